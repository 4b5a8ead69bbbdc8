//! The plant simulation and the trial controller as pure state machines, and the in-process
//! trial runner that ticks them against each other exactly as the two processes do.
//!
//! - [`PlantSim`]: the robot's true dynamics (its own [`Model`], possibly mismatched to the
//!   controller's) integrated with classical RK4 in `substeps` steps per tick, with zero-order
//!   hold of the last command and saturation at the plant's torque limits. It reports what a
//!   robot's encoders give ([`StateSample`]) and simulation ground truth ([`Diagnostics`]).
//! - [`TrialController`]: estimates `(s, sdot)` from the joint state (forward kinematics, then
//!   a Newton projection onto the path from the previous estimate), picks the phase of the
//!   switching sequence, the `sddot` target between the bounds of the constraint rows and the
//!   torque that realizes it ([`Constraints`], redundant case: [`TorqueQp`]), and accumulates
//!   the [`TrialOutcome`].
//! - [`run_trial`]: sample, command, hold, integrate: one tick at a time, no clock.
//!
//! The processes wrap these same structs, and the messages carry the `f64` values unchanged,
//! so a lockstep run over IPC reproduces this runner bit for bit.

use crate::constraints::{ConstraintError, Constraints, Rows, TorqueQp};
use crate::learning::{Plan, Sequence, TrialOutcome, phase_target};
use crate::messages::{Diagnostics, FLAG_SATURATED, MAX_ACTUATORS, StateSample, TorqueCommand};
use crate::path::{Path, PathPoint};
use crate::robot::{MAX_DOF, MAX_JOINTS, Model, ModelWorkspace};
use thiserror::Error;

/// Errors of the simulation or the controller.
#[derive(Debug, Error, Clone, PartialEq)]
pub enum SimError {
    /// Constraint rows or kinematics failed.
    #[error(transparent)]
    Constraints(#[from] ConstraintError),
    /// The plant's state left the model's domain (out of reach, singular, non-finite).
    #[error("plant fault at t = {t:.4} s: {what}")]
    Fault { t: f64, what: String },
    /// A message could not be built or read.
    #[error("message error: {0}")]
    Message(String),
}

/// Newton projection of a point onto the path, from a starting guess.
#[derive(Debug, Clone)]
pub struct PathProjector {
    path: Path,
    point: PathPoint,
    lo: f64,
    hi: f64,
}

impl PathProjector {
    /// Projection onto `path`, allowed to run `margin` beyond either end.
    pub fn new(path: Path, margin: f64) -> Self {
        let (lo, hi) = (path.s0() - margin, path.sf() + margin);
        let point = PathPoint::zeros(path.dim());
        Self {
            path,
            point,
            lo,
            hi,
        }
    }

    /// The closest `s` to `x` near `guess`, the path rate `sdot = f' . xd / |f'|^2`, and the
    /// distance from the path.
    pub fn project(&mut self, x: &[f64], xd: &[f64], guess: f64) -> (f64, f64, f64) {
        let n = self.path.dim();
        let mut s = guess.clamp(self.lo, self.hi);
        for _ in 0..4 {
            self.path.eval(s, &mut self.point);
            let p = &self.point;
            let (mut g1, mut g2) = (0.0, 0.0);
            for k in 0..n {
                let r = p.x[k] - x[k];
                g1 += r * p.dx[k];
                g2 += p.dx[k] * p.dx[k] + r * p.ddx[k];
            }
            if g2 <= 0.0 || !g2.is_finite() {
                break;
            }
            let step = g1 / g2;
            s = (s - step).clamp(self.lo, self.hi);
            if step.abs() < 1e-13 {
                break;
            }
        }
        self.path.eval(s, &mut self.point);
        let p = &self.point;
        let (mut num, mut den, mut dist) = (0.0, 0.0, 0.0);
        for k in 0..n {
            num += p.dx[k] * xd[k];
            den += p.dx[k] * p.dx[k];
            dist += (p.x[k] - x[k]) * (p.x[k] - x[k]);
        }
        (s, if den > 0.0 { num / den } else { 0.0 }, dist.sqrt())
    }

    /// The path point of the last projection.
    pub fn last_point(&self) -> &PathPoint {
        &self.point
    }
}

/// Plant settings.
#[derive(Debug, Clone, PartialEq)]
pub struct PlantConfig {
    /// Tick rate, Hz.
    pub rate_hz: f64,
    /// RK4 sub-steps per tick.
    pub substeps: usize,
}

/// The simulated robot.
#[derive(Debug)]
pub struct PlantSim {
    model: Model,
    ws: ModelWorkspace,
    cfg: PlantConfig,
    projector: PathProjector,
    g: [f64; MAX_DOF],
    gd: [f64; MAX_DOF],
    tau: [f64; MAX_DOF],
    saturated: bool,
    time: f64,
    seq: u64,
    trial: u32,
    path_s: f64,
    deviation: f64,
}

impl PlantSim {
    /// A plant of `model` (its true dynamics and limits) for `path` (used for ground truth only).
    pub fn new(model: Model, path: Path, cfg: PlantConfig) -> Self {
        let ws = model.workspace();
        let margin = 0.5 * (path.sf() - path.s0());
        let s0 = path.s0();
        let projector = PathProjector::new(path, margin);
        Self {
            model,
            ws,
            cfg,
            projector,
            g: [0.0; MAX_DOF],
            gd: [0.0; MAX_DOF],
            tau: [0.0; MAX_DOF],
            saturated: false,
            time: 0.0,
            seq: 0,
            trial: 0,
            path_s: s0,
            deviation: 0.0,
        }
    }

    /// The plant's model.
    pub fn model(&self) -> &Model {
        &self.model
    }

    /// Tick period, s.
    pub fn dt(&self) -> f64 {
        1.0 / self.cfg.rate_hz
    }

    /// Reset to the path point at `s` at rest, time 0, zero torque, for `trial`.
    pub fn reset_on_path(&mut self, path: &Path, s: f64, trial: u32) -> Result<(), SimError> {
        let p = path.at(s);
        let gp = self.model.gen_on_path(&p, s).map_err(|e| SimError::Fault {
            t: 0.0,
            what: e.to_string(),
        })?;
        let n = self.model.n();
        self.g = [0.0; MAX_DOF];
        self.g[..n].copy_from_slice(&gp.g[..n]);
        self.gd = [0.0; MAX_DOF];
        self.tau = [0.0; MAX_DOF];
        self.time = 0.0;
        self.trial = trial;
        self.path_s = s;
        self.deviation = 0.0;
        Ok(())
    }

    /// Hold `tau` (saturated at the plant's limits) over the next tick. Returns whether any
    /// torque was saturated. Non-finite or malformed commands are refused (`Err`), keeping
    /// the previous torque.
    pub fn apply(&mut self, cmd: &TorqueCommand) -> Result<bool, SimError> {
        let tau = cmd
            .torques()
            .map_err(|e| SimError::Message(e.to_string()))?;
        let m = self.model.m();
        if tau.len() != m {
            return Err(SimError::Message(format!(
                "command has {} torques, the plant has {m} actuators",
                tau.len()
            )));
        }
        let (lo, hi) = (self.model.tau_min(), self.model.tau_max());
        let mut sat = false;
        for i in 0..m {
            let t = tau[i].clamp(lo[i], hi[i]);
            sat |= t != tau[i];
            self.tau[i] = t;
        }
        self.saturated = sat;
        Ok(sat)
    }

    /// Hold zero torque? No: a plant holds its last torque. This sets it explicitly (safe stop).
    pub fn set_torque(&mut self, tau: &[f64]) {
        let m = self.model.m();
        let (lo, hi) = (self.model.tau_min(), self.model.tau_max());
        for i in 0..m {
            self.tau[i] = tau[i].clamp(lo[i], hi[i]);
        }
    }

    fn accel(
        &mut self,
        g: &[f64; MAX_DOF],
        gd: &[f64; MAX_DOF],
    ) -> Result<[f64; MAX_DOF], SimError> {
        let mut a = [0.0; MAX_DOF];
        let tau = self.tau;
        let t = self.time;
        self.model
            .forward_dynamics(g, gd, &tau[..self.model.m()], &mut self.ws, &mut a)
            .map_err(|e| SimError::Fault {
                t,
                what: e.to_string(),
            })?;
        Ok(a)
    }

    /// Integrate one tick (RK4, `substeps` steps) under the held torque.
    pub fn tick(&mut self) -> Result<(), SimError> {
        let n = self.model.n();
        let h = self.dt() / self.cfg.substeps.max(1) as f64;
        for _ in 0..self.cfg.substeps.max(1) {
            let (g, gd) = (self.g, self.gd);
            let k1 = self.accel(&g, &gd)?;
            let mut g2 = g;
            let mut v2 = gd;
            for k in 0..n {
                g2[k] += 0.5 * h * gd[k];
                v2[k] += 0.5 * h * k1[k];
            }
            let k2 = self.accel(&g2, &v2)?;
            let mut g3 = g;
            let mut v3 = gd;
            for k in 0..n {
                g3[k] += 0.5 * h * v2[k];
                v3[k] += 0.5 * h * k2[k];
            }
            let k3 = self.accel(&g3, &v3)?;
            let mut g4 = g;
            let mut v4 = gd;
            for k in 0..n {
                g4[k] += h * v3[k];
                v4[k] += h * k3[k];
            }
            let k4 = self.accel(&g4, &v4)?;
            for k in 0..n {
                self.g[k] += h / 6.0 * (gd[k] + 2.0 * v2[k] + 2.0 * v3[k] + v4[k]);
                self.gd[k] += h / 6.0 * (k1[k] + 2.0 * k2[k] + 2.0 * k3[k] + k4[k]);
            }
        }
        self.time += self.dt();
        self.seq += 1;
        Ok(())
    }

    /// The encoder sample at the current time (joint positions and velocities) and the torque
    /// held over the tick that just ended.
    pub fn sample(&mut self) -> Result<StateSample, SimError> {
        let mut q = [0.0; MAX_JOINTS];
        let mut qd = [0.0; MAX_JOINTS];
        let j = self.model.joints();
        let t = self.time;
        self.model
            .joints_from_gen(&self.g, &self.gd, &mut q, &mut qd)
            .map_err(|e| SimError::Fault {
                t,
                what: e.to_string(),
            })?;
        let m = self.model.m();
        let mut s = StateSample::new(
            self.seq,
            self.trial,
            self.time,
            &q[..j],
            &qd[..j],
            &self.tau[..m],
        )
        .map_err(|e| SimError::Message(e.to_string()))?;
        if self.saturated {
            s.flags |= FLAG_SATURATED;
        }
        Ok(s)
    }

    /// Ground truth: pose, its rate, closest path point and distance from the path.
    pub fn diagnostics(&mut self) -> Result<Diagnostics, SimError> {
        let mut q = [0.0; MAX_JOINTS];
        let mut qd = [0.0; MAX_JOINTS];
        let t = self.time;
        self.model
            .joints_from_gen(&self.g, &self.gd, &mut q, &mut qd)
            .map_err(|e| SimError::Fault {
                t,
                what: e.to_string(),
            })?;
        let mut x = [0.0; MAX_DOF];
        let mut xd = [0.0; MAX_DOF];
        self.model.path_coords_from_joints(&q, &qd, &mut x, &mut xd);
        let d = self.model.path_dim();
        let (s, _, dev) = self.projector.project(&x[..d], &xd[..d], self.path_s);
        self.path_s = s;
        self.deviation = dev;
        let mut diag = Diagnostics::new(self.seq, self.trial, self.time, &x[..d], &xd[..d])
            .map_err(|e| SimError::Message(e.to_string()))?;
        diag.path_s = s;
        diag.path_deviation = dev;
        diag.energy = self.model.energy(&self.g, &self.gd).unwrap_or(f64::NAN);
        Ok(diag)
    }

    /// Generalized state `(g, gd)`.
    pub fn state(&self) -> (&[f64], &[f64]) {
        let n = self.model.n();
        (&self.g[..n], &self.gd[..n])
    }

    /// Plant time, s.
    pub fn time(&self) -> f64 {
        self.time
    }
}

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
}

/// The controller's per-trial state machine.
#[derive(Debug)]
pub struct TrialController {
    cons: Constraints,
    qp: Option<TorqueQp>,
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
    contacts: Vec<f64>,
    contacts_cap: usize,
    max_dev: f64,
    peak_ratio: f64,
    sdot_at_switch: f64,
    switch_seen: bool,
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
}

/// Default phase-plane feedback gain: an error in `sdot^2` decays over 1/40 of `s`.
pub const PLAN_FEEDBACK: f64 = 40.0;

/// Steps of the nominal phase-plane plan over `[s0, sf + L/2]`.
pub const NOMINAL_STEPS: usize = 6000;

/// The nominal phase-plane curve of a sequence on the controller's model: `x(s) = sdot^2` on a
/// uniform grid, from rest at `s0` until it stops, with each phase's `sddot` bound at the
/// nominal state and the switches placed exactly (steps are split at switch points).
#[derive(Debug, Clone)]
struct Nominal {
    s0: f64,
    h: f64,
    /// `x` at the grid points (valid up to `len`).
    x: Vec<f64>,
    /// Number of valid grid points.
    len: usize,
    /// `s` where the plan stops (`x = 0`).
    s_stop: f64,
}

impl Nominal {
    fn new(path: &Path) -> Self {
        let span = 1.5 * (path.sf() - path.s0());
        Self {
            s0: path.s0(),
            h: span / NOMINAL_STEPS as f64,
            x: vec![0.0; NOMINAL_STEPS + 1],
            len: 0,
            s_stop: path.s0(),
        }
    }

    /// `(x, u)` of the plan at `s`: `x` linear between grid points, `u = dx/ds / 2`.
    fn at(&self, s: f64) -> Option<(f64, f64)> {
        if self.len < 2 || s >= self.s_stop {
            return None;
        }
        let f = ((s - self.s0) / self.h).max(0.0);
        let k = (f.floor() as usize).min(self.len - 2);
        let t = (f - k as f64).clamp(0.0, 1.0);
        let (x0, x1) = (self.x[k], self.x[k + 1]);
        Some((x0 + t * (x1 - x0), (x1 - x0) / (2.0 * self.h)))
    }

    /// Take a ready profile `x(s)` (linear between its points; zero beyond its end).
    fn take_profile(&mut self, ps: &[f64], px: &[f64]) {
        let n = ps.len().min(px.len());
        if n < 2 {
            self.len = 0;
            return;
        }
        let end = ps[n - 1];
        self.s_stop = end;
        let mut j = 0;
        let mut len = 0;
        for k in 0..=NOMINAL_STEPS {
            let s = self.s0 + k as f64 * self.h;
            if s > end {
                self.x[k] = 0.0;
                len = k + 1;
                break;
            }
            while j + 2 < n && ps[j + 1] < s {
                j += 1;
            }
            let t = ((s - ps[j]) / (ps[j + 1] - ps[j])).clamp(0.0, 1.0);
            self.x[k] = (px[j] + t * (px[j + 1] - px[j])).max(0.0);
            len = k + 1;
        }
        self.len = len;
    }

    /// Integrate the plan of `seq` (exact constant-`u` steps, split at switch points).
    fn plan(
        &mut self,
        cons: &mut Constraints,
        rows: &mut Rows,
        seq: &Sequence,
    ) -> Result<(), SimError> {
        self.len = 1;
        self.x[0] = 0.0;
        self.s_stop = self.s0 + self.h * NOMINAL_STEPS as f64;
        let mut phase = 0;
        for k in 0..NOMINAL_STEPS {
            let (mut s, s_end) = (
                self.s0 + k as f64 * self.h,
                self.s0 + (k + 1) as f64 * self.h,
            );
            let mut x = self.x[k];
            // Up to a few switches inside one step.
            loop {
                phase = seq.phase_index(s, phase);
                let (ph, end) = seq.phase(phase);
                let stop = if phase + 1 < seq.len() {
                    end.min(s_end)
                } else {
                    s_end
                };
                cons.rows(s, rows)?;
                let b = rows.accel_bounds(x.max(0.0));
                let u = phase_target(ph, b.lo, b.hi);
                let xn = x + 2.0 * (stop - s) * u;
                if xn <= 0.0 && !(k == 0 && x == 0.0 && u > 0.0) {
                    // Stops inside this piece: x reaches 0 at s + x / (-2u).
                    self.s_stop = if u < 0.0 { s + x / (-2.0 * u) } else { s };
                    self.x[k + 1] = 0.0;
                    self.len = k + 2;
                    return Ok(());
                }
                x = xn;
                s = stop;
                if stop >= s_end {
                    break;
                }
            }
            self.x[k + 1] = x;
            self.len = k + 2;
        }
        Ok(())
    }
}

/// Default bandwidth of the path-tracking feedback, Hz.
pub const TRACKING_HZ: f64 = 15.0;

/// Largest number of contact regions recorded per trial (preallocated).
pub const MAX_CONTACTS: usize = 16;

impl TrialController {
    /// A controller for `model` (the controller's own) along `path`.
    pub fn new(model: Model, path: Path) -> Result<Self, SimError> {
        let cons = Constraints::new(model, path.clone())?;
        let qp = if cons.is_square() {
            None
        } else {
            let (lo, hi) = cons.box_limits();
            Some(TorqueQp::new(lo, hi)?)
        };
        let margin = 0.5 * (path.sf() - path.s0());
        let s0 = path.s0();
        let seq = Sequence::single(s0, s0).map_err(|e| SimError::Message(e.to_string()))?;
        Ok(Self {
            cons,
            qp,
            projector: PathProjector::new(path.clone(), margin),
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
            contacts: Vec::with_capacity(MAX_CONTACTS),
            contacts_cap: MAX_CONTACTS,
            max_dev: 0.0,
            peak_ratio: 0.0,
            sdot_at_switch: 0.0,
            switch_seen: false,
            end: None,
            gains: tracking_gains(TRACKING_HZ),
            dt: 1e-3,
            last_tau: [0.0; MAX_ACTUATORS],
            solver_failures: 0,
            nominal: Nominal::new(&path),
            lambda: PLAN_FEEDBACK,
        })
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
        self.seq = seq;
        self.trial = trial;
        self.phase = 0;
        self.s = self.cons.path().s0();
        self.sdot = 0.0;
        self.t = 0.0;
        self.ticks = 0;
        self.in_contact = false;
        self.contacts.clear();
        self.max_dev = 0.0;
        self.peak_ratio = 0.0;
        self.sdot_at_switch = 0.0;
        self.switch_seen = false;
        self.end = None;
        self.last_tau = [0.0; MAX_ACTUATORS];
        self.solver_failures = 0;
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

    /// Start trial `trial` with a [`Plan`]: a sequence (integrated on the model) or a ready
    /// profile (used as the nominal curve directly).
    pub fn begin_plan(&mut self, trial: u32, plan: &Plan) {
        match plan {
            Plan::Sequence(seq) => self.begin(trial, *seq),
            Plan::Profile { s, x, sequence } => {
                self.begin(trial, *sequence);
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

    /// Answer one state sample with a torque command. No allocation.
    pub fn step(&mut self, sample: &StateSample) -> Result<(TorqueCommand, TickInfo), SimError> {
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
        let (s, sdot, _) = self.projector.project(&x[..d], &xd[..d], self.s);
        let (s_prev, sdot_prev, t_prev) = (self.s, self.sdot, self.t);
        self.s = s;
        self.sdot = sdot;
        self.t = sample.plant_time;
        self.ticks += 1;
        // End: sdot <= 0 after the start, interpolated inside the tick.
        let mut done = false;
        if self.ticks > 1 && sdot <= 0.0 && self.end.is_none() {
            let f = if sdot_prev > sdot {
                sdot_prev / (sdot_prev - sdot)
            } else {
                1.0
            };
            self.end = Some((t_prev + f * (self.t - t_prev), s_prev + f * (s - s_prev)));
            done = true;
        }
        let new_phase = self.seq.phase_index(s, self.phase);
        if !self.switch_seen && new_phase > 0 {
            self.switch_seen = true;
            self.sdot_at_switch = sdot_prev.max(0.0);
        }
        self.phase = new_phase;
        let (phase, _) = self.seq.phase(self.phase);
        self.cons.rows(s, &mut self.rows)?;
        let x2 = sdot.max(0.0) * sdot.max(0.0);
        let b = self.rows.accel_bounds(x2);
        let contact = !b.feasible();
        if contact && !self.in_contact && self.contacts.len() < self.contacts_cap {
            self.contacts.push(s);
        }
        self.in_contact = contact;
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
        let mut w = self.cons.required_force(u, x2);
        let (kp, kd) = self.gains;
        let direct = !matches!(
            self.cons.model(),
            Model::Serial {
                space: crate::serial::PathSpace::Task,
                ..
            }
        );
        if kp > 0.0 && direct {
            let p = self.projector.last_point();
            let mut corr = [0.0; MAX_DOF];
            for k in 0..d {
                corr[k] = -kp * (x[k] - p.x[k]) - kd * (xd[k] - p.dx[k] * sdot);
            }
            let mut f = [0.0; MAX_DOF];
            let zero = [0.0; MAX_DOF];
            self.cons
                .model()
                .inverse_dynamics(&x, &zero, &corr, 0.0, s, &mut f)
                .map_err(|e| SimError::Constraints(e.into()))?;
            for k in 0..d {
                w[k] += f[k];
            }
        }
        let m = self.cons.model().m();
        let mut tau = [0.0; MAX_ACTUATORS];
        match self.qp.as_mut() {
            None => {
                let mut t = [0.0; MAX_DOF];
                self.cons.square_torque(&w, s, &mut t)?;
                let (lo, hi) = self.cons.box_limits();
                for i in 0..m {
                    tau[i] = t[i].clamp(lo[i], hi[i]);
                }
            }
            Some(qp) => match qp.solve(self.cons.coeffs(), &w, s) {
                Ok(sol) => tau[..m].copy_from_slice(&sol.tau[..m]),
                // Far outside the zonotope (deep in a contact) the QP may not converge: hold the
                // last torque (within the box) for this tick and count it, never abort.
                Err(_) => {
                    self.solver_failures += 1;
                    tau[..m].copy_from_slice(&self.last_tau[..m]);
                }
            },
        }
        self.last_tau = tau;
        self.cmd_seq += 1;
        let cmd = TorqueCommand::new(
            self.cmd_seq,
            self.trial,
            sample.seq,
            sample.plant_time,
            &tau[..m],
        )
        .map_err(|e| SimError::Message(e.to_string()))?;
        Ok((
            cmd,
            TickInfo {
                s,
                sdot,
                u,
                phase: self.phase,
                contact,
                done,
            },
        ))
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
            max_path_deviation: self.max_dev,
            peak_torque_ratio: self.peak_ratio,
            sdot_at_switch: self.sdot_at_switch,
            aborted,
            solver_failures: self.solver_failures,
        }
    }
}

fn tracking_gains(hz: f64) -> (f64, f64) {
    let w = std::f64::consts::TAU * hz.max(0.0);
    (w * w, 2.0 * w)
}

/// Run one trial in process: reset the plant at the path start, then tick until the controller
/// reports the stop or `max_ticks` pass. Returns the outcome.
pub fn run_trial(
    plant: &mut PlantSim,
    ctrl: &mut TrialController,
    path: &Path,
    trial: u32,
    plan: &Plan,
    max_ticks: u64,
    mut on_tick: impl FnMut(&StateSample, &TickInfo),
) -> Result<TrialOutcome, SimError> {
    plant.reset_on_path(path, path.s0(), trial)?;
    ctrl.begin_plan(trial, plan);
    for _ in 0..max_ticks {
        let sample = plant.sample()?;
        let diag = plant.diagnostics()?;
        ctrl.observe_deviation(diag.path_deviation);
        let (cmd, info) = ctrl.step(&sample)?;
        on_tick(&sample, &info);
        if info.done {
            break;
        }
        plant.apply(&cmd)?;
        plant.tick()?;
    }
    Ok(ctrl.outcome())
}
