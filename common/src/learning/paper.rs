//! The paper's learning law (sections 3 and 4): one single-switch pair `(s1, s2)` per segment,
//! closing in on the switch point by eq. (10)-(12), and the split at a contact.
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

use super::error::LawError;
use super::outcome::TrialOutcome;
use super::sequence::{MAX_PHASES, Phase, Sequence, SequenceError};
use super::table::TableRow;
use serde::{Deserialize, Serialize};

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

impl PaperLaw {
    /// What makes this (persisted) law unfit to continue in place of `fresh`, the law the
    /// current configuration starts: parameters or path range that differ (named with both
    /// values), and switch points or splits that are not finite, leave `[s0, sf + margin]`,
    /// or are out of order. Empty when it can be resumed.
    pub fn resume_problems(&self, fresh: &PaperLaw) -> Vec<String> {
        let mut problems = Vec::new();
        let (a, b) = (&self.params, &fresh.params);
        for (key, state, config) in [
            ("alpha", a.alpha, b.alpha),
            ("gamma", a.gamma, b.gamma),
            ("beta", a.beta, b.beta),
            ("cruise_tol", a.cruise_tol, b.cruise_tol),
            ("alpha_near", a.alpha_near, b.alpha_near),
        ] {
            if state != config {
                problems.push(format!(
                    "learning.{key} is {state} in the state but {config} in the configuration"
                ));
            }
        }
        if self.s0 != fresh.s0 || self.sf != fresh.sf {
            problems.push(format!(
                "the path runs over [{}, {}] in the state but [{}, {}] in the configuration",
                self.s0, self.sf, fresh.s0, fresh.sf
            ));
        }
        let l = fresh.sf - fresh.s0;
        let (lo, hi) = (fresh.s0, fresh.sf + OVERSHOOT_MARGIN * l);
        if self.pairs.is_empty() || self.pairs.len() != self.splits.len() + 1 {
            problems.push(format!(
                "{} switch pairs for {} splits (expected one more pair than splits)",
                self.pairs.len(),
                self.splits.len()
            ));
        }
        if self.pairs.len() > MAX_SEGMENTS {
            problems.push(format!(
                "{} segments, at most {MAX_SEGMENTS} are supported",
                self.pairs.len()
            ));
        }
        for (k, p) in self.pairs.iter().enumerate() {
            for (name, v) in [("s1", p.s1), ("s2", p.s2)] {
                if !(v.is_finite() && v >= lo && v <= hi) {
                    problems.push(format!(
                        "pair {k}: switch point {name} = {v} is outside [{lo}, {hi}]"
                    ));
                }
            }
            for (name, v) in [("eps", p.eps), ("step", p.step)] {
                if !(v.is_finite() && v >= 0.0 && v <= l) {
                    problems.push(format!("pair {k}: {name} = {v} is outside [0, {l}]"));
                }
            }
            if p.s1 > p.s2 {
                problems.push(format!("pair {k}: s1 = {} is after s2 = {}", p.s1, p.s2));
            }
        }
        let mut prev = fresh.s0;
        for (k, &c) in self.splits.iter().enumerate() {
            if !(c.is_finite() && c > prev && c < fresh.sf) {
                problems.push(format!(
                    "split {k} = {c} is not inside ({prev}, {}) in increasing order",
                    fresh.sf
                ));
            }
            prev = c;
        }
        if problems.is_empty()
            && let Err(e) = self.sequence()
        {
            problems.push(format!("its next trial is not a valid sequence: {e}"));
        }
        problems
    }
}
