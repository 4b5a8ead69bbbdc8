//! Our controller against a plant written from PROTOCOL.md alone: the MuJoCo plant of
//! `tests/clients/mujoco_plant.py` (Python, iceoryx2's binding) simulates the UR5e of the
//! arm6 scenario with its 5 kg payload, and the real `controller` binary learns on it in
//! lockstep with both learners. Each must end within [`GAP`] of MuJoCo's own optimum along the
//! same path, computed here by `tests/clients/mujoco_optimum.py` (TOPP-RA, toppra 0.6.10, on
//! MuJoCo's inverse dynamics): the learners reach the optimum of the plant they run on, not
//! only of our model.
//!
//! Needs `pip install mujoco toppra==0.6.10 iceoryx2==0.10.0`; without them the tests skip
//! with a message, and fail under `TOL_REQUIRE_PYTHON=1` (`.ci/run` sets it).

use std::path::Path;
use std::time::Duration;
use system_tests::{Proc, TempDir, TestError, bin, read_json, serial, unique};

/// Largest `|learned / MuJoCo's optimum - 1|` accepted (0.1 %).
const GAP: f64 = 1e-3;

/// A learning run or an optimum not done by then is killed.
const TIMEOUT: Duration = Duration::from_secs(240);

/// The arm6 scenario's payload, as the plant's option: 5 kg at 0.05 m along the tool's z.
const PAYLOAD: [&str; 5] = ["--payload", "5.0", "0", "0", "0.05"];

fn client(name: &str) -> String {
    format!("{}/clients/{name}", env!("CARGO_MANIFEST_DIR"))
}

/// Whether python3 has the modules; `Err` when they are missing and required.
fn python_ready() -> Result<bool, TestError> {
    let ok = std::process::Command::new("python3")
        .args(["-c", "import mujoco, toppra, iceoryx2"])
        .output()
        .is_ok_and(|o| o.status.success());
    if !ok {
        if std::env::var_os("TOL_REQUIRE_PYTHON").is_some() {
            return Err(
                "python3 with mujoco, toppra and iceoryx2 is required (pip install \
                        mujoco toppra==0.6.10 iceoryx2==0.10.0)"
                    .into(),
            );
        }
        eprintln!(
            "SKIPPED: python3 -c 'import mujoco, toppra, iceoryx2' fails; pip install mujoco \
             toppra==0.6.10 iceoryx2==0.10.0"
        );
    }
    Ok(ok)
}

/// MuJoCo's own optimal time along arm6's path, s.
fn mujoco_optimum(dir: &Path) -> Result<f64, TestError> {
    let out = dir.join("optimum.json");
    let launch = bin("launch")?;
    let optimum = client("mujoco_optimum.py");
    let mut args = vec![
        optimum.as_str(),
        "--scenario",
        "arm6",
        "--launch",
        launch.to_str().ok_or("launch path")?,
        "--json",
        out.to_str().ok_or("temp path")?,
    ];
    args.extend(PAYLOAD);
    Proc::start(Path::new("python3"), &args, dir)?
        .finish(TIMEOUT)?
        .check("mujoco_optimum.py")?;
    read_json(&out)?["optimal_time_s"]
        .as_f64()
        .ok_or_else(|| "optimum.json has no optimal_time_s".into())
}

/// The controller's report of a lockstep learning run of `learner` on the MuJoCo plant.
fn learn_on_mujoco(dir: &Path, learner: &str) -> Result<serde_json::Value, TestError> {
    let instance = unique("mujoco");
    let plant_script = client("mujoco_plant.py");
    let mut plant_args = vec![
        plant_script.as_str(),
        "--instance",
        &instance,
        "--mode",
        "lockstep",
    ];
    plant_args.extend(PAYLOAD);
    let plant = Proc::start(Path::new("python3"), &plant_args, dir)?;
    let report = dir.join(format!("report-{learner}.json"));
    let state = dir.join(format!("state-{learner}.json"));
    let controller = Proc::start(
        &bin("controller")?,
        &[
            "--scenario",
            "arm6",
            "--mode",
            "lockstep",
            "--instance",
            &instance,
            "--learner",
            learner,
            "--rerun",
            "off",
            "--shutdown-plant",
            "--state",
            state.to_str().ok_or("temp path")?,
            "--report",
            report.to_str().ok_or("temp path")?,
        ],
        dir,
    )?
    .finish(TIMEOUT)?
    .check(&format!("controller ({learner}) on the MuJoCo plant"))?;
    // The controller's shutdown ends the plant, which says so and exits 0.
    let plant = plant
        .finish(Duration::from_secs(30))?
        .check("mujoco_plant.py")?;
    assert!(
        plant.stderr.contains("mujoco_plant: shutdown;") && plant.stderr.contains("late 0,"),
        "{learner}: the plant's end:\n{}",
        plant.stderr
    );
    println!("{learner}:\n{}", controller.stdout);
    read_json(&report)
}

fn check(learner: &str) -> Result<(), TestError> {
    if !python_ready()? {
        return Ok(());
    }
    let _serial = serial();
    let dir = TempDir::new(&format!("mujoco-{learner}"))?;
    let optimum = mujoco_optimum(&dir.0)?;
    let report = learn_on_mujoco(&dir.0, learner)?;
    assert_eq!(
        report["converged"], true,
        "{learner}: not converged: {report}"
    );
    let learned = report["learned_time_s"]
        .as_f64()
        .ok_or("no learned time in the report")?;
    let gap = learned / optimum - 1.0;
    println!(
        "{learner}: learned {learned:.6} s on the MuJoCo plant, MuJoCo's optimum {optimum:.6} \
         s: {:+.4} %",
        100.0 * gap
    );
    assert!(
        gap.abs() <= GAP,
        "{learner}: learned {learned} s, MuJoCo's optimum {optimum} s ({:+.4} %)",
        100.0 * gap
    );
    Ok(())
}

#[test]
fn the_seeded_learner_reaches_mujocos_optimum_on_the_mujoco_plant() -> Result<(), TestError> {
    check("seeded")
}

#[test]
fn the_paper_law_reaches_mujocos_optimum_on_the_mujoco_plant() -> Result<(), TestError> {
    check("paper")
}
