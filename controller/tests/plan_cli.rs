//! `launch plan` as a user runs it: the real binary, its JSON and its errors.

use std::process::Command;

fn launch(args: &[&str]) -> std::process::Output {
    Command::new(env!("CARGO_BIN_EXE_launch"))
        .args(args)
        .output()
        .expect("launch binary runs")
}

#[test]
fn plan_json_has_the_documented_keys() {
    let out = launch(&["plan", "--json", "--grid", "400"]);
    assert!(
        out.status.success(),
        "{}",
        String::from_utf8_lossy(&out.stderr)
    );
    let v: serde_json::Value = serde_json::from_slice(&out.stdout).expect("one JSON object");
    let t = v["optimal_time_s"].as_f64().expect("optimal_time_s");
    assert!(t > 0.15 && t < 0.18, "paper line optimum {t}");
    assert_eq!(v["grid"], 400);
    assert_eq!(
        v["switch_points"].as_array().expect("switch_points").len(),
        1
    );
    assert!(
        v["mvc_contacts"]
            .as_array()
            .expect("mvc_contacts")
            .is_empty()
    );
    let mvc = v["mvc"].as_array().expect("mvc");
    let profile = v["profile"].as_array().expect("profile");
    assert_eq!(mvc.len(), 401);
    assert_eq!(profile.len(), 401);
    for (m, p) in mvc.iter().zip(profile) {
        assert!(p[1].as_f64().unwrap_or(f64::NAN) <= m[1].as_f64().unwrap_or(0.0) * (1.0 + 1e-9));
    }
}

#[test]
fn plan_of_the_circle_reports_its_contact() {
    let out = launch(&["plan", "--json", "--scenario", "paper-circle"]);
    assert!(
        out.status.success(),
        "{}",
        String::from_utf8_lossy(&out.stderr)
    );
    let v: serde_json::Value = serde_json::from_slice(&out.stdout).expect("JSON");
    assert_eq!(v["mvc_contacts"].as_array().expect("contacts").len(), 1);
    assert_eq!(v["switch_points"].as_array().expect("switches").len(), 3);
}

#[test]
fn bad_input_gets_an_error_naming_it() {
    let out = launch(&["plan", "--scenario", "paper-lin"]);
    assert!(!out.status.success());
    let err = String::from_utf8_lossy(&out.stderr);
    assert!(
        err.contains("paper-lin") && err.contains("paper-line"),
        "{err}"
    );
    let out = launch(&["plan", "--grid", "1"]);
    assert!(!out.status.success());
    let err = String::from_utf8_lossy(&out.stderr);
    assert!(
        err.contains("--grid") && err.contains("2..=100000"),
        "{err}"
    );
    let dir = std::env::temp_dir().join(format!("tol-bad-config-{}.toml", std::process::id()));
    std::fs::write(&dir, "default_scenario = 3\n").expect("write");
    let out = launch(&["--config", dir.to_str().expect("utf8"), "plan"]);
    assert!(!out.status.success());
    assert!(
        String::from_utf8_lossy(&out.stderr).contains("default_scenario"),
        "{}",
        String::from_utf8_lossy(&out.stderr)
    );
    let _ = std::fs::remove_file(dir);
}
