//! The `plant` binary as a user starts it: help, and errors naming the bad input.

use std::process::Command;

fn plant(args: &[&str]) -> std::process::Output {
    Command::new(env!("CARGO_BIN_EXE_plant"))
        .args(args)
        .output()
        .expect("plant binary runs")
}

#[test]
fn help_lists_the_options() {
    let out = plant(&["--help"]);
    assert!(out.status.success());
    let text = String::from_utf8_lossy(&out.stdout);
    for flag in ["--config", "--scenario", "--mode", "--instance", "--report"] {
        assert!(text.contains(flag), "{flag} missing from:\n{text}");
    }
}

#[test]
fn bad_input_is_an_error_naming_it() {
    let out = plant(&["--mode", "fast"]);
    assert!(!out.status.success());
    assert!(String::from_utf8_lossy(&out.stderr).contains("fast"));
    let out = plant(&["--scenario", "paper-lin"]);
    assert!(!out.status.success());
    let err = String::from_utf8_lossy(&out.stderr);
    assert!(
        err.contains("paper-lin") && err.contains("paper-line"),
        "{err}"
    );
    let out = plant(&["--instance", "a/b"]);
    assert!(!out.status.success());
    let cfg = std::env::temp_dir().join(format!("tol-plant-bad-{}.toml", std::process::id()));
    std::fs::write(&cfg, "default_scenario = \"x\"\n[loop]\nrate_hz = 1\n").expect("write");
    let out = plant(&["--config", cfg.to_str().expect("utf8")]);
    let _ = std::fs::remove_file(&cfg);
    assert!(!out.status.success());
    assert!(
        String::from_utf8_lossy(&out.stderr).contains("config"),
        "{}",
        String::from_utf8_lossy(&out.stderr)
    );
}
