//! The learning laws against the in-process trial runner.

use common::config::{Config, DEFAULT_CONFIG};
use common::constraints::Constraints;
use common::learning::{PaperLaw, PaperParams, Plan, SeededLearner, TrialOutcome};
use common::model::Model;
use common::path::Path;
use common::reference::{GridRows, Profile, Reachability};
use common::sim::{PlantConfig, PlantSim, TrialController, run_trial};

fn optimum(model: &Model, path: &Path) -> Profile {
    let mut cons =
        common::constraints::Constraints::new(model.clone(), path.clone()).expect("constraints");
    Reachability::new(GridRows::new(&mut cons, 1000).expect("grid"))
        .solve()
        .expect("solve")
}

fn setup(scenario: &str) -> (Config, Model, Model, Path) {
    let cfg = Config::from_toml(DEFAULT_CONFIG, "launch.toml").expect("config");
    let model = cfg.model(scenario, false).expect("model");
    let plant = cfg.model(scenario, true).expect("plant");
    let path = cfg.path(scenario).expect("path");
    (cfg, model, plant, path)
}

fn print_row(o: &TrialOutcome, opt: f64) {
    println!(
        "trial {:2} switches {:?} sdot@s1 {:7.4} delta {:+.4} contacts {:?} dev {:.2e} t {:.4} ({:+.2}%)",
        o.trial,
        o.switch_points
            .iter()
            .map(|s| format!("{s:.4}"))
            .collect::<Vec<_>>(),
        o.sdot_at_switch,
        o.delta,
        o.contacts
            .iter()
            .map(|s| format!("{s:.3}"))
            .collect::<Vec<_>>(),
        o.max_path_deviation,
        o.time_s,
        100.0 * (o.time_s / opt - 1.0)
    );
}

fn run_paper(scenario: &str, params: PaperParams, trials: u32) -> (Vec<TrialOutcome>, f64) {
    let (cfg, model, plant_model, path) = setup(scenario);
    let opt = optimum(&model, &path).time;
    let mut plant = PlantSim::new(
        plant_model,
        path.clone(),
        PlantConfig {
            rate_hz: cfg.loop_.rate_hz,
            substeps: cfg.loop_.substeps,
        },
    );
    let mut ctrl = TrialController::new(model, path.clone()).expect("controller");
    let mut law = PaperLaw::new(params, path.s0(), path.sf()).expect("law");
    let mut out = Vec::new();
    for k in 1..=trials {
        let seq = law.sequence().expect("sequence");
        let o = run_trial(
            &mut plant,
            &mut ctrl,
            &path,
            k,
            &Plan::Sequence(seq),
            3000,
            |_, _| {},
        )
        .expect("trial");
        print_row(&o, opt);
        law.update(&o);
        out.push(o);
        if law.converged() {
            break;
        }
    }
    (out, opt)
}

/// Paper's line, alpha = 0.1, gamma across the paper's range: a trial within the first 6 stops
/// within beta of sf and within 0.3 % of the reference optimum (the target, measured).
#[test]
fn paper_law_on_the_line() {
    let mut met = Vec::new();
    for gamma in [0.75, 0.8, 0.85, 0.9] {
        println!("gamma = {gamma}");
        let params = PaperParams {
            alpha: 0.1,
            gamma,
            ..PaperParams::default()
        };
        let (out, opt) = run_paper("paper-line", params, 10);
        let hit = out
            .iter()
            .take(6)
            .find(|o| o.delta.abs() < params.beta && !o.contact() && o.time_s <= opt * 1.003);
        println!(
            "optimum {opt:.4}: within 0.3 % and beta by trial 6: {:?}",
            hit.map(|o| o.trial)
        );
        met.push((gamma, hit.is_some()));
        // Every trial stays on the path (exact plant, tracking feedback) and ends stopped.
        for o in &out {
            assert!(
                !o.aborted && !o.contact(),
                "trial {} aborted or left the feasible region",
                o.trial
            );
            assert!(
                o.max_path_deviation < 1e-3,
                "trial {} deviates {}",
                o.trial,
                o.max_path_deviation
            );
        }
        let last = out.last().expect("trials");
        assert!(
            last.delta.abs() < params.beta,
            "gamma {gamma}: final error {}",
            last.delta
        );
        // A final error of up to beta = 0.005 moves the stop, and with it the time, by up to
        // about 0.4 % (the line's last deceleration covers half the path in half the time).
        assert!(
            (last.time_s / opt - 1.0).abs() < 0.005,
            "gamma {gamma}: final time {} vs {opt}",
            last.time_s
        );
    }
    println!("target met per gamma: {met:?}");
    assert!(
        met.iter().any(|(_, ok)| *ok),
        "no gamma in 0.75..0.9 met the 6-trial target: {met:?}"
    );
}

/// Paper's circle, alpha = 0.08: contact is detected and the law splits there (section 4).
/// The 30-trial target (within 1.3 % of the optimum) is reported, not yet met: see the issue note.
#[test]
fn paper_law_on_the_circle_detects_contact_and_splits() {
    let (cfg, model, plant_model, path) = setup("paper-circle");
    let params = cfg.paper_params(Some("paper-circle"));
    let opt = optimum(&model, &path).time;
    let mut plant = PlantSim::new(
        plant_model,
        path.clone(),
        PlantConfig {
            rate_hz: cfg.loop_.rate_hz,
            substeps: cfg.loop_.substeps,
        },
    );
    let mut ctrl = TrialController::new(model, path.clone()).expect("controller");
    let mut law = PaperLaw::new(params, path.s0(), path.sf()).expect("law");
    let mut split_seen = false;
    let mut contact_seen = false;
    let mut best = f64::INFINITY;
    for k in 1..=30 {
        let seq = law.sequence().expect("sequence");
        let o = run_trial(
            &mut plant,
            &mut ctrl,
            &path,
            k,
            &Plan::Sequence(seq),
            3000,
            |_, _| {},
        )
        .expect("trial");
        print_row(&o, opt);
        contact_seen |= o.contact();
        if !o.contact() && !o.aborted && o.delta.abs() < params.beta {
            best = best.min(o.time_s);
        }
        law.update(&o);
        if o.contact() || law.split().is_some() {
            split_seen |= law.split().is_some();
        }
    }
    println!(
        "circle: optimum {opt:.4} s, best contact-free trial within beta {best:.4} s ({:+.2} %)",
        100.0 * (best / opt - 1.0)
    );
    assert!(contact_seen, "the circle's first trials must touch the MVC");
    assert!(split_seen, "the law must split at the contact point");
}

fn run_seeded(scenario: &str, max_trials: u32) -> (Vec<TrialOutcome>, f64, f64) {
    let (cfg, model, plant_model, path) = setup(scenario);
    let opt = optimum(&model, &path).time;
    let plant_opt = optimum(&plant_model, &path).time;
    let mut plant = PlantSim::new(
        plant_model,
        path.clone(),
        PlantConfig {
            rate_hz: cfg.loop_.rate_hz,
            substeps: cfg.loop_.substeps,
        },
    );
    let mut ctrl = TrialController::new(model.clone(), path.clone()).expect("controller");
    let cons = Constraints::new(model, path.clone()).expect("constraints");
    let mut learner = SeededLearner::new(
        cons,
        cfg.reference.grid,
        cfg.learning.beta,
        cfg.learning.contact_backoff,
    )
    .expect("seed");
    let mut out = Vec::new();
    for k in 1..=max_trials {
        let plan = learner.plan().expect("plan");
        let o = run_trial(&mut plant, &mut ctrl, &path, k, &plan, 3000, |_, _| {}).expect("trial");
        print_row(&o, plant_opt);
        learner.update(&o);
        out.push(o);
    }
    (out, opt, plant_opt)
}

/// Best trial that stopped within beta of sf without contact.
fn best(out: &[TrialOutcome], beta: f64) -> Option<&TrialOutcome> {
    out.iter()
        .filter(|o| !o.contact() && !o.aborted && o.delta.abs() < beta)
        .min_by(|a, b| a.time_s.total_cmp(&b.time_s))
}

/// The model-seeded learner on exact plants (the targets: line within 0.1 % in at
/// most 4 trials, circle within 0.5 % in at most 12).
#[test]
fn seeded_learner_on_exact_plants() {
    for (scenario, max_trials, target) in [("paper-line", 4, 0.001), ("paper-circle", 12, 0.005)] {
        let (out, opt, _) = run_seeded(scenario, max_trials);
        let b = best(&out, 0.005).expect("a trial within beta");
        let gap = b.time_s / opt - 1.0;
        println!(
            "{scenario}: seeded best trial {} t = {:.5} s vs optimum {opt:.5} s ({:+.3} %), delta {:+.4}",
            b.trial,
            b.time_s,
            100.0 * gap,
            b.delta
        );
        assert!(
            gap.abs() < target,
            "{scenario}: gap {gap} vs target {target}"
        );
    }
}

/// Plant heavier than the model (payload +20 %, link inertias -10 %): the seeded learner still
/// stops at sf within beta; the gap is measured against the plant's own optimum.
#[test]
fn seeded_learner_with_model_mismatch() {
    let (out, opt, plant_opt) = run_seeded("paper-line-mismatch", 8);
    let b = best(&out, 0.005).expect("a trial within beta");
    println!(
        "mismatch: model optimum {opt:.5} s, plant optimum {plant_opt:.5} s, best trial {} t = {:.5} s ({:+.3} % above the plant's optimum), delta {:+.4}",
        b.trial,
        b.time_s,
        100.0 * (b.time_s / plant_opt - 1.0),
        b.delta
    );
    let last = out.last().expect("trials");
    assert!(
        !last.contact() && last.delta.abs() < 0.005,
        "last trial: delta {} contacts {:?}",
        last.delta,
        last.contacts
    );
}
