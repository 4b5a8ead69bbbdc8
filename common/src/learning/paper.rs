//! The paper's learning law (sections 3 and 4): the single-switch algorithm (eq. 9-12), and
//! after a contact with the non-feasible region the split at the critical point into one
//! switch before it and one after it.
//!
//! ## Section 3: readings of the paper's garbled formulas (documented choices)
//! - Eq. (11), second case: printed as `gamma (s2 - s1) / (2 (sf - ds + delta))`. With `s` in
//!   `[0, 1]` this is a length only if the numerator is read against the path length, so we
//!   use the dimensionally consistent `eps = gamma ds L / (2 (L - ds + delta))`, `L = sf - s0`,
//!   which equals the printed formula for `L = 1`. For small `ds` and `delta` it is about
//!   `gamma ds / 2`: the pair closes by the fraction `gamma` of the gap per trial, as the text
//!   says ("how fast the switch points approach each other at final stages").
//! - Eq. (11), first case: `eps = alpha L` while `ds > 2 alpha L`.
//! - Eq. (12): `s1 += eps`, `s2 -= eps + delta / k`. The paper's eq. (9) assumes parallel
//!   deceleration curves (`k = 1`: moving the deceleration start by `d` moves the stop by
//!   `d`), and eq. (12) that moving `s1` up and `s2` down by the same `eps` leaves the stop
//!   where it was: together, the final error is a function of `s1 + s2` with slope 1. We keep
//!   that model but measure its slope: `k` is the secant of `delta` over `s1 + s2` between
//!   this pair's last two contact-free trials, when it lies in [`K_MIN`]`..=`[`K_MAX`] (else
//!   1, as in the paper). On the line `k` comes out near 1; on the circle's last deceleration
//!   it is about 2.5, where eq. (9) with slope 1 overshoots by 150 % and its iteration
//!   diverges (`delta = -0.013, +0.019, ...`).
//! - The paper is silent on a pair that would cross: then the end error wins, `s1` holds and
//!   `s2 -= delta / k`; if even that crosses, the pair collapses onto one switch at
//!   `(s1 + s2 - delta / k) / 2`, where the sum has moved by the same correction (a single
//!   switch moves the end of the acceleration and the start of the deceleration together).
//!   Collapsing onto the corrected `s2` instead throws away the progress of `s1` and
//!   oscillates: on the circle's segment b it alternated `delta = -0.009, +0.006` for ten
//!   trials.
//! - Done: the cruise of the trial that ran is below `cruise_tol` and `|delta| < beta`.
//!
//! ## Section 4: the reading we keep, and why
//! The paper says only: after a contact at `s_c1`, run the single-switch algorithm once
//! between `(s1, sdot)` and `(s_c1, sdot)` and once between `(s_c1, sdot)` and `(s2, sdot)`,
//! with `epsilon` reduced near the difficult portion. Two literal readings failed on the
//! circle (+6.6 % after 30 trials): near the MVC's corner the maximum-deceleration curves
//! diverge (from the acceleration curve, switching at `s = 0.1435` arrives at the corner with
//! `sdot = 1.2`, at `0.1440` with `4.4`, at `0.1441` it touches the MVC), so "where it stops"
//! and "how fast it arrives" are almost discontinuous in the switch point, and eq. (9)'s
//! parallel-curves assumption overshoots into contact again and again. What we keep gives each
//! segment a measured target that is continuous and known to be feasible:
//!
//! 1. **Speed floor** (stage [`Stage::Floor`]). The first contact brackets the first switch
//!    `s1` between the last contact-free single-switch trial and the contacting one. Bisect
//!    `s1` (each probe is a single-switch trial: accelerate to `s1`, cruise, decelerate) until
//!    the measured speeds at `s1` of the two ends agree within [`FLOOR_SPEED_TOL`]: the
//!    feasible end's speed `v_b` is a cruise speed known to pass the critical region (a floor).
//!    The feasible probes also correct `s2` by eq. (9).
//! 2. **Split point.** `s_c` is estimated from the measured first contact points of the
//!    probes that touched: a cruise at `v` touches where the MVC has come down to `v`, so the
//!    contact point moves right towards the corner as `v` falls; it is extrapolated linearly
//!    (from the two slowest touching probes) to `v_b`, and never left of the rightmost measured
//!    contact (left of the corner, segment b's acceleration from `v_b` would hit the MVC). If a
//!    trial's acceleration right after `s_c` still touches (a contact between `s_c` and `s_b1`),
//!    `s_c` moves to that contact point.
//! 3. **Segment a** (stage [`Stage::Split`]): accelerate to `s_ad`, decelerate until `sdot`
//!    reaches `v_b` (a speed end, [`Sequence::set_speed_end`]), cruise at `v_b` to `s_c`; a
//!    deceleration that arrives at `s_c` faster than `v_b` goes on until `v_b`, so segment b
//!    always starts from the floor (otherwise its final error would follow segment a's arrival
//!    speed, which is nearly discontinuous in `s_ad`, and it could not converge). Its
//!    single switch `s_ad` starts at the floor probe's `s1` (where the acceleration reaches
//!    `v_b`: no deceleration, all cruise) and grows by `alpha_near L` per trial (Table 4's
//!    `epsilon = 0.005`: "increase of velocity must be slow" near the difficult portion) until a
//!    trial touches the MVC; then it is bisected between the last switch that
//!    landed on the floor (no contact) and the last that touched, until the bracket is below
//!    [`SWITCH_BRACKET_TOL`] `L`; it then stays at the feasible end. The floor turns a near
//!    miss into a short cruise (a fraction of a percent) instead of a stall.
//! 4. **Segment b**: the single-switch law (eq. 9-12) on `[s_c, sf]`, starting at `v_b`:
//!    accelerate to `s_b1`, cruise to `s_b2`, decelerate to rest, with `alpha` and `gamma` on
//!    the segment's length. A contact inside segment b (past `s_b1`) falls back to its last
//!    contact-free pair with half the step (the paper's "epsilon reduced effectively").
//!
//! A trial that touches in segment a says nothing about segment b (the state left the path
//! before it), so segment b learns only from trials without contact in segment a.
//!
//! Done (split): segment a's bracket has closed and the trial ran its feasible end, segment b's
//! cruise was below `cruise_tol`, no contact, and `|delta| < beta`.
//!
//! The law uses only what a trial measures ([`TrialOutcome`]): contacts and where, the speed
//! at the first switch, where a deceleration reached its speed end, and the final error; never
//! the model's optimum.

use super::error::LawError;
use super::law::{LearnerKind, LearningLaw};
use super::outcome::TrialOutcome;
use super::sequence::Plan;
use super::sequence::{Phase, Sequence};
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
    /// First step of segment a's switch after a split, as a fraction of the path length
    /// (Table 4: 0.005).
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

/// The floor search ends when the speeds at `s1` of its two ends agree within this fraction.
pub const FLOOR_SPEED_TOL: f64 = 0.03;

/// Segment a's bisection ends when its bracket is below this fraction of the path length.
pub const SWITCH_BRACKET_TOL: f64 = 2e-4;

/// How far beyond `sf` switch points may go, as a fraction of the path length (paths are
/// defined that far; a plant that stops short needs its switches late).
pub const OVERSHOOT_MARGIN: f64 = 0.2;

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
    /// `(s1 + s2, delta)` of the last contact-free trial of this pair.
    #[serde(default)]
    pub prev: Option<(f64, f64)>,
}

impl Pair {
    /// Cruise length.
    pub fn ds(&self) -> f64 {
        self.s2 - self.s1
    }

    /// Eq. (10)-(12) on `[lo, hi]` (segment length `l`) after a contact-free trial with final
    /// error `delta`: the next pair (see the module docs for the measured slope `k`).
    fn next(&self, delta: f64, gamma: f64, lo: f64, hi: f64, l: f64) -> Self {
        let sum = self.s1 + self.s2;
        let k = self
            .prev
            .and_then(|(psum, pdelta)| {
                let k = (delta - pdelta) / (sum - psum);
                ((sum - psum).abs() > 1e-6 * l && (K_MIN..=K_MAX).contains(&k)).then_some(k)
            })
            .unwrap_or(1.0);
        let corr = delta / k;
        let mut eps = paper_step(self.ds(), delta, self.step, gamma, l);
        let mut s1 = self.s1 + eps;
        let mut s2 = self.s2 - eps - corr;
        if s2 < s1 {
            // The pair would cross: the end error wins, s1 holds and s2 takes all of the
            // correction.
            eps = 0.0;
            s1 = self.s1;
            s2 = self.s2 - corr;
            if s2 < s1 {
                // Even the whole cruise is too much: one switch, where the pair's sum has
                // moved by the correction.
                s1 = (0.5 * (self.s1 + self.s2 - corr)).max(lo);
                s2 = s1;
            }
        }
        let s1 = s1.clamp(lo, hi);
        Self {
            s1,
            s2: s2.clamp(s1, hi),
            eps,
            step: self.step,
            prev: Some((sum, delta)),
        }
    }
}

/// Range of the measured slope of the final error over the pair's sum `s1 + s2` that eq. (9)
/// uses (outside it the paper's slope 1).
pub const K_MIN: f64 = 0.3;
/// See [`K_MIN`].
pub const K_MAX: f64 = 5.0;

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

/// A single-switch trial as it ran and what it measured (for the floor search).
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct Probe {
    /// Its first switch.
    pub s1: f64,
    /// The measured speed there.
    pub sdot: f64,
}

/// Stage 1 of section 4: bisecting `s1` for a speed floor.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct FloorSearch {
    /// The fastest contact-free probe so far.
    pub lo: Probe,
    /// The slowest contacting probe so far.
    pub hi: Probe,
    /// `s2` of the probes (eq. 9 on the contact-free ones).
    pub s2: f64,
    /// `(speed at s1, first contact point)` of every probe that touched.
    pub touched: Vec<(f64, f64)>,
    /// `s1` of the next probe.
    pub next: f64,
}

/// Stages 2-4 of section 4: split at `s_c` with the speed floor `v_b`.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct Split {
    /// The split point.
    pub sc: f64,
    /// The speed floor.
    pub vb: f64,
    /// Segment a's switch of the next trial.
    pub sad: f64,
    /// The last switch that landed on the floor without contact.
    pub lo: f64,
    /// The last switch that touched the MVC.
    pub hi: Option<f64>,
    /// The step while no switch has touched yet.
    pub grow: f64,
    /// Segment b's pair of the next trial.
    pub b: Pair,
    /// Segment b's last pair that ran without contact.
    pub b_good: Option<Pair>,
}

impl Split {
    /// Whether segment a's bisection has closed.
    pub fn a_closed(&self, l: f64) -> bool {
        self.hi
            .is_some_and(|hi| hi - self.lo < SWITCH_BRACKET_TOL * l)
    }

    fn next_sad(&mut self, l: f64) {
        self.sad = match self.hi {
            None => self.lo + self.grow,
            Some(_) if self.a_closed(l) => self.lo,
            Some(hi) => 0.5 * (self.lo + hi),
        };
    }
}

/// Where the law is.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(tag = "stage", rename_all = "snake_case")]
pub enum Stage {
    /// Section 3: one single-switch pair on `[s0, sf]`.
    Single {
        /// The pair of the next trial.
        pair: Pair,
        /// The last contact-free trial: its pair, measured speed at `s1` and final error.
        good: Option<(Pair, f64, f64)>,
    },
    /// Section 4, after the first contact: the floor search.
    Floor(FloorSearch),
    /// Section 4: split at the critical point.
    Split(Split),
}

/// What one trial measured that the law's update reads.
struct Measured {
    /// `sdot` at the first switch.
    v1: f64,
    /// The first contact with the MVC, if any.
    contact: Option<f64>,
    /// The final error `s_end - sf`.
    delta: f64,
}

/// The law's parameters and the path's span, for one update.
struct Bounds {
    p: PaperParams,
    s0: f64,
    sf: f64,
    /// `sf - s0`.
    l: f64,
    /// The highest switch point allowed (`sf` and the overshoot margin).
    hi: f64,
}

/// The paper's learning state.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct PaperLaw {
    params: PaperParams,
    s0: f64,
    sf: f64,
    stage: Stage,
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
            prev: None,
        };
        Ok(Self {
            params,
            s0,
            sf,
            stage: Stage::Single { pair, good: None },
            converged: false,
        })
    }

    /// Parameters.
    pub fn params(&self) -> &PaperParams {
        &self.params
    }

    /// The stage.
    pub fn stage(&self) -> &Stage {
        &self.stage
    }

    /// The split point and speed floor, once split.
    pub fn split(&self) -> Option<(f64, f64)> {
        match &self.stage {
            Stage::Split(sp) => Some((sp.sc, sp.vb)),
            _ => None,
        }
    }

    /// Done (see the module docs).
    pub fn converged(&self) -> bool {
        self.converged
    }

    fn len(&self) -> f64 {
        self.sf - self.s0
    }

    fn hi(&self) -> f64 {
        self.sf + OVERSHOOT_MARGIN * self.len()
    }

    /// The sequence of the next trial.
    pub fn sequence(&self) -> Result<Sequence, LawError> {
        let hi = self.hi();
        let clamp = |s: f64, lo: f64| s.clamp(lo, hi);
        Ok(match &self.stage {
            Stage::Single { pair, .. } => {
                let s1 = clamp(pair.s1, self.s0);
                Sequence::single(s1, clamp(pair.s2, s1))?
            }
            Stage::Floor(f) => {
                let s1 = clamp(f.next, self.s0);
                Sequence::single(s1, clamp(f.s2, s1))?
            }
            Stage::Split(sp) => {
                let sad = clamp(sp.sad, self.s0);
                let sc = clamp(sp.sc, sad);
                let b1 = clamp(sp.b.s1, sc);
                let b2 = clamp(sp.b.s2, b1);
                // Decelerate until the floor (past s_c if it arrives faster), cruise on it to
                // s_c, then segment b.
                let mut seq = Sequence::new(&[
                    (Phase::Accel, sad),
                    (Phase::Decel, sc),
                    (Phase::Cruise, sc),
                    (Phase::Decel, b1),
                    (Phase::Accel, b1),
                    (Phase::Cruise, b2),
                    (Phase::Decel, f64::INFINITY),
                ])?;
                seq.set_speed_end(1, sp.vb)?;
                seq.set_speed_end(3, sp.vb)?;
                seq
            }
        })
    }

    /// Update after a trial (equations 9-12 and section 4): the stage's own step.
    pub fn update(&mut self, outcome: &TrialOutcome) {
        let b = Bounds {
            p: self.params,
            s0: self.s0,
            sf: self.sf,
            l: self.len(),
            hi: self.hi(),
        };
        let m = Measured {
            // The measured speed at the first switch (interpolated when measured).
            v1: outcome
                .switch_sdot
                .first()
                .copied()
                .unwrap_or(outcome.sdot_at_switch),
            contact: outcome.contacts.first().copied(),
            delta: outcome.delta,
        };
        let (next, converged) = match &mut self.stage {
            Stage::Single { pair, good } => Self::update_single(pair, good, &m, &b),
            Stage::Floor(f) => (Self::update_floor(f, &m, &b), false),
            Stage::Split(sp) => (None, Self::update_split(sp, &m, &b)),
        };
        if let Some(stage) = next {
            self.stage = stage;
        }
        self.converged = converged;
    }

    /// Section 3's step: the next pair (equations 9-12), or on the first contact the floor
    /// search (or at once the split). Returns the next stage, if it changes, and whether the
    /// law has converged.
    fn update_single(
        pair: &mut Pair,
        good: &mut Option<(Pair, f64, f64)>,
        m: &Measured,
        b: &Bounds,
    ) -> (Option<Stage>, bool) {
        let (p, s0, hi, l) = (b.p, b.s0, b.hi, b.l);
        let (v1, delta) = (m.v1, m.delta);
        let ran = *pair;
        let Some(c) = m.contact else {
            *good = Some((ran, v1, delta));
            *pair = ran.next(delta, p.gamma, s0, hi, l);
            return (None, ran.ds() < p.cruise_tol && delta.abs() < p.beta);
        };
        // Bracket s1 between the last contact-free trial and this one.
        let (lo, s2) = match good {
            Some((g, v, d)) => (Probe { s1: g.s1, sdot: *v }, g.s2 - *d),
            None => (Probe { s1: s0, sdot: 0.0 }, ran.s2),
        };
        let hi_probe = Probe {
            s1: ran.s1,
            sdot: v1,
        };
        if hi_probe.s1 <= lo.s1 {
            // Contact at or before the feasible switch: nothing to bracket; fall back with
            // half the step (section 4's smaller epsilon).
            if let Some((g, _, _)) = good {
                *pair = *g;
            }
            pair.step *= 0.5;
            pair.eps = 0.0;
            return (None, false);
        }
        let mut f = FloorSearch {
            lo,
            hi: hi_probe,
            s2: s2.clamp(hi_probe.s1, hi),
            touched: vec![(v1, c)],
            next: 0.5 * (lo.s1 + hi_probe.s1),
        };
        let next = match Self::floor_done(&f, p, s0, l) {
            Some(sp) => Stage::Split(sp),
            None => {
                f.next = 0.5 * (f.lo.s1 + f.hi.s1);
                Stage::Floor(f)
            }
        };
        (Some(next), false)
    }

    /// The floor search's step (section 4): bisect the first switch between the last
    /// contact-free probe and the first that touched; the split once it has closed.
    fn update_floor(f: &mut FloorSearch, m: &Measured, b: &Bounds) -> Option<Stage> {
        let probe = Probe {
            s1: f.next,
            sdot: m.v1,
        };
        match m.contact {
            None => {
                f.lo = probe;
                f.s2 = (f.s2 - m.delta).clamp(f.hi.s1, b.hi);
            }
            Some(c) => {
                f.hi = probe;
                f.touched.push((m.v1, c));
            }
        }
        if let Some(sp) = Self::floor_done(f, b.p, b.s0, b.l) {
            return Some(Stage::Split(sp));
        }
        f.next = 0.5 * (f.lo.s1 + f.hi.s1);
        None
    }

    /// The split's step (section 4): segment a's bracket on the saddle, segment b's pair on
    /// its final error. Returns whether the law has converged.
    fn update_split(sp: &mut Split, m: &Measured, b: &Bounds) -> bool {
        let (p, sf, hi, l) = (b.p, b.sf, b.hi, b.l);
        let (contact, delta) = (m.contact, m.delta);
        let mut converged = false;
        let ran_sad = sp.sad;
        let ran_b = sp.b;
        let lb = sf - sp.sc;
        let a_touched = contact.is_some_and(|c| c <= sp.sc);
        if a_touched {
            sp.hi = Some(ran_sad);
        } else {
            sp.lo = sp.lo.max(ran_sad);
            match contact {
                None => {
                    converged = sp.a_closed(l)
                        && ran_sad == sp.lo
                        && ran_b.ds() < p.cruise_tol
                        && delta.abs() < p.beta;
                    sp.b_good = Some(ran_b);
                    sp.b = ran_b.next(delta, p.gamma, sp.sc, hi, lb);
                }
                Some(c) if c <= ran_b.s1 => {
                    // Segment b's acceleration right after s_c touched: s_c is left of the
                    // corner; move it to the contact.
                    let shift = c - sp.sc;
                    sp.sc = c;
                    sp.b.s1 = (sp.b.s1 + shift).clamp(sp.sc, hi);
                    sp.b.s2 = sp.b.s2.clamp(sp.b.s1, hi);
                }
                Some(_) => {
                    // Segment b went too fast: its last contact-free pair, half the step.
                    if let Some(g) = sp.b_good {
                        sp.b = g;
                    }
                    sp.b.step *= 0.5;
                    sp.b.eps = 0.0;
                }
            }
        }
        // Segment a may not pass the split.
        if let Some(h) = sp.hi {
            sp.hi = Some(h.min(sp.sc));
        }
        sp.lo = sp.lo.min(sp.sc);
        sp.next_sad(l);
        sp.sad = sp.sad.min(sp.sc);
        converged
    }

    /// The split, once the floor search has closed.
    fn floor_done(f: &FloorSearch, p: PaperParams, s0: f64, l: f64) -> Option<Split> {
        if f.hi.sdot - f.lo.sdot > FLOOR_SPEED_TOL * f.hi.sdot.abs() {
            return None;
        }
        let vb = f.lo.sdot;
        // The split: the contact points extrapolated to v_b, never left of the rightmost.
        let mut t = f.touched.clone();
        t.sort_by(|a, b| a.0.total_cmp(&b.0));
        let right = t.iter().map(|c| c.1).fold(f64::NEG_INFINITY, f64::max);
        let mut sc = right;
        if t.len() >= 2 {
            let ((v1, c1), (v2, c2)) = (t[0], t[1]);
            if v2 - v1 > 1e-9 {
                let slope = (c2 - c1) / (v2 - v1);
                let ext = c1 + slope * (vb - v1);
                if ext.is_finite() {
                    sc = ext.clamp(right, right + 2.0 * p.alpha_near * l);
                }
            }
        }
        let sc = sc.max(f.lo.s1);
        // Segment b: the single-switch law on [s_c, sf], its first pair alpha L_b in from the
        // split, ending its cruise where the probes did.
        let step = p.alpha * ((s0 + l) - sc).max(0.0);
        let b1 = sc + step;
        let b = Pair {
            s1: b1,
            s2: f.s2.max(b1),
            eps: step,
            step,
            prev: None,
        };
        let mut sp = Split {
            sc,
            vb,
            sad: f.lo.s1,
            lo: f.lo.s1,
            hi: None,
            grow: p.alpha_near * l,
            b,
            b_good: None,
        };
        sp.next_sad(l);
        sp.sad = sp.sad.min(sp.sc);
        Some(sp)
    }

    /// Table row for a finished trial, with the state that ran (call before
    /// [`Self::update`]).
    pub fn table_row(&self, outcome: &TrialOutcome) -> TableRow {
        let (pairs, split) = match &self.stage {
            Stage::Single { pair, .. } => (vec![(pair.s1, pair.s2, pair.ds(), pair.eps)], None),
            Stage::Floor(f) => (vec![(f.next, f.s2, f.s2 - f.next, f.hi.s1 - f.lo.s1)], None),
            Stage::Split(sp) => {
                // Segment a: its switch, where the deceleration reached the floor (measured),
                // the cruise on the floor up to s_c, and the bracket (or growing step).
                let land = [1, 3]
                    .into_iter()
                    .find(|&i| outcome.switch_by_speed.get(i).copied().unwrap_or(false))
                    .and_then(|i| outcome.switch_s.get(i).copied())
                    .unwrap_or(sp.sc);
                let width = sp.hi.map_or(sp.grow, |h| h - sp.lo);
                (
                    vec![
                        (sp.sad, land, (sp.sc - land).max(0.0), width),
                        (sp.b.s1, sp.b.s2, sp.b.ds(), sp.b.eps),
                    ],
                    Some((sp.sc, sp.vb)),
                )
            }
        };
        TableRow {
            step: outcome.trial,
            pairs,
            sdot: outcome.sdot_at_switch,
            delta: outcome.delta,
            contact: outcome.contact(),
            time_s: outcome.time_s,
            split,
            gap_percent: None,
            failed: None,
        }
    }
}

impl PaperLaw {
    /// What makes this (persisted) law unfit to continue in place of `fresh`, the law the
    /// current configuration starts: parameters or path range that differ (named with both
    /// values), and switch points, splits or speeds of its stage that are not finite or leave
    /// `[s0, sf + margin]`. Empty when it can be resumed.
    pub fn resume_problems(&self, fresh: &PaperLaw) -> Vec<String> {
        let mut problems = self.config_problems(fresh);
        let (points, amounts) = self.stage.points_and_amounts();
        let (lo, hi) = (fresh.s0, fresh.hi());
        for (what, v) in points {
            if !(v.is_finite() && v >= lo && v <= hi) {
                problems.push(format!("{what} = {v} is outside [{lo}, {hi}]"));
            }
        }
        for (what, a, after, b) in self.stage.orders() {
            if a > b {
                problems.push(format!(
                    "{what} = {a} comes after {after} = {b}: the law never orders them so"
                ));
            }
        }
        for (what, v) in amounts {
            if !(v.is_finite() && v >= 0.0) {
                problems.push(format!("{what} = {v} is not a finite, non-negative number"));
            }
        }
        if problems.is_empty()
            && let Err(e) = self.sequence()
        {
            problems.push(format!("its next trial is not a valid sequence: {e}"));
        }
        problems
    }

    /// Parameters or path range of the state that differ from the configuration's.
    fn config_problems(&self, fresh: &PaperLaw) -> Vec<String> {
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
        problems
    }
}

/// A named switch point or speed of a stage.
type Named = (&'static str, f64);

impl Stage {
    /// Every switch point of the stage (to lie on the path), and every step and speed (to be
    /// finite and non-negative).
    fn points_and_amounts(&self) -> (Vec<Named>, Vec<Named>) {
        let mut points: Vec<Named> = Vec::new();
        let mut amounts: Vec<Named> = Vec::new();
        match self {
            Stage::Single { pair, good } => {
                points.extend([
                    ("pair 0: switch point s1", pair.s1),
                    ("pair 0: switch point s2", pair.s2),
                ]);
                amounts.extend([("pair 0: eps", pair.eps), ("pair 0: step", pair.step)]);
                if let Some((g, _, _)) = good {
                    points.extend([
                        ("the last good pair: switch point s1", g.s1),
                        ("the last good pair: switch point s2", g.s2),
                    ]);
                }
            }
            Stage::Floor(f) => {
                points.extend([
                    ("floor search: next s1", f.next),
                    ("floor search: s2", f.s2),
                    ("floor search: feasible probe s1", f.lo.s1),
                    ("floor search: contacting probe s1", f.hi.s1),
                ]);
                amounts.extend([
                    ("floor search: feasible probe speed", f.lo.sdot),
                    ("floor search: contacting probe speed", f.hi.sdot),
                ]);
            }
            Stage::Split(sp) => {
                points.extend([
                    ("split point s_c", sp.sc),
                    ("segment a: switch s_ad", sp.sad),
                    ("segment a: bracket low", sp.lo),
                    ("segment b: switch point s1", sp.b.s1),
                    ("segment b: switch point s2", sp.b.s2),
                ]);
                points.extend(sp.hi.map(|h| ("segment a: bracket high", h)));
                amounts.extend([
                    ("the speed floor v_b", sp.vb),
                    ("segment a: step", sp.grow),
                    ("segment b: eps", sp.b.eps),
                    ("segment b: step", sp.b.step),
                ]);
            }
        }
        (points, amounts)
    }

    /// The pairs of points the law keeps in order (eq. (12) never lets a pair cross:
    /// `Pair::next`): a state that breaks one was not written by the law.
    fn orders(&self) -> Vec<(&'static str, f64, &'static str, f64)> {
        let mut ordered: Vec<(&'static str, f64, &'static str, f64)> = Vec::new();
        let mut pair = |name: &'static str, p: &Pair| ordered.push((name, p.s1, "its s2", p.s2));
        match self {
            Stage::Single { pair: p, good } => {
                pair("pair 0: switch point s1", p);
                if let Some((g, _, _)) = good {
                    pair("the last good pair: switch point s1", g);
                }
            }
            Stage::Floor(_) => {}
            Stage::Split(sp) => {
                pair("segment b: switch point s1", &sp.b);
                if let Some(g) = &sp.b_good {
                    pair("segment b's last good pair: switch point s1", g);
                }
                ordered.push(("split point s_c", sp.sc, "segment b's s1", sp.b.s1));
            }
        }
        ordered
    }
}

impl LearningLaw for PaperLaw {
    fn kind(&self) -> LearnerKind {
        LearnerKind::Paper
    }

    fn plan(&self) -> Result<Plan, LawError> {
        Ok(Plan::Sequence(self.sequence()?))
    }

    fn update(&mut self, outcome: &TrialOutcome) {
        PaperLaw::update(self, outcome);
    }

    fn converged(&self) -> bool {
        PaperLaw::converged(self)
    }

    fn table_row(&self, outcome: &TrialOutcome) -> TableRow {
        PaperLaw::table_row(self, outcome)
    }

    fn resume_problems(&self, fresh: &dyn LearningLaw) -> Vec<String> {
        match fresh.as_any().downcast_ref::<PaperLaw>() {
            Some(fresh) => PaperLaw::resume_problems(self, fresh),
            None => vec![format!(
                "the state holds the {} learner, the configuration the {}",
                self.kind().name(),
                fresh.kind().name()
            )],
        }
    }

    /// The law does not plan on the model (the trial controller integrates its sequences on
    /// the new one): it keeps its switch points, forgets the measured slope of the final
    /// error (measured on the old model's motions) and is not converged until a trial on
    /// the new model says so.
    fn adopt_model(&mut self, _constraints: crate::constraints::Constraints) {
        self.converged = false;
        match &mut self.stage {
            Stage::Single { pair, .. } => pair.prev = None,
            Stage::Split(sp) => sp.b.prev = None,
            Stage::Floor(_) => {}
        }
    }

    fn state(&self) -> serde_json::Value {
        serde_json::to_value(self).unwrap_or(serde_json::Value::Null)
    }

    fn clone_law(&self) -> Box<dyn LearningLaw> {
        Box::new(self.clone())
    }

    fn as_any(&self) -> &dyn std::any::Any {
        self
    }
}
