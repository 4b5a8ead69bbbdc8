//! One experiment, as both the controller process and the in-process reference runner build
//! it: the scenario's models and path, the reference optimum, the trial controller, the
//! learner, and the trial loop.
//!
//! Everything that decides the bits of a trial is built here (and in [`plant_sim`] for
//! the plant), once, for both: so a lockstep run over iceoryx2 and [`run_in_process`]
//! ([`common::sim::run_trial`] on the same structs) give `==` outcomes, which the system
//! tests check.
//!
//! The trial loop ([`learn`]): trial `k` runs the learner's plan; after it the table row is
//! taken (before the update, as [`Learner::table_row`] requires), the learner updates, the
//! identification ([`common::learning::identify`]) adds the trial's samples and may replace
//! the model (the learner and the trial controller then work on the identified one), and the
//! loop stops after `trials` trials or when the learner has converged (unless told to run
//! them all).

use anyhow::{Context, Result};
use common::config::{Config, ExperimentArgs, RunArgs};
use common::constraints::Constraints;
use common::learning::{
    History, Identifier, LawContext, Learner, LearnerKind, Plan, TrialLog, TrialRecord,
};
use common::messages::MAX_JOINTS;
use common::model::{MAX_DOF, Model};
use common::path::Path;
use common::reference::Profile;
use common::sim::{Allocation, TrialController, plant_sim, run_trial_end};

/// The experiment of one scenario.
#[derive(Debug, Clone)]
pub struct Experiment {
    /// The configuration, overrides applied.
    pub cfg: Config,
    /// Scenario name.
    pub scenario: String,
    /// Learning law.
    pub learner: LearnerKind,
    /// Largest number of trials.
    pub trials: u32,
    /// The controller's model.
    pub model: Model,
    /// The path.
    pub path: Path,
    /// Reference optimum of the controller's model (what gaps are measured against).
    pub profile: Profile,
    /// Longest trial in ticks (`loop.max_trial_s * loop.rate_hz`).
    pub max_ticks: u64,
    /// Final-error tolerance, path units (the scenario's `beta`).
    pub beta: f64,
    /// The redundant case's torque solver (the active set; clarabel for cross-checks).
    pub allocation: Allocation,
}

impl Experiment {
    /// Builds the experiment from a loaded configuration and the command line's choices
    /// (`--trials` is range-checked by its parser, the configuration's trials by
    /// [`Config::validate`]).
    pub fn new(mut cfg: Config, exp: &ExperimentArgs, run: &RunArgs) -> Result<Self> {
        cfg.apply(exp, run);
        let scenario = exp.scenario_in(&cfg);
        cfg.scenario(&scenario)?;
        let trials = run.trials.unwrap_or_else(|| cfg.trials(&scenario));
        // The model comes back with the speed reference the optimum's viscous friction rows
        // were exact at: the learners and the trial controller see the same rows.
        let path = cfg.path(&scenario)?;
        let solved = crate::plan::solve_model(
            cfg.model(&scenario, false)?,
            &path,
            cfg.reference.grid,
            &scenario,
        )?;
        let (model, profile) = (solved.model, solved.profile);
        let max_ticks = (cfg.loop_.max_trial_s * cfg.loop_.rate_hz).ceil().max(1.0) as u64;
        let beta = cfg.paper_params(Some(&scenario)).beta;
        Ok(Self {
            learner: cfg.learning.learner,
            cfg,
            scenario,
            trials,
            model,
            path,
            profile,
            max_ticks,
            beta,
            allocation: Allocation::default(),
        })
    }

    /// The trial controller (the controller's model, the plant's tick period).
    pub fn trial_controller(&self) -> Result<TrialController> {
        let mut ctrl = TrialController::new(self.model.clone(), self.path.clone())
            .with_context(|| format!("the trial controller of scenario `{}`", self.scenario))?;
        ctrl.set_tick(1.0 / self.cfg.loop_.rate_hz);
        let sc = self.cfg.scenario(&self.scenario)?;
        ctrl.set_command_delay(sc.command_delay_ticks);
        ctrl.set_state_filter(sc.state_filter);
        ctrl.set_path_tolerance(self.cfg.path_tolerance(&self.scenario));
        ctrl.set_allocation(self.allocation)
            .with_context(|| format!("the torque allocation of scenario `{}`", self.scenario))?;
        // Every sample of a trial, for the identification: the trial's longest run plus its
        // first sample.
        ctrl.set_log_capacity(
            usize::try_from(self.max_ticks)
                .unwrap_or(usize::MAX)
                .saturating_add(1),
        );
        Ok(ctrl)
    }

    /// The identification of the controller's model from the trials (`None` for a kind it
    /// does not parameterise: the dual arm, the planar arms).
    pub fn identifier(&self) -> Option<Identifier> {
        Identifier::new(&self.model, 1.0 / self.cfg.loop_.rate_hz)
    }

    fn constraints(&self) -> Result<Constraints> {
        Constraints::new(self.model.clone(), self.path.clone())
            .with_context(|| format!("the constraints of scenario `{}`", self.scenario))
    }

    /// A fresh learner of the configured kind (a seeded one takes the reference optimum
    /// solved above as its first plan: it is not solved again).
    pub fn new_learner(&self) -> Result<Learner> {
        let constraints = self.constraints()?;
        let ctx = LawContext {
            params: self.cfg.paper_params(Some(&self.scenario)),
            s0: self.path.s0(),
            sf: self.path.sf(),
            constraints: &constraints,
            grid: self.cfg.reference.grid,
            contact_backoff: self.cfg.learning.contact_backoff,
            reference: Some(&self.profile),
        };
        Ok(Learner::new(self.learner, &ctx)?)
    }

    /// Re-attaches what a deserialized learner does not carry (the controller's model).
    pub fn attach(&self, learner: &mut Learner) -> Result<()> {
        learner.attach(self.constraints()?);
        Ok(())
    }

    /// Joint positions at the path start (what the controller asks the plant to reset to),
    /// and their number; velocities are zero.
    pub fn start_joints(&self) -> Result<([f64; MAX_JOINTS], usize)> {
        let s0 = self.path.s0();
        let gp = self
            .model
            .gen_on_path(&self.path.at(s0), s0)
            .with_context(|| format!("the start of scenario `{}`'s path", self.scenario))?;
        let mut q = [0.0; MAX_JOINTS];
        let mut qd = [0.0; MAX_JOINTS];
        self.model
            .joints_from_gen(&gp.g, &[0.0; MAX_DOF], &mut q, &mut qd)
            .context("joint positions at the path start")?;
        Ok((q, self.model.joints()))
    }

    /// The learning state file (`output.dir/<instance>-<scenario>-<learner>.json`: one per
    /// instance, so that two instances run from one folder keep theirs apart).
    pub fn state_path(&self) -> std::path::PathBuf {
        std::path::Path::new(&self.cfg.output.dir).join(format!(
            "{}-{}-{}.json",
            self.cfg.ipc.instance,
            self.scenario,
            self.learner.name()
        ))
    }

    /// The recording written when no viewer is found (`auto`): `output.dir/<instance>-
    /// <scenario>.rrd`, or, resuming after trial `k`, `...<scenario>.from-trial-<k+1>.rrd`,
    /// so that a resumed run never overwrites the recording of the trials before it.
    pub fn fallback_rrd(&self, resumed_trials: u32) -> std::path::PathBuf {
        let base = format!("{}-{}", self.cfg.ipc.instance, self.scenario);
        let name = if resumed_trials > 0 {
            format!("{base}.from-trial-{}.rrd", resumed_trials + 1)
        } else {
            format!("{base}.rrd")
        };
        std::path::Path::new(&self.cfg.output.dir).join(name)
    }
}

/// What to do after a trial.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Flow {
    /// Go on.
    Continue,
    /// Stop the loop.
    Stop,
}

/// One trial as the loop gets it back: its record and the samples it logged.
#[derive(Debug)]
pub struct TrialRun {
    /// The record.
    pub record: TrialRecord,
    /// The trial controller's log of the trial ([`TrialController::log`]).
    pub log: TrialLog,
}

impl TrialRun {
    /// The record and a copy of `ctrl`'s log (taken between trials).
    pub fn new(record: TrialRecord, ctrl: &TrialController) -> Self {
        Self {
            record,
            log: ctrl.log().clone(),
        }
    }
}

/// What the trial loop identifies from: the identification (`None`: the nominal model
/// throughout) and the path, for the identified model's constraints.
#[derive(Debug)]
pub struct Identification<'a> {
    /// The identification of the run.
    pub identifier: Option<Identifier>,
    /// The path.
    pub path: &'a Path,
}

/// The trial loop shared by the process and the in-process runner: from the trial after the
/// last in `history` up to `trials`, stopping at convergence unless `all_trials`. `run`
/// executes one trial (`trial`, the plan, and the model to run it on when the identification
/// has just replaced it: the trial controller takes it before the trial; `None`:
/// interrupted, nothing recorded, the loop ends); `after` sees each record with the updated
/// learner and history. Each record and table row carries its percent above
/// `optimal_time_s` (the reference optimum), and, where the model is identified, what the
/// identification made of the trials so far.
#[expect(clippy::too_many_arguments, reason = "the loop's inputs, one each")]
pub fn learn(
    learner: &mut Learner,
    history: &mut History,
    mut ident: Identification<'_>,
    trials: u32,
    all_trials: bool,
    optimal_time_s: f64,
    mut run: impl FnMut(u32, &Plan, Option<&Model>) -> Result<Option<TrialRun>>,
    mut after: impl FnMut(&TrialRecord, &Learner, &History) -> Result<Flow>,
) -> Result<()> {
    let mut new_model: Option<Model> = None;
    loop {
        let trial = u32::try_from(history.trials.len())
            .unwrap_or(u32::MAX)
            .saturating_add(1);
        if trial > trials || (!all_trials && learner.converged()) {
            return Ok(());
        }
        let plan = learner
            .plan()
            .with_context(|| format!("the plan of trial {trial}"))?;
        let Some(TrialRun { record, log }) = run(trial, &plan, new_model.take().as_ref())? else {
            return Ok(());
        };
        let mut record = record.with_gap(optimal_time_s);
        let mut row = learner.table_row(&record.outcome);
        row.gap_percent = record.gap_percent;
        row.failed = record.failed().then(|| record.end.describe().to_string());
        if record.learnable() {
            learner.update(&record.outcome);
        }
        if let Some(id) = ident.identifier.as_mut() {
            // Every trial's samples are measurements, a failed trial's too.
            let (report, adopted) = id.add_trial(&log);
            record.identification = Some(report);
            if let Some(model) = adopted {
                let cons = Constraints::new(model.clone(), ident.path.clone())
                    .context("the constraints of the identified model")?;
                learner.adopt_model(cons);
                new_model = Some(model);
            }
        }
        history.rows.push(row);
        history.trials.push(record);
        let history: &History = history;
        if let Some(record) = history.trials.last()
            && after(record, learner, history)? == Flow::Stop
        {
            return Ok(());
        }
    }
}

/// The reference: the whole learning run in one process, [`run_trial_end`] on the same plant
/// simulation and trial controller the processes wrap. Returns the records of every trial.
pub fn run_in_process(exp: &Experiment) -> Result<Vec<TrialRecord>> {
    let (mut plant, path) = plant_sim(&exp.cfg, &exp.scenario)?;
    let mut ctrl = exp.trial_controller()?;
    let mut learner = exp.new_learner()?;
    let mut history = History::default();
    learn(
        &mut learner,
        &mut history,
        Identification {
            identifier: exp.identifier(),
            path: &exp.path,
        },
        exp.trials,
        false,
        exp.profile.time,
        |trial, plan, model| {
            if let Some(model) = model {
                ctrl.set_model(model.clone())
                    .with_context(|| format!("the identified model before trial {trial}"))?;
            }
            let (outcome, end) = run_trial_end(
                &mut plant,
                &mut ctrl,
                &path,
                trial,
                plan,
                exp.max_ticks,
                |_, _| {},
            )
            .with_context(|| format!("in-process trial {trial}"))?;
            Ok(Some(TrialRun::new(TrialRecord::new(outcome, end), &ctrl)))
        },
        |_, _, _| Ok(Flow::Continue),
    )?;
    Ok(history.trials)
}
