//! [`TrialController`]: the controller's per-trial state machine. It estimates `(s, sdot)` from
//! the joint state (forward kinematics, then a Newton projection onto the path from the
//! previous estimate), picks the phase of the switching sequence, the `sddot` target between
//! the bounds of the constraint rows and the torque that realizes it ([`Constraints`],
//! redundant case: [`TorqueAllocator`]), and accumulates the [`TrialOutcome`].
//!
//! On a noisy plant the measured path coordinates and rates first pass a model-based Kalman
//! filter ([`StateObserver`], module [`super::observer`]): the encoder noise is estimated from
//! the samples at rest before each trial's first command acts, and the filter engages only
//! where it is not zero, so an exact plant's trials are bit-identical to the raw readings'.
//! Everything the law and the trial's measurements use (the projection onto the path, the plan
//! feedback, the tracking feedback, the switches, contacts and the end) reads the filtered
//! state. The noise cost mostly through the tracking feedback (see the observer's docs).
//!
//! The redundant case's torque comes from the active-set [`TorqueAllocator`] by default (exact,
//! allocation-free, warm-started; the `allocation` and `kernels` benches time it against
//! clarabel); clarabel's [`TorqueQp`] solves the same QP and stays selectable
//! ([`Allocation::Clarabel`]) as the cross-check of whole trials. The allocator's warm start is reset at every trial's start, so a trial's
//! torques never depend on the trials before it (a rerun or a resumed run reproduces it).

use super::error::SimError;
use super::nominal::{Nominal, PlanRows, PlanRowsJob};
use super::observer::StateObserver;
use super::projector::PathProjector;
use crate::config::{DEFAULT_PATH_TOLERANCE, MAX_DELAY_TICKS};
use crate::constraints::{AccelBounds, Constraints, Rows, TorqueAllocator, TorqueQp};
use crate::learning::{
    MAX_PHASES, Phase, Plan, Sequence, TrialEnd, TrialLog, TrialOutcome, phase_target,
};
use crate::messages::{MAX_ACTUATORS, StateSample, TorqueCommand};
use crate::model::{MAX_DOF, Model};
use crate::path::Path;

/// What the controller did on one tick (for telemetry and tables).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct TickInfo {
    /// Estimated `s`.
    pub s: f64,
    /// Estimated `sdot`.
    pub sdot: f64,
    /// `sddot` target.
    pub u: f64,
    /// Phase index in the sequence.
    pub phase: usize,
    /// The state was above the MVC (no admissible `sddot`).
    pub contact: bool,
    /// The trial ended on this tick.
    pub done: bool,
    /// How it ended, when it did: [`TrialEnd::Stopped`], or the failure that ended it here
    /// ([`TrialEnd::Stalled`], [`TrialEnd::OffPath`], [`TrialEnd::PlantClock`]; the outcome's
    /// `failure` says why).
    pub end: Option<TrialEnd>,
}

/// Which solver allocates the torques of a redundant actuation (module docs).
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default)]
pub enum Allocation {
    /// [`TorqueAllocator`]: active set, warm-started, no heap (the default).
    #[default]
    ActiveSet,
    /// [`TorqueQp`]: clarabel's interior point (the cross-check; one allocation per solve).
    Clarabel,
}

/// The redundant case's solver.
#[derive(Debug)]
#[expect(
    clippy::large_enum_variant,
    reason = "the active set is the per-tick variant: inline, no pointer to chase; clarabel's boxed"
)]
enum Redundant {
    ActiveSet(TorqueAllocator),
    Clarabel(Box<TorqueQp>),
}

impl Redundant {
    fn new(kind: Allocation, cons: &Constraints) -> Result<Self, SimError> {
        let (lo, hi) = cons.box_limits();
        Ok(match kind {
            Allocation::ActiveSet => Self::ActiveSet(TorqueAllocator::new(lo, hi)?),
            Allocation::Clarabel => Self::Clarabel(Box::new(TorqueQp::new(lo, hi)?)),
        })
    }
}

/// One sample's estimate: the (filtered) path coordinates and rates, their projection onto
/// the path and the previous sample's state.
#[derive(Debug, Clone, Copy)]
struct Estimate {
    x: [f64; MAX_DOF],
    xd: [f64; MAX_DOF],
    /// Number of path coordinates used in `x` and `xd`.
    d: usize,
    s: f64,
    sdot: f64,
    /// Distance from the path.
    deviation: f64,
    s_prev: f64,
    sdot_prev: f64,
    t_prev: f64,
}

/// What the trial's events left for the law at the measured state.
#[derive(Debug, Clone, Copy)]
struct Events {
    /// The phase in force.
    phase: Phase,
    /// `sdot^2`.
    x2: f64,
    /// The `sddot` bounds.
    b: AccelBounds,
    /// The state is above the MVC.
    contact: bool,
    /// How the trial ended on this sample, if it did.
    end: Option<TrialEnd>,
}

/// The `sddot` target and the state it is computed at.
#[derive(Debug, Clone, Copy)]
struct Target {
    s: f64,
    /// `sdot^2`.
    x2: f64,
    /// The `sddot` target.
    u: f64,
}

/// The controller's per-trial state machine.
#[derive(Debug)]
pub struct TrialController {
    cons: Constraints,
    qp: Option<Redundant>,
    projector: PathProjector,
    rows: Rows,
    seq: Sequence,
    trial: u32,
    cmd_seq: u64,
    // Per-trial accumulation.
    phase: usize,
    s: f64,
    sdot: f64,
    t: f64,
    ticks: u64,
    in_contact: bool,
    /// `hi - lo` of the admissible `sddot` interval at the previous sample.
    last_width: f64,
    contacts: Vec<f64>,
    contacts_cap: usize,
    max_dev: f64,
    peak_ratio: f64,
    sdot_at_switch: f64,
    switch_seen: bool,
    switch_s: Vec<f64>,
    switch_sdot: Vec<f64>,
    switch_by_speed: Vec<bool>,
    end: Option<(f64, f64)>,
    /// Path-tracking feedback gains `(kp, kd)` (1/s^2, 1/s), see [`TrialController::set_tracking`].
    gains: (f64, f64),
    /// Tick period, s (for sub-tick switching).
    dt: f64,
    last_tau: [f64; MAX_ACTUATORS],
    solver_failures: u32,
    nominal: Nominal,
    /// Phase-plane feedback gain on `sdot^2` per unit `s` (see [`TrialController::step`]).
    lambda: f64,
    /// Command delay the law predicts over, ticks ([`TrialController::set_command_delay`]).
    delay: usize,
    /// The path accelerations `u` of the last `delay + 1` commands, oldest at `u_head` (it
    /// acted over the tick just measured); the others are in flight.
    u_hist: [f64; MAX_DELAY_TICKS as usize + 1],
    u_head: usize,
    /// Model-based filter of the measured path coordinates, on where noise is measured.
    observer: StateObserver,
    /// The filter may engage ([`TrialController::set_state_filter`]).
    filter_on: bool,
    /// Largest distance from the path a trial may reach, path units
    /// ([`TrialController::set_path_tolerance`]).
    path_tol: f64,
    /// Largest distance from the path measured so far (from the joint readings).
    measured_dev: f64,
    /// Sequence number of the trial's tick 0 (plant time 0), from the first sample received:
    /// its sequence number less its plant time in ticks (a realtime plant's tick 0 may be
    /// superseded before it is read, across a bridge or by a late start).
    first_seq: Option<u64>,
    /// The failure that ended the trial, and why (set once).
    failure: Option<(TrialEnd, String)>,
    /// The trial's samples, for the identification between trials (allocated before the
    /// trial: [`TrialController::set_log_capacity`]).
    log: TrialLog,
    /// The joints' missing inertia, estimated during the trial ([`DriveLag`]).
    lag: DriveLag,
}

/// The inertia the model lacks on each joint, estimated within a trial from the measured
/// motion (beyond the paper). Per tick: the torque residual of the model, `r = tau_applied -
/// ID(q, qd, qdd)` at the tick's middle with its mean acceleration (the samples' velocity
/// difference), and per joint the least-squares `dI_j = sum r_j qdd_j / sum qdd_j^2`. Where
/// the model underestimates a joint's inertia (a motor's armature it was not told of), the
/// residual on that joint is `dI_j qdd_j`: the bang-bang law's torque and the tracking
/// feedback, both computed through the model's inertia, are too weak there by that much, the
/// joint lags, the projection onto the path holds `s` back with it, and the feedback pulls
/// every other joint back to wait for it until the motion stalls. Once the estimate is
/// significant ([`DriveLag::engaged`]) the joint's generalized force gets `dI_j` times its
/// desired acceleration (the path's `q' u + q'' sdot^2` plus the feedback's), which restores
/// the joint's own bandwidth. Between trials the identification ([`crate::learning::identify`])
/// puts the missing inertia into the model itself, and the estimate starts again at zero each
/// trial, so a trial's torques never depend on the trials before it.
///
/// Significant: the residual's RMS is above [`LAG_RESIDUAL`] of the joint's torque range, the
/// estimate explains at least [`LAG_CORRELATION`] of its square, and it is positive. On an
/// exact plant the residual is the finite differences' alone (about 1e-6 of the range), so it
/// never engages and the commands are the same bits as without it. Only for serial arms on
/// joint-space paths (generalized coordinates = joints = path coordinates, `B = I`).
#[derive(Debug, Clone, Copy)]
struct DriveLag {
    on: bool,
    prev: Option<([f64; MAX_DOF], [f64; MAX_DOF], f64)>,
    rq: [f64; MAX_DOF],
    qq: [f64; MAX_DOF],
    rr: [f64; MAX_DOF],
    count: u32,
    extra: [f64; MAX_DOF],
}

/// RMS residual (fraction of the torque range) below which [`DriveLag`] stays off.
pub const LAG_RESIDUAL: f64 = 0.01;

/// Share of the residual's square the inertia estimate must explain for [`DriveLag`].
pub const LAG_CORRELATION: f64 = 0.8;

/// Ticks of a trial before [`DriveLag`] may engage.
pub const LAG_MIN_TICKS: u32 = 5;

impl DriveLag {
    fn new(model: &Model) -> Self {
        Self {
            on: model.path_is_gen()
                && model.gen_are_joints()
                && model.input_is_identity()
                && model.n() == model.m()
                && model.path_dim() == model.n(),
            prev: None,
            rq: [0.0; MAX_DOF],
            qq: [0.0; MAX_DOF],
            rr: [0.0; MAX_DOF],
            count: 0,
            extra: [0.0; MAX_DOF],
        }
    }

    fn reset(&mut self) {
        *self = Self {
            on: self.on,
            ..Self::new_off()
        };
    }

    fn new_off() -> Self {
        Self {
            on: false,
            prev: None,
            rq: [0.0; MAX_DOF],
            qq: [0.0; MAX_DOF],
            rr: [0.0; MAX_DOF],
            count: 0,
            extra: [0.0; MAX_DOF],
        }
    }

    /// Whether any joint's estimate is in force.
    fn engaged(&self) -> bool {
        self.extra.iter().any(|e| *e > 0.0)
    }

    /// One sample: the tick since the previous one, unless it is skipped (a contact, no
    /// torques, a gap in time). No allocation.
    fn observe(&mut self, model: &Model, sample: &StateSample, dt: f64, skip: bool) {
        if !self.on {
            return;
        }
        let n = model.n();
        let (Ok(q), Ok(qd), Ok(tau)) = (
            sample.positions(),
            sample.velocities(),
            sample.applied_torques(),
        ) else {
            self.prev = None;
            return;
        };
        if q.len() != n || tau.len() != n {
            self.prev = None;
            return;
        }
        let mut qa = [0.0; MAX_DOF];
        let mut qda = [0.0; MAX_DOF];
        qa[..n].copy_from_slice(q);
        qda[..n].copy_from_slice(qd);
        let prev = self.prev.replace((qa, qda, sample.plant_time));
        let Some((q0, qd0, t0)) = prev else { return };
        if skip || (sample.plant_time - t0 - dt).abs() > 0.25 * dt {
            return;
        }
        let (mut qm, mut qdm, mut qdd) = ([0.0; MAX_DOF], [0.0; MAX_DOF], [0.0; MAX_DOF]);
        for i in 0..n {
            qm[i] = 0.5 * (q0[i] + qa[i]);
            qdm[i] = 0.5 * (qd0[i] + qda[i]);
            qdd[i] = (qda[i] - qd0[i]) / dt;
        }
        let mut id = [0.0; MAX_DOF];
        if model
            .inverse_dynamics(&qm, &qdm, &qdd, 1.0, 0.0, &mut id)
            .is_err()
        {
            return;
        }
        self.count += 1;
        let hi = model.tau_max();
        for i in 0..n {
            let r = tau[i] - id[i];
            if !(r.is_finite() && qdd[i].is_finite()) {
                continue;
            }
            self.rq[i] += r * qdd[i];
            self.qq[i] += qdd[i] * qdd[i];
            self.rr[i] += r * r;
            let range = hi[i].abs().max(1e-12);
            let rms = (self.rr[i] / f64::from(self.count)).sqrt() / range;
            let ok = self.count >= LAG_MIN_TICKS
                && self.qq[i] > 0.0
                && self.rq[i] > 0.0
                && rms > LAG_RESIDUAL
                && self.rq[i] * self.rq[i] >= LAG_CORRELATION * self.qq[i] * self.rr[i];
            self.extra[i] = if ok { self.rq[i] / self.qq[i] } else { 0.0 };
        }
    }
}

/// Default phase-plane feedback gain: an error in `sdot^2` decays over 1/40 of `s`.
pub const PLAN_FEEDBACK: f64 = 40.0;

/// Default bandwidth of the path-tracking feedback, Hz.
pub const TRACKING_HZ: f64 = 15.0;

/// Largest number of contact regions recorded per trial (preallocated).
pub const MAX_CONTACTS: usize = 16;

/// Before the last phase, a trial ends on `sdot <= 0` only once it has covered this fraction
/// of the path (so that a noisy speed at the start, or a delayed first command, never ends it;
/// a motion that stalls further on still ends).
pub const END_MIN_TRAVEL: f64 = 0.01;

impl TrialController {
    /// A controller for `model` (the controller's own) along `path`.
    pub fn new(model: Model, path: Path) -> Result<Self, SimError> {
        let cons = Constraints::new(model, path.clone())?;
        let qp = if cons.is_square() {
            None
        } else {
            Some(Redundant::new(Allocation::default(), &cons)?)
        };
        let margin = 0.5 * (path.sf() - path.s0());
        let wrapped = cons.model().wrapped_path_coords();
        let observer = StateObserver::new(cons.model());
        let s0 = path.s0();
        let seq = Sequence::single(s0, s0).map_err(|e| SimError::Message(e.to_string()))?;
        Ok(Self {
            qp,
            projector: PathProjector::new(path.clone(), margin).with_wrapped(wrapped),
            rows: Rows::default(),
            seq,
            trial: 0,
            cmd_seq: 0,
            phase: 0,
            s: s0,
            sdot: 0.0,
            t: 0.0,
            ticks: 0,
            in_contact: false,
            last_width: f64::INFINITY,
            contacts: Vec::with_capacity(MAX_CONTACTS),
            contacts_cap: MAX_CONTACTS,
            max_dev: 0.0,
            peak_ratio: 0.0,
            sdot_at_switch: 0.0,
            switch_seen: false,
            switch_s: Vec::with_capacity(MAX_PHASES),
            switch_sdot: Vec::with_capacity(MAX_PHASES),
            switch_by_speed: Vec::with_capacity(MAX_PHASES),
            end: None,
            gains: tracking_gains(TRACKING_HZ),
            dt: 1e-3,
            last_tau: [0.0; MAX_ACTUATORS],
            solver_failures: 0,
            nominal: Nominal::new(&path),
            lambda: PLAN_FEEDBACK,
            delay: 0,
            u_hist: [0.0; MAX_DELAY_TICKS as usize + 1],
            u_head: 0,
            observer,
            filter_on: true,
            path_tol: DEFAULT_PATH_TOLERANCE,
            measured_dev: 0.0,
            first_seq: None,
            failure: None,
            log: TrialLog::default(),
            lag: DriveLag::new(cons.model()),
            cons,
        })
    }

    /// Logs up to `samples` state samples per trial for the identification (the buffer is
    /// allocated here, before the trials: logging never allocates on the tick). Default 0:
    /// no log.
    pub fn set_log_capacity(&mut self, samples: usize) {
        self.log = TrialLog::with_capacity(samples);
    }

    /// The last trial's samples (what the identification learns from).
    pub fn log(&self) -> &TrialLog {
        &self.log
    }

    /// Runs the next trials on `model` (the identified one, [`crate::learning::identify`]):
    /// its constraint rows, its plans, its torques. The torque solver, the observer and the
    /// settings stay; the plan rows are computed again as the next plan reaches them.
    pub fn set_model(&mut self, model: Model) -> Result<(), SimError> {
        let path = self.cons.path().clone();
        let cons = Constraints::new(model, path.clone())?;
        let kind = self.allocation().unwrap_or_default();
        self.qp = if cons.is_square() {
            None
        } else {
            Some(Redundant::new(kind, &cons)?)
        };
        self.lag = DriveLag::new(cons.model());
        self.nominal = Nominal::new(&path);
        self.cons = cons;
        Ok(())
    }

    /// The joints' missing inertia estimated so far in this trial, per joint (0 where the
    /// estimate is not in force; [`DriveLag`]).
    pub fn lag_inertia(&self) -> &[f64] {
        &self.lag.extra[..self.cons.model().n()]
    }

    /// The largest distance from the path a trial may reach, path units (default
    /// [`DEFAULT_PATH_TOLERANCE`]): a sample measured farther from the path ends the trial there as
    /// failed ([`TrialEnd::OffPath`]). The distance is the controller's own measurement, from
    /// the joint readings through its model's kinematics, so it holds for any plant.
    pub fn set_path_tolerance(&mut self, tol: f64) {
        if tol > 0.0 {
            self.path_tol = tol;
        }
    }

    /// The command delay of the plant, whole ticks (clamped to `0..=MAX_DELAY_TICKS`; default
    /// 0): a command computed from the sample of tick `k` acts over `[k + delay, k + delay +
    /// 1]`. The law then computes each command at the state predicted `delay` ticks ahead (a
    /// Smith predictor on the path: the measured `(s, sdot)` integrated over the path
    /// accelerations of the commands in flight), so that a switch acts where it is planned
    /// instead of `delay` ticks late. What the trial measures (switches, contacts, the end)
    /// stays the measured state's.
    pub fn set_command_delay(&mut self, ticks: u32) {
        self.delay = ticks.min(MAX_DELAY_TICKS) as usize;
        self.u_hist = [0.0; MAX_DELAY_TICKS as usize + 1];
        self.u_head = 0;
    }

    /// Whether the measured state may be filtered where noise is measured at rest (default
    /// on; [`super::observer`]). Off, the law uses the raw readings, as on an exact plant.
    pub fn set_state_filter(&mut self, on: bool) {
        self.filter_on = on;
    }

    /// The state filter ran in the current (or last) trial.
    pub fn state_filter_active(&self) -> bool {
        self.observer.active()
    }

    /// The measurement noise estimated so far from the samples at rest, per path coordinate:
    /// `(position, rate)` standard deviations (zero on an exact plant).
    pub fn measured_noise(&self, k: usize) -> (f64, f64) {
        self.observer.noise(k)
    }

    /// The state `delay` ticks ahead of the measured `(s, sdot)` under the commands in flight.
    fn predict(&self, s: f64, sdot: f64) -> (f64, f64) {
        let (mut s, mut v) = (s, sdot);
        let dt = self.dt;
        for k in 1..=self.delay {
            let u = self.u_hist[(self.u_head + k) % (self.delay + 1)];
            s += v * dt + 0.5 * u * dt * dt;
            v += u * dt;
        }
        (s, v)
    }

    /// Path-tracking feedback (beyond the paper, which is open loop): the bang-bang law's
    /// generalized force `w = c u + d sdot^2 + e` is augmented by `M(g) (-kp e - kd edot)`, with
    /// `e = X - f(s)` the deviation from the path at the projected `s` (perpendicular to `f'`),
    /// critically damped at `hz` (0 turns it off). Without it the held torque of each tick
    /// (zero-order hold) lets the off-path error grow over a trial. At a bang-bang bound the
    /// torque QP trades a little of the path acceleration for the correction. Applies where the
    /// path coordinates are the generalized ones (dual arm, joint-space paths).
    pub fn set_tracking(&mut self, hz: f64) {
        self.gains = tracking_gains(hz);
    }

    /// Phase-plane feedback gain (per unit `s`; 0 = open loop on the plan).
    pub fn set_plan_feedback(&mut self, lambda: f64) {
        if lambda.is_finite() && lambda >= 0.0 {
            self.lambda = lambda;
        }
    }

    /// The redundant case's torque solver (default [`Allocation::ActiveSet`]; no effect on a
    /// square actuation).
    pub fn set_allocation(&mut self, kind: Allocation) -> Result<(), SimError> {
        if self.qp.is_some() {
            self.qp = Some(Redundant::new(kind, &self.cons)?);
        }
        Ok(())
    }

    /// The redundant case's torque solver in use (`None`: square actuation, no allocation).
    pub fn allocation(&self) -> Option<Allocation> {
        self.qp.as_ref().map(|r| match r {
            Redundant::ActiveSet(_) => Allocation::ActiveSet,
            Redundant::Clarabel(_) => Allocation::Clarabel,
        })
    }

    /// Tick period of the plant, s (default 1 ms).
    pub fn set_tick(&mut self, dt: f64) {
        if dt.is_finite() && dt > 0.0 {
            self.dt = dt;
        }
    }

    /// The constraint rows (the controller's model).
    pub fn constraints(&mut self) -> &mut Constraints {
        &mut self.cons
    }

    /// Start trial `trial` with `seq`.
    pub fn begin(&mut self, trial: u32, seq: Sequence) {
        self.reset_for(trial, seq);
        if self
            .nominal
            .plan(&mut self.cons, &mut self.rows, &seq)
            .is_err()
        {
            // Rows failed along the plan (path out of reach): no plan, the law falls back to
            // the bounds at the measured state.
            self.nominal.len = 0;
        }
    }

    /// The trial's state back to its start, for `seq` (the nominal curve is the caller's).
    fn reset_for(&mut self, trial: u32, seq: Sequence) {
        self.seq = seq;
        self.trial = trial;
        self.phase = 0;
        self.s = self.cons.path().s0();
        self.sdot = 0.0;
        self.t = 0.0;
        self.ticks = 0;
        self.in_contact = false;
        self.last_width = f64::INFINITY;
        self.contacts.clear();
        self.max_dev = 0.0;
        self.peak_ratio = 0.0;
        self.sdot_at_switch = 0.0;
        self.switch_seen = false;
        self.switch_s.clear();
        self.switch_sdot.clear();
        self.switch_by_speed.clear();
        self.end = None;
        self.last_tau = [0.0; MAX_ACTUATORS];
        self.solver_failures = 0;
        self.measured_dev = 0.0;
        self.first_seq = None;
        self.failure = None;
        self.log.clear();
        self.lag.reset();
        // The drives hold the robot at rest until the first command acts.
        self.u_hist = [0.0; MAX_DELAY_TICKS as usize + 1];
        self.u_head = 0;
        self.observer.begin();
        if let Some(Redundant::ActiveSet(a)) = self.qp.as_mut() {
            a.reset();
        }
    }

    /// Computes the constraint rows of the nominal plans' grid now (6001 points, 5-10 ms on
    /// the dual arm), not as the first trial's plan reaches them. The plans are the same
    /// either way. For sweeps: a controller filled once and cloned for each run of the same
    /// model and path saves each run its first trial's rows.
    pub fn prefill_plan_rows(&mut self) {
        self.nominal.prefill(&mut self.cons, &mut self.rows);
    }

    /// The computation of this controller's plan rows, to run on another thread (e.g. while
    /// a process opens its ports) and hand back with [`TrialController::set_plan_rows`].
    pub fn plan_rows_job(&self) -> PlanRowsJob {
        self.nominal.rows_job(&self.cons)
    }

    /// Takes plan rows computed by [`TrialController::plan_rows_job`] (of this controller or
    /// one of the same model and path): `Ok(true)` if taken, `Ok(false)` if this controller
    /// had computed rows already (the same ones); an error if they are another model's or
    /// path's.
    pub fn set_plan_rows(&mut self, rows: PlanRows) -> Result<bool, SimError> {
        self.nominal.take_rows(&self.cons, rows)
    }

    /// Start trial `trial` with a [`Plan`]: a sequence (integrated on the model) or a ready
    /// profile (used as the nominal curve directly).
    pub fn begin_plan(&mut self, trial: u32, plan: &Plan) {
        match plan {
            Plan::Sequence(seq) => self.begin(trial, *seq),
            Plan::Profile { s, x, sequence } => {
                // The profile is the nominal curve: the sequence's own is not integrated
                // (it would be overwritten whole).
                self.reset_for(trial, *sequence);
                self.nominal.take_profile(s, x);
            }
        }
    }

    /// The nominal plan's `sdot^2` at `s` and its stopping point (for telemetry and tests).
    pub fn nominal(&self, s: f64) -> Option<f64> {
        self.nominal.at(s).map(|(x, _)| x)
    }

    /// Note the ground-truth path deviation (from the plant's diagnostics).
    pub fn observe_deviation(&mut self, deviation: f64) {
        if deviation.is_finite() {
            self.max_dev = self.max_dev.max(deviation);
        }
    }

    /// Brings the next step's data into the caches: the rows at the last estimate of `s`,
    /// into the scratch rows that [`Self::step`] overwrites before it reads them (so the
    /// commands are the same bits with or without it). For a realtime loop that slept until
    /// just before a sample: called then, it saves the step the cache misses. No allocation.
    pub fn warm(&mut self) {
        let _ = self.cons.rows(self.s, &mut self.rows);
    }

    /// Answer one state sample with a torque command. No allocation.
    pub fn step(&mut self, sample: &StateSample) -> Result<(TorqueCommand, TickInfo), SimError> {
        let est = self.estimate(sample)?;
        let ev = self.events(sample, &est)?;
        self.log.push(sample, ev.contact);
        self.lag
            .observe(self.cons.model(), sample, self.dt, ev.contact);
        let target = self.target(&est, &ev)?;
        let w = self.generalized_force(&est, &target)?;
        let tau = self.allocate(&w, target.s)?;
        let cmd = self.command(sample, &tau, target.u)?;
        Ok((
            cmd,
            TickInfo {
                s: est.s,
                sdot: est.sdot,
                u: target.u,
                phase: self.phase,
                contact: ev.contact,
                done: ev.end.is_some(),
                end: ev.end,
            },
        ))
    }

    /// The sample's (filtered) path coordinates projected onto the path: the new `(s, sdot)`,
    /// stored with the sample's time and the largest measured deviation.
    fn estimate(&mut self, sample: &StateSample) -> Result<Estimate, SimError> {
        let (x, xd, d) = self.path_coords(sample)?;
        let (s, sdot, deviation) = self.projector.project(&x[..d], &xd[..d], self.s);
        let (s_prev, sdot_prev, t_prev) = (self.s, self.sdot, self.t);
        self.s = s;
        self.sdot = sdot;
        self.t = sample.plant_time;
        self.ticks += 1;
        if deviation.is_finite() {
            self.measured_dev = self.measured_dev.max(deviation);
        }
        Ok(Estimate {
            x,
            xd,
            d,
            s,
            sdot,
            deviation,
            s_prev,
            sdot_prev,
            t_prev,
        })
    }

    /// The sample's joint readings as path coordinates and rates (filtered on a noisy plant),
    /// and their number; notes the peak ratio of the applied torques to their limits.
    fn path_coords(
        &mut self,
        sample: &StateSample,
    ) -> Result<([f64; MAX_DOF], [f64; MAX_DOF], usize), SimError> {
        let q = sample
            .positions()
            .map_err(|e| SimError::Message(e.to_string()))?;
        let qd = sample
            .velocities()
            .map_err(|e| SimError::Message(e.to_string()))?;
        let model = self.cons.model();
        if q.len() != model.joints() {
            return Err(SimError::Message(format!(
                "sample has {} joints, the model {}",
                q.len(),
                model.joints()
            )));
        }
        if let Ok(applied) = sample.applied_torques() {
            let hi = model.tau_max();
            for (i, t) in applied.iter().enumerate().take(hi.len()) {
                self.peak_ratio = self.peak_ratio.max(t.abs() / hi[i].abs().max(1e-12));
            }
        }
        let mut x = [0.0; MAX_DOF];
        let mut xd = [0.0; MAX_DOF];
        model.path_coords_from_joints(q, qd, &mut x, &mut xd);
        let d = model.path_dim();
        self.filter_path_coords(sample, &mut x[..d], &mut xd[..d]);
        Ok((x, xd, d))
    }

    /// Filters the path coordinates `x` and rates `xd` of a noisy plant in place (the
    /// observer's module docs); feeds the noise estimate while the robot is still at rest.
    fn filter_path_coords(&mut self, sample: &StateSample, x: &mut [f64], xd: &mut [f64]) {
        let model = self.cons.model();
        // On a noisy plant the readings are filtered (the observer's module docs): the samples
        // before the first command acts (the robot at rest) feed the noise estimate; from
        // the last of them on, the model-based filter runs where noise was measured.
        if model.path_is_gen() && self.filter_on {
            if self.ticks <= self.delay as u64 {
                self.observer.observe_rest(x, xd);
            }
            let m = model.m();
            let tau = sample.applied_torques().ok().filter(|t| t.len() == m);
            if self.ticks >= self.delay as u64 {
                self.observer.filter(model, x, xd, tau, self.dt);
            }
        }
    }

    /// The trial's events at the new estimate, in order: the plant's clock, the end, the
    /// switches, the contacts and the path tolerance; leaves the rows at the measured `s`.
    fn events(&mut self, sample: &StateSample, est: &Estimate) -> Result<Events, SimError> {
        let first = *self
            .first_seq
            .get_or_insert_with(|| tick_zero(sample, self.dt));
        let clock = self.check_clock(sample, first);
        let new_phase = self.seq.phase_index_at(est.s, est.sdot, self.phase);
        let mut end = self.detect_end(est, new_phase);
        if let Err((kind, why)) = clock {
            // Not a stop: the outcome is the motion so far, aborted.
            self.fail(kind, why);
            end = Some(kind);
        }
        self.record_switches(est, new_phase);
        self.phase = new_phase;
        let (phase, _) = self.seq.phase(self.phase);
        let (x2, b, contact) = self.record_contact(est)?;
        // Off the path: the trial ends here, whatever the plan (a robot is never driven on
        // far from its path). Without a contact the plant did not follow the model: a failed
        // trial. After a contact (where the path cannot be held) the learner still learns
        // the contact from it.
        if end.is_none() && !(est.deviation.is_finite() && est.deviation <= self.path_tol) {
            self.fail_off_path(est);
            end = Some(TrialEnd::OffPath);
        }
        Ok(Events {
            phase,
            x2,
            b,
            contact,
            end,
        })
    }

    /// `s0` and the length of the path.
    fn path_span(&self) -> (f64, f64) {
        let path = self.cons.path();
        (path.s0(), path.sf() - path.s0())
    }

    /// The end of the trial at this sample, if it stopped: records where and when (inside the
    /// tick), and the failure when it came to rest before its final deceleration.
    fn detect_end(&mut self, est: &Estimate, new_phase: usize) -> Option<TrialEnd> {
        let (s, sdot) = (est.s, est.sdot);
        let (s_prev, sdot_prev, t_prev) = (est.s_prev, est.sdot_prev, est.t_prev);
        // End: sdot <= 0 after the start, interpolated inside the tick: in the last phase, or
        // anywhere once the motion has covered END_MIN_TRAVEL of the path.
        let (s0, len) = self.path_span();
        let armed = new_phase + 1 == self.seq.len() || s - s0 > END_MIN_TRAVEL * len;
        let mut end = None;
        if self.ticks > 1 && sdot <= 0.0 && self.end.is_none() && armed {
            let f = if sdot_prev > sdot {
                sdot_prev / (sdot_prev - sdot)
            } else {
                1.0
            };
            self.end = Some((t_prev + f * (self.t - t_prev), s_prev + f * (s - s_prev)));
            end = Some(TrialEnd::Stopped);
            if new_phase + 1 < self.seq.len() {
                // At rest before the final deceleration: the plant did not follow the plan.
                self.fail(
                    TrialEnd::Stalled,
                    format!(
                        "the motion came to rest at s = {s:.4} ({:.1} % of the path), in phase \
                         {} of {} ({:?}), before its final deceleration",
                        100.0 * (s - s0) / len,
                        new_phase + 1,
                        self.seq.len(),
                        self.seq.phase(new_phase).0
                    ),
                );
                end = Some(TrialEnd::Stalled);
            }
        }
        end
    }

    /// Records the switch of each phase left since the previous sample, up to `new_phase`.
    fn record_switches(&mut self, est: &Estimate, new_phase: usize) {
        let (s, sdot, s_prev, sdot_prev) = (est.s, est.sdot, est.s_prev, est.sdot_prev);
        if !self.switch_seen && new_phase > 0 {
            self.switch_seen = true;
            self.sdot_at_switch = sdot_prev.max(0.0);
        }
        // Where each phase left ended, between the previous sample and this one: at its `s`
        // end, or where `sdot` fell to its speed end.
        for i in self.phase..new_phase {
            if self.switch_s.len() >= MAX_PHASES {
                break;
            }
            let (_, end) = self.seq.phase(i);
            let by_speed = self.ticks > 1 && self.seq.leaves_on_speed(i, sdot) && s < end;
            let f = if by_speed {
                let v = self.seq.speed_end(i).unwrap_or(0.0);
                if sdot_prev > sdot {
                    ((sdot_prev - v) / (sdot_prev - sdot)).clamp(0.0, 1.0)
                } else {
                    1.0
                }
            } else if s > s_prev {
                ((end - s_prev) / (s - s_prev)).clamp(0.0, 1.0)
            } else {
                1.0
            };
            self.switch_s.push(s_prev + f * (s - s_prev));
            self.switch_sdot.push(sdot_prev + f * (sdot - sdot_prev));
            self.switch_by_speed.push(by_speed);
        }
    }

    /// The rows and `sddot` bounds at the measured state, `(sdot^2, bounds, contact)`;
    /// records where a contact with the MVC began.
    fn record_contact(&mut self, est: &Estimate) -> Result<(f64, AccelBounds, bool), SimError> {
        let (s, sdot, s_prev) = (est.s, est.sdot, est.s_prev);
        self.cons.rows(s, &mut self.rows)?;
        let x2 = sdot.max(0.0) * sdot.max(0.0);
        let b = self.rows.accel_bounds(x2);
        let contact = !b.feasible();
        let width = b.hi - b.lo;
        if contact && !self.in_contact && self.contacts.len() < self.contacts_cap {
            // Where the state crossed the MVC, between the previous sample (width of the
            // admissible sddot interval >= 0) and this one (< 0), to first order.
            let f = if self.ticks > 1 && self.last_width.is_finite() && self.last_width >= 0.0 {
                (self.last_width / (self.last_width - width)).clamp(0.0, 1.0)
            } else {
                1.0
            };
            self.contacts.push(s_prev + f * (s - s_prev));
        }
        self.in_contact = contact;
        self.last_width = width;
        Ok((x2, b, contact))
    }

    /// Records the failure of a motion that left the path farther than the tolerance.
    fn fail_off_path(&mut self, est: &Estimate) {
        let (s, deviation) = (est.s, est.deviation);
        let why = match self.contacts.first() {
            None => format!(
                "the motion left the path by {deviation:.4} at s = {s:.4}, without a \
                 contact (more than learning.path_tolerance = {})",
                self.path_tol
            ),
            Some(c) => format!(
                "the motion left the path by {deviation:.4} at s = {s:.4} after its \
                 contact at s = {c:.4} (more than learning.path_tolerance = {}); stopped \
                 there",
                self.path_tol
            ),
        };
        self.fail(TrialEnd::OffPath, why);
    }

    /// The `sddot` target at the state where the command will act (the predicted one under a
    /// command delay), with the state it is computed at; leaves the rows at that state.
    fn target(&mut self, est: &Estimate, ev: &Events) -> Result<Target, SimError> {
        let (s, sdot) = (est.s, est.sdot);
        let (phase, x2, b) = (ev.phase, ev.x2, ev.b);
        let predicted = self.predicted_rows(s, sdot)?;
        let (s, sdot, phase, x2, b) = match predicted {
            Some((sp, vp)) => {
                let p_idx = self.seq.phase_index_at(sp, vp, self.phase);
                let x2p = vp.max(0.0) * vp.max(0.0);
                let bp = self.rows.accel_bounds(x2p);
                (sp, vp, self.seq.phase(p_idx).0, x2p, bp)
            }
            None => (s, sdot, phase, x2, b),
        };
        let u = self.plan_target(s, sdot, phase, x2, b);
        Ok(Target { s, x2, u })
    }

    /// The state `delay` ticks ahead of the measured `(s, sdot)` with the rows there, or
    /// `None` (no delay, or no rows there: the rows back at the measured `s`).
    fn predicted_rows(&mut self, s: f64, sdot: f64) -> Result<Option<(f64, f64)>, SimError> {
        // With a command delay, the command is computed at the state where it will act.
        // Where the predicted point has no rows (out of the arm's reach past the end of an
        // overshooting trial), the measured state's command is used.
        if self.delay == 0 {
            return Ok(None);
        }
        let (s0, len) = self.path_span();
        let (sp, vp) = self.predict(s, sdot);
        let sp = sp.clamp(s0 - 0.5 * len, s0 + 1.5 * len);
        match self.cons.rows(sp, &mut self.rows) {
            Ok(()) => Ok(Some((sp, vp))),
            Err(_) => {
                self.cons.rows(s, &mut self.rows)?;
                Ok(None)
            }
        }
    }

    /// The `sddot` target of `phase` at `(s, sdot)` (`x2 = sdot^2`, bounds `b`): the nominal
    /// plan's, with its feedback, clamped into the bounds; the phase's bound without a plan.
    fn plan_target(&self, s: f64, sdot: f64, phase: Phase, x2: f64, b: AccelBounds) -> f64 {
        // The torque tracks the nominal plan of the trial in the phase plane: the plan's sddot,
        // averaged over the tick it will be held for (zero-order hold: four points between s
        // and the predicted s of the next sample, which also places a switch inside the tick
        // exactly to first order), plus a feedback on the plan's sdot^2, u = u_plan +
        // lambda / 2 (x_plan(s) - x), so that d(x_plan - x)/ds = -lambda (x_plan - x), clamped
        // into the bounds at the measured state. Applying the bound at the measured state
        // alone (pure bang-bang state feedback) diverges on deceleration arcs where the bound
        // grows with sdot (the circle's arc into its critical point: one percent below it the
        // bound is five times stronger and the robot stops short). Without a plan (or past
        // its stop) the phase's bound at the measured state is used.
        let mut u = phase_target(phase, b.lo, b.hi);
        if let Some((xn, _)) = self.nominal.at(s) {
            let s_pred = s + sdot.max(0.0) * self.dt;
            const POINTS: usize = 4;
            let mut un = 0.0;
            for j in 0..POINTS {
                let sj = s + (j as f64 + 0.5) / POINTS as f64 * (s_pred - s);
                un += self.nominal.at(sj).map(|(_, uj)| uj).unwrap_or(u) / POINTS as f64;
            }
            u = un + 0.5 * self.lambda * (xn - x2);
            if b.feasible() {
                u = u.clamp(b.lo, b.hi);
            }
        }
        u
    }

    /// The generalized force that realizes the target, with the path-tracking feedback on
    /// the measured deviation from the path.
    fn generalized_force(
        &self,
        est: &Estimate,
        target: &Target,
    ) -> Result<[f64; MAX_DOF], SimError> {
        let (x, xd, d, sdot_m) = (&est.x, &est.xd, est.d, est.sdot);
        let s = target.s;
        let mut w = self.cons.required_force(target.u, target.x2);
        let (kp, kd) = self.gains;
        let direct = self.cons.model().path_is_gen();
        if kp > 0.0 && direct {
            let p = self.projector.last_point();
            let mut corr = [0.0; MAX_DOF];
            for k in 0..d {
                corr[k] = -kp * (x[k] - p.x[k]) - kd * (xd[k] - p.dx[k] * sdot_m);
            }
            let mut f = [0.0; MAX_DOF];
            let zero = [0.0; MAX_DOF];
            self.cons
                .model()
                .inverse_dynamics(x, &zero, &corr, 0.0, s, &mut f)
                .map_err(|e| SimError::Constraints(e.into()))?;
            for k in 0..d {
                w[k] += f[k];
            }
            if self.lag.engaged() {
                // The inertia the model lacks, times the joint's desired acceleration: the
                // path's at the target and the feedback's ([`DriveLag`]).
                let x2 = target.x2;
                for k in 0..d {
                    let qdd = p.dx[k] * target.u + p.ddx[k] * x2 + corr[k];
                    w[k] += self.lag.extra[k] * qdd;
                }
            }
        }
        Ok(w)
    }

    /// The actuator torques that realize the generalized force `w` at `s`: clamped into the
    /// box on a square actuation, allocated by the solver on a redundant one.
    fn allocate(&mut self, w: &[f64; MAX_DOF], s: f64) -> Result<[f64; MAX_ACTUATORS], SimError> {
        let m = self.cons.model().m();
        let mut tau = [0.0; MAX_ACTUATORS];
        match self.qp.as_mut() {
            None => {
                let mut t = [0.0; MAX_DOF];
                self.cons.square_torque(w, s, &mut t)?;
                let (lo, hi) = self.cons.box_limits();
                for i in 0..m {
                    tau[i] = t[i].clamp(lo[i], hi[i]);
                }
            }
            Some(solver) => match match solver {
                Redundant::ActiveSet(a) => a.solve(self.cons.coeffs(), w, s),
                Redundant::Clarabel(q) => q.solve(self.cons.coeffs(), w, s),
            } {
                Ok(sol) => tau[..m].copy_from_slice(&sol.tau[..m]),
                // Far outside the zonotope (deep in a contact) clarabel may not converge (the
                // active set reports only non-finite input): hold the last torque (within the
                // box) for this tick and count it, never abort.
                Err(_) => {
                    self.solver_failures += 1;
                    tau[..m].copy_from_slice(&self.last_tau[..m]);
                }
            },
        }
        Ok(tau)
    }

    /// The command for `sample` with the torques `tau`; notes them and the target `u` in
    /// flight.
    fn command(
        &mut self,
        sample: &StateSample,
        tau: &[f64; MAX_ACTUATORS],
        u: f64,
    ) -> Result<TorqueCommand, SimError> {
        let m = self.cons.model().m();
        self.last_tau = *tau;
        self.u_hist[self.u_head] = u;
        self.u_head = (self.u_head + 1) % (self.delay + 1);
        self.cmd_seq += 1;
        TorqueCommand::new(
            self.cmd_seq,
            self.trial,
            sample.seq,
            sample.plant_time,
            &tau[..m],
        )
        .map_err(|e| SimError::Message(e.to_string()))
    }

    /// The plant's clock against its ticks: the sample `k` sequence numbers after the
    /// trial's tick 0 carries the plant time `k dt`, within half a tick.
    /// Otherwise (a plant reporting milliseconds, or not counting its ticks) the trial's
    /// times would be wrong, so it fails.
    fn check_clock(&self, sample: &StateSample, first: u64) -> Result<(), (TrialEnd, String)> {
        let k = sample.seq.checked_sub(first);
        let expected = k.map(|k| k as f64 * self.dt);
        let ok = expected.is_some_and(|e| {
            sample.plant_time.is_finite() && (sample.plant_time - e).abs() <= 0.5 * self.dt
        });
        if ok {
            return Ok(());
        }
        Err((
            TrialEnd::PlantClock,
            match expected {
                Some(e) => format!(
                    "the plant's clock does not fit its ticks: the sample of seq {}, {} ticks \
                     after the trial's tick 0 (seq {first}), carries plant_time {} s, where {} \
                     Hz puts it at {e:.6} s (plant_time is in seconds from the trial's start, \
                     one tick per sequence number)",
                    sample.seq,
                    sample.seq - first,
                    sample.plant_time,
                    1.0 / self.dt
                ),
                None => format!(
                    "the plant's sequence numbers went back: seq {} before the trial's tick 0, \
                     {first}",
                    sample.seq
                ),
            },
        ))
    }

    /// Records the failure that ends the trial (the first one counts).
    fn fail(&mut self, kind: TrialEnd, why: String) {
        if self.failure.is_none() {
            self.failure = Some((kind, why));
        }
    }

    /// The outcome of the trial so far (`aborted` when it has not stopped).
    pub fn outcome(&self) -> TrialOutcome {
        let sf = self.cons.path().sf();
        let (time_s, s_end, aborted) = match self.end {
            Some((t, s)) => (t, s, false),
            None => (self.t, self.s, true),
        };
        TrialOutcome {
            trial: self.trial,
            switch_points: self.seq.switch_points().collect(),
            s_end,
            delta: s_end - sf,
            time_s,
            contacts: self.contacts.clone(),
            max_path_deviation: self.measured_dev,
            true_path_deviation: (self.max_dev > 0.0).then_some(self.max_dev),
            failure: self.failure.as_ref().map(|(_, why)| why.clone()),
            peak_torque_ratio: self.peak_ratio,
            sdot_at_switch: self.sdot_at_switch,
            switch_s: self.switch_s.clone(),
            switch_sdot: self.switch_sdot.clone(),
            switch_by_speed: self.switch_by_speed.clone(),
            aborted,
            solver_failures: self.solver_failures,
        }
    }
}

fn tracking_gains(hz: f64) -> (f64, f64) {
    let w = std::f64::consts::TAU * hz.max(0.0);
    (w * w, 2.0 * w)
}

/// How many ticks into a trial its first sample received may be: tick 0 can be superseded
/// before the controller reads it (a realtime plant across a bridge), but a plant whose clock
/// did not start at the trial's start is not to be mistaken for that.
const FIRST_SAMPLE_MAX_TICKS: f64 = 20.0;

/// The sequence number of a trial's tick 0 from its first sample received: its own, less its
/// plant time in whole ticks, up to [`FIRST_SAMPLE_MAX_TICKS`] (otherwise the sample's own,
/// and the clock check then names its plant time).
fn tick_zero(sample: &StateSample, dt: f64) -> u64 {
    let ticks = (sample.plant_time / dt).round();
    if ticks.is_finite() && (0.0..=FIRST_SAMPLE_MAX_TICKS).contains(&ticks) {
        sample.seq.saturating_sub(ticks as u64)
    } else {
        sample.seq
    }
}
