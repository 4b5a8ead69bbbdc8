//! [`PlantSim`]: the robot's true dynamics (its own [`Model`], possibly mismatched to the
//! controller's) integrated with classical RK4 in `substeps` steps per tick, with zero-order
//! hold of the last command and saturation at the plant's torque limits. It reports what a
//! robot's encoders give ([`StateSample`]) and simulation ground truth ([`Diagnostics`]).
//!
//! The number of substeps (`loop.substeps`, default 2) is chosen by convergence
//! (`common/tests/plant_substeps.rs`): the torque is held over a tick, so within a tick the
//! dynamics are smooth and RK4 converges at fourth order (the outcomes' change halves the
//! step, 1/16 the difference, as measured). With one RK4 step per 1 ms tick the four golden
//! learning runs (paper line and circle, both learners) stay within 1.9e-7 s of a 4x finer
//! integration in every trial's time (2.5e-10 s on the line; the circle's contacts with the
//! MVC amplify it); 10 substeps, the earlier habit, cost 10x as much for no visible change.
//! The noisy circle (encoder noise and ripple feeding back through 26 trials) moves by 4.4e-6 s
//! at 1 substep and 1.0e-8 s at 2, so the default is 2: the bound holds for every scenario of
//! launch.toml (the test runs them all, both learners).
//!
//! Joint drives ([`crate::model::Drives`]): the armature is in the mass matrix and the viscous
//! friction in the forward dynamics (smooth, integrated by RK4 as the rest). Coulomb friction
//! is simulated as exact stick-slip (a switch model, per RK4 sub-step), not smoothed: a
//! smooth `fc tanh(qd / eps)` creeps at rest under any load and, with an `eps` small enough
//! to hold, is too stiff for RK4 at the plant's step, where a robot engineer expects a loaded
//! joint at rest to stay put and not chatter. At the start of each sub-step a joint at rest
//! (`qd_i = 0` exactly) is stuck: its acceleration is zero and its friction is whatever holds
//! it, which the forward dynamics with the stuck joints held gives
//! ([`Model::forward_dynamics_stick`]); where that exceeds `fc_i` the joint breaks away
//! (the largest excess first, the rest solved again), slipping towards the net torque. A
//! moving joint slips with `fc_i` against its direction at the sub-step's start, held over
//! the sub-step (so the RK4 stages see a smooth right-hand side); a joint whose velocity
//! reaches or crosses zero within the sub-step ends it at rest (`qd_i = 0`), and the next
//! sub-step decides whether it sticks. A reversal is thus resolved to the sub-step (an error
//! of at most one sub-step's velocity change), and a robot at rest under loads its static
//! friction holds stays exactly at rest.
//!
//! The model's workspace keeps the last pose's arm states ([`crate::model::DualArmCache`]):
//! the sample, the diagnostics and the energy after a tick, and the next tick's first RK4
//! stage, evaluate the same pose, once.
//!
//! A real plant ([`PlantNoise`], off by default): white Gaussian noise on the sampled joint
//! positions and velocities; a transport delay of whole ticks (the command that arrives for
//! tick `k` acts from tick `k + delay`; before the first command of a trial has come through,
//! the drives hold the robot at rest with its static torque, as they did before the start);
//! a torque ripple of each drive, `ripple * tau_max * sin(ripple_periods * q + phase)`, with
//! the joint angle of the tick's start (not measured: the sample reports the commanded,
//! saturated torque, as a drive reports its current). The noise is drawn from a generator
//! seeded with `(seed, trial)` at every reset, so the plant process and the in-process runner
//! draw the same numbers in the same order: a lockstep run stays bit-identical.

use super::brake::hold_torque;
use super::error::SimError;
use super::integrate::rk4_step;
use super::projector::PathProjector;
use crate::config::{Config, ConfigError, MAX_DELAY_TICKS, PlantNoise};
use crate::messages::{
    Diagnostics, FLAG_SATURATED, MAX_ACTUATORS, MAX_JOINTS, StateSample, TorqueCommand,
};
use crate::model::{FrictionState, MAX_DOF, Model, ModelWorkspace};
use crate::path::Path;

/// Length of the command delay line.
const DELAY_LINE: usize = MAX_DELAY_TICKS as usize + 1;

/// A small deterministic generator (xoshiro256++, seeded by splitmix64) with Gaussian draws
/// (Marsaglia's polar method): the same numbers on every platform and in every process.
#[derive(Debug, Clone)]
pub struct NoiseRng {
    s: [u64; 4],
    spare: Option<f64>,
}

impl NoiseRng {
    /// A generator for `seed` and `stream` (the trial).
    pub fn new(seed: u64, stream: u64) -> Self {
        let mut x = seed ^ stream.wrapping_mul(0xA076_1D64_78BD_642F);
        let mut next = || {
            x = x.wrapping_add(0x9E37_79B9_7F4A_7C15);
            let mut z = x;
            z = (z ^ (z >> 30)).wrapping_mul(0xBF58_476D_1CE4_E5B9);
            z = (z ^ (z >> 27)).wrapping_mul(0x94D0_49BB_1331_11EB);
            z ^ (z >> 31)
        };
        Self {
            s: [next(), next(), next(), next()],
            spare: None,
        }
    }

    /// Next 64 random bits.
    pub fn next_u64(&mut self) -> u64 {
        let s = &mut self.s;
        let out = s[0].wrapping_add(s[3]).rotate_left(23).wrapping_add(s[0]);
        let t = s[1] << 17;
        s[2] ^= s[0];
        s[3] ^= s[1];
        s[1] ^= s[2];
        s[0] ^= s[3];
        s[2] ^= t;
        s[3] = s[3].rotate_left(45);
        out
    }

    /// Uniform in `[0, 1)`.
    pub fn uniform(&mut self) -> f64 {
        (self.next_u64() >> 11) as f64 * (1.0 / (1u64 << 53) as f64)
    }

    /// Standard normal.
    pub fn normal(&mut self) -> f64 {
        if let Some(v) = self.spare.take() {
            return v;
        }
        loop {
            let u = 2.0 * self.uniform() - 1.0;
            let v = 2.0 * self.uniform() - 1.0;
            let r = u * u + v * v;
            if r > 0.0 && r < 1.0 {
                let f = (-2.0 * r.ln() / r).sqrt();
                self.spare = Some(v * f);
                return u * f;
            }
        }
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
    noise: PlantNoise,
    rng: NoiseRng,
    /// The torque acting over the current tick (the held one plus the ripple).
    acting: [f64; MAX_DOF],
    /// Saturated commands waiting for their tick (ring buffer), newest at `head`.
    line: [[f64; MAX_DOF]; DELAY_LINE],
    head: usize,
    /// The latest command (what the delay line is fed each tick).
    commanded: [f64; MAX_DOF],
    /// The drives' ripple phase of each actuator, rad.
    ripple_phase: [f64; MAX_DOF],
}

impl PlantSim {
    /// A plant of `model` (its true dynamics and limits) for `path` (used for ground truth only).
    pub fn new(model: Model, path: Path, cfg: PlantConfig) -> Self {
        let ws = model.workspace();
        let margin = 0.5 * (path.sf() - path.s0());
        let s0 = path.s0();
        let projector = PathProjector::new(path, margin).with_wrapped(model.wrapped_path_coords());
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
            noise: PlantNoise::default(),
            rng: NoiseRng::new(0, 0),
            acting: [0.0; MAX_DOF],
            line: [[0.0; MAX_DOF]; DELAY_LINE],
            head: 0,
            commanded: [0.0; MAX_DOF],
            ripple_phase: [0.0; MAX_DOF],
        }
    }

    /// Makes it a real plant: measurement noise, command delay, torque ripple (see the module
    /// docs). Takes effect at the next reset.
    pub fn set_noise(&mut self, noise: PlantNoise) {
        let mut n = noise;
        n.delay_ticks = n.delay_ticks.min(MAX_DELAY_TICKS);
        // The ripple's phases are fixed per drive (from the seed), the same for every trial.
        let mut rng = NoiseRng::new(n.seed, u64::MAX);
        for p in &mut self.ripple_phase {
            *p = std::f64::consts::TAU * rng.uniform();
        }
        self.noise = n;
    }

    /// The plant's noise settings.
    pub fn noise(&self) -> &PlantNoise {
        &self.noise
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
        self.rng = NoiseRng::new(self.noise.seed, u64::from(trial));
        // With a delay, the drives hold the robot at rest until the first command acts.
        let hold = if self.noise.delay_ticks > 0 {
            self.static_torque()
        } else {
            [0.0; MAX_DOF]
        };
        self.tau = hold;
        self.commanded = hold;
        self.line = [hold; DELAY_LINE];
        self.head = 0;
        Ok(())
    }

    /// The torque that holds the robot at rest where it is (the safe stop's at rest; zero
    /// where it cannot be computed).
    fn static_torque(&self) -> [f64; MAX_DOF] {
        let mut tau = [0.0; MAX_ACTUATORS];
        let mut out = [0.0; MAX_DOF];
        if hold_torque(&self.model, &self.g, &mut tau).is_ok() {
            let (lo, hi) = (self.model.tau_min(), self.model.tau_max());
            for j in 0..self.model.m() {
                out[j] = tau[j].clamp(lo[j], hi[j]);
            }
        }
        out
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
            self.commanded[i] = t;
        }
        if self.noise.delay_ticks == 0 {
            self.tau = self.commanded;
        }
        self.saturated = sat;
        Ok(sat)
    }

    /// Hold zero torque? No: a plant holds its last torque. This sets it explicitly (safe stop).
    /// The drive's own safe stop acts at once (no transport delay).
    pub fn set_torque(&mut self, tau: &[f64]) {
        let m = self.model.m();
        let (lo, hi) = (self.model.tau_min(), self.model.tau_max());
        for i in 0..m {
            self.tau[i] = tau[i].clamp(lo[i], hi[i]);
        }
        self.commanded = self.tau;
        self.line = [self.tau; DELAY_LINE];
    }

    fn accel(
        &mut self,
        g: &[f64; MAX_DOF],
        gd: &[f64; MAX_DOF],
    ) -> Result<[f64; MAX_DOF], SimError> {
        let mut a = [0.0; MAX_DOF];
        let tau = self.acting;
        let t = self.time;
        self.model
            .forward_dynamics(g, gd, &tau[..self.model.m()], &mut self.ws, &mut a)
            .map_err(|e| SimError::Fault {
                t,
                what: e.to_string(),
            })?;
        Ok(a)
    }

    /// Forward dynamics with the Coulomb friction of `state` (see the module docs).
    fn accel_stick(
        &mut self,
        g: &[f64; MAX_DOF],
        gd: &[f64; MAX_DOF],
        state: &FrictionState,
    ) -> Result<[f64; MAX_DOF], SimError> {
        let mut a = [0.0; MAX_DOF];
        let mut hold = [0.0; MAX_DOF];
        let tau = self.acting;
        let t = self.time;
        self.model
            .forward_dynamics_stick(
                g,
                gd,
                &tau[..self.model.m()],
                state,
                &mut self.ws,
                &mut a,
                &mut hold,
            )
            .map_err(|e| SimError::Fault {
                t,
                what: e.to_string(),
            })?;
        Ok(a)
    }

    /// How each joint's Coulomb friction acts over the next sub-step from the current state
    /// (module docs): a joint at rest is stuck unless the torque that holds it exceeds its
    /// static friction, then it slips towards the net torque (the largest excess released
    /// first, the others solved again); a moving joint slips against its motion.
    fn friction_state(&mut self) -> Result<FrictionState, SimError> {
        let n = self.model.n();
        let fc = self.model.drives().coulomb;
        let mut state = FrictionState {
            dir: [0.0; MAX_DOF],
            stuck: [false; MAX_DOF],
        };
        for i in 0..n {
            if fc[i] == 0.0 {
                continue;
            }
            if self.gd[i] > 0.0 {
                state.dir[i] = 1.0;
            } else if self.gd[i] < 0.0 {
                state.dir[i] = -1.0;
            } else {
                state.stuck[i] = true;
            }
        }
        let tau = self.acting;
        let t = self.time;
        for _ in 0..n {
            if !state.stuck.iter().any(|&s| s) {
                break;
            }
            let (mut a, mut hold) = ([0.0; MAX_DOF], [0.0; MAX_DOF]);
            self.model
                .forward_dynamics_stick(
                    &self.g,
                    &self.gd,
                    &tau[..self.model.m()],
                    &state,
                    &mut self.ws,
                    &mut a,
                    &mut hold,
                )
                .map_err(|e| SimError::Fault {
                    t,
                    what: e.to_string(),
                })?;
            let mut worst: Option<(usize, f64)> = None;
            for i in 0..n {
                if state.stuck[i] {
                    let ratio = hold[i].abs() / fc[i];
                    if ratio > 1.0 && worst.is_none_or(|(_, r)| ratio > r) {
                        worst = Some((i, ratio));
                    }
                }
            }
            let Some((i, _)) = worst else { break };
            state.stuck[i] = false;
            state.dir[i] = hold[i].signum();
        }
        Ok(state)
    }

    /// One RK4 sub-step of length `h` with Coulomb friction's stick-slip (module docs).
    fn stick_slip_step(&mut self, h: f64) -> Result<(), SimError> {
        let n = self.model.n();
        let state = self.friction_state()?;
        let (mut g, mut gd) = (self.g, self.gd);
        rk4_step(&mut g, &mut gd, n, h, |g, gd| {
            self.accel_stick(g, gd, &state)
        })?;
        let fc = self.model.drives().coulomb;
        for i in 0..n {
            if fc[i] != 0.0 && !state.stuck[i] && gd[i] * state.dir[i] <= 0.0 {
                gd[i] = 0.0;
            }
        }
        (self.g, self.gd) = (g, gd);
        Ok(())
    }

    /// Integrate one tick (RK4, `substeps` steps) under the held torque (the command of
    /// `delay_ticks` ticks ago, plus the ripple).
    pub fn tick(&mut self) -> Result<(), SimError> {
        let n = self.model.n();
        let d = self.noise.delay_ticks as usize;
        if d > 0 {
            self.head = (self.head + 1) % DELAY_LINE;
            self.line[self.head] = self.commanded;
            self.tau = self.line[(self.head + DELAY_LINE - d) % DELAY_LINE];
        }
        self.acting = self.tau;
        if self.noise.ripple > 0.0 {
            let mut q = [0.0; MAX_JOINTS];
            let mut qd = [0.0; MAX_JOINTS];
            if self
                .model
                .joints_from_gen_cached(&self.g, &self.gd, &mut self.ws, &mut q, &mut qd)
                .is_ok()
            {
                let hi = self.model.tau_max();
                let m = self.model.m().min(self.model.joints());
                for i in 0..m {
                    self.acting[i] += self.noise.ripple
                        * hi[i].abs()
                        * (self.noise.ripple_periods * q[i] + self.ripple_phase[i]).sin();
                }
            }
        }
        let h = self.dt() / self.cfg.substeps.max(1) as f64;
        let stick_slip = self.model.drives().has_coulomb();
        for _ in 0..self.cfg.substeps.max(1) {
            if stick_slip {
                self.stick_slip_step(h)?;
                continue;
            }
            let (mut g, mut gd) = (self.g, self.gd);
            rk4_step(&mut g, &mut gd, n, h, |g, gd| self.accel(g, gd))?;
            (self.g, self.gd) = (g, gd);
        }
        self.time += self.dt();
        self.seq += 1;
        Ok(())
    }

    /// The encoder sample at the current time (joint positions and velocities, with the
    /// measurement noise) and the torque held over the tick that just ended.
    pub fn sample(&mut self) -> Result<StateSample, SimError> {
        let mut s = self.sample_exact()?;
        let (qs, qds) = (self.noise.q_std, self.noise.qd_std);
        if qs > 0.0 || qds > 0.0 {
            let j = s.joint_count as usize;
            for k in 0..j {
                s.q[k] += qs * self.rng.normal();
                s.qd[k] += qds * self.rng.normal();
            }
        }
        Ok(s)
    }

    /// The sample without measurement noise (the true joint state).
    pub fn sample_exact(&mut self) -> Result<StateSample, SimError> {
        let mut q = [0.0; MAX_JOINTS];
        let mut qd = [0.0; MAX_JOINTS];
        let j = self.model.joints();
        let t = self.time;
        self.model
            .joints_from_gen_cached(&self.g, &self.gd, &mut self.ws, &mut q, &mut qd)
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
        let (x, xd) = self.project()?;
        let d = self.model.path_dim();
        let mut diag = Diagnostics::new(self.seq, self.trial, self.time, &x[..d], &xd[..d])
            .map_err(|e| SimError::Message(e.to_string()))?;
        diag.path_s = self.path_s;
        diag.path_deviation = self.deviation;
        diag.energy = self
            .model
            .energy_cached(&self.g, &self.gd, &mut self.ws)
            .unwrap_or(f64::NAN);
        Ok(diag)
    }

    /// The distance from the path, as [`PlantSim::diagnostics`] measures it (the same
    /// projection, the same bits, and it moves the projection's guess the same way), without
    /// the rest of the diagnostics (the energy, the message): what the in-process runner
    /// hands the controller each tick.
    pub fn path_deviation(&mut self) -> Result<f64, SimError> {
        self.project()?;
        Ok(self.deviation)
    }

    /// The true pose and its rate in path coordinates from the joints, projected onto the path
    /// (from the last projection's `s`): sets the closest `s` and the distance.
    fn project(&mut self) -> Result<([f64; MAX_DOF], [f64; MAX_DOF]), SimError> {
        let mut q = [0.0; MAX_JOINTS];
        let mut qd = [0.0; MAX_JOINTS];
        let t = self.time;
        self.model
            .joints_from_gen_cached(&self.g, &self.gd, &mut self.ws, &mut q, &mut qd)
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
        Ok((x, xd))
    }

    /// Puts the robot at generalized state `(g, gd)` (first `n` entries each), keeping the
    /// time and the held torque: e.g. to tick from a recorded state again.
    pub fn set_state(&mut self, g: &[f64], gd: &[f64]) {
        let n = self.model.n().min(g.len()).min(gd.len());
        self.g[..n].copy_from_slice(&g[..n]);
        self.gd[..n].copy_from_slice(&gd[..n]);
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

/// The plant's simulation of `scenario` (the plant's model, with the scenario's mismatch;
/// `loop.rate_hz`, `loop.substeps`) and its path. The plant process and the in-process
/// reference runner both build it here, so they simulate the same bits.
pub fn plant_sim(cfg: &Config, scenario: &str) -> Result<(PlantSim, Path), ConfigError> {
    let model = cfg.model(scenario, true)?;
    let path = cfg.path(scenario)?;
    let mut sim = PlantSim::new(
        model,
        path.clone(),
        PlantConfig {
            rate_hz: cfg.loop_.rate_hz,
            substeps: cfg.loop_.substeps,
        },
    );
    sim.set_noise(cfg.scenario(scenario)?.plant_noise.clone());
    Ok((sim, path))
}
