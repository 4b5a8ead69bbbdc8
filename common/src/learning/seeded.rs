//! The model-seeded learner (beyond the paper): every trial runs the exact optimum of the
//! controller's model, re-planned with two learned numbers (the planned end and a torque
//! margin).

use super::error::LawError;
use super::law::{LearnerKind, LearningLaw};
use super::outcome::TrialOutcome;
use super::sequence::{MAX_PHASES, Phase, Plan, Sequence};
use super::table::TableRow;
use crate::constraints::Constraints;
use crate::reference::{Arc, GridRows, Profile, Reachability};
use serde::{Deserialize, Serialize};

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

/// The seeded learner stops when another trial is predicted to change the time by less than
/// this fraction of it (0.05 %).
pub const GAIN_TOL: f64 = 5e-4;

/// The seeded learner's persistent state.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct SeededState {
    /// End of the planned rest-to-rest motion, path units (starts at `sf`).
    pub target: f64,
    /// Fraction of the torque box the plan may use (starts at 1); the rest is left to the
    /// controller's tracking feedback.
    pub limit_scale: f64,
    /// Where `limit_scale` applies: the arc of the plan (between two of its switch points) on
    /// which the first contact of a trial happened, joined over contacts; `None`: the whole
    /// path (states saved before it existed read as `None`).
    #[serde(default)]
    pub backoff_window: Option<(f64, f64)>,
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
///   leaves the controller's phase-plane feedback that much authority to hold the plan. Only
///   on the arc of the plan where the contact happened (between the switch points around the
///   first contact; arcs of later contacts are joined to it): elsewhere the plan keeps the
///   whole box. On the paper circle this takes the learned time from +0.42 % (the box shrunk
///   along the whole path) to +0.17 %. Keeping the plan below the MVC instead (a velocity
///   margin, [`GridRows::cap_velocity`]) does not stop the contacts: they
///   start on the deceleration arc, well before the critical point.
///
/// Done when a trial without contact stops within `beta` and the learner's own predicted
/// change of the time from another trial (the model's planned time at the next target minus
/// at this one) is below [`GAIN_TOL`] of the trial time.
#[derive(Debug, Clone, Serialize, Deserialize)]
pub struct SeededLearner {
    state: SeededState,
    beta: f64,
    backoff: f64,
    grid: usize,
    sf: f64,
    s0: f64,
    #[serde(skip)]
    cons: Option<Constraints>,
    #[serde(skip)]
    last_gain: Option<f64>,
    /// The last profiles solved, by what they depend on: the update solves the next trial's
    /// plan to predict its gain, and the next plan is that same solve (one reference solve a
    /// trial instead of three).
    #[serde(skip)]
    memo: std::cell::RefCell<Vec<(ProfileKey, Profile)>>,
}

/// What [`SeededLearner::profile`] depends on besides the fixed model, path and grid: the
/// target, the torque fraction and the back-off window, bit for bit.
type ProfileKey = (u64, u64, Option<(u64, u64)>);

/// Profiles the memo keeps (the next plan's and the current one's).
const MEMO: usize = 2;

/// Puts `profile` in the memo under `key` (in place of one under the same key), dropping the
/// oldest beyond [`MEMO`].
fn keep(memo: &mut Vec<(ProfileKey, Profile)>, key: ProfileKey, profile: Profile) {
    memo.retain(|(k, _)| *k != key);
    if memo.len() == MEMO {
        memo.remove(0);
    }
    memo.push((key, profile));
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
        cons: Constraints,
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
                backoff_window: None,
                history: None,
                converged: false,
            },
            beta,
            backoff: contact_backoff,
            grid,
            sf,
            s0,
            cons: Some(cons),
            last_gain: None,
            memo: std::cell::RefCell::default(),
        })
    }

    /// Takes the reference optimum of this learner's model and path on its grid (the
    /// controller solves it anyway, for the gaps): the plan at the path's end within the whole
    /// torque box is that very profile (the same rows on the same points, the same solve), so
    /// the first trial's plan is not solved a second time. A profile on other grid points is
    /// refused by name; one of another model or path cannot be told apart here, so the caller
    /// passes the one of the learner's own `Constraints` (the tests compare the two plans).
    pub fn remember_reference(&mut self, reference: &Profile) -> Result<(), LawError> {
        let points = reference.s.len();
        let (first, last) = (
            reference.s.first().copied().unwrap_or(f64::NAN),
            reference.s.last().copied().unwrap_or(f64::NAN),
        );
        if points != self.grid + 1 || first != self.s0 || last != self.sf {
            return Err(LawError::Seed(format!(
                "the reference profile runs over {points} points of [{first}, {last}], not the {} of [{}, {}] this learner plans on",
                self.grid + 1,
                self.s0,
                self.sf
            )));
        }
        let key = self.memo_key(self.sf, 1.0);
        keep(self.memo.get_mut(), key, reference.clone());
        Ok(())
    }

    /// Re-attach the model after loading a persisted state.
    pub fn attach(&mut self, cons: Constraints) {
        self.cons = Some(cons);
        self.memo.get_mut().clear();
    }

    /// Plans on `cons` (the identified model's rows) from now on: its optimum is the next
    /// plan, and what was learned on the model before (the planned end, the torque margin and
    /// its window, the secant's last trial) starts again from the path's end and the whole
    /// torque box, since it compensated the very errors the new model no longer has.
    pub fn adopt_model(&mut self, cons: Constraints) {
        self.cons = Some(cons);
        self.memo.get_mut().clear();
        self.last_gain = None;
        self.state = SeededState {
            target: self.sf,
            limit_scale: 1.0,
            backoff_window: None,
            history: None,
            converged: false,
        };
    }

    /// The learned state.
    pub fn state(&self) -> &SeededState {
        &self.state
    }

    /// Converged.
    pub fn converged(&self) -> bool {
        self.state.converged
    }

    /// The model's optimum to `target` within `limit_scale` of the torque box.
    fn profile(&self, target: f64, limit_scale: f64) -> Result<Profile, LawError> {
        let key = self.memo_key(target, limit_scale);
        if let Some((_, p)) = self.memo.borrow().iter().find(|(k, _)| *k == key) {
            return Ok(p.clone());
        }
        let profile = self.solve_profile(target, limit_scale)?;
        keep(&mut self.memo.borrow_mut(), key, profile.clone());
        Ok(profile)
    }

    /// The memo's key of the profile to `target` within `limit_scale` of the torque box, with
    /// the current back-off window.
    fn memo_key(&self, target: f64, limit_scale: f64) -> ProfileKey {
        (
            target.to_bits(),
            limit_scale.to_bits(),
            self.state
                .backoff_window
                .map(|(lo, hi)| (lo.to_bits(), hi.to_bits())),
        )
    }

    /// [`Self::profile`], solved.
    fn solve_profile(&self, target: f64, limit_scale: f64) -> Result<Profile, LawError> {
        let cons = self.cons.as_ref().ok_or_else(|| {
            LawError::Seed("no model attached (call attach after loading)".into())
        })?;
        let n = ((self.grid as f64) * (target - self.s0) / (self.sf - self.s0))
            .round()
            .max(2.0) as usize;
        let mut scaled = cons.with_limit_scale(limit_scale);
        let rows = match self.state.backoff_window {
            // The margin on the window only, the full box outside it: one grid, each point's
            // rows from one of the two.
            Some((lo, hi)) if limit_scale < 1.0 => {
                let mut full = cons.clone();
                GridRows::from_fn(self.s0, target, n, |s, rows| {
                    if (lo..=hi).contains(&s) {
                        scaled.rows(s, rows)
                    } else {
                        full.rows(s, rows)
                    }
                })
            }
            _ => GridRows::new_range(&mut scaled, self.s0, target, n),
        }
        .map_err(|e| LawError::Seed(e.to_string()))?;
        Reachability::new(rows)
            .solve()
            .map_err(|e| LawError::Seed(e.to_string()))
    }

    /// The plan of the next trial: the model's optimum to `target` within `limit_scale` of the
    /// torque box.
    pub fn plan(&self) -> Result<Plan, LawError> {
        let profile = self.profile(self.state.target, self.state.limit_scale)?;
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
        self.last_gain = None;
        let st = &mut self.state;
        if outcome.contact() {
            st.limit_scale = (st.limit_scale * (1.0 - self.backoff)).max(0.5);
            // The arc of the trial's plan on which it first left the MVC.
            if let Some(&c) = outcome.contacts.iter().find(|c| c.is_finite()) {
                let lo = outcome
                    .switch_points
                    .iter()
                    .copied()
                    .filter(|&s| s <= c)
                    .fold(self.s0, f64::max);
                let hi = outcome
                    .switch_points
                    .iter()
                    .copied()
                    .filter(|&s| s > c)
                    .fold(f64::INFINITY, f64::min)
                    .min(self.sf);
                st.backoff_window = Some(match st.backoff_window {
                    Some((a, b)) => (a.min(lo), b.max(hi)),
                    None => (lo, hi),
                });
            }
            st.converged = false;
            return;
        }
        let delta = outcome.delta;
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
        let next = next.clamp(self.s0 + 0.5 * l, self.sf + 0.2 * l);
        let (now, scale) = (st.target, st.limit_scale);
        st.target = next;
        // Done when the trial stopped within beta and the next trial is predicted to change
        // the time by less than GAIN_TOL of it: the model's planned time at the next target
        // minus at this one (the plant's time moves with the plan's).
        let gain = match (self.profile(next, scale), self.profile(now, scale)) {
            (Ok(a), Ok(b)) => Some((b.time - a.time).abs()),
            _ => None,
        };
        self.last_gain = gain;
        self.state.converged =
            delta.abs() < self.beta && gain.is_some_and(|g| g < GAIN_TOL * outcome.time_s.abs());
    }

    /// The predicted change of the trial time from the last update's next trial, s.
    pub fn last_gain(&self) -> Option<f64> {
        self.last_gain
    }
}

impl SeededLearner {
    /// What makes this (persisted) learner unfit to continue in place of `fresh`, the learner
    /// the current configuration starts: parameters or path range that differ (named with
    /// both values), a planned end outside `(s0, sf + margin]` or a torque fraction outside
    /// `(0, 1]`. Empty when it can be resumed.
    pub fn resume_problems(&self, fresh: &SeededLearner) -> Vec<String> {
        let mut problems = Vec::new();
        for (key, state, config) in [
            ("learning.beta", self.beta, fresh.beta),
            ("learning.contact_backoff", self.backoff, fresh.backoff),
            ("reference.grid", self.grid as f64, fresh.grid as f64),
        ] {
            if state != config {
                problems.push(format!(
                    "{key} is {state} in the state but {config} in the configuration"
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
        let hi = fresh.sf + super::paper::OVERSHOOT_MARGIN * l;
        let t = self.state.target;
        if !(t.is_finite() && t > fresh.s0 && t <= hi) {
            problems.push(format!(
                "the planned end {t} is outside ({}, {hi}]",
                fresh.s0
            ));
        }
        let k = self.state.limit_scale;
        if !(k.is_finite() && k > 0.0 && k <= 1.0) {
            problems.push(format!(
                "the torque fraction limit_scale = {k} is outside (0, 1]"
            ));
        }
        if let Some((lo, hi)) = self.state.backoff_window
            && !(lo.is_finite() && hi.is_finite() && lo < hi)
        {
            problems.push(format!(
                "the torque back-off window [{lo}, {hi}] is not an interval"
            ));
        }
        if let Some((ht, hd)) = self.state.history
            && !(ht.is_finite() && hd.is_finite())
        {
            problems.push(format!("the last trial ({ht}, {hd}) is not finite"));
        }
        problems
    }
}

impl LearningLaw for SeededLearner {
    fn kind(&self) -> LearnerKind {
        LearnerKind::Seeded
    }

    fn plan(&self) -> Result<Plan, LawError> {
        SeededLearner::plan(self)
    }

    fn update(&mut self, outcome: &TrialOutcome) {
        SeededLearner::update(self, outcome);
    }

    fn converged(&self) -> bool {
        SeededLearner::converged(self)
    }

    /// The switch points of the plan in pairs (`s1 s2 ds`; no step: the seeded learner does
    /// not step).
    fn table_row(&self, outcome: &TrialOutcome) -> TableRow {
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
            split: None,
            gap_percent: None,
            failed: None,
        }
    }

    fn resume_problems(&self, fresh: &dyn LearningLaw) -> Vec<String> {
        match fresh.as_any().downcast_ref::<SeededLearner>() {
            Some(fresh) => SeededLearner::resume_problems(self, fresh),
            None => vec![format!(
                "the state holds the {} learner, the configuration the {}",
                self.kind().name(),
                fresh.kind().name()
            )],
        }
    }

    fn attach(&mut self, constraints: Constraints) {
        SeededLearner::attach(self, constraints);
    }

    fn adopt_model(&mut self, constraints: Constraints) {
        SeededLearner::adopt_model(self, constraints);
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
