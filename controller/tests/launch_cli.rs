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
    let cases: [(&[&str], &[&str]); 6] = [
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
