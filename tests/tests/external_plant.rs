//! A plant that is not the launch's own, with the real binaries: `launch --plant external`
//! against a `plant` started on its own (the table, the summary without the plant's figures,
//! the plant's own optimum from the scenario's `plant_robot`, the plant left running unless
//! `--shutdown-plant`, a clear error without a plant), and `launch check-plant`: every rule
//! passes against this project's plant, and a plant that breaks a rule (a deliberately wrong
//! setting, another scenario) fails that rule by name.

use common::config::DEFAULT_CONFIG;
use common::learning::LearnerKind;
use common::reports::Summary;
use std::path::Path;
use std::time::{Duration, Instant};
use system_tests::{
    Finished, Proc, TempDir, TestError, bin, in_process_with, launch, read_json, serial, unique,
};

const TIMEOUT: Duration = Duration::from_secs(120);

/// Scenarios whose plant is not the controller's model: the planar 3-link arm of
/// `arm3-joint` whose `plant_robot` has motors 10 % stronger (the plant could go faster than
/// the model says), or a first link 2 % heavier.
const PLANT_ROBOTS: &str = r#"
[scenarios.arm3-strong]
robot = { kind = "serial", lengths = [0.5, 0.4, 0.3], masses = [2.0, 1.5, 1.0], tau_max = [60.0, 40.0, 20.0], space = "joint", gravity = 9.81 }
plant_robot = { kind = "serial", lengths = [0.5, 0.4, 0.3], masses = [2.0, 1.5, 1.0], tau_max = [66.0, 44.0, 22.0], space = "joint", gravity = 9.81 }
path = { kind = "spline", waypoints = [[0.0, 0.3, -0.2], [0.5, 0.6, 0.1], [1.0, 0.2, 0.6], [1.4, -0.2, 0.9]] }

[scenarios.arm3-heavy]
robot = { kind = "serial", lengths = [0.5, 0.4, 0.3], masses = [2.0, 1.5, 1.0], tau_max = [60.0, 40.0, 20.0], space = "joint", gravity = 9.81 }
plant_robot = { kind = "serial", lengths = [0.5, 0.4, 0.3], masses = [2.04, 1.5, 1.0], tau_max = [60.0, 40.0, 20.0], space = "joint", gravity = 9.81 }
path = { kind = "spline", waypoints = [[0.0, 0.3, -0.2], [0.5, 0.6, 0.1], [1.0, 0.2, 0.6], [1.4, -0.2, 0.9]] }
"#;

/// `launch --plant external --mode lockstep --scenario SCENARIO --instance INSTANCE
/// --learner L --trials N --rerun off --summary summary.json` in `dir`: its output and
/// summary.
fn external(
    dir: &TempDir,
    scenario: &str,
    instance: &str,
    (learner, trials): (&str, &str),
) -> Result<(Finished, Summary, serde_json::Value), TestError> {
    let summary = dir.join("summary.json");
    let f = launch(
        &[
            "--plant",
            "external",
            "--mode",
            "lockstep",
            "--scenario",
            scenario,
            "--instance",
            instance,
            "--learner",
            learner,
            "--trials",
            trials,
            "--rerun",
            "off",
            "--summary",
            summary.to_str().ok_or("utf8")?,
        ],
        &dir.0,
        TIMEOUT,
    )?;
    println!(
        "launch: {}\n{}\n--- stderr\n{}",
        f.status, f.stdout, f.stderr
    );
    let f = f.check_ran("launch --plant external")?;
    Ok((f, Summary::read(&summary)?, read_json(&summary)?))
}

/// Writes `text` as `launch.toml` in `dir` (read by every binary started there).
fn config(dir: &TempDir, text: &str) -> Result<(), TestError> {
    std::fs::write(dir.join("launch.toml"), text)?;
    Ok(())
}

/// `plant --mode lockstep --instance INSTANCE extra...` in `dir`, on its own.
fn plant(dir: &TempDir, instance: &str, extra: &[&str]) -> Result<Proc, TestError> {
    let mut args = vec!["--mode", "lockstep", "--instance", instance];
    args.extend_from_slice(extra);
    let p = Proc::start(&bin("plant")?, &args, &dir.0)?;
    wait_served(instance)?;
    Ok(p)
}

/// Waits until a plant serves `instance`'s trial service (opening nothing that is not there).
fn wait_served(instance: &str) -> Result<(), TestError> {
    use common::ipc::{self, ServiceKind};
    let node = ipc::make_node(&format!("tol-st-wait-{}", std::process::id()))?;
    let start = Instant::now();
    while start.elapsed() < Duration::from_secs(20) {
        if ipc::service_exists(instance, ServiceKind::Trial)?
            && ipc::trial_served(&ipc::trial_service(&node, instance)?)
        {
            return Ok(());
        }
        std::thread::sleep(Duration::from_millis(20));
    }
    Err(format!("no plant serves {instance} after 20 s").into())
}

/// `launch check-plant --mode lockstep --instance INSTANCE` in `dir`.
fn check(dir: &Path, instance: &str) -> Result<Finished, TestError> {
    let f = launch(
        &["check-plant", "--mode", "lockstep", "--instance", instance],
        dir,
        TIMEOUT,
    )?;
    println!(
        "check-plant: {}\n{}\n--- stderr\n{}",
        f.status, f.stdout, f.stderr
    );
    Ok(f)
}

/// The verdict lines of a check: `(verdict, rule)`.
fn verdicts(stdout: &str) -> Vec<(String, String)> {
    stdout
        .lines()
        .filter_map(|l| {
            let (verdict, rest) = l.split_once(' ')?;
            let rule = rest.split_once(':')?.0;
            ["PASS", "FAIL", "SKIP"]
                .contains(&verdict)
                .then(|| (verdict.to_string(), rule.to_string()))
        })
        .collect()
}

/// Whether process `pid` is still there.
fn alive(pid: u32) -> bool {
    Path::new(&format!("/proc/{pid}")).exists()
}

/// Against this project's plant (the reference) every rule passes, the check exits 0, and
/// the plant is shut down by the last rule.
#[test]
fn check_plant_passes_against_this_projects_plant() -> Result<(), TestError> {
    let _serial = serial();
    let dir = TempDir::new("check-pass")?;
    let instance = unique("check-pass");
    let p = plant(&dir, &instance, &[])?;
    let f = check(&dir.0, &instance)?;
    let v = verdicts(&f.stdout);
    let rules: Vec<&str> = v.iter().map(|(_, r)| r.as_str()).collect();
    for rule in [
        "service tol/state",
        "service tol/command",
        "service tol/trial",
        "reset",
        "start",
        "reset-pose",
        "lockstep-step",
        "echo",
        "stop",
        "hold-brake",
        "wake-ups",
        "shutdown",
    ] {
        assert!(rules.contains(&rule), "no rule `{rule}` in {rules:?}");
    }
    assert!(v.iter().all(|(verdict, _)| verdict == "PASS"), "{v:?}");
    assert_eq!(f.code(), Some(0), "{f:?}");
    // The shutdown rule ended the plant, which acknowledged it.
    let p = p.finish(TIMEOUT)?;
    assert_eq!(p.code(), Some(0), "{p:?}");
    Ok(())
}

/// This project's plant started with a deliberately wrong setting (its lockstep watchdog at
/// 0.5 s where the experiment says `ipc.peer_timeout_s = 2`): the hold-brake rule fails by
/// name with what it saw and expected, the others pass, exit 1.
#[test]
fn check_plant_names_the_rule_a_wrong_setting_breaks() -> Result<(), TestError> {
    let _serial = serial();
    let (plant_dir, check_dir) = (TempDir::new("wrong-plant")?, TempDir::new("wrong-check")?);
    let instance = unique("wrong");
    let wrong = DEFAULT_CONFIG.replace("peer_timeout_s = 2.0", "peer_timeout_s = 0.5");
    assert_ne!(
        wrong, DEFAULT_CONFIG,
        "no `peer_timeout_s = 2.0` in the default config"
    );
    config(&plant_dir, &wrong)?;
    let p = plant(&plant_dir, &instance, &[])?;
    let f = check(&check_dir.0, &instance)?;
    let v = verdicts(&f.stdout);
    let failed: Vec<&str> = v
        .iter()
        .filter(|(verdict, _)| verdict != "PASS")
        .map(|(_, r)| r.as_str())
        .collect();
    assert_eq!(failed, ["hold-brake"], "{v:?}");
    let line = f
        .stdout
        .lines()
        .find(|l| l.starts_with("FAIL hold-brake"))
        .ok_or("no FAIL line")?;
    assert!(
        line.contains("no sample for 0.5") && line.contains("until ipc.peer_timeout_s = 2.0 s"),
        "{line}"
    );
    assert!(
        f.stdout
            .contains("1 of 15 rules checked failed: hold-brake"),
        "{}",
        f.stdout
    );
    assert_eq!(f.code(), Some(1), "{f:?}");
    p.finish(TIMEOUT)?;
    Ok(())
}

/// A plant of another scenario (the noisy line against the line): the reset rule fails
/// naming what differs, the rules that need a trial are skipped, exit 1.
#[test]
fn check_plant_fails_the_reset_of_a_plant_of_another_scenario() -> Result<(), TestError> {
    let _serial = serial();
    let dir = TempDir::new("check-other")?;
    let instance = unique("check-other");
    let p = plant(&dir, &instance, &["--scenario", "paper-line-noisy"])?;
    let f = check(&dir.0, &instance)?;
    let line = f
        .stdout
        .lines()
        .find(|l| l.starts_with("FAIL reset"))
        .ok_or_else(|| format!("no FAIL reset line in {}", f.stdout))?;
    assert!(
        line.contains("the plant model (its mismatch and noise) differs"),
        "{line}"
    );
    let v = verdicts(&f.stdout);
    assert!(
        v.iter()
            .any(|(verdict, rule)| verdict == "SKIP" && rule == "echo"),
        "{v:?}"
    );
    assert_eq!(f.code(), Some(1), "{f:?}");
    p.finish(TIMEOUT)?;
    Ok(())
}

/// `launch --plant external` against this project's plant of a scenario with stronger
/// motors in `plant_robot`: the controller's table and the summary as for a local launch, the
/// trials bit-identical to the in-process runner, the plant's own optimum filled (faster than
/// the model's) with the learned time's gap to it, the plant's figures null in the file, and
/// the plant still running afterwards.
#[test]
fn an_external_plant_is_learned_against_and_left_running() -> Result<(), TestError> {
    let _serial = serial();
    let dir = TempDir::new("external")?;
    let instance = unique("external");
    let text = format!("{DEFAULT_CONFIG}{PLANT_ROBOTS}");
    config(&dir, &text)?;
    let p = plant(&dir, &instance, &["--scenario", "arm3-strong"])?;
    let plant_pid = p.pid().ok_or("no pid")?;
    let (f, s, raw) = external(&dir, "arm3-strong", &instance, ("seeded", "6"))?;
    assert!(f.stdout.contains("per trial:"), "{}", f.stdout);
    assert!(f.stdout.contains("plant's optimum"), "{}", f.stdout);
    assert!(
        f.stdout.contains("the plant not this launch's"),
        "{}",
        f.stdout
    );
    let reference = in_process_with(&text, "arm3-strong", LearnerKind::Seeded, Some(6))?;
    let outcomes: Vec<_> = s.trials.iter().map(|t| t.outcome.clone()).collect();
    assert_eq!(
        outcomes, reference,
        "the external run differs from the in-process runner"
    );
    // Stronger motors: the plant could go faster than the model's optimum.
    let plant_optimal = s.plant_optimal_time_s.ok_or("no plant optimum")?;
    assert!(
        plant_optimal < s.optimal_time_s,
        "{plant_optimal} vs {}",
        s.optimal_time_s
    );
    let (learned, gap) = (
        s.learned_time_s.ok_or("nothing learned")?,
        s.plant_gap_percent.ok_or("no gap to the plant's optimum")?,
    );
    assert!(
        (gap - 100.0 * (learned / plant_optimal - 1.0)).abs() < 1e-9,
        "{gap}"
    );
    assert!(!s.loop_.plant_measured);
    for key in [
        "ticks",
        "late_commands",
        "tick_to_command_us",
        "plant_tick_us",
    ] {
        assert!(
            raw["loop"][key].is_null(),
            "loop.{key} = {}",
            raw["loop"][key]
        );
    }
    assert!(raw["loop"]["rt"]["plant"].is_null());
    assert!(
        raw["loop"]["controller_compute_us"]["p50"]
            .as_f64()
            .is_some()
    );
    assert!(s.loop_.controller_compute_us.count > 100, "{:?}", s.loop_);
    assert_eq!(s.processes.plant_pid, plant_pid, "{:?}", s.processes);
    // The plant is left running and serving.
    std::thread::sleep(Duration::from_millis(300));
    assert!(alive(plant_pid), "the launch ended the plant");
    wait_served(&instance)?;
    system_tests::signal(i64::from(plant_pid), libc::SIGTERM)?;
    p.finish(TIMEOUT)?;
    Ok(())
}

/// This project's plant simulates a scenario's `plant_robot`: with a 2 % heavier first link
/// the trials over the processes are the in-process runner's for that plant, and not the
/// ones of the controller's own model (where the plant would have ignored it).
#[test]
fn this_projects_plant_simulates_the_plant_robot() -> Result<(), TestError> {
    let _serial = serial();
    let dir = TempDir::new("plant-robot")?;
    let instance = unique("plant-robot");
    let text = format!("{DEFAULT_CONFIG}{PLANT_ROBOTS}");
    config(&dir, &text)?;
    let p = plant(&dir, &instance, &["--scenario", "arm3-heavy"])?;
    let (_, s, _) = external(&dir, "arm3-heavy", &instance, ("paper", "2"))?;
    let outcomes: Vec<_> = s.trials.iter().map(|t| t.outcome.clone()).collect();
    let heavy = in_process_with(&text, "arm3-heavy", LearnerKind::Paper, Some(2))?;
    let exact = in_process_with(&text, "arm3-joint", LearnerKind::Paper, Some(2))?;
    assert_eq!(outcomes, heavy, "not the heavier plant's trials");
    assert_ne!(
        outcomes[0].time_s, exact[0].time_s,
        "the model's own trials"
    );
    let plant_optimal = s.plant_optimal_time_s.ok_or("no plant optimum")?;
    assert!(
        plant_optimal > s.optimal_time_s,
        "{plant_optimal} vs {}",
        s.optimal_time_s
    );
    system_tests::signal(i64::from(p.pid().ok_or("no pid")?), libc::SIGTERM)?;
    p.finish(TIMEOUT)?;
    Ok(())
}

/// With `--shutdown-plant` the external plant is shut down at the end.
#[test]
fn an_external_plant_is_shut_down_when_asked() -> Result<(), TestError> {
    let _serial = serial();
    let dir = TempDir::new("external-down")?;
    let instance = unique("external-down");
    let p = plant(&dir, &instance, &[])?;
    let f = launch(
        &[
            "--plant",
            "external",
            "--shutdown-plant",
            "--mode",
            "lockstep",
            "--instance",
            &instance,
            "--trials",
            "1",
            "--rerun",
            "off",
        ],
        &dir.0,
        TIMEOUT,
    )?;
    println!(
        "launch: {}\n{}\n--- stderr\n{}",
        f.status, f.stdout, f.stderr
    );
    assert_eq!(f.code(), Some(2), "one trial learns no motion: {f:?}");
    let p = p.finish(Duration::from_secs(10))?;
    assert_eq!(p.code(), Some(0), "{p:?}");
    assert!(p.stdout.contains("in 1 trials"), "{}", p.stdout);
    Ok(())
}

/// No plant on the instance: the launch fails after `--plant-timeout`, naming the instance
/// and what to start.
#[test]
fn an_external_launch_without_a_plant_says_what_to_start() -> Result<(), TestError> {
    let _serial = serial();
    let dir = TempDir::new("external-none")?;
    let instance = unique("external-none");
    let start = Instant::now();
    let f = launch(
        &[
            "--plant",
            "external",
            "--plant-timeout",
            "0.5",
            "--instance",
            &instance,
            "--rerun",
            "off",
        ],
        &dir.0,
        TIMEOUT,
    )?;
    let took = start.elapsed();
    println!(
        "launch: {}\n{}\n--- stderr\n{}",
        f.status, f.stdout, f.stderr
    );
    assert_eq!(f.code(), Some(1), "{f:?}");
    assert!(
        f.stderr
            .contains(&format!("no plant serves instance `{instance}`"))
            && f.stderr
                .contains(&format!("launch plant --instance {instance}")),
        "{}",
        f.stderr
    );
    assert!(took < Duration::from_secs(20), "{took:?}");
    Ok(())
}
