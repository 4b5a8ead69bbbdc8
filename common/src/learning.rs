//! The learning law: switching sequences, the bang-bang law, the paper's learning algorithm
//! (single and multi switch), and a model-seeded learner. Pure: no IPC, clock or logging.
//!
//! ## Switching sequence
//! A trial is a list of phases `Accel | Cruise | Decel`, each ending at a given `s`; the last
//! phase is `Decel` until `sdot <= 0`. Single switch (paper section 3):
//! `[Accel to s1, Cruise to s2, Decel]`. Multi switch (section 4), split at a contact point
//! `s_c`: `[Accel to sa1, Cruise to sa2, Decel to s_c, Accel to sb1, Cruise to sb2, Decel]`.
//!
//! ## Readings of the paper's garbled formulas (documented choices)
//! - Eq. (11), second case: printed as `gamma (s2 - s1) / (2 (sf - ds + delta))`. With `s` in
//!   `[0, 1]` this is a length only if the numerator is read against the path length, so we
//!   use the dimensionally consistent `eps = gamma ds L / (2 (L - ds + delta))`, `L = sf - s0`,
//!   which equals the printed formula for `L = 1`. For small `ds` and `delta` it is about
//!   `gamma ds / 2`: the pair closes by the fraction `gamma` of the gap per trial, as the text
//!   says ("how fast the switch points approach each other at final stages").
//! - Eq. (11), first case: `eps = alpha L` while `ds > 2 alpha L`.
//! - Eq. (12): `s1 += eps`, `s2 -= eps + delta` (the step of this update and the last final
//!   error). If that would put `s2` before `s1`, both collapse onto one switch at the corrected
//!   `s2` (the end error wins: the robot must stop at `sf`).
//! - Convergence: `ds < cruise_tol` and `|delta| < beta`.
//! - Contact (the trial crossed the MVC): the trial's switch points are discarded (fall back to
//!   the last trial without contact) and the problem is split at the first contact point `s_c`
//!   into two single-switch problems, each started with the cruise of the fallback trial and
//!   updated with its own step `eps_near` (smaller, "increase of velocity must be slow near a
//!   difficult portion of the path"); a further contact in a sub-problem halves that
//!   sub-problem's step and falls back again. Segment a has no final error of its own (it ends
//!   at `s_c` by construction), so only its cruise is shrunk; segment b takes the final error.

use crate::reference::{Arc, Profile};
use serde::{Deserialize, Serialize};
use thiserror::Error;

/// Largest number of phases in a sequence.
pub const MAX_PHASES: usize = 12;

/// A phase of the bang-bang motion.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum Phase {
    /// `sddot` at its upper bound.
    Accel,
    /// `sddot = 0` (clamped into the bounds).
    Cruise,
    /// `sddot` at its lower bound.
    Decel,
}

/// A switching sequence: phases and the `s` at which each ends (the last one never ends).
/// Serialized as `{ phases: [..], ends: [..] }` with one end fewer than phases (JSON has no
/// infinity).
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
#[serde(into = "SequenceSpec", try_from = "SequenceSpec")]
pub struct Sequence {
    count: usize,
    phases: [Phase; MAX_PHASES],
    ends: [f64; MAX_PHASES],
}

/// Errors building a sequence.
#[derive(Debug, Error, Clone, PartialEq)]
pub enum SequenceError {
    /// Too many or no phases.
    #[error("a sequence needs 1..={MAX_PHASES} phases, got {0}")]
    Count(usize),
    /// Phase ends must be non-decreasing.
    #[error("phase ends must be non-decreasing: phase {index} ends at {end} before {prev}")]
    Unordered { index: usize, end: f64, prev: f64 },
    /// The last phase must be a deceleration.
    #[error("the last phase must be Decel, got {0:?}")]
    LastNotDecel(Phase),
    /// A switch point is not finite.
    #[error("switch point {index} is not finite: {end}")]
    NotFinite { index: usize, end: f64 },
}

/// Serialized form of a [`Sequence`].
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct SequenceSpec {
    /// Phases in order.
    pub phases: Vec<Phase>,
    /// End of every phase but the last.
    pub ends: Vec<f64>,
}

impl From<Sequence> for SequenceSpec {
    fn from(s: Sequence) -> Self {
        Self {
            phases: s.phases[..s.count].to_vec(),
            ends: s.ends[..s.count - 1].to_vec(),
        }
    }
}

impl TryFrom<SequenceSpec> for Sequence {
    type Error = SequenceError;
    fn try_from(spec: SequenceSpec) -> Result<Self, Self::Error> {
        if spec.ends.len() + 1 != spec.phases.len() {
            return Err(SequenceError::Count(spec.phases.len()));
        }
        let pairs: Vec<(Phase, f64)> = spec
            .phases
            .iter()
            .enumerate()
            .map(|(i, p)| (*p, spec.ends.get(i).copied().unwrap_or(f64::INFINITY)))
            .collect();
        Sequence::new(&pairs)
    }
}

impl Sequence {
    /// A sequence from `(phase, end)` pairs; the last pair's end is ignored (runs until stop).
    pub fn new(spec: &[(Phase, f64)]) -> Result<Self, SequenceError> {
        if spec.is_empty() || spec.len() > MAX_PHASES {
            return Err(SequenceError::Count(spec.len()));
        }
        let mut seq = Self {
            count: spec.len(),
            phases: [Phase::Decel; MAX_PHASES],
            ends: [f64::INFINITY; MAX_PHASES],
        };
        for (i, &(p, e)) in spec.iter().enumerate() {
            seq.phases[i] = p;
            if i + 1 < spec.len() {
                if !e.is_finite() {
                    return Err(SequenceError::NotFinite { index: i, end: e });
                }
                if i > 0 && e < seq.ends[i - 1] {
                    return Err(SequenceError::Unordered {
                        index: i,
                        end: e,
                        prev: seq.ends[i - 1],
                    });
                }
                seq.ends[i] = e;
            }
        }
        let last = seq.phases[spec.len() - 1];
        if last != Phase::Decel {
            return Err(SequenceError::LastNotDecel(last));
        }
        Ok(seq)
    }

    /// `[Accel to s1, Cruise to s2, Decel]`.
    pub fn single(s1: f64, s2: f64) -> Result<Self, SequenceError> {
        Self::new(&[
            (Phase::Accel, s1),
            (Phase::Cruise, s2),
            (Phase::Decel, f64::INFINITY),
        ])
    }

    /// Number of phases.
    pub fn len(&self) -> usize {
        self.count
    }

    /// Never empty.
    pub fn is_empty(&self) -> bool {
        false
    }

    /// Phase `i` and its end.
    pub fn phase(&self, i: usize) -> (Phase, f64) {
        (self.phases[i], self.ends[i])
    }

    /// Index of the phase active at `s` at or after phase `from` (phases are left when `s`
    /// reaches their end; the index never goes back within a trial).
    pub fn phase_index(&self, s: f64, from: usize) -> usize {
        let mut i = from.min(self.count - 1);
        while i + 1 < self.count && s >= self.ends[i] {
            i += 1;
        }
        i
    }

    /// The finite switch points (phase ends).
    pub fn switch_points(&self) -> impl Iterator<Item = f64> + '_ {
        self.ends[..self.count - 1].iter().copied()
    }
}

/// The `sddot` target of a phase, given the admissible interval `[lo, hi]` at the current
/// state. When the interval is empty (the state is above the MVC: contact) the law brakes as
/// hard as the rows allow, `min(lo, hi)`, and the caller records the contact.
pub fn phase_target(phase: Phase, lo: f64, hi: f64) -> f64 {
    if lo > hi {
        return lo.min(hi);
    }
    match phase {
        Phase::Accel => hi,
        Phase::Decel => lo,
        Phase::Cruise => 0.0f64.clamp(lo, hi),
    }
}

/// What a trial produced (the same type from the in-process runner and from the processes).
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct TrialOutcome {
    /// Trial number (1-based).
    pub trial: u32,
    /// Switch points the trial ran with.
    pub switch_points: Vec<f64>,
    /// `s` where the motion stopped (interpolated inside the last tick).
    pub s_end: f64,
    /// Final error `delta = s_end - sf`.
    pub delta: f64,
    /// Duration until `sdot <= 0` (interpolated inside the last tick), s.
    pub time_s: f64,
    /// `s` where the state first went above the MVC, per contact region.
    pub contacts: Vec<f64>,
    /// Largest distance of the plant from the path (ground truth), path units.
    pub max_path_deviation: f64,
    /// Largest `|tau_i| / tau_max_i` applied.
    pub peak_torque_ratio: f64,
    /// `sdot` at the first switch point (the paper's `sdot^i` column).
    pub sdot_at_switch: f64,
    /// Ended by timeout or fault rather than by stopping.
    pub aborted: bool,
    /// Ticks on which the torque QP failed and the last torque was held.
    pub solver_failures: u32,
}

impl TrialOutcome {
    /// Whether the trial touched the non-feasible region.
    pub fn contact(&self) -> bool {
        !self.contacts.is_empty()
    }
}

/// Parameters of the paper's law.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct PaperParams {
    /// Early step as a fraction of the path length (`alpha < 0.5`; paper: 0.1 line, 0.08 circle).
    pub alpha: f64,
    /// Late step fraction of the gap (`gamma <= 1`; paper: 0.75..0.9).
    pub gamma: f64,
    /// Final-error tolerance, path units.
    pub beta: f64,
    /// Cruise-length tolerance, path units.
    pub cruise_tol: f64,
    /// Step of the sub-problems after a split, as a fraction of the path length (Table 4: 0.005).
    pub alpha_near: f64,
}

impl Default for PaperParams {
    fn default() -> Self {
        Self {
            alpha: 0.1,
            gamma: 0.85,
            beta: 0.005,
            cruise_tol: 0.005,
            alpha_near: 0.005,
        }
    }
}

/// Invalid learning parameters.
#[derive(Debug, Error, Clone, PartialEq)]
pub enum LawError {
    /// A parameter is outside its range.
    #[error("learning parameter `{name}` = {value} is outside {range}")]
    Param {
        name: &'static str,
        value: f64,
        range: &'static str,
    },
    /// Sequence error.
    #[error(transparent)]
    Sequence(#[from] SequenceError),
    /// The reference profile has no usable structure.
    #[error("reference profile cannot seed a sequence: {0}")]
    Seed(String),
}

impl PaperParams {
    /// Check ranges.
    pub fn validate(&self) -> Result<(), LawError> {
        let check = |name, value: f64, ok: bool, range| {
            if ok {
                Ok(())
            } else {
                Err(LawError::Param { name, value, range })
            }
        };
        check(
            "alpha",
            self.alpha,
            self.alpha > 0.0 && self.alpha < 0.5,
            "(0, 0.5)",
        )?;
        check(
            "gamma",
            self.gamma,
            self.gamma > 0.0 && self.gamma <= 1.0,
            "(0, 1]",
        )?;
        check(
            "beta",
            self.beta,
            self.beta > 0.0 && self.beta.is_finite(),
            "(0, inf)",
        )?;
        check(
            "cruise_tol",
            self.cruise_tol,
            self.cruise_tol > 0.0 && self.cruise_tol.is_finite(),
            "(0, inf)",
        )?;
        check(
            "alpha_near",
            self.alpha_near,
            self.alpha_near > 0.0 && self.alpha_near < 0.5,
            "(0, 0.5)",
        )
    }
}

/// One single-switch pair being learned.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct Pair {
    /// End of the acceleration.
    pub s1: f64,
    /// End of the cruise.
    pub s2: f64,
    /// Step used to reach these values.
    pub eps: f64,
    /// Step size while far (`alpha L`).
    pub step: f64,
}

impl Pair {
    /// Cruise length.
    pub fn ds(&self) -> f64 {
        self.s2 - self.s1
    }
}

/// Eq. (11): the step for a pair with cruise length `ds`, final error `delta`, path length `l`.
pub fn paper_step(ds: f64, delta: f64, step_far: f64, gamma: f64, l: f64) -> f64 {
    if ds > 2.0 * step_far {
        step_far
    } else {
        let den = 2.0 * (l - ds + delta);
        if den > 1e-12 * l {
            gamma * ds * l / den
        } else {
            0.5 * gamma * ds
        }
    }
}

/// One row of the learning table (the paper's Table 2 / Table 4 columns).
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct TableRow {
    /// Trial number.
    pub step: u32,
    /// Switch pairs `(s1, s2, ds, eps)`, one per segment.
    pub pairs: Vec<(f64, f64, f64, f64)>,
    /// `sdot` at the first switch.
    pub sdot: f64,
    /// Final error.
    pub delta: f64,
    /// Contact flag.
    pub contact: bool,
    /// Trial time, s.
    pub time_s: f64,
}

/// The paper's learning state: one single-switch pair per segment, the segments separated by
/// the contact points found so far (section 4).
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct PaperLaw {
    params: PaperParams,
    s0: f64,
    sf: f64,
    /// One pair per segment (`splits.len() + 1` of them).
    pairs: Vec<Pair>,
    /// Contact points separating the segments, increasing.
    splits: Vec<f64>,
    /// Pairs of the last trial that ran without contact (with the same splits).
    last_good: Option<Vec<Pair>>,
    converged: bool,
}

/// How far beyond `sf` switch points may go, as a fraction of the path length (paths are
/// defined that far; a plant that stops short needs its switches late).
pub const OVERSHOOT_MARGIN: f64 = 0.2;

/// Largest number of segments (each takes three phases of a [`Sequence`]).
pub const MAX_SEGMENTS: usize = MAX_PHASES / 3;

impl PaperLaw {
    /// Start: `s1 = s0 + alpha L`, `s2 = sf - alpha L` (the paper's first trial).
    pub fn new(params: PaperParams, s0: f64, sf: f64) -> Result<Self, LawError> {
        params.validate()?;
        let l = sf - s0;
        let step = params.alpha * l;
        let pair = Pair {
            s1: s0 + step,
            s2: sf - step,
            eps: step,
            step,
        };
        Ok(Self {
            params,
            s0,
            sf,
            pairs: vec![pair],
            splits: Vec::new(),
            last_good: None,
            converged: false,
        })
    }

    /// Parameters.
    pub fn params(&self) -> &PaperParams {
        &self.params
    }

    /// Pairs of the next trial, one per segment.
    pub fn pairs(&self) -> &[Pair] {
        &self.pairs
    }

    /// The first split point, if split.
    pub fn split(&self) -> Option<f64> {
        self.splits.first().copied()
    }

    /// All split points.
    pub fn splits(&self) -> &[f64] {
        &self.splits
    }

    /// Converged (every cruise and the final error within tolerance).
    pub fn converged(&self) -> bool {
        self.converged
    }

    /// The sequence of the next trial.
    pub fn sequence(&self) -> Result<Sequence, LawError> {
        Ok(pairs_to_sequence(&self.pairs, &self.splits)?)
    }

    fn segment_of(&self, s: f64) -> usize {
        self.splits.iter().take_while(|&&c| s >= c).count()
    }

    /// Update after a trial (equations 9-12 and section 4).
    pub fn update(&mut self, outcome: &TrialOutcome) {
        let l = self.sf - self.s0;
        let p = self.params;
        self.converged = false;
        if outcome.contact() {
            self.on_contact(outcome.contacts[0]);
            return;
        }
        self.last_good = Some(self.pairs.clone());
        let delta = outcome.delta;
        let last = self.pairs.len() - 1;
        let mut all_closed = true;
        for k in 0..self.pairs.len() {
            let pr = self.pairs[k];
            let ds = pr.ds();
            // Only the last segment ends at sf and takes the final error (eq. 12).
            let d = if k == last { delta } else { 0.0 };
            let eps = paper_step(ds, d, pr.step, p.gamma, l);
            let lo = if k == 0 { self.s0 } else { self.splits[k - 1] };
            let mut s1 = pr.s1 + eps;
            let mut s2 = pr.s2 - eps - d;
            if k < last {
                s2 = s2.min(self.splits[k]);
            }
            if s2 < s1 {
                // Collapse onto one switch at the corrected s2 (the end error wins).
                s1 = s2.max(lo);
                s2 = s1;
            }
            if ds >= p.cruise_tol {
                all_closed = false;
            }
            self.pairs[k] = Pair {
                s1,
                s2,
                eps,
                step: pr.step,
            };
        }
        self.clamp_pairs();
        self.converged = all_closed && delta.abs() < p.beta;
    }

    /// Keep every switch inside its segment and within `[s0, sf + OVERSHOOT_MARGIN L]`.
    fn clamp_pairs(&mut self) {
        let hi = self.sf + OVERSHOOT_MARGIN * (self.sf - self.s0);
        for k in 0..self.pairs.len() {
            let lo = if k == 0 { self.s0 } else { self.splits[k - 1] };
            let top = self.splits.get(k).copied().unwrap_or(hi);
            let pr = &mut self.pairs[k];
            pr.s1 = pr.s1.clamp(lo, top);
            pr.s2 = pr.s2.clamp(pr.s1, top);
        }
    }

    /// Section 4: a contact at `sc`. Far from the known contact points it becomes a new split
    /// (the segment holding it becomes two single-switch problems, each starting from the
    /// fallback trial's cruise, with the small step `alpha_near L`); at a known split it means
    /// the segment before it approached too fast: fall back and halve that segment's step.
    fn on_contact(&mut self, sc: f64) {
        let l = self.sf - self.s0;
        let near = self.params.alpha_near * l;
        let known = self
            .splits
            .iter()
            .position(|&c| (c - sc).abs() <= 4.0 * near);
        match known {
            None if self.pairs.len() < MAX_SEGMENTS => {
                if let Some(good) = self.last_good.clone() {
                    self.pairs = good;
                }
                let k = self.segment_of(sc);
                let base = self.pairs[k];
                let lo = if k == 0 { self.s0 } else { self.splits[k - 1] };
                let sc = sc.clamp(lo + 2.0 * near, self.sf - 2.0 * near);
                // Left part: keep its acceleration, cruise up to just before the contact.
                let a1 = base.s1.min(sc - near);
                let a = Pair {
                    s1: a1,
                    s2: (sc - near).max(a1),
                    eps: 0.0,
                    step: near,
                };
                // Right part: accelerate again just after it, keep the old end of the cruise.
                let b1 = sc + near;
                let b = Pair {
                    s1: b1,
                    s2: base.s2.max(b1),
                    eps: 0.0,
                    step: near,
                };
                self.pairs[k] = a;
                self.pairs.insert(k + 1, b);
                self.splits.insert(k, sc);
                for pr in &mut self.pairs {
                    pr.step = pr.step.min(near.max(pr.step * 0.5));
                }
                self.last_good = None;
            }
            _ => {
                // Contact at (or near) a known split, or no room for more segments: every
                // segment up to that split shaped the speed with which the motion arrived
                // there, so those fall back to the last contact-free trial and learn on with
                // half their step; the segments after it keep their last update (it came from
                // a contact-free trial; this trial says nothing about them).
                let i = match known {
                    Some(i) => i,
                    None => self.segment_of(sc),
                }
                .min(self.pairs.len() - 1);
                for k in 0..=i {
                    if let Some(g) = self.last_good.as_ref().and_then(|g| g.get(k)) {
                        self.pairs[k] = *g;
                    }
                    self.pairs[k].step *= 0.5;
                    self.pairs[k].eps = 0.0;
                }
            }
        }
        self.clamp_pairs();
    }

    /// Table row for a finished trial (pairs as they ran).
    pub fn table_row(ran: &[Pair], outcome: &TrialOutcome) -> TableRow {
        TableRow {
            step: outcome.trial,
            pairs: ran.iter().map(|p| (p.s1, p.s2, p.ds(), p.eps)).collect(),
            sdot: outcome.sdot_at_switch,
            delta: outcome.delta,
            contact: outcome.contact(),
            time_s: outcome.time_s,
        }
    }
}

/// The sequence of single-switch pairs separated by split points:
/// `[Accel s1, Cruise s2, Decel split_1, Accel s1', Cruise s2', Decel split_2, .., Decel]`,
/// with every end clamped so the ends are non-decreasing.
pub fn pairs_to_sequence(pairs: &[Pair], splits: &[f64]) -> Result<Sequence, SequenceError> {
    if pairs.is_empty() || pairs.len() != splits.len() + 1 || 3 * pairs.len() > MAX_PHASES {
        return Err(SequenceError::Count(3 * pairs.len()));
    }
    let mut spec: Vec<(Phase, f64)> = Vec::with_capacity(3 * pairs.len());
    let mut floor = f64::NEG_INFINITY;
    for (k, p) in pairs.iter().enumerate() {
        let s1 = p.s1.max(floor);
        let s2 = p.s2.max(s1);
        spec.push((Phase::Accel, s1));
        spec.push((Phase::Cruise, s2));
        match splits.get(k) {
            Some(&c) => {
                let c = c.max(s2);
                spec.push((Phase::Decel, c));
                floor = c;
            }
            None => spec.push((Phase::Decel, f64::INFINITY)),
        }
    }
    Sequence::new(&spec)
}

/// Sequence from a reference profile: its runs of Accel / Decel arcs (boundary arcs ride the MVC;
/// they become cruise phases, the closest constant-speed stand-in).
pub fn sequence_from_profile(profile: &Profile) -> Result<Sequence, LawError> {
    let mut spec: Vec<(Phase, f64)> = Vec::new();
    let n = profile.arcs.len();
    for (i, arc) in profile.arcs.iter().enumerate() {
        let phase = match arc {
            Arc::Accel => Phase::Accel,
            Arc::Decel => Phase::Decel,
            Arc::Boundary => Phase::Cruise,
        };
        let end = profile.s[i + 1];
        match spec.last_mut() {
            Some((p, e)) if *p == phase => *e = end,
            _ => spec.push((phase, end)),
        }
        let _ = n;
    }
    // Merge tiny runs (single grid intervals flickering at a contact) into their neighbours.
    if spec.len() > MAX_PHASES {
        return Err(LawError::Seed(format!(
            "{} phases exceed {MAX_PHASES}",
            spec.len()
        )));
    }
    match spec.last() {
        Some((Phase::Decel, _)) => {}
        _ => spec.push((Phase::Decel, f64::INFINITY)),
    }
    Ok(Sequence::new(&spec)?)
}

/// What a trial executes: a switching sequence (integrated on the model into a nominal
/// phase-plane curve by the controller) or a ready phase-plane profile (the seeded learner's
/// time-optimal plans).
#[derive(Debug, Clone, PartialEq)]
pub enum Plan {
    /// Bang-bang phases.
    Sequence(Sequence),
    /// `sdot^2 = x[i]` at `s[i]`, rest to rest, and the switching structure it has.
    Profile {
        s: Vec<f64>,
        x: Vec<f64>,
        sequence: Sequence,
    },
}

impl Plan {
    /// The switching sequence (for phases, switch points and tables).
    pub fn sequence(&self) -> Sequence {
        match self {
            Plan::Sequence(s) => *s,
            Plan::Profile { sequence, .. } => *sequence,
        }
    }
}

/// The seeded learner's persistent state.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct SeededState {
    /// End of the planned rest-to-rest motion, path units (starts at `sf`).
    pub target: f64,
    /// Fraction of the torque box the plan may use (starts at 1); the rest is left to the
    /// controller's tracking feedback.
    pub limit_scale: f64,
    /// `(target, delta)` of the last contact-free trial (for the secant step).
    pub history: Option<(f64, f64)>,
    /// Converged.
    pub converged: bool,
}

/// Model-seeded learner (beyond the paper). Trial 1 runs the reference optimum of the
/// controller's model (rest to rest on `[s0, sf]`). It then learns two numbers from the
/// measured outcome, and every trial re-plans the exact optimum on the model with them, so all
/// switch points move consistently:
/// - the planned end `target`: the plan stops at `target`, and the final error moves it
///   (eq. 9 for the first step, then a secant step, the stopping point being close to linear
///   in the target);
/// - the torque margin `limit_scale`: a contact (the plant could not follow the plan and went
///   above the MVC: on the circle's deceleration arc into its critical point the bound weakens
///   as the speed rises, so the slightest lag of a plan that uses the whole torque box runs
///   away) shrinks the torque box the plan may use by the fraction `contact_backoff`, which
///   leaves the controller's phase-plane feedback that much authority to hold the plan.
///
/// Converged when a trial without contact stops within `beta`.
#[derive(Debug, Clone, Serialize, Deserialize)]
pub struct SeededLearner {
    state: SeededState,
    beta: f64,
    backoff: f64,
    grid: usize,
    sf: f64,
    s0: f64,
    #[serde(skip)]
    cons: Option<crate::constraints::Constraints>,
}

impl PartialEq for SeededLearner {
    fn eq(&self, other: &Self) -> bool {
        self.state == other.state
            && self.beta == other.beta
            && self.backoff == other.backoff
            && self.grid == other.grid
    }
}

impl SeededLearner {
    /// A learner planning on `cons` (the controller's model and path) with a reference grid of
    /// `grid` intervals. `contact_backoff` is the fraction of the torque box given up per
    /// contact.
    pub fn new(
        cons: crate::constraints::Constraints,
        grid: usize,
        beta: f64,
        contact_backoff: f64,
    ) -> Result<Self, LawError> {
        let check = |name, value: f64, ok: bool, range| {
            if ok {
                Ok(())
            } else {
                Err(LawError::Param { name, value, range })
            }
        };
        check("beta", beta, beta > 0.0 && beta.is_finite(), "(0, inf)")?;
        check(
            "contact_backoff",
            contact_backoff,
            contact_backoff > 0.0 && contact_backoff < 0.5,
            "(0, 0.5)",
        )?;
        check("grid", grid as f64, grid >= 2, ">= 2")?;
        let (s0, sf) = (cons.path().s0(), cons.path().sf());
        Ok(Self {
            state: SeededState {
                target: sf,
                limit_scale: 1.0,
                history: None,
                converged: false,
            },
            beta,
            backoff: contact_backoff,
            grid,
            sf,
            s0,
            cons: Some(cons),
        })
    }

    /// Re-attach the model after loading a persisted state.
    pub fn attach(&mut self, cons: crate::constraints::Constraints) {
        self.cons = Some(cons);
    }

    /// The learned state.
    pub fn state(&self) -> &SeededState {
        &self.state
    }

    /// Converged.
    pub fn converged(&self) -> bool {
        self.state.converged
    }

    /// The plan of the next trial: the model's optimum to `target` within `limit_scale` of the
    /// torque box.
    pub fn plan(&self) -> Result<Plan, LawError> {
        let cons = self.cons.as_ref().ok_or_else(|| {
            LawError::Seed("no model attached (call attach after loading)".into())
        })?;
        let mut cons = cons.with_limit_scale(self.state.limit_scale);
        let n = ((self.grid as f64) * (self.state.target - self.s0) / (self.sf - self.s0))
            .round()
            .max(2.0) as usize;
        let rows = crate::reference::GridRows::new_range(&mut cons, self.s0, self.state.target, n)
            .map_err(|e| LawError::Seed(e.to_string()))?;
        let profile = crate::reference::Reachability::new(rows)
            .solve()
            .map_err(|e| LawError::Seed(e.to_string()))?;
        let sequence = sequence_from_profile(&profile)?;
        let x = profile.sdot.iter().map(|v| v * v).collect();
        Ok(Plan::Profile {
            s: profile.s,
            x,
            sequence,
        })
    }

    /// Update after a trial.
    pub fn update(&mut self, outcome: &TrialOutcome) {
        let st = &mut self.state;
        if outcome.contact() {
            st.limit_scale = (st.limit_scale * (1.0 - self.backoff)).max(0.5);
            st.converged = false;
            return;
        }
        let delta = outcome.delta;
        st.converged = delta.abs() < self.beta;
        let mut next = st.target - delta;
        if let Some((prev_target, prev_delta)) = st.history {
            let slope = (delta - prev_delta) / (st.target - prev_target);
            if slope.is_finite() && slope > 0.2 && slope < 5.0 {
                next = st.target - delta / slope;
            }
        }
        st.history = Some((st.target, delta));
        // Keep the target within the overshoot margin of the path.
        let l = self.sf - self.s0;
        st.target = next.clamp(self.s0 + 0.5 * l, self.sf + 0.2 * l);
    }
}

/// Either learning law, with one interface for the controller process (and serializable, so
/// the learning state can be persisted and resumed).
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(tag = "learner", rename_all = "snake_case")]
pub enum Learner {
    /// The paper's law.
    Paper(PaperLaw),
    /// The model-seeded learner.
    Seeded(SeededLearner),
}

impl Learner {
    /// Plan of the next trial.
    pub fn plan(&self) -> Result<Plan, LawError> {
        match self {
            Learner::Paper(p) => Ok(Plan::Sequence(p.sequence()?)),
            Learner::Seeded(s) => s.plan(),
        }
    }

    /// Switching sequence of the next trial.
    pub fn sequence(&self) -> Result<Sequence, LawError> {
        Ok(self.plan()?.sequence())
    }

    /// Learn from a finished trial.
    pub fn update(&mut self, outcome: &TrialOutcome) {
        match self {
            Learner::Paper(p) => p.update(outcome),
            Learner::Seeded(s) => s.update(outcome),
        }
    }

    /// Whether the law has converged.
    pub fn converged(&self) -> bool {
        match self {
            Learner::Paper(p) => p.converged(),
            Learner::Seeded(s) => s.converged(),
        }
    }

    /// The table row of a trial that ran with the current state (call before [`Self::update`]).
    pub fn table_row(&self, outcome: &TrialOutcome) -> TableRow {
        match self {
            Learner::Paper(p) => PaperLaw::table_row(p.pairs(), outcome),
            Learner::Seeded(_) => {
                let sw = &outcome.switch_points;
                let pairs = sw.chunks(2).map(|c| {
                    let (a, b) = (c[0], *c.get(1).unwrap_or(&c[0]));
                    (a, b, b - a, 0.0)
                });
                TableRow {
                    step: outcome.trial,
                    pairs: pairs.collect(),
                    sdot: outcome.sdot_at_switch,
                    delta: outcome.delta,
                    contact: outcome.contact(),
                    time_s: outcome.time_s,
                }
            }
        }
    }
}

/// The per-trial table in the paper's columns, one block of `s1 s2 ds eps` per switch pair
/// (Table 4 for the multi-switch case), then `sdot`, `delta`, contact and `t`.
pub fn format_table(rows: &[TableRow]) -> String {
    let blocks = rows.iter().map(|r| r.pairs.len()).max().unwrap_or(1).max(1);
    let mut out = String::from("step");
    for b in 0..blocks {
        let tag = if blocks > 1 {
            ["a", "b", "c", "d", "e", "f"]
                .get(b)
                .copied()
                .unwrap_or("x")
        } else {
            ""
        };
        out += &format!(
            "  {:>7} {:>7} {:>7} {:>7}",
            format!("s{tag}1"),
            format!("s{tag}2"),
            format!("ds{tag}"),
            "eps"
        );
    }
    out += &format!(
        "  {:>8} {:>8} {:>7} {:>8}\n",
        "sdot", "delta", "contact", "t [s]"
    );
    for r in rows {
        out += &format!("{:4}", r.step);
        for b in 0..blocks {
            match r.pairs.get(b) {
                Some((s1, s2, ds, eps)) => {
                    out += &format!("  {s1:7.4} {s2:7.4} {ds:7.4} {eps:7.4}")
                }
                None => out += &format!("  {:>7} {:>7} {:>7} {:>7}", "-", "-", "-", "-"),
            }
        }
        out += &format!(
            "  {:8.4} {:+8.4} {:>7} {:8.4}\n",
            r.sdot,
            r.delta,
            if r.contact { 1 } else { 0 },
            r.time_s
        );
    }
    out
}
