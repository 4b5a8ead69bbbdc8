//! Golden outcomes: the lockstep trials of the paper's line and circle, with both learners,
//! pinned bit for bit against files in `tests/golden/` (every `f64` is written so that it
//! reads back exactly).
//!
//! The runs go through the real processes (`launch --mode lockstep`), so anything that changes
//! a trial's numbers (the dynamics, the constraint rows, the torque allocation, the learning
//! law, the messages) shows up here as a named difference. When a change of the numbers is
//! intended, rewrite the files with `TOL_BLESS=1 cargo test --release -p system-tests --test
//! golden` and say why in the commit.
//!
//! What each rewrite changed, so that a reader knows which numbers moved and why:
//! - the active-set torque allocation (torques within 3.5e-4 N m of clarabel's at its default
//!   tolerances; `cargo run --release -p controller --no-default-features --example
//!   golden_allocation` measures that change in process, without building rerun), the dual
//!   arm's algebraic joint sines and cosines, its closed-form mass matrix: rounding only, each
//!   time (every trial time within 4.8e-13 s, every switch, end and contact within 3.6e-13);
//! - the seeded learner giving up torque only on the arc of a contact (the seeded circle: 4
//!   trials, the last +0.17 % above the optimum, was 3 trials and +0.42 %);
//! - a trial stopped where it leaves the path by more than `learning.path_tolerance` (the two
//!   circle files): the contact trials that ran on far off the path after their contact now
//!   end there (their end, time and later contacts differ); every switch point, every first
//!   contact and every contact-free trial is the same to the bit, so every plan and the
//!   learned motions are too.

use common::learning::GoldenTrial;
use std::path::PathBuf;
use system_tests::{TempDir, TestError, run_lockstep_as, serial, unique};

fn golden_path(name: &str) -> PathBuf {
    PathBuf::from(env!("CARGO_MANIFEST_DIR"))
        .join("golden")
        .join(format!("{name}.json"))
}

/// Runs the lockstep experiment and returns its trials.
fn run(scenario: &str, learner: &str) -> Result<Vec<GoldenTrial>, TestError> {
    let dir = TempDir::new(&format!("golden-{scenario}-{learner}"))?;
    let (summary, _) = run_lockstep_as(&dir, &unique("golden"), scenario, learner, &[])?;
    Ok(summary
        .trials
        .into_iter()
        .map(|t| GoldenTrial::from(t.outcome))
        .collect())
}

fn check(scenario: &str, learner: &str) -> Result<(), TestError> {
    let _serial = serial();
    let name = format!("{scenario}-{learner}");
    let got = run(scenario, learner)?;
    let path = golden_path(&name);
    if std::env::var_os("TOL_BLESS").is_some() {
        let text = serde_json::to_string_pretty(&got)? + "\n";
        std::fs::write(&path, text)?;
        println!("{name}: wrote {} trials to {}", got.len(), path.display());
        return Ok(());
    }
    let text = std::fs::read_to_string(&path).map_err(|e| {
        format!(
            "{}: {e} (write it with TOL_BLESS=1 cargo test --release -p system-tests --test golden)",
            path.display()
        )
    })?;
    let want: Vec<GoldenTrial> = serde_json::from_str(&text)?;
    assert_eq!(
        got.len(),
        want.len(),
        "{name}: {} trials, the golden file has {}",
        got.len(),
        want.len()
    );
    for (g, w) in got.iter().zip(&want) {
        assert!(
            g.same_bits(w),
            "{name}: trial {} differs from {}:\n got  {g:?}\n want {w:?}",
            w.trial,
            path.display()
        );
    }
    println!("{name}: {} trials identical to the golden file", got.len());
    Ok(())
}

#[test]
fn paper_line_paper_law() -> Result<(), TestError> {
    check("paper-line", "paper")
}

#[test]
fn paper_circle_paper_law() -> Result<(), TestError> {
    check("paper-circle", "paper")
}

#[test]
fn paper_line_seeded() -> Result<(), TestError> {
    check("paper-line", "seeded")
}

#[test]
fn paper_circle_seeded() -> Result<(), TestError> {
    check("paper-circle", "seeded")
}
