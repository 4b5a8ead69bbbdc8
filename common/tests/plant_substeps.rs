//! The plant's RK4 substeps (`loop.substeps`) chosen by convergence, not by habit.
//!
//! The criterion: the trial outcomes of the in-process runner (the same trials as
//! a lockstep run over IPC) change by less than 1e-6 against an integration 4x finer. The
//! scenarios of launch.toml are run as whole learning runs (each with the paper's law and the
//! seeded learner, each to its stop rule, as `run_in_process` does), once with
//! the default substeps and once with 4x as many; every trial's `time_s` (s), `s_end` (path
//! units, and so `delta`), switch points and contact points must agree within 1e-6, with the
//! same number of trials and of contacts. Each trial's outcome depends on the ones before it
//! through the learner, so this is the closed loop's sensitivity to the integration, not one
//! trial's.
//!
//! The largest differences are printed for the default and, when the default is above 1, for
//! one substep fewer, to show the choice is the smallest that passes (printed, not asserted: a
//! smaller count that passes one day means the default may be lowered, not that anything is
//! wrong). The default is 2: at 1 the golden cases pass (at most 1.9e-7 s) but the noisy
//! circle's trials move by up to 4.4e-6 s (its noise makes the learning path sensitive); at 2
//! every scenario is within 2e-7 s (see `common::sim::plant`).

use common::config::{Config, DEFAULT_CONFIG};
use common::constraints::Constraints;
use common::learning::{Learner, PaperLaw, SeededLearner, TrialOutcome};
use common::sim::{TrialController, plant_sim, run_trial};

/// The criterion: s (time), path units (positions).
const TOL: f64 = 1e-6;

/// The refinement the default is checked against.
const FINER: usize = 4;

/// Every scenario shipped in launch.toml, with both learners: the default must hold for all.
const CASES: [(&str, bool); 12] = [
    ("paper-line", false),
    ("paper-circle", false),
    ("paper-line", true),
    ("paper-circle", true),
    ("paper-line-mismatch", false),
    ("paper-line-mismatch", true),
    ("paper-line-noisy", false),
    ("paper-line-noisy", true),
    ("paper-circle-noisy", false),
    ("paper-circle-noisy", true),
    ("arm3-joint", false),
    ("arm3-joint", true),
];

fn config() -> Config {
    Config::from_toml(DEFAULT_CONFIG, "launch.toml").expect("built-in config")
}

/// A whole learning run of `scenario` with `substeps` RK4 steps per tick, as the in-process
/// runner does it (learner plan, trial, update, until the stop rule or the trial budget).
fn learning_run(scenario: &str, seeded: bool, substeps: usize) -> Vec<TrialOutcome> {
    let mut cfg = config();
    cfg.loop_.substeps = substeps;
    let model = cfg.model(scenario, false).expect("model");
    let path = cfg.path(scenario).expect("path");
    let (mut plant, _) = plant_sim(&cfg, scenario).expect("plant");
    let mut ctrl = TrialController::new(model.clone(), path.clone()).expect("controller");
    ctrl.set_tick(1.0 / cfg.loop_.rate_hz);
    let params = cfg.paper_params(Some(scenario));
    let mut learner = if seeded {
        Learner::from_law(Box::new(
            SeededLearner::new(
                Constraints::new(model, path.clone()).expect("constraints"),
                cfg.reference.grid,
                params.beta,
                cfg.learning.contact_backoff,
            )
            .expect("seeded learner"),
        ))
    } else {
        Learner::from_law(Box::new(
            PaperLaw::new(params, path.s0(), path.sf()).expect("paper law"),
        ))
    };
    let max_ticks = (cfg.loop_.max_trial_s * cfg.loop_.rate_hz).ceil().max(1.0) as u64;
    let mut out = Vec::new();
    for k in 1..=cfg.trials(scenario) {
        if learner.converged() {
            break;
        }
        let plan = learner.plan().expect("plan");
        let o =
            run_trial(&mut plant, &mut ctrl, &path, k, &plan, max_ticks, |_, _| {}).expect("trial");
        learner.update(&o);
        out.push(o);
    }
    out
}

/// How far two runs of the same case are apart.
#[derive(Debug, Default, Clone, Copy)]
struct Change {
    trials: (usize, usize),
    /// Trials whose number of switch points, of contacts or whose abort flag differ.
    shape: usize,
    time_s: f64,
    s_end: f64,
    switch: f64,
    contact: f64,
}

impl Change {
    fn of(a: &[TrialOutcome], b: &[TrialOutcome]) -> Self {
        let mut c = Change {
            trials: (a.len(), b.len()),
            ..Change::default()
        };
        for (x, y) in a.iter().zip(b) {
            c.time_s = c.time_s.max((x.time_s - y.time_s).abs());
            c.s_end = c.s_end.max((x.s_end - y.s_end).abs());
            let sx: Vec<f64> = x.switch_points.clone();
            let sy: Vec<f64> = y.switch_points.clone();
            if sx.len() != sy.len()
                || x.contacts.len() != y.contacts.len()
                || x.aborted != y.aborted
            {
                c.shape += 1;
                continue;
            }
            for (p, q) in sx.iter().zip(&sy) {
                c.switch = c.switch.max((p - q).abs());
            }
            for (p, q) in x.contacts.iter().zip(&y.contacts) {
                c.contact = c.contact.max((p - q).abs());
            }
        }
        c
    }

    fn within(&self, tol: f64) -> bool {
        self.trials.0 == self.trials.1
            && self.shape == 0
            && self.time_s < tol
            && self.s_end < tol
            && self.switch < tol
            && self.contact < tol
    }
}

impl std::fmt::Display for Change {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        write!(
            f,
            "trials {} vs {}, differing shape {}; max |diff| time_s {:.2e} s, s_end {:.2e}, \
             switch points {:.2e}, contacts {:.2e}",
            self.trials.0,
            self.trials.1,
            self.shape,
            self.time_s,
            self.s_end,
            self.switch,
            self.contact
        )
    }
}

/// The default substeps give the four golden cases' learning runs within 1e-6 of a 4x finer
/// integration, trial by trial.
#[test]
fn default_substeps_converge_against_four_times_finer() {
    let n = config().loop_.substeps;
    let mut failed = Vec::new();
    for (scenario, seeded) in CASES {
        let coarse = learning_run(scenario, seeded, n);
        let fine = learning_run(scenario, seeded, FINER * n);
        let change = Change::of(&coarse, &fine);
        println!(
            "{scenario}, seeded {seeded}: substeps {n} vs {}: {change}",
            FINER * n
        );
        if n > 1 {
            let fewer = learning_run(scenario, seeded, n - 1);
            let finer = learning_run(scenario, seeded, FINER * (n - 1));
            println!(
                "{scenario}, seeded {seeded}: substeps {} vs {} (printed only): {}",
                n - 1,
                FINER * (n - 1),
                Change::of(&fewer, &finer)
            );
        }
        if !change.within(TOL) {
            failed.push(format!("{scenario}, seeded {seeded}: {change}"));
        }
    }
    assert!(
        failed.is_empty(),
        "substeps {n} vs {}: not within {TOL:e}: {failed:#?}",
        FINER * n
    );
}
