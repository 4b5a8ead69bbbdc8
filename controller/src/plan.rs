//! `launch plan`: the reference optimum of a scenario, without starting a plant.

use anyhow::{Context, Result};
use common::config::Config;
use common::constraints::Constraints;
use common::reference::{GridRows, Profile, Reachability};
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
    let mut cons =
        Constraints::new(model, path).with_context(|| format!("scenario `{scenario}`"))?;
    let rows = GridRows::new(&mut cons, grid)
        .with_context(|| format!("constraint rows of scenario `{scenario}`"))?;
    Reachability::new(rows)
        .solve()
        .with_context(|| format!("reference optimum of scenario `{scenario}`"))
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
        }
    }
}

/// The human-readable report.
pub fn report(scenario: &str, grid: usize, p: &Profile) -> String {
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
