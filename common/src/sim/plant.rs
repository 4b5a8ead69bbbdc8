//! [`PlantSim`]: the robot's true dynamics (its own [`Model`], possibly mismatched to the
//! controller's) integrated with classical RK4 in `substeps` steps per tick, with zero-order
//! hold of the last command and saturation at the plant's torque limits. It reports what a
//! robot's encoders give ([`StateSample`]) and simulation ground truth ([`Diagnostics`]).

use super::error::SimError;
use super::projector::PathProjector;
use crate::config::{Config, ConfigError};
use crate::messages::{Diagnostics, FLAG_SATURATED, MAX_JOINTS, StateSample, TorqueCommand};
use crate::model::{MAX_DOF, Model, ModelWorkspace};
use crate::path::Path;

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
    let sim = PlantSim::new(
        model,
        path.clone(),
        PlantConfig {
            rate_hz: cfg.loop_.rate_hz,
            substeps: cfg.loop_.substeps,
        },
    );
    Ok((sim, path))
}
