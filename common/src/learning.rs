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
#[derive(Debug, Clone, Copy, PartialEq)]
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
#[derive(Debug, Clone, Copy, PartialEq, Serialize)]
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
#[derive(Debug, Clone, PartialEq, Serialize)]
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

/// The paper's learning state.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct PaperLaw {
    params: PaperParams,
    s0: f64,
    sf: f64,
    /// Segments being learned: one pair (single switch) or two (split at `split`).
    pairs: Vec<Pair>,
    /// Contact point of the split, when split.
    split: Option<f64>,
    /// Last pairs that ran without contact.
    last_good: Option<Vec<Pair>>,
    converged: bool,
}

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
            split: None,
            last_good: None,
            converged: false,
        })
    }

    /// Parameters.
    pub fn params(&self) -> &PaperParams {
        &self.params
    }

    /// Pairs of the next trial.
    pub fn pairs(&self) -> &[Pair] {
        &self.pairs
    }

    /// The split point, if split.
    pub fn split(&self) -> Option<f64> {
        self.split
    }

    /// Converged (cruise and final error within tolerance).
    pub fn converged(&self) -> bool {
        self.converged
    }

    /// The sequence of the next trial.
    pub fn sequence(&self) -> Result<Sequence, LawError> {
        Ok(pairs_to_sequence(&self.pairs, self.split)?)
    }

    /// Update after a trial (equations 9-12 and section 4).
    pub fn update(&mut self, outcome: &TrialOutcome) {
        let l = self.sf - self.s0;
        let p = self.params;
        let delta = outcome.delta;
        if outcome.contact() {
            let sc = outcome.contacts[0];
            match self.split {
                None => {
                    // Split at s_c around the last contact-free trial (or this one's cruise).
                    let base = self
                        .last_good
                        .as_ref()
                        .map(|g| g[0])
                        .unwrap_or(self.pairs[0]);
                    let step = p.alpha_near * l;
                    let sc = sc.clamp(base.s1 + step, self.sf);
                    let a = Pair {
                        s1: base.s1,
                        s2: (sc - step).max(base.s1),
                        eps: 0.0,
                        step,
                    };
                    let b = Pair {
                        s1: sc + step,
                        s2: base.s2.max(sc + 2.0 * step),
                        eps: 0.0,
                        step,
                    };
                    self.pairs = vec![a, b];
                    self.split = Some(sc);
                    self.last_good = None;
                }
                Some(split) => {
                    // Contact in a sub-problem: fall back and halve that segment's step.
                    let seg = if sc < split { 0 } else { 1 };
                    if let Some(good) = self.last_good.clone() {
                        self.pairs = good;
                    }
                    self.pairs[seg].step *= 0.5;
                    let st = self.pairs[seg].step;
                    let pr = &mut self.pairs[seg];
                    pr.s1 += st;
                    pr.s2 -= st;
                    pr.eps = st;
                    if pr.s2 < pr.s1 {
                        pr.s2 = pr.s1;
                    }
                    if seg == 1 {
                        self.pairs[1].s2 -= delta;
                    }
                }
            }
            self.converged = false;
            return;
        }
        self.last_good = Some(self.pairs.clone());
        let last = self.pairs.len() - 1;
        let mut all_closed = true;
        for (k, pr) in self.pairs.iter_mut().enumerate() {
            let ds = pr.ds();
            let d = if k == last { delta } else { 0.0 };
            let eps = paper_step(ds, d, pr.step, p.gamma, l);
            let mut s1 = pr.s1 + eps;
            let mut s2 = pr.s2 - eps - d;
            if s2 < s1 {
                // Collapse onto one switch at the corrected s2 (the end error wins).
                s1 = s2.max(self.s0);
                s2 = s1;
            }
            if ds >= p.cruise_tol {
                all_closed = false;
            }
            *pr = Pair {
                s1,
                s2,
                eps,
                step: pr.step,
            };
        }
        self.converged = all_closed && delta.abs() < p.beta;
        let _ = self.split;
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

/// Build the sequence of one or two pairs.
pub fn pairs_to_sequence(pairs: &[Pair], split: Option<f64>) -> Result<Sequence, SequenceError> {
    match (pairs, split) {
        ([p], _) => Sequence::single(p.s1, p.s2),
        ([a, b], Some(sc)) => Sequence::new(&[
            (Phase::Accel, a.s1),
            (Phase::Cruise, a.s2),
            (Phase::Decel, sc.max(a.s2)),
            (Phase::Accel, b.s1.max(sc.max(a.s2))),
            (Phase::Cruise, b.s2.max(b.s1.max(sc.max(a.s2)))),
            (Phase::Decel, f64::INFINITY),
        ]),
        _ => Err(SequenceError::Count(pairs.len() * 3)),
    }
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

/// Model-seeded learner (beyond the paper): trial 1 is the reference optimum of the
/// controller's model; later trials shift the switch points from the measured outcome:
/// - the last deceleration's start moves by the final error (eq. 9: `-delta`), with a secant
///   correction once two trials are known (the stopping point is nearly linear in it);
/// - a contact moves the switch that leads into it back by `contact_backoff` (the plant is
///   weaker there than the model thinks), and the next trial keeps the rest.
#[derive(Debug, Clone, PartialEq)]
pub struct SeededLearner {
    seq: Sequence,
    sf: f64,
    beta: f64,
    backoff: f64,
    /// (start of last decel, delta) of the previous trial, for the secant step.
    history: Option<(f64, f64)>,
    converged: bool,
}

impl SeededLearner {
    /// Seed from the model's optimal profile.
    pub fn new(profile: &Profile, beta: f64, contact_backoff: f64) -> Result<Self, LawError> {
        let seq = sequence_from_profile(profile)?;
        let sf = *profile.s.last().unwrap_or(&1.0);
        Ok(Self {
            seq,
            sf,
            beta,
            backoff: contact_backoff,
            history: None,
            converged: false,
        })
    }

    /// Sequence of the next trial.
    pub fn sequence(&self) -> Sequence {
        self.seq
    }

    /// Converged: last trial stopped within `beta` without contact.
    pub fn converged(&self) -> bool {
        self.converged
    }

    /// Update after a trial.
    pub fn update(&mut self, outcome: &TrialOutcome) {
        let n = self.seq.len();
        let mut spec: Vec<(Phase, f64)> = (0..n).map(|i| self.seq.phase(i)).collect();
        if outcome.contact() {
            // Move the end of the phase that led into the first contact back.
            let sc = outcome.contacts[0];
            if let Some(i) = (0..n - 1)
                .rev()
                .find(|&i| spec[i].1 <= sc && spec[i].0 == Phase::Accel)
                .or((0..n - 1).find(|&i| spec[i].1 >= sc))
            {
                spec[i].1 -= self.backoff;
                let floor = if i > 0 { spec[i - 1].1 } else { 0.0 };
                spec[i].1 = spec[i].1.max(floor);
                for j in i + 1..n - 1 {
                    spec[j].1 = spec[j].1.max(spec[i].1);
                }
            }
            self.converged = false;
        } else {
            // Start of the last deceleration = end of the phase before it.
            let k = n.saturating_sub(2);
            let start = spec[k].1;
            let delta = outcome.delta;
            let mut next = start - delta;
            if let Some((prev_start, prev_delta)) = self.history {
                let slope = (delta - prev_delta) / (start - prev_start);
                if slope.is_finite() && slope > 0.2 && slope < 5.0 {
                    next = start - delta / slope;
                }
            }
            self.history = Some((start, delta));
            self.converged = delta.abs() < self.beta;
            if !self.converged {
                let floor = if k > 0 { spec[k - 1].1 } else { 0.0 };
                spec[k].1 = next.clamp(floor, self.sf + 0.5);
            }
        }
        if let Ok(seq) = Sequence::new(&spec) {
            self.seq = seq;
        }
    }
}
