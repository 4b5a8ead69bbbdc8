//! `launch plan`: the reference optimum of a scenario, without starting a plant.
//!
//! The optimum is [`common::reference::solve_exact`]'s: one reachability solve, or, with
//! viscous joint friction, the solves that make its rows exact along the optimum; the model
//! comes back with the speed reference of the last solve ([`solve_model`]), so that the
//! learners and the trial controller see the rows the optimum was solved on. `launch plan
//! --json --detail` adds what an independent check needs ([`PlanDetail`]).

use anyhow::{Context, Result};
use common::config::Config;
use common::constraints::Constraints;
use common::model::{MAX_DOF, Model};
use common::path::Path;
use common::reference::{Profile, solve_exact};
use serde::{Deserialize, Serialize};

/// Solve the reference optimum of `scenario` on `grid` intervals (the controller's model).
pub fn solve(cfg: &Config, scenario: &str, grid: usize) -> Result<Profile> {
    solve_for(cfg, scenario, grid, false)
}

/// Whether the plant of `scenario` differs from the controller's model (its own model
/// `plant_robot`, a mismatch, or noise, delay or ripple).
pub fn plant_differs(cfg: &Config, scenario: &str) -> Result<bool> {
    let sc = cfg.scenario(scenario)?;
    Ok(sc.plant_robot.is_some()
        || sc.plant_mismatch != common::config::Mismatch::default()
        || sc.plant_noise.any())
}

/// Where the plant of `scenario` differs from the controller's model: the plant's own
/// optimum, s (the reference optimum of the plant's model, `plant_robot` or `robot` with the
/// mismatch applied, plus the command delay, during which the robot is held at rest; noise
/// and ripple have no optimum of their own). Any plant whose model the scenario states has
/// one: this project's simulated plant, or a user's (`launch --plant external`).
pub fn plant_optimal_time(cfg: &Config, scenario: &str, grid: usize) -> Result<Option<f64>> {
    if !plant_differs(cfg, scenario)? {
        return Ok(None);
    }
    let delay = cfg
        .scenario(scenario)?
        .plant_noise
        .delay_s(cfg.loop_.rate_hz);
    Ok(Some(solve_for(cfg, scenario, grid, true)?.time + delay))
}

/// The reference optimum of `scenario` for the controller's model (`plant = false`) or the
/// plant's own (`true`: `plant_robot` when given, the mismatch applied; noise and ripple
/// have no optimum of their own).
pub fn solve_for(cfg: &Config, scenario: &str, grid: usize, plant: bool) -> Result<Profile> {
    let model = cfg.model(scenario, plant)?;
    let path = cfg.path(scenario)?;
    Ok(solve_model(model, &path, grid, scenario)?.profile)
}

/// A reference optimum and what it was solved with.
#[derive(Debug, Clone)]
pub struct Solved {
    /// The optimum.
    pub profile: Profile,
    /// The model with the speed reference its viscous friction's rows were exact at (the
    /// model unchanged without viscous friction).
    pub model: Model,
    /// The time of each solve, s (more than one with viscous friction).
    pub solve_times: Vec<f64>,
}

/// The reference optimum of `model` along `path` on `grid` intervals (`scenario` names it in
/// errors).
pub fn solve_model(model: Model, path: &Path, grid: usize, scenario: &str) -> Result<Solved> {
    let mut cons =
        Constraints::new(model, path.clone()).with_context(|| format!("scenario `{scenario}`"))?;
    let solved = solve_exact(&mut cons, grid)
        .with_context(|| format!("reference optimum of scenario `{scenario}`"))?;
    Ok(Solved {
        profile: solved.profile,
        model: cons.model().clone(),
        solve_times: solved.times,
    })
}

/// What `launch plan --json --detail` adds: the joint path and the coefficients of equation
/// (7) at every grid point, the limits and the joint drives, for a check by another
/// implementation (`tests/clients/dynamics_reference.py`). Per grid point, one value per
/// joint (generalized coordinate); the torque of joint `i` is `c_i sddot + d_i sdot^2 + e_i +
/// v_i sdot`, within `band_i` of it at a joint that rests along the path.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct PlanDetail {
    /// `q(s_k)`, rad (m).
    pub q: Vec<Vec<f64>>,
    /// `q'(s_k)`.
    pub dq: Vec<Vec<f64>>,
    /// `q''(s_k)`.
    pub ddq: Vec<Vec<f64>>,
    /// `c(s_k)`.
    pub c: Vec<Vec<f64>>,
    /// `d(s_k)`.
    pub d: Vec<Vec<f64>>,
    /// `e(s_k)`.
    pub e: Vec<Vec<f64>>,
    /// `v(s_k)`: viscous friction per unit `sdot`.
    pub v: Vec<Vec<f64>>,
    /// Static friction band at joints resting along the path.
    pub band: Vec<Vec<f64>>,
    /// Lower torque limits, N m.
    pub tau_min: Vec<f64>,
    /// Upper torque limits, N m.
    pub tau_max: Vec<f64>,
    /// Joint velocity limits (`None`: none).
    pub velocity_limits: Vec<Option<f64>>,
    /// Joint acceleration limits (`None`: none).
    pub acceleration_limits: Vec<Option<f64>>,
    /// Armature per joint, kg m^2.
    pub armature: Vec<f64>,
    /// Coulomb friction per joint, N m.
    pub coulomb: Vec<f64>,
    /// Viscous friction per joint, N m s/rad.
    pub viscous: Vec<f64>,
    /// The time of each solve, s.
    pub solve_times: Vec<f64>,
}

impl PlanDetail {
    /// The detail of `solved` along `path` at the optimum's grid points.
    pub fn new(solved: &Solved, path: &Path) -> Result<Self> {
        let model = &solved.model;
        let n = model.n();
        let mut cons = Constraints::new(model.clone(), path.clone())?;
        let mut out = Self {
            q: Vec::new(),
            dq: Vec::new(),
            ddq: Vec::new(),
            c: Vec::new(),
            d: Vec::new(),
            e: Vec::new(),
            v: Vec::new(),
            band: Vec::new(),
            tau_min: model.tau_min().to_vec(),
            tau_max: model.tau_max().to_vec(),
            velocity_limits: model.velocity_limits()[..n].to_vec(),
            acceleration_limits: model.acceleration_limits()[..n].to_vec(),
            armature: model.drives().armature[..n].to_vec(),
            coulomb: model.drives().coulomb[..n].to_vec(),
            viscous: model.drives().viscous[..n].to_vec(),
            solve_times: solved.solve_times.clone(),
        };
        for &s in &solved.profile.s {
            let gp = model.gen_on_path(&path.at(s), s)?;
            let k = cons.eval_coeffs(s)?;
            let row = |v: &[f64; MAX_DOF]| v[..n].to_vec();
            out.q.push(row(&gp.g));
            out.dq.push(row(&gp.dg));
            out.ddq.push(row(&gp.ddg));
            out.c.push(row(&k.c));
            out.d.push(row(&k.d));
            out.e.push(row(&k.e));
            out.v.push(row(&k.v));
            out.band.push(row(&k.band));
        }
        Ok(out)
    }
}

/// The JSON object printed by `launch plan --json`.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct PlanReport {
    /// Scenario.
    pub scenario: String,
    /// Optimal time, s.
    pub optimal_time_s: f64,
    /// Grid intervals.
    pub grid: usize,
    /// Switch points, path units.
    pub switch_points: Vec<f64>,
    /// Where the optimum touches the MVC, path units.
    pub mvc_contacts: Vec<f64>,
    /// `(s, MVC(s))` on the grid.
    pub mvc: Vec<[f64; 2]>,
    /// `(s, sdot(s))` of the optimum on the grid.
    pub profile: Vec<[f64; 2]>,
    /// `sddot` per grid interval.
    pub sddot: Vec<f64>,
    /// The path in joint space on the same grid (`launch plan --json --joints`).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub joints: Option<JointPath>,
    /// `--detail`: the joint path, the coefficients, the limits and the drives.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub detail: Option<PlanDetail>,
}

/// The joint positions of a path and their derivatives with respect to `s` at the grid's
/// points: what another solver (`tests/clients/mujoco_optimum.py`) needs to compute its own
/// optimum along the same path.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct JointPath {
    /// The grid's `s`.
    pub s: Vec<f64>,
    /// `q(s)`, rad (m for a prismatic joint), one row per point.
    pub q: Vec<Vec<f64>>,
    /// `q'(s)`.
    pub dq: Vec<Vec<f64>>,
    /// `q''(s)`.
    pub ddq: Vec<Vec<f64>>,
}

/// The joint path of `scenario` at the points `s` (the controller's model: for a task-space
/// path, its inverse kinematics). Only for robots whose generalized coordinates are their
/// joints (the serial arms); the dual arm's joints are not a function of `s` alone.
pub fn joint_path(cfg: &Config, scenario: &str, s: &[f64]) -> Result<JointPath> {
    let model = cfg.model(scenario, false)?;
    if !model.gen_are_joints() {
        anyhow::bail!(
            "scenario `{scenario}`: --joints needs a robot whose generalized coordinates are its \
             joints (a serial arm); this robot's are not"
        );
    }
    let path = cfg.path(scenario)?;
    let n = model.n();
    let mut out = JointPath {
        s: s.to_vec(),
        q: Vec::with_capacity(s.len()),
        dq: Vec::with_capacity(s.len()),
        ddq: Vec::with_capacity(s.len()),
    };
    for &si in s {
        let g = model
            .gen_on_path(&path.at(si), si)
            .with_context(|| format!("scenario `{scenario}`: the joints at s = {si}"))?;
        out.q.push(g.g[..n].to_vec());
        out.dq.push(g.dg[..n].to_vec());
        out.ddq.push(g.ddg[..n].to_vec());
    }
    Ok(out)
}

impl PlanReport {
    /// The report of `profile`.
    pub fn new(scenario: &str, grid: usize, p: &Profile) -> Self {
        let pairs = |v: &[f64]| p.s.iter().zip(v).map(|(s, y)| [*s, *y]).collect();
        Self {
            scenario: scenario.to_string(),
            optimal_time_s: p.time,
            grid,
            switch_points: p.switch_points.clone(),
            mvc_contacts: p.mvc_contacts.clone(),
            mvc: pairs(&p.mvc),
            profile: pairs(&p.sdot),
            sddot: p.sddot.clone(),
            joints: None,
            detail: None,
        }
    }
}

/// The human-readable report (`solve_times`: the time of each solve, more than one with
/// viscous friction).
pub fn report(scenario: &str, grid: usize, p: &Profile, solve_times: &[f64]) -> String {
    let fmt = |v: &[f64]| {
        v.iter()
            .map(|s| format!("{s:.4}"))
            .collect::<Vec<_>>()
            .join(", ")
    };
    let mut out = String::new();
    out += &format!("scenario        {scenario}\n");
    out += &format!("grid            {grid} intervals (reachability, rest to rest)\n");
    out += &format!("optimal time    {:.6} s\n", p.time);
    if solve_times.len() > 1 {
        out += &format!(
            "solves          {} (viscous friction's rows made exact along the optimum; first \
             {:.6} s)\n",
            solve_times.len(),
            solve_times[0]
        );
    }
    out += &format!("switch points   [{}]\n", fmt(&p.switch_points));
    out += &format!("MVC contacts    [{}]\n", fmt(&p.mvc_contacts));
    let peak = p.sdot.iter().cloned().fold(0.0, f64::max);
    out += &format!("peak sdot       {peak:.4} 1/s\n");
    out += "MVC(s)         ";
    for q in [0.0, 0.25, 0.5, 0.75, 1.0] {
        let i = ((q * grid as f64).round() as usize).min(grid);
        out += &format!(" s={:.2}: {:.4}", p.s[i], p.mvc[i]);
    }
    out.push('\n');
    out
}
