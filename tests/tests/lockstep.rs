//! Learning over iceoryx2 in lockstep, with the real binaries, against the in-process runner.
//!
//! `launch --mode lockstep` starts the plant and the controller as two OS processes; their
//! trials, read back from the summary JSON (every `f64` round-trips exactly), must equal the
//! outcomes of `controller::experiment::run_in_process` (`common::sim::run_trial` on the same
//! structs) with `==`: bit for bit. Also checked: the summary's documented keys, the two
//! processes being distinct, no allocation in our per-tick code, `--resume` continuing
//! bit-identically, and the standalone `plant` and `controller` binaries working together.

use common::learning::LearnerKind;
use common::learning::TrialOutcome;
use common::reports::{ControllerReport, PlantEnd, PlantReport, Summary};
use std::time::Duration;
use system_tests::{
    Standalone, TempDir, TestError, in_process, in_process_with, launch, read_json,
    run_lockstep_as, run_lockstep_output, serial, unique,
};

/// Generous bound for one lockstep launch (they take about a second).
const TIMEOUT: Duration = Duration::from_secs(120);

fn outcomes(summary: &Summary) -> Vec<TrialOutcome> {
    summary.trials.iter().map(|t| t.outcome.clone()).collect()
}

/// Runs `launch` in lockstep in a fresh directory on a fresh instance; returns the summary
/// (and its raw JSON).
fn run_lockstep(
    dir: &TempDir,
    scenario: &str,
    learner: &str,
    extra: &[&str],
) -> Result<(Summary, serde_json::Value), TestError> {
    run_lockstep_as(dir, &unique(scenario), scenario, learner, extra)
}

fn assert_same(ipc: &[TrialOutcome], reference: &[TrialOutcome]) {
    assert_eq!(ipc.len(), reference.len(), "number of trials");
    for (a, b) in ipc.iter().zip(reference) {
        assert_eq!(a, b, "trial {} differs between IPC and in-process", b.trial);
    }
}

#[test]
fn paper_line_over_ipc_matches_the_in_process_runner() -> Result<(), TestError> {
    let _serial = serial();
    let dir = TempDir::new("line")?;
    let (summary, raw) = run_lockstep(&dir, "paper-line", "paper", &[])?;
    let reference = in_process("paper-line", LearnerKind::Paper, None)?;
    let ipc = outcomes(&summary);
    assert_same(&ipc, &reference);
    println!(
        "paper line, paper law: {} trials identical over IPC and in process",
        ipc.len()
    );

    // The documented keys, as scripts read them from the JSON.
    for key in [
        "scenario",
        "mode",
        "learner",
        "optimal_time_s",
        "learned_time_s",
        "learned_trial",
        "gap_percent",
        "converged",
        "trials_used",
        "trials",
        "loop",
    ] {
        assert!(raw.get(key).is_some(), "summary lacks {key}");
    }
    assert_eq!(raw["scenario"], "paper-line");
    assert_eq!(raw["mode"], "lockstep");
    for t in raw["trials"].as_array().ok_or("trials")? {
        for key in [
            "trial",
            "switch_points",
            "delta",
            "time_s",
            "contact",
            "max_path_deviation",
        ] {
            assert!(t.get(key).is_some(), "trial entry lacks {key}: {t}");
        }
    }
    for key in ["ticks", "late_commands"] {
        assert!(raw["loop"].get(key).is_some(), "loop lacks {key}");
    }
    for series in [
        "tick_to_command_us",
        "controller_compute_us",
        "controller_tick_us",
        "plant_tick_us",
    ] {
        for q in ["p50", "p99", "max"] {
            assert!(
                raw["loop"][series][q].as_f64().is_some(),
                "loop.{series}.{q}"
            );
        }
    }

    let lp = &summary.loop_;
    assert!(lp.ticks > 100);
    assert_eq!(lp.late_commands, 0, "lockstep never has late commands");
    assert!(lp.tick_period_us.is_none(), "no tick period in lockstep");
    assert!(raw["loop"].get("tick_period_us").is_none());
    assert!(
        raw["loop"].get("controller_spin_window").is_none(),
        "no spin window in lockstep (no plant clock to anticipate)"
    );
    // Every tick's simulation is timed (no safe stop in this run), and the controller's
    // compute is a prefix of its tick (the command built, then sent).
    assert_eq!(lp.plant_tick_us.count, lp.ticks, "{:?}", lp.plant_tick_us);
    let (compute, tick) = (&lp.controller_compute_us, &lp.controller_tick_us);
    assert_eq!(compute.count, tick.count);
    assert!(compute.count > 100 && compute.p50 <= tick.p50 && compute.max <= tick.max);

    // Two distinct OS processes besides the launcher.
    let p = &summary.processes;
    let pids = [p.launch_pid, p.plant_pid, p.controller_pid];
    assert!(
        pids[0] != pids[1] && pids[1] != pids[2] && pids[0] != pids[2],
        "{pids:?}"
    );

    // `loop.cpus = "auto"` with event wake-ups on both sides: both control threads on one
    // CPU, the same one, the last of the test's affinity mask.
    let (plant_cpu, controller_cpu) = (lp.rt.plant.cpu, lp.rt.controller.cpu);
    if cfg!(target_os = "linux") {
        assert!(plant_cpu.is_some(), "plant not pinned: {:?}", lp.rt.plant);
        assert_eq!(plant_cpu, controller_cpu, "{:?}", lp.rt);
        assert_eq!(plant_cpu, common::runtime::last_allowed_cpu());
    }

    // Our per-tick code allocates nothing. iceoryx2's send does (one block per sample, now
    // and then a few more: printed, not asserted: it is not our code). The dual arm's torque
    // allocation (`lib`) is the active set, which allocates nothing (pinned in common's
    // tests; clarabel's solve, the cross-check, would allocate once per tick).
    for (who, a) in [
        ("plant", &lp.allocations.plant),
        ("controller", &lp.allocations.controller),
    ] {
        assert!(a.measured, "{who}: counting allocator not installed");
        assert_eq!(a.ours, 0, "{who} allocated on its per-tick path: {a:?}");
        println!("{who} allocations per tick: {a:?}");
    }
    Ok(())
}

#[test]
fn seeded_learner_over_ipc_matches_the_in_process_runner() -> Result<(), TestError> {
    let _serial = serial();
    let dir = TempDir::new("seeded")?;
    let (summary, _) = run_lockstep(&dir, "paper-line", "seeded", &[])?;
    assert_same(
        &outcomes(&summary),
        &in_process("paper-line", LearnerKind::Seeded, None)?,
    );
    Ok(())
}

/// The launch's doorbell (`ipc.doorbell`, on by default: `common::ipc::doorbell`) changes how
/// the two processes sleep, not what they compute: with it off (iceoryx2's event alone) the
/// trials are the same bits, and each process says which wake-up it used.
#[test]
fn the_doorbell_changes_how_the_processes_sleep_not_what_they_learn() -> Result<(), TestError> {
    let _serial = serial();
    let dir = TempDir::new("doorbell")?;
    let off = dir.join("no-doorbell.toml");
    let text = common::config::DEFAULT_CONFIG.replace("doorbell = true ", "doorbell = false");
    assert_ne!(
        text,
        common::config::DEFAULT_CONFIG,
        "launch.toml sets ipc.doorbell"
    );
    std::fs::write(&off, text)?;
    let off = off.to_str().ok_or("utf8")?.to_string();
    let mut runs = Vec::new();
    for (config, says, doorbell) in [
        (&[][..], "wake-ups: event (the launcher's doorbell)", true),
        (
            &["--config", off.as_str()][..],
            "wake-ups: event (iceoryx2 event)",
            false,
        ),
    ] {
        let (read, _, stdout) =
            run_lockstep_output(&dir, &unique("doorbell"), "paper-line", "paper", config)?;
        for who in ["[plant] plant: scenario", "controller: scenario"] {
            let line = stdout
                .lines()
                .find(|l| l.starts_with(who))
                .ok_or_else(|| format!("no `{who}` line in:\n{stdout}"))?;
            assert!(line.ends_with(says), "{config:?}: {line}");
        }
        // The summary says it too, and the printed figures.
        let wake = &read.loop_.wake;
        assert_eq!(
            (wake.plant.doorbell, wake.controller.doorbell),
            (doorbell, doorbell)
        );
        let figures = stdout
            .lines()
            .find(|l| l.trim_start().starts_with("wake-ups "))
            .ok_or_else(|| format!("no wake-ups figure in:\n{stdout}"))?;
        assert_eq!(
            figures.contains("(the launcher's doorbell)"),
            doorbell,
            "{figures}"
        );
        runs.push(outcomes(&read));
    }
    assert_same(&runs[1], &runs[0]);
    assert_same(
        &runs[0],
        &in_process("paper-line", LearnerKind::Paper, None)?,
    );
    Ok(())
}

/// The circle touches the MVC: contacts, the split, the multi-switch sequences.
#[test]
fn paper_circle_over_ipc_matches_the_in_process_runner() -> Result<(), TestError> {
    let _serial = serial();
    let dir = TempDir::new("circle")?;
    let (summary, _) = run_lockstep(&dir, "paper-circle", "paper", &[])?;
    let ipc = outcomes(&summary);
    assert_same(&ipc, &in_process("paper-circle", LearnerKind::Paper, None)?);
    assert!(
        ipc.iter().any(TrialOutcome::contact),
        "the circle's trials touch the MVC"
    );
    Ok(())
}

/// The noisy plant (encoder noise, a tick of delay, ripple) is seeded per trial: over IPC it
/// draws the same numbers as in process, so lockstep stays bit-identical; the summary names the
/// seed and gives the plant's own optimum (its model's plus the delay) and the gap to it.
#[test]
fn noisy_plant_over_ipc_matches_the_in_process_runner() -> Result<(), TestError> {
    let _serial = serial();
    let dir = TempDir::new("noisy")?;
    let (summary, raw) = run_lockstep(&dir, "paper-line-noisy", "seeded", &[])?;
    assert_same(
        &outcomes(&summary),
        &in_process("paper-line-noisy", LearnerKind::Seeded, None)?,
    );
    assert_eq!(raw["noise_seed"], 1);
    let opt = summary.optimal_time_s;
    let plant_opt = summary
        .plant_optimal_time_s
        .ok_or("no plant_optimal_time_s")?;
    // One tick of delay at 1 kHz on top of the (unchanged) model's optimum.
    assert!(
        (plant_opt - opt - 1e-3).abs() < 1e-12,
        "plant optimum {plant_opt} vs {opt}"
    );
    let learned = summary.learned_time_s.ok_or("nothing learned")?;
    let gap = summary.plant_gap_percent.ok_or("no plant_gap_percent")?;
    assert!((gap - 100.0 * (learned / plant_opt - 1.0)).abs() < 1e-9);
    assert!(
        summary.converged,
        "the seeded learner stops on the noisy line"
    );
    Ok(())
}

/// Without the state filter (`state_filter = false`) and with the path tolerance opened to 1
/// (so that a trial is not stopped where it leaves the path), the paper's law on the noisy
/// circle overshoots far past the end in a contact trial (trial 2), until the controller's
/// rows fail out of the arm's reach (`ControllerError`). The robot is then moving fast at the
/// edge of the workspace, where the plant's safe stop cannot bring it to rest either (its
/// simulation leaves the model's domain): the trial is recorded as the plant's fault and the
/// experiment stops there (exit 1). Up to that trial the run over the processes and the
/// in-process runner are bit-identical, and so is that trial's motion. (With the filter and the
/// tolerance, the defaults, no trial of this scenario ends so.)
#[test]
fn controller_error_trials_match_the_in_process_runner() -> Result<(), TestError> {
    let _serial = serial();
    let dir = TempDir::new("noisy-circle")?;
    let header = "[scenarios.paper-circle-noisy]\n";
    let at = common::config::DEFAULT_CONFIG
        .find(header)
        .ok_or("no noisy circle scenario")?;
    let (before, after) = common::config::DEFAULT_CONFIG.split_at(at);
    let learning = "learning = { alpha = 0.08, trials = 30 }";
    let after = after.replacen(
        learning,
        "learning = { alpha = 0.08, trials = 30, path_tolerance = 1.0 }",
        1,
    );
    let text =
        format!("{before}{after}").replace(header, &format!("{header}state_filter = false\n"));
    // `launch` reads `./launch.toml` of its working directory.
    std::fs::write(dir.join("launch.toml"), &text)?;
    let summary_path = dir.join("summary.json");
    let f = launch(
        &[
            "--mode",
            "lockstep",
            "--rerun",
            "off",
            "--scenario",
            "paper-circle-noisy",
            "--learner",
            "paper",
            "--instance",
            &unique("ctl-error"),
            "--summary",
            summary_path.to_str().ok_or("utf8")?,
        ],
        &dir.0,
        TIMEOUT,
    )?;
    assert_eq!(
        f.code(),
        Some(1),
        "the plant's fault ends the launch: {f:?}"
    );
    assert!(
        f.stderr.contains("cannot reach pose") && f.stderr.contains("the plant faulted in trial"),
        "{}",
        f.stderr
    );
    let summary = Summary::read(&summary_path)?;
    let reference = in_process_with(&text, "paper-circle-noisy", LearnerKind::Paper, None)?;
    let k = reference
        .iter()
        .position(|o| o.failure.is_some())
        .ok_or("no in-process trial ended on a controller error: the case is not covered")?;
    let ipc = outcomes(&summary);
    assert_eq!(
        ipc.len(),
        k + 1,
        "the experiment stops at the faulted trial"
    );
    assert_same(&ipc[..k], &reference[..k]);
    let last = summary.trials.last().ok_or("no trial")?;
    assert_eq!(last.end, common::learning::TrialEnd::Fault, "{last:?}");
    let motion = |o: &TrialOutcome| {
        let mut o = o.clone();
        o.failure = None;
        o
    };
    assert_eq!(
        motion(&ipc[k]),
        motion(&reference[k]),
        "the faulted trial's motion"
    );
    Ok(())
}

#[test]
fn resume_continues_bit_identically() -> Result<(), TestError> {
    let _serial = serial();
    let dir = TempDir::new("resume")?;
    let instance = unique("resume");
    let (first, _) = run_lockstep_as(&dir, &instance, "paper-line", "paper", &["--trials", "3"])?;
    assert_eq!(outcomes(&first).len(), 3);
    let (resumed, _) = run_lockstep_as(&dir, &instance, "paper-line", "paper", &["--resume"])?;
    assert_eq!(resumed.resumed_trials, 3);
    assert_same(
        &outcomes(&resumed),
        &in_process("paper-line", LearnerKind::Paper, None)?,
    );
    // A mismatched resume is an error naming the problem.
    let out = launch(
        &[
            "--mode",
            "lockstep",
            "--rerun",
            "off",
            "--learner",
            "seeded",
            "--resume",
            "--instance",
            &unique("bad"),
        ],
        &dir.0,
        TIMEOUT,
    )?;
    assert!(!out.status.success());
    assert!(out.stderr.contains("--resume"), "{}", out.stderr);
    Ok(())
}

/// The standalone binaries, each started on its own (as in two terminals).
#[test]
fn standalone_plant_and_controller_binaries() -> Result<(), TestError> {
    let _serial = serial();
    let dir = TempDir::new("standalone")?;
    let Standalone {
        plant,
        controller,
        plant_report,
        controller_report,
        ..
    } = Standalone::start(
        &dir,
        "standalone",
        "lockstep",
        &["--trials", "2", "--rerun", "off", "--shutdown-plant"],
    )?;
    let c = controller.finish(TIMEOUT)?.check_ran("controller")?;
    let p = plant.finish(TIMEOUT)?.check("plant")?;
    assert!(c.stdout.contains("per trial:"), "{}", c.stdout);
    assert!(p.stdout.contains("ticks in 2 trials"), "{}", p.stdout);
    let report: ControllerReport = serde_json::from_value(read_json(&controller_report)?)?;
    let ipc: Vec<TrialOutcome> = report.trials.into_iter().map(|t| t.outcome).collect();
    assert_same(
        &ipc,
        &in_process("paper-line", LearnerKind::Paper, Some(2))?,
    );
    let plant: PlantReport = serde_json::from_value(read_json(&plant_report)?)?;
    assert_eq!(plant.end, PlantEnd::Shutdown);
    Ok(())
}
