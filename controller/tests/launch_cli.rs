//! `launch` (the experiment) refuses bad input before it starts any process: each error names
//! what was wrong, and the exit status is non-zero.

use std::process::Command;

/// Runs `launch args` in `dir` (so that `tol-runs/` lands there).
fn launch_in(dir: &std::path::Path, args: &[&str]) -> (bool, String, String) {
    let out = Command::new(env!("CARGO_BIN_EXE_launch"))
        .args(args)
        .current_dir(dir)
        .output()
        .expect("launch binary runs");
    (
        out.status.success(),
        String::from_utf8_lossy(&out.stdout).into_owned(),
        String::from_utf8_lossy(&out.stderr).into_owned(),
    )
}

#[test]
fn bad_experiment_input_fails_before_anything_starts() {
    let dir = std::env::temp_dir().join(format!("tol-launch-cli-{}", std::process::id()));
    std::fs::create_dir_all(&dir).expect("temp dir");
    let config = concat!(env!("CARGO_MANIFEST_DIR"), "/../launch.toml");
    let cases: [(&[&str], &[&str]); 8] = [
        (
            &["--bridge", "dial=tcp/h:1"],
            &["dial", "not a bridge mode"],
        ),
        (
            &["--bridge", "connect=udp/h:1"],
            &["udp/h:1", "tcp/HOST:PORT"],
        ),
        (&["--scenario", "paper-lin"], &["paper-lin", "paper-line"]),
        (&["--trials", "0"], &["--trials", "1..=1000"]),
        (&["--rerun", "bogus"], &["bogus"]),
        (&["--learner", "fast"], &["fast"]),
        (
            &["--resume", "--rerun", "off"],
            &["--resume", "paper-line-paper.json"],
        ),
        (
            &[
                "--summary",
                "/proc/no/such/dir/summary.json",
                "--rerun",
                "off",
            ],
            &["--summary", "/proc/no/such/dir"],
        ),
    ];
    for (args, needles) in cases {
        let mut full = vec!["--config", config, "--instance", "tol-launch-cli"];
        full.extend_from_slice(args);
        let (ok, stdout, stderr) = launch_in(&dir, &full);
        assert!(!ok, "{args:?} succeeded");
        for n in needles {
            assert!(stderr.contains(n), "{args:?}: `{n}` not in:\n{stderr}");
        }
        assert!(
            !stdout.contains("starting the plant"),
            "{args:?} started the processes:\n{stdout}"
        );
    }
    let _ = std::fs::remove_dir_all(&dir);
}

#[test]
fn a_bad_bridge_section_is_refused_naming_the_key() {
    let dir = std::env::temp_dir().join(format!("tol-bridge-cli-{}", std::process::id()));
    std::fs::create_dir_all(&dir).expect("temp dir");
    let text = std::fs::read_to_string(concat!(env!("CARGO_MANIFEST_DIR"), "/../launch.toml"))
        .expect("launch.toml");
    let cases = [
        (
            "endpoints = [\"tcp/0.0.0.0:7447\"]",
            "endpoints = [\"tcp/0.0.0.0\"]",
            "bridge.endpoints[0]",
        ),
        (
            "max_late_ticks = 2 ",
            "max_late_ticks = 500 ",
            "bridge.max_late_ticks",
        ),
    ];
    for (from, to, key) in cases {
        let bad = text.replace(from, to);
        assert_ne!(bad, text, "no `{from}` in launch.toml");
        let config = dir.join("bad.toml");
        std::fs::write(&config, bad).expect("write config");
        for args in [
            &["bridge", "--side", "plant", "--config"][..],
            &["--plant-host", "--config"][..],
        ] {
            let mut full = args.to_vec();
            full.push(config.to_str().expect("utf8"));
            let (ok, stdout, stderr) = launch_in(&dir, &full);
            assert!(!ok, "{full:?} succeeded");
            assert!(stderr.contains(key), "{full:?}: `{key}` not in:\n{stderr}");
            assert!(!stdout.contains("starting"), "{full:?} started:\n{stdout}");
        }
    }
    let _ = std::fs::remove_dir_all(&dir);
}

/// The launcher checks every scenario of the file in depth, not only the one it runs (the
/// plant and the controller check only theirs): a file whose arm6 path leaves the elbow's
/// limits is refused for a run of `paper-line`, naming the scenario and the joint, before
/// anything starts.
#[test]
fn a_broken_scenario_the_run_does_not_use_is_still_refused() {
    let dir = std::env::temp_dir().join(format!("tol-other-scenario-{}", std::process::id()));
    std::fs::create_dir_all(&dir).expect("temp dir");
    let urdf = concat!(env!("CARGO_MANIFEST_DIR"), "/../assets/urdf/ur5e.urdf");
    let text = std::fs::read_to_string(concat!(env!("CARGO_MANIFEST_DIR"), "/../launch.toml"))
        .expect("launch.toml");
    let bad = text.replace("assets/urdf/ur5e.urdf", urdf).replace(
        "[[0.0, -0.3, 0.6, -1.4, -1.57, 0.0],",
        "[[0.0, -0.3, 3.5, -1.4, -1.57, 0.0],",
    );
    assert!(
        bad.contains("[[0.0, -0.3, 3.5,"),
        "the arm6 path's first waypoint moved"
    );
    let config = dir.join("bad.toml");
    std::fs::write(&config, bad).expect("write config");
    let args = [
        "--config",
        config.to_str().expect("utf8"),
        "--scenario",
        "paper-line",
        "--mode",
        "lockstep",
        "--rerun",
        "off",
        "--instance",
        "tol-other-scenario",
    ];
    let (ok, stdout, stderr) = launch_in(&dir, &args);
    assert!(!ok, "a file with a broken arm6 was accepted:\n{stdout}");
    assert!(
        stderr.contains("scenarios.arm6.path") && stderr.contains("elbow_joint"),
        "{stderr}"
    );
    assert!(!stdout.contains("starting"), "started:\n{stdout}");
    let _ = std::fs::remove_dir_all(&dir);
}
