//! The learning laws against the in-process trial runner.

use common::config::{Config, DEFAULT_CONFIG};
use common::constraints::Constraints;
use common::learning::{
    Learner, PaperLaw, PaperParams, Plan, SeededLearner, Sequence, TrialOutcome,
};
use common::model::Model;
use common::path::Path;
use common::reference::{GridRows, Profile, Reachability};
use common::sim::{PlantConfig, PlantSim, TrialController, plant_sim, run_trial, run_trial_end};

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

/// A run as a user gets it: the scenario's plant (mismatch, noise), the scenario's learning
/// parameters, trials until the learner's stop rule or the scenario's budget.
struct Run {
    out: Vec<TrialOutcome>,
    converged: bool,
    beta: f64,
    /// The reference optimum (the controller's model), s.
    opt: f64,
    /// The plant's own: its model's optimum plus the command delay, s.
    plant_opt: f64,
    /// Whether the paper's law split (section 4).
    split: bool,
}

impl Run {
    /// The learned trial: the latest among the first `n` that stopped within beta without
    /// contact.
    fn learned_by(&self, n: usize) -> Option<&TrialOutcome> {
        self.out
            .iter()
            .take(n)
            .rev()
            .find(|o| !o.contact() && !o.aborted && o.delta.abs() < self.beta)
    }

    fn gap(&self, o: &TrialOutcome) -> f64 {
        100.0 * (o.time_s / self.opt - 1.0)
    }

    fn plant_gap(&self, o: &TrialOutcome) -> f64 {
        100.0 * (o.time_s / self.plant_opt - 1.0)
    }
}

fn run(scenario: &str, seeded: bool) -> Run {
    let cfg = Config::from_toml(DEFAULT_CONFIG, "launch.toml").expect("config");
    run_with(&cfg, scenario, seeded)
}

fn run_with(cfg: &Config, scenario: &str, seeded: bool) -> Run {
    run_filtered(cfg, scenario, seeded, true)
}

fn run_filtered(cfg: &Config, scenario: &str, seeded: bool, filter: bool) -> Run {
    let model = cfg.model(scenario, false).expect("model");
    let plant_model = cfg.model(scenario, true).expect("plant");
    let path = cfg.path(scenario).expect("path");
    let opt = optimum(&model, &path).time;
    let delay = cfg
        .scenario(scenario)
        .expect("scenario")
        .plant_noise
        .delay_s(cfg.loop_.rate_hz);
    let plant_opt = optimum(&plant_model, &path).time + delay;
    let (mut plant, _) = plant_sim(cfg, scenario).expect("plant");
    let mut ctrl = TrialController::new(model.clone(), path.clone()).expect("controller");
    ctrl.set_state_filter(filter);
    ctrl.set_command_delay(
        cfg.scenario(scenario)
            .expect("scenario")
            .command_delay_ticks,
    );
    let params = cfg.paper_params(Some(scenario));
    let mut learner = if seeded {
        Learner::from_law(Box::new(
            SeededLearner::new(
                Constraints::new(model, path.clone()).expect("constraints"),
                cfg.reference.grid,
                params.beta,
                cfg.learning.contact_backoff,
            )
            .expect("seed"),
        ))
    } else {
        Learner::from_law(Box::new(
            PaperLaw::new(params, path.s0(), path.sf()).expect("law"),
        ))
    };
    let max_ticks = (cfg.loop_.max_trial_s * cfg.loop_.rate_hz).ceil() as u64;
    let mut out = Vec::new();
    let mut split = false;
    println!("{scenario}, seeded {seeded}:");
    for k in 1..=cfg.trials(scenario) {
        let plan = learner.plan().expect("plan");
        // As the processes: a trial the controller fails on (far past the end) is not
        // learned from; the next one repeats the plan.
        let (o, end) = run_trial_end(&mut plant, &mut ctrl, &path, k, &plan, max_ticks, |_, _| {})
            .expect("trial");
        print_row(&o, opt);
        if o.learnable(end) {
            learner.update(&o);
        }
        out.push(o);
        if let Some(p) = learner.law::<PaperLaw>() {
            split |= p.split().is_some();
        }
        if learner.converged() {
            break;
        }
    }
    Run {
        out,
        converged: learner.converged(),
        beta: params.beta,
        opt,
        plant_opt,
        split,
    }
}

/// Paper's circle, alpha = 0.08 (Table 4; the targets: within 1.3 % of the optimum by
/// trial 20, within 0.5 % at its stop within 30 trials): the first trials touch the MVC, the
/// law splits, and its stop rule ends the run within the budget with the cruise closed.
#[test]
fn paper_law_on_the_circle_splits_and_converges() {
    let r = run("paper-circle", false);
    assert!(
        r.out.iter().take(6).any(|o| o.contact()),
        "the circle's first trials must touch the MVC"
    );
    assert!(r.split, "the law must split at the contact point");
    let by20 = r.learned_by(20).expect("a learned trial by trial 20");
    println!(
        "learned by trial 20: trial {} {:+.3} %",
        by20.trial,
        r.gap(by20)
    );
    assert!(r.gap(by20) <= 1.3, "by trial 20: {:+.3} %", r.gap(by20));
    assert!(r.converged, "no stop within {} trials", r.out.len());
    let last = r.out.last().expect("trials");
    assert!(
        !last.contact() && last.delta.abs() < r.beta,
        "the stop trial is not feasible"
    );
    println!("stop: trial {} {:+.3} %", last.trial, r.gap(last));
    assert!(
        r.gap(last).abs() <= 0.5,
        "at the stop: {:+.3} %",
        r.gap(last)
    );
}

/// The model-seeded learner on exact plants, run to its stop rule, against the targets:
/// line within 0.05 % at its stop in at most 3 trials; circle within 0.2 % in at most 6 (the
/// torque given up after a contact only on the arc where it happened).
#[test]
fn seeded_learner_on_exact_plants_stops_when_done() {
    let line = run("paper-line", true);
    let last = line.out.last().expect("trials");
    println!(
        "line: stop at trial {} {:+.3} %",
        last.trial,
        line.gap(last)
    );
    assert!(
        line.converged && line.out.len() <= 3,
        "line: {} trials",
        line.out.len()
    );
    assert!(
        line.gap(last).abs() <= 0.05,
        "line: {:+.3} %",
        line.gap(last)
    );

    let circle = run("paper-circle", true);
    let last = circle.out.last().expect("trials");
    println!(
        "circle: stop at trial {} {:+.3} %",
        last.trial,
        circle.gap(last)
    );
    assert!(
        circle.converged && circle.out.len() <= 6,
        "circle: {} trials",
        circle.out.len()
    );
    assert!(!last.contact() && last.delta.abs() < circle.beta);
    assert!(
        circle.gap(last).abs() <= 0.2,
        "circle: {:+.3} %",
        circle.gap(last)
    );
}

/// Plant heavier than the model (payload +20 %, link inertias -10 %): the seeded learner stops
/// within 0.1 % of the plant's own optimum in at most 4 trials (the target).
#[test]
fn seeded_learner_with_model_mismatch() {
    let r = run("paper-line-mismatch", true);
    let last = r.out.last().expect("trials");
    println!(
        "mismatch: model optimum {:.5} s, plant optimum {:.5} s, stop at trial {} ({:+.3} % vs the plant's)",
        r.opt,
        r.plant_opt,
        last.trial,
        r.plant_gap(last)
    );
    assert!(r.converged && r.out.len() <= 4, "{} trials", r.out.len());
    assert!(!last.contact() && last.delta.abs() < r.beta);
    assert!(
        r.plant_gap(last).abs() <= 0.1,
        "{:+.3} %",
        r.plant_gap(last)
    );
}

/// The noisy plants (encoder noise, one tick of delay, torque ripple): both learners stop by
/// their own rule within the budget, on a trial that stopped within beta without contact. The
/// figures (percent above the plant's optimum) are printed; the seeded learner's noisy targets
/// are checked in `state_filter_on_the_noisy_plants`.
#[test]
fn both_learners_converge_on_the_noisy_plants() {
    for scenario in ["paper-line-noisy", "paper-circle-noisy"] {
        for seeded in [false, true] {
            let r = run(scenario, seeded);
            let last = r.out.last().expect("trials");
            println!(
                "{scenario}, seeded {seeded}: stop at trial {} ({:+.3} % vs the model's optimum, {:+.3} % vs the plant's)",
                last.trial,
                r.gap(last),
                r.plant_gap(last)
            );
            assert!(
                r.converged,
                "{scenario}, seeded {seeded}: no stop in {} trials",
                r.out.len()
            );
            assert!(!last.contact() && last.delta.abs() < r.beta);
        }
    }
}

/// Paper's line with the default parameters, run to the law's stop rule (cruise closed and
/// `|delta| < beta`): the learned motion after 6 trials is within 0.3 % of the optimum (the
/// issue's target, Table 2), and so is the trial it stops on.
#[test]
fn paper_law_on_the_line_stops_when_done() {
    let r = run("paper-line", false);
    let by6 = r.learned_by(6).expect("a learned trial by trial 6");
    println!(
        "learned by trial 6: trial {} {:+.3} %",
        by6.trial,
        r.gap(by6)
    );
    assert!(r.gap(by6).abs() <= 0.3, "by trial 6: {:+.3} %", r.gap(by6));
    assert!(r.converged, "no stop within {} trials", r.out.len());
    let last = r.out.last().expect("trials");
    println!("stop: trial {} {:+.3} %", last.trial, r.gap(last));
    assert!(!last.contact() && last.delta.abs() < r.beta);
    assert!(
        r.gap(last).abs() <= 0.3,
        "at the stop: {:+.3} %",
        r.gap(last)
    );
}

/// A one-tick command delay and nothing else: with the controller predicting over it
/// (`command_delay_ticks = 1`) the seeded learner reaches the delayed plant's own optimum (its
/// model's plus the tick it holds at rest; measured +0.004 %) in at most 3 trials; without it,
/// every switch acts a tick late and the learned motion stays further above (measured
/// +0.08 %, 4 trials).
#[test]
fn command_delay_compensation_reaches_the_delayed_plants_optimum() {
    let noisy = "plant_noise = { q_std = 1e-4, qd_std = 1e-2, delay_ticks = 1, ripple = 0.01, \
                 ripple_periods = 20.0, seed = 1 }\ncommand_delay_ticks = 1";
    assert!(
        DEFAULT_CONFIG.contains(noisy),
        "the noisy scenarios changed"
    );
    let gap = |compensate: u32| {
        let toml = DEFAULT_CONFIG.replace(
            noisy,
            &format!(
                "plant_noise = {{ delay_ticks = 1, seed = 1 }}\ncommand_delay_ticks = {compensate}"
            ),
        );
        let cfg = Config::from_toml(&toml, "launch.toml").expect("config");
        let r = run_with(&cfg, "paper-line-noisy", true);
        let last = r.out.last().expect("trials");
        assert!(r.converged, "compensate {compensate}: no stop");
        println!(
            "delay 1, compensate {compensate}: {} trials, {:+.4} % vs the plant's optimum",
            r.out.len(),
            r.plant_gap(last)
        );
        (r.out.len(), r.plant_gap(last))
    };
    let (trials, with) = gap(1);
    let (_, without) = gap(0);
    assert!(
        trials <= 3 && with.abs() < 0.02,
        "{trials} trials, {with} %"
    );
    assert!(
        without > with + 0.02,
        "compensated {with} %, not {without} %"
    );
}

/// The noisy plants with the controller's state filter (noise measured at rest, model-based
/// Kalman filter): the seeded learner stops within 0.5 % of the plant's own optimum in at most
/// 6 trials on the line and on the circle (the target; measured +0.105 % in 3 and
/// +0.027 % in 6), where the raw readings give +0.631 % and +0.593 %. On an exact plant the
/// filter never engages (nothing measured at rest) and the raw and filtered runs are the same.
#[test]
fn state_filter_on_the_noisy_plants() {
    let cfg = Config::from_toml(DEFAULT_CONFIG, "launch.toml").expect("config");
    for scenario in ["paper-line-noisy", "paper-circle-noisy"] {
        let f = run_filtered(&cfg, scenario, true, true);
        let raw = run_filtered(&cfg, scenario, true, false);
        let (last, last_raw) = (
            f.out.last().expect("trials"),
            raw.out.last().expect("trials"),
        );
        println!(
            "{scenario}: filtered {} trials {:+.3} %, raw {} trials {:+.3} % (vs the plant's optimum)",
            f.out.len(),
            f.plant_gap(last),
            raw.out.len(),
            raw.plant_gap(last_raw)
        );
        assert!(
            f.converged && f.out.len() <= 6,
            "{scenario}: {} trials",
            f.out.len()
        );
        assert!(!last.contact() && last.delta.abs() < f.beta);
        assert!(
            f.plant_gap(last) <= 0.5,
            "{scenario}: {:+.3} %",
            f.plant_gap(last)
        );
        assert!(
            f.plant_gap(last) < raw.plant_gap(last_raw) - 0.2,
            "{scenario}: the filter does not help"
        );
    }
    // The exact plant: bit-identical with and without the filter.
    let f = run_filtered(&cfg, "paper-line", true, true);
    let raw = run_filtered(&cfg, "paper-line", true, false);
    assert_eq!(f.out, raw.out);
    let model = cfg.model("paper-line", false).expect("model");
    let path = cfg.path("paper-line").expect("path");
    let (mut plant, _) = plant_sim(&cfg, "paper-line").expect("plant");
    let mut ctrl = TrialController::new(model, path.clone()).expect("controller");
    let plan = Plan::Sequence(Sequence::single(0.4, 0.5).expect("sequence"));
    run_trial_end(&mut plant, &mut ctrl, &path, 1, &plan, 2000, |_, _| {}).expect("trial");
    assert!(!ctrl.state_filter_active());
    assert_eq!(ctrl.measured_noise(0), (0.0, 0.0));
    // The noisy plant: noise measured at rest, the filter runs.
    let model = cfg.model("paper-line-noisy", false).expect("model");
    let (mut plant, _) = plant_sim(&cfg, "paper-line-noisy").expect("plant");
    let mut ctrl = TrialController::new(model, path.clone()).expect("controller");
    ctrl.set_command_delay(1);
    run_trial_end(&mut plant, &mut ctrl, &path, 1, &plan, 2000, |_, _| {}).expect("trial");
    assert!(ctrl.state_filter_active());
    let (sp, sv) = ctrl.measured_noise(0);
    assert!(sp > 0.0 && sv > 0.0, "{sp} {sv}");
}

/// The seeded learner keeps its last two solves (the update solves the next plan to predict
/// its gain; the next plan is that solve): every plan it gives from its memo is the plan a
/// learner without one solves from scratch (the same state, serialized and read back, its
/// model attached again), over the trials of the circle, contacts and back-offs included.
#[test]
fn the_seeded_learners_memo_gives_the_plans_it_would_solve() {
    let (cfg, model, _, path) = setup("paper-circle");
    let (mut plant, _) = plant_sim(&cfg, "paper-circle").expect("plant");
    let mut ctrl = TrialController::new(model.clone(), path.clone()).expect("controller");
    let cons = || Constraints::new(model.clone(), path.clone()).expect("constraints");
    let params = cfg.paper_params(Some("paper-circle"));
    let mut learner = SeededLearner::new(
        cons(),
        cfg.reference.grid,
        params.beta,
        cfg.learning.contact_backoff,
    )
    .expect("seed");
    let max_ticks = (cfg.loop_.max_trial_s * cfg.loop_.rate_hz).ceil() as u64;
    let mut contacts = 0;
    for k in 1..=8 {
        let plan = learner.plan().expect("plan");
        let text = serde_json::to_string(&learner).expect("serialize");
        let mut fresh: SeededLearner = serde_json::from_str(&text).expect("read back");
        fresh.attach(cons());
        assert_eq!(plan, fresh.plan().expect("fresh plan"), "trial {k}");
        let (o, end) = run_trial_end(&mut plant, &mut ctrl, &path, k, &plan, max_ticks, |_, _| {})
            .expect("trial");
        contacts += usize::from(o.contact());
        if o.learnable(end) {
            learner.update(&o);
        }
        if learner.converged() {
            break;
        }
    }
    assert!(contacts > 0, "the circle's trials back off after a contact");
}

/// The reference optimum the controller solves for the gaps, handed to the seeded learner
/// (`remember_reference`), is its first plan bit for bit: the same plan as a learner that
/// solves it itself, on the line and on the circle (the circle's second plan, after a
/// contact, is solved and equal too). A profile on another grid is refused by name.
#[test]
fn the_reference_optimum_is_the_seeded_learners_first_plan() {
    for scenario in ["paper-line", "paper-circle"] {
        let (cfg, model, _, path) = setup(scenario);
        let cons = || Constraints::new(model.clone(), path.clone()).expect("constraints");
        let beta = cfg.paper_params(Some(scenario)).beta;
        let new = || {
            SeededLearner::new(
                cons(),
                cfg.reference.grid,
                beta,
                cfg.learning.contact_backoff,
            )
            .expect("seed")
        };
        let reference =
            Reachability::new(GridRows::new(&mut cons(), cfg.reference.grid).expect("rows"))
                .solve()
                .expect("reference");
        let (mut given, mut solving) = (new(), new());
        given.remember_reference(&reference).expect("on the grid");
        let plan = given.plan().expect("plan");
        assert_eq!(plan, solving.plan().expect("solved plan"), "{scenario}");
        let (mut plant, _) = plant_sim(&cfg, scenario).expect("plant");
        let mut ctrl = TrialController::new(model.clone(), path.clone()).expect("controller");
        let max_ticks = (cfg.loop_.max_trial_s * cfg.loop_.rate_hz).ceil() as u64;
        let (o, _) = run_trial_end(&mut plant, &mut ctrl, &path, 1, &plan, max_ticks, |_, _| {})
            .expect("trial");
        given.update(&o);
        solving.update(&o);
        assert_eq!(
            given.plan().expect("second plan"),
            solving.plan().expect("second solved plan"),
            "{scenario}"
        );

        let coarse = Reachability::new(
            GridRows::new(&mut cons(), cfg.reference.grid / 2).expect("coarse rows"),
        )
        .solve()
        .expect("coarse reference");
        let err = new()
            .remember_reference(&coarse)
            .expect_err("another grid")
            .to_string();
        assert!(
            err.contains("reference profile") && err.contains("points"),
            "{err}"
        );
    }
}

/// However a trial controller's plan rows are computed, it gives the same trials, bit for
/// bit, as one that computes them as the first plan reaches them: before the first trial
/// (`prefill_plan_rows`, what a sweep does once per model and path), and on another thread as
/// a job handed over (`plan_rows_job`, `set_plan_rows`, what the controller process does while
/// it opens its ports). The paper's law on the line and on the circle.
#[test]
fn plan_rows_computed_any_way_give_the_same_trials() {
    for scenario in ["paper-line", "paper-circle"] {
        let (cfg, model, _, path) = setup(scenario);
        let max_ticks = (cfg.loop_.max_trial_s * cfg.loop_.rate_hz).ceil() as u64;
        let run = |way: &str| -> Vec<TrialOutcome> {
            let (mut plant, _) = plant_sim(&cfg, scenario).expect("plant");
            let mut ctrl = TrialController::new(model.clone(), path.clone()).expect("controller");
            match way {
                "lazy" => {}
                "prefill" => ctrl.prefill_plan_rows(),
                "job" => {
                    let job = ctrl.plan_rows_job();
                    let rows = std::thread::spawn(move || job.run())
                        .join()
                        .expect("the job's thread");
                    assert_eq!(ctrl.set_plan_rows(rows.clone()), Ok(true));
                    // Taken once: a controller with rows keeps its own.
                    assert_eq!(ctrl.set_plan_rows(rows), Ok(false));
                }
                _ => unreachable!("{way}"),
            }
            let params = cfg.paper_params(Some(scenario));
            let mut law = PaperLaw::new(params, path.s0(), path.sf()).expect("law");
            let mut out = Vec::new();
            for k in 1..=cfg.trials(scenario) {
                let plan = Plan::Sequence(law.sequence().expect("plan"));
                let (o, end) =
                    run_trial_end(&mut plant, &mut ctrl, &path, k, &plan, max_ticks, |_, _| {})
                        .expect("trial");
                if o.learnable(end) {
                    law.update(&o);
                }
                out.push(o);
                if law.converged() {
                    break;
                }
            }
            out
        };
        let lazy = run("lazy");
        assert!(lazy.len() >= 5, "{scenario}: {} trials", lazy.len());
        for way in ["prefill", "job"] {
            assert_eq!(lazy, run(way), "{scenario}, plan rows {way}");
        }
    }
}

/// Plan rows are refused by a controller of another path (or model): they would plan the
/// wrong robot.
#[test]
fn plan_rows_of_another_path_are_refused() {
    let (_, model, _, line) = setup("paper-line");
    let (_, _, _, circle) = setup("paper-circle");
    let of_line = TrialController::new(model.clone(), line)
        .expect("controller")
        .plan_rows_job()
        .run();
    let mut on_circle = TrialController::new(model, circle).expect("controller");
    let err = on_circle.set_plan_rows(of_line).expect_err("refused");
    assert!(
        err.to_string().contains("another model, path or grid"),
        "{err}"
    );
}

/// `TrialController::warm` (the realtime controller calls it before each sample) changes no
/// command: two controllers answer the same samples of a whole trial, one warmed before each
/// step (a warm at the last `s`, then the step at the new one), and their torques agree to
/// the bit. On both paper paths, the circle with its contacts with the MVC.
#[test]
fn warming_the_controller_changes_no_command() {
    for scenario in ["paper-line", "paper-circle"] {
        let (cfg, model, _, path) = setup(scenario);
        let law = PaperLaw::new(cfg.paper_params(Some(scenario)), path.s0(), path.sf())
            .expect("paper law");
        let plan = Plan::Sequence(law.sequence().expect("sequence"));
        let (mut plant, _) = plant_sim(&cfg, scenario).expect("plant");
        let mut cold = TrialController::new(model.clone(), path.clone()).expect("controller");
        let mut warm = TrialController::new(model, path.clone()).expect("controller");
        plant.reset_on_path(&path, path.s0(), 1).expect("reset");
        cold.begin_plan(1, &plan);
        warm.begin_plan(1, &plan);
        let mut ticks = 0;
        loop {
            let sample = plant.sample().expect("sample");
            let (c, info) = cold.step(&sample).expect("step");
            warm.warm();
            let (w, _) = warm.step(&sample).expect("warmed step");
            let bits = |t: &[f64]| t.iter().map(|v| v.to_bits()).collect::<Vec<_>>();
            assert_eq!(
                bits(c.torques().expect("torques")),
                bits(w.torques().expect("torques")),
                "{scenario}, tick {ticks}"
            );
            ticks += 1;
            if info.done || ticks > 2000 {
                break;
            }
            plant.apply(&c).expect("apply");
            plant.tick().expect("tick");
        }
        assert!(ticks > 100, "{scenario}: {ticks} ticks");
        println!("{scenario}: {ticks} commands the same bits, warmed or not");
    }
}
