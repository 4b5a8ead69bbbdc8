//! The 6-DOF arm end to end: `launch --scenario arm6` (the UR5e from
//! `assets/urdf/ur5e.urdf`, 5 kg payload, joint-space spline) learns in lockstep over
//! iceoryx2 with the real binaries, with both learners, and converges to within
//! [`GAP_PERCENT`] of the reference optimum; the trials are the in-process runner's, bit for
//! bit, and our per-tick code allocates nothing.

use common::config::Learner as LearnerKind;
use common::learning::TrialOutcome;
use common::reports::Summary;
use system_tests::{TempDir, TestError, in_process, run_lockstep_as, serial, unique};

/// Largest `|learned - optimum| / optimum` accepted, percent (measured: seeded 0.002, paper
/// 0.053; a learned time may be below the optimum by the final error `delta`, which the law
/// tolerates up to `learning.beta`).
const GAP_PERCENT: f64 = 0.5;

fn learn(learner: &str) -> Result<Summary, TestError> {
    let dir = TempDir::new(&format!("arm6-{learner}"))?;
    Ok(run_lockstep_as(&dir, &unique("arm6"), "arm6", learner, &[])?.0)
}

fn check(learner: &str, kind: LearnerKind) -> Result<Summary, TestError> {
    let _serial = serial();
    let summary = learn(learner)?;
    assert_eq!(summary.scenario, "arm6");
    assert!(
        summary.converged,
        "{learner}: not converged in {} trials",
        summary.trials_used
    );
    let gap = summary.gap_percent.ok_or("no learned time")?;
    assert!(
        gap.abs() <= GAP_PERCENT,
        "{learner}: learned {:?} s vs optimum {} s: {gap} %",
        summary.learned_time_s,
        summary.optimal_time_s
    );
    let ipc: Vec<TrialOutcome> = summary.trials.iter().map(|t| t.outcome.clone()).collect();
    let reference = in_process("arm6", kind, None)?;
    assert_eq!(ipc.len(), reference.len(), "{learner}: number of trials");
    for (a, b) in ipc.iter().zip(&reference) {
        assert_eq!(
            a, b,
            "{learner}: trial {} differs between IPC and in-process",
            b.trial
        );
    }
    let lp = &summary.loop_;
    assert_eq!((lp.late_commands, lp.faults), (0, 0), "{learner}: {lp:?}");
    for (who, a) in [
        ("plant", &lp.allocations.plant),
        ("controller", &lp.allocations.controller),
    ] {
        assert!(a.measured, "{who}: counting allocator not installed");
        assert_eq!(
            a.ours, 0,
            "{learner}: {who} allocated on its per-tick path: {a:?}"
        );
    }
    println!(
        "arm6, {learner}: optimum {:.6} s, learned {:?} s ({gap:+.3} %), {} trials",
        summary.optimal_time_s, summary.learned_time_s, summary.trials_used
    );
    Ok(summary)
}

#[test]
fn arm6_learns_over_ipc_with_the_paper_law() -> Result<(), TestError> {
    let summary = check("paper", LearnerKind::Paper)?;
    // The law had something to learn: its first trial (accelerate to 0.1, cruise, brake from
    // 0.9) is far from the optimum.
    let first = summary.trials.first().ok_or("no trials")?;
    assert!(
        first.outcome.time_s > 1.05 * summary.optimal_time_s,
        "first trial {} s is already near the optimum {} s",
        first.outcome.time_s,
        summary.optimal_time_s
    );
    Ok(())
}

#[test]
fn arm6_learns_over_ipc_with_the_seeded_learner() -> Result<(), TestError> {
    check("seeded", LearnerKind::Seeded)?;
    Ok(())
}
