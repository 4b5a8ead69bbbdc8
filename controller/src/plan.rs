//! `launch plan`: the reference optimum of a scenario, without starting a plant.

use anyhow::{Context, Result};
use common::config::Config;
use common::constraints::Constraints;
use common::reference::{GridRows, Profile, Reachability};
use serde_json::json;

/// Solve the reference optimum of `scenario` on `grid` intervals.
pub fn solve(cfg: &Config, scenario: &str, grid: usize) -> Result<Profile> {
    let model = cfg.model(scenario, false)?;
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
pub fn to_json(scenario: &str, grid: usize, p: &Profile) -> serde_json::Value {
    json!({
        "scenario": scenario,
        "optimal_time_s": p.time,
        "grid": grid,
        "switch_points": p.switch_points,
        "mvc_contacts": p.mvc_contacts,
        "mvc": p.s.iter().zip(&p.mvc).map(|(s, v)| [*s, *v]).collect::<Vec<_>>(),
        "profile": p.s.iter().zip(&p.sdot).map(|(s, v)| [*s, *v]).collect::<Vec<_>>(),
        "sddot": p.sddot,
    })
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
