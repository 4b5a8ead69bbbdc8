//! [`StateObserver`]: a model-based Kalman filter of the path coordinates and their rates,
//! engaged only where the encoders are measured to be noisy.
//!
//! Why: on a noisy plant what costs time is not the phase-plane law but the path-tracking
//! feedback ([`super::TrialController::set_tracking`]). At a bang-bang bound every tracking
//! correction, whatever its sign, is paid for with path acceleration (the torque QP trades
//! one for the other), so white encoder noise fed through the tracking gains (`kp` on the
//! position noise, `kd` on the velocity noise) is rectified into a steady loss of acceleration
//! and braking. Measured on the noisy line, seeded learner (lockstep, against the plant's own
//! optimum): +0.63 % with the raw readings, -0.04 % with the tracking feedback off (but the
//! payload then leaves the path by 1 cm); low-passing the tracking error alone recovers part
//! of it (+0.27 %) at the cost of lag. A filter whose prediction is the model's own forward
//! dynamics under the torque that acted does not lag where the law saturates or touches the
//! MVC, where a kinematic alpha-beta filter of the state lags.
//!
//! What it estimates, per path coordinate `k` (which must be the generalized coordinates:
//! the dual arm, joint-space paths; elsewhere it stays off), the state `(p_k, v_k)`:
//! - prediction over a tick: the acceleration `a = M^-1 (B tau - h)` of the controller's
//!   model at the estimate, under the torque that acted over the tick (the command `delay`
//!   ticks old; zero acceleration while the drives still hold the robot at rest), with a
//!   Heun step (`a` at the start and at the end of the tick, averaged);
//! - update with the measured `(p_k, v_k)` (both measured, independent white noise) by two
//!   scalar time-varying Kalman gains, started at the last rest sample of each trial with the
//!   measurement and its noise as the covariance: the rate from the rate readings alone, the
//!   position from the position readings and the estimated rate. Decoupled on purpose: the
//!   full 2-state gain also corrects the rate by the position innovation, and with a position
//!   noise underestimated from the few samples at rest (or not yet known: one rest sample with
//!   no delay) the rate then follows position differences (0.14 rad/s of noise for 1e-4 rad)
//!   and oscillates (the first noisy trial stalled at s = 0.03). A zero estimate passes that
//!   reading through unfiltered;
//! - process noise: a white unmodelled acceleration of standard deviation
//!   [`ACCEL_UNCERTAINTY`] times the model's own acceleration at the state (ripple, friction,
//!   a payload mismatch scale with the torque), plus [`ACCEL_FLOOR`]. A design assumption
//!   (drives deliver the commanded torque to about 1 %), not the plant's parameter; measured
//!   on the noisy scenarios over noise seeds 1-6 (seeded learner, against the plant's optimum):
//!   0.5-1 % gives the smallest gaps (at 1 %: line +0.07..+0.23 %, circle +0.03..+0.59 %;
//!   unfiltered +0.41..+0.81 % and +0.35..+0.79 %), 5 % somewhat larger ones, 10 % most of the
//!   unfiltered loss back; the trial counts on the circle vary with the seed (the contacts at
//!   its critical point), 6-15 at 1 %. The paper's law on the noisy circle stays erratic with
//!   the seed, filtered or not (unfiltered: two of the six seeds exhaust the 30 trials; at 1 %:
//!   one, seed 4, and seed 5 stops at +2.2 %).
//!
//! Figures (lockstep, noise seed 1, against the plant's own optimum, trials to the stop):
//! seeded line +0.631 % (2) -> +0.105 % (3), seeded circle +0.593 % (8) -> +0.027 % (6), paper's
//! line +0.426 % (7) -> -0.133 % (7), paper's circle +0.726 % (23) -> +0.322 % (20).
//!
//! The measurement noise is never given: it is estimated from what the controller measures
//! with the robot at rest, the samples before the first command of a trial acts (the first
//! `delay + 1` of each trial), pooled over the trials: the rates' mean square (their true value
//! is zero) and the positions' variance about their mean (every trial starts at the same pose;
//! with one rest sample a trial, the spread across trials). An exact plant reads exactly zero
//! there, the observer stays off, and the controller's output is bit-identical to the raw
//! readings' (the golden runs do not move).

use crate::model::{MAX_DOF, Model, ModelWorkspace};

/// The unmodelled acceleration the filter allows for, as a fraction of the model's
/// acceleration at the state (per coordinate).
pub const ACCEL_UNCERTAINTY: f64 = 0.01;

/// The unmodelled acceleration the filter allows for at the least, per coordinate (units of
/// the coordinate / s^2).
pub const ACCEL_FLOOR: f64 = 0.5;

/// Running noise statistics of one coordinate from the samples at rest.
#[derive(Debug, Clone, Copy, Default)]
struct RestStats {
    /// Rate samples and their sum of squares.
    nv: u64,
    v2: f64,
    /// Position samples, their mean and sum of squared deviations (Welford).
    np: u64,
    mean: f64,
    m2: f64,
}

impl RestStats {
    fn add(&mut self, p: f64, v: f64) {
        self.nv += 1;
        self.v2 += v * v;
        self.np += 1;
        let d = p - self.mean;
        self.mean += d / self.np as f64;
        self.m2 += d * (p - self.mean);
    }

    /// Variance of the rate readings (0 before any sample).
    fn var_v(&self) -> f64 {
        if self.nv == 0 {
            0.0
        } else {
            self.v2 / self.nv as f64
        }
    }

    /// Variance of the position readings (0 before two samples).
    fn var_p(&self) -> f64 {
        if self.np < 2 {
            0.0
        } else {
            self.m2 / (self.np - 1) as f64
        }
    }
}

/// Model-based Kalman filter of the path coordinates (module docs).
#[derive(Debug)]
pub struct StateObserver {
    n: usize,
    stats: [RestStats; MAX_DOF],
    /// The filter runs this trial (noise was seen at its start).
    on: bool,
    started: bool,
    p: [f64; MAX_DOF],
    v: [f64; MAX_DOF],
    /// Error variances of each coordinate's estimate: `(position, rate)`.
    cov: [[f64; 2]; MAX_DOF],
    rp: [f64; MAX_DOF],
    rv: [f64; MAX_DOF],
    ws: ModelWorkspace,
}

impl StateObserver {
    /// An observer of the `n` path coordinates of `model` (off until noise is seen).
    pub fn new(model: &Model) -> Self {
        Self {
            n: model.n().min(MAX_DOF),
            stats: [RestStats::default(); MAX_DOF],
            on: false,
            started: false,
            p: [0.0; MAX_DOF],
            v: [0.0; MAX_DOF],
            cov: [[0.0; 2]; MAX_DOF],
            rp: [0.0; MAX_DOF],
            rv: [0.0; MAX_DOF],
            ws: model.workspace(),
        }
    }

    /// Start a trial: the next [`StateObserver::filter`] starts from its measurement.
    pub fn begin(&mut self) {
        self.started = false;
        self.on = false;
    }

    /// A sample taken with the robot at rest (before the first command acts): feeds the
    /// noise estimate. Non-finite readings are ignored.
    pub fn observe_rest(&mut self, p: &[f64], v: &[f64]) {
        if p.len() < self.n || v.len() < self.n {
            return;
        }
        if p[..self.n]
            .iter()
            .chain(&v[..self.n])
            .all(|x| x.is_finite())
        {
            for k in 0..self.n {
                self.stats[k].add(p[k], v[k]);
            }
        }
    }

    /// The estimated measurement noise of coordinate `k`: `(position, rate)` standard
    /// deviations.
    pub fn noise(&self, k: usize) -> (f64, f64) {
        match self.stats.get(k) {
            Some(s) => (s.var_p().sqrt(), s.var_v().sqrt()),
            None => (0.0, 0.0),
        }
    }

    /// Noise has been measured at rest (the filter engages).
    pub fn noisy(&self) -> bool {
        (0..self.n).any(|k| {
            let (a, b) = self.noise(k);
            a > 0.0 || b > 0.0
        })
    }

    /// Whether the filter runs in this trial.
    pub fn active(&self) -> bool {
        self.on
    }

    /// Filter the measured `(p, v)` in place. `tau`: the torque that acted over the tick since
    /// the previous sample (`None`: the drives held the robot at rest); `dt` the tick. Where
    /// no noise was measured the readings are left as they are.
    pub fn filter(
        &mut self,
        model: &Model,
        p: &mut [f64],
        v: &mut [f64],
        tau: Option<&[f64]>,
        dt: f64,
    ) {
        let n = self.n;
        if p.len() < n || v.len() < n || !dt.is_finite() || dt <= 0.0 {
            return;
        }
        if !self.started {
            self.start(p, v);
            return;
        }
        if !self.on {
            return;
        }
        let (a1, a2) = self.predicted_accels(model, tau, dt);
        self.update(p, v, &a1, &a2, dt);
    }

    /// Starts the trial's filter at the measured `(p, v)` with their noise as the covariance,
    /// if noise was measured at rest (otherwise it stays off for the trial).
    fn start(&mut self, p: &[f64], v: &[f64]) {
        let n = self.n;
        self.started = true;
        self.on = self.noisy();
        if !self.on {
            return;
        }
        for k in 0..n {
            let (sp, sv) = self.noise(k);
            self.rp[k] = sp * sp;
            self.rv[k] = sv * sv;
            self.p[k] = p[k];
            self.v[k] = v[k];
            self.cov[k] = [self.rp[k], self.rv[k]];
        }
    }

    /// The model's accelerations at the start and at the end of the tick under `tau` (Heun's
    /// step from the estimate); zero without a torque or out of the model's reach.
    fn predicted_accels(
        &mut self,
        model: &Model,
        tau: Option<&[f64]>,
        dt: f64,
    ) -> ([f64; MAX_DOF], [f64; MAX_DOF]) {
        let n = self.n;
        // Prediction: Heun's step under the acting torque.
        let mut a1 = [0.0; MAX_DOF];
        let mut a2 = [0.0; MAX_DOF];
        if let Some(tau) = tau {
            let ok = model
                .forward_dynamics(&self.p[..n], &self.v[..n], tau, &mut self.ws, &mut a1[..n])
                .is_ok();
            let mut pe = [0.0; MAX_DOF];
            let mut ve = [0.0; MAX_DOF];
            for k in 0..n {
                pe[k] = self.p[k] + self.v[k] * dt + 0.5 * a1[k] * dt * dt;
                ve[k] = self.v[k] + a1[k] * dt;
            }
            let ok = ok
                && model
                    .forward_dynamics(&pe[..n], &ve[..n], tau, &mut self.ws, &mut a2[..n])
                    .is_ok();
            let finite = a1[..n].iter().chain(&a2[..n]).all(|x| x.is_finite());
            if !(ok && finite) {
                // Out of the model's reach: no prediction of the acceleration.
                a1 = [0.0; MAX_DOF];
                a2 = [0.0; MAX_DOF];
            }
        }
        (a1, a2)
    }

    /// The Kalman update of each coordinate: the prediction under the accelerations `a1`,
    /// `a2` corrected by the measured `(p, v)`, written to the estimate and back into `p`, `v`.
    fn update(
        &mut self,
        p: &mut [f64],
        v: &mut [f64],
        a1: &[f64; MAX_DOF],
        a2: &[f64; MAX_DOF],
        dt: f64,
    ) {
        let n = self.n;
        for k in 0..n {
            let (a1, a2) = (a1[k], a2[k]);
            // Exact for an acceleration linear over the tick from a1 to a2.
            let pp = self.p[k] + self.v[k] * dt + (2.0 * a1 + a2) / 6.0 * dt * dt;
            let vp = self.v[k] + 0.5 * (a1 + a2) * dt;
            let sa = ACCEL_UNCERTAINTY * 0.5 * (a1 + a2).abs() + ACCEL_FLOOR;
            let q = sa * sa;
            let [c_p, c_v] = self.cov[k];
            // The rate from the rate readings alone; the position from the position readings
            // and the estimated rate (decoupled: a position noise misread from few samples
            // never feeds the rate).
            let m_v = c_v + dt * dt * q;
            let k_v = if self.rv[k] > 0.0 {
                m_v / (m_v + self.rv[k])
            } else {
                1.0
            };
            let ev = vp + k_v * (v[k] - vp);
            let n_v = (1.0 - k_v) * m_v;
            let m_p = c_p + dt * dt * c_v + 0.25 * dt * dt * dt * dt * q;
            let k_p = if self.rp[k] > 0.0 {
                m_p / (m_p + self.rp[k])
            } else {
                1.0
            };
            let ep = pp + k_p * (p[k] - pp);
            let n_p = (1.0 - k_p) * m_p;
            let (ep, ev, n_p, n_v) = if ep.is_finite() && ev.is_finite() {
                (ep, ev, n_p, n_v)
            } else {
                (p[k], v[k], self.rp[k], self.rv[k])
            };
            self.cov[k] = [n_p, n_v];
            self.p[k] = ep;
            self.v[k] = ev;
            p[k] = ep;
            v[k] = ev;
        }
    }
}
