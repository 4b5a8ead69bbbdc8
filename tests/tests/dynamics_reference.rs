//! The planner's dynamics with joint drives against independent implementations: the
//! `arm6` scenario (the UR5e of `assets/urdf/ur5e.urdf` with its 5 kg payload along the
//! scenario's joint-space spline) as shipped, with armature 0.1 kg m^2 on every joint, with
//! Coulomb friction 1 N m besides, and with viscous friction 0.5 N m s/rad (with and without
//! the Coulomb friction). The real `launch plan --json --detail` writes our side (the grid,
//! the joint path at its points, the coefficients of equation (7), the optimum), and
//! `tests/clients/dynamics_reference.py` recomputes it with pinocchio (RNEA, CRBA,
//! `model.armature`, its own URDF parser) and solves the same discrete problem with toppra
//! 0.6.10 (the interpolation scheme, on our grid, with our q, q', q'' at its points):
//!
//! - every case: our coefficients `c, d, e, v` (and the static band) agree with pinocchio's to
//!   [`COEFF_TOL`] relative, and with MuJoCo's (`mj_inverse` with `dof_armature` and
//!   `dof_damping`) where `mujoco` is installed (optional: the script reports whether);
//! - without viscous friction: toppra's optimal time agrees with ours to [`TIME_TOL`] relative;
//! - with viscous friction (which toppra's rows cannot say): our optimum's exact torques (the
//!   friction from `sdot`, pinocchio's RNEA) stay within the URDF's limits to [`FEASIBLE_TOL`]
//!   of them, and reach them (the optimum is at its limits).
//!
//! Needs `pip install pin==4.1.0 toppra==0.6.10` (`.ci/run` installs them and sets
//! `TOL_REQUIRE_PYTHON=1`, so CI fails instead of skipping when they are missing).

use std::path::Path;
use std::time::Duration;
use system_tests::{Proc, TempDir, TestError, launch};

const TIMEOUT: Duration = Duration::from_secs(300);
/// Largest relative difference of the coefficients of equation (7).
const COEFF_TOL: f64 = 1e-9;
/// Largest relative difference of the optimal times.
const TIME_TOL: f64 = 1e-6;
/// Largest violation of a torque limit by the exact torques, relative to the limit.
const FEASIBLE_TOL: f64 = 1e-9;

/// The arm6 scenario's waypoints (launch.toml).
const ARM6_WAYPOINTS: &str = "[[0.0, -0.3, 0.6, -1.4, -1.57, 0.0], [0.18, -0.09, 0.7, -1.33, \
    -1.47, 0.14], [0.39, 0.16, 0.85, -1.26, -1.36, 0.32], [0.56, 0.4, 1.02, -1.19, -1.29, 0.49]]";

/// The cases: scenario name and what its robot table adds to arm6's.
const CASES: [(&str, &str); 5] = [
    ("arm6", ""),
    (
        "arm6-armature",
        ", armature = [0.1, 0.1, 0.1, 0.1, 0.1, 0.1]",
    ),
    (
        "arm6-coulomb",
        ", armature = [0.1, 0.1, 0.1, 0.1, 0.1, 0.1], friction = { coulomb = [1.0, 1.0, 1.0, \
         1.0, 1.0, 1.0] }",
    ),
    (
        "arm6-viscous",
        ", armature = [0.1, 0.1, 0.1, 0.1, 0.1, 0.1], friction = { viscous = [0.5, 0.5, 0.5, \
         0.5, 0.5, 0.5] }",
    ),
    (
        "arm6-friction",
        ", armature = [0.1, 0.1, 0.1, 0.1, 0.1, 0.1], friction = { coulomb = [1.0, 1.0, 1.0, \
         1.0, 1.0, 1.0], viscous = [0.5, 0.5, 0.5, 0.5, 0.5, 0.5] }",
    ),
];

/// Whether `python3` imports every module.
fn python_has(modules: &str) -> bool {
    std::process::Command::new("python3")
        .args(["-c", &format!("import {modules}")])
        .output()
        .is_ok_and(|o| o.status.success())
}

#[test]
fn arm6_with_drives_agrees_with_pinocchio_and_toppra() -> Result<(), TestError> {
    if !python_has("numpy, pinocchio, toppra") {
        if std::env::var_os("TOL_REQUIRE_PYTHON").is_some() {
            return Err("python3 with pinocchio and toppra is required \
                        (pip install pin==4.1.0 toppra==0.6.10)"
                .into());
        }
        eprintln!("SKIPPED: python3 cannot import pinocchio and toppra; pip install pin toppra");
        return Ok(());
    }
    let dir = TempDir::new("dynref")?;
    let mut toml = common::config::DEFAULT_CONFIG.to_string();
    for (name, drives) in CASES.iter().skip(1) {
        toml += &format!(
            "\n[scenarios.{name}]\nrobot = {{ kind = \"urdf\", file = \"assets/urdf/ur5e.urdf\", \
             tip = \"tool0\", payload = {{ mass = 5.0, com = [0.0, 0.0, 0.05] }}{drives} }}\n\
             path = {{ kind = \"spline\", waypoints = {ARM6_WAYPOINTS} }}\n"
        );
    }
    let cfg = dir.join("launch.toml");
    std::fs::write(&cfg, toml)?;
    let cfg = cfg.to_string_lossy().into_owned();
    let mut plans = Vec::new();
    for (name, _) in CASES {
        let out = launch(
            &[
                "plan",
                "--config",
                &cfg,
                "--scenario",
                name,
                "--json",
                "--detail",
            ],
            &dir.0,
            TIMEOUT,
        )?
        .check(&format!("launch plan --scenario {name}"))?;
        let file = dir.join(&format!("{name}.json"));
        std::fs::write(&file, out.stdout)?;
        plans.push(format!("{name}={}", file.display()));
    }
    let client = concat!(env!("CARGO_MANIFEST_DIR"), "/clients/dynamics_reference.py");
    let urdf = concat!(env!("CARGO_MANIFEST_DIR"), "/../assets/urdf/ur5e.urdf");
    let (ct, tt, ft) = (
        COEFF_TOL.to_string(),
        TIME_TOL.to_string(),
        FEASIBLE_TOL.to_string(),
    );
    let mut args = vec![
        client,
        "--urdf",
        urdf,
        "--tip",
        "tool0",
        "--payload-mass",
        "5.0",
        "--payload-com",
        "0",
        "0",
        "0.05",
        "--coeff-tol",
        &ct,
        "--time-tol",
        &tt,
        "--feasible-tol",
        &ft,
    ];
    args.extend(plans.iter().map(String::as_str));
    let run = Proc::start(Path::new("python3"), &args, &dir.0)?.finish(TIMEOUT)?;
    for line in run.stdout.lines().filter(|l| l.starts_with("case ")) {
        println!("{line}");
    }
    let run = run.check("dynamics_reference.py")?;
    let results: Vec<serde_json::Value> = run
        .stdout
        .lines()
        .filter_map(|l| l.strip_prefix("RESULT "))
        .map(serde_json::from_str)
        .collect::<Result<_, _>>()?;
    assert_eq!(results.len(), CASES.len(), "{}", run.stdout);
    let num = |r: &serde_json::Value, k: &str| r[k].as_f64().ok_or(format!("no {k} in {r}"));
    let mut times = Vec::new();
    for (r, (name, drives)) in results.iter().zip(CASES) {
        assert_eq!(r["case"], name);
        assert!(num(r, "coefficients_rel")? <= COEFF_TOL, "{name}: {r}");
        if let Some(mj) = r["mujoco_coefficients_rel"].as_f64() {
            assert!(mj <= COEFF_TOL, "{name}: MuJoCo: {r}");
        }
        if drives.contains("viscous") {
            assert!(
                num(r, "exact_violation_rel")? <= FEASIBLE_TOL,
                "{name}: {r}"
            );
            assert!(
                num(r, "exact_peak_use")? > 1.0 - 1e-6,
                "{name}: off its limits: {r}"
            );
            assert!(num(r, "solves")? >= 3.0, "{name}: {r}");
        } else {
            assert!(num(r, "time_rel")? <= TIME_TOL, "{name}: {r}");
        }
        times.push(num(r, "optimal_time_s")?);
    }
    // The armature's inertia costs time; the rest is the check's.
    assert!(
        times[1] > times[0] * 1.001,
        "armature changed nothing: {times:?}"
    );
    Ok(())
}
