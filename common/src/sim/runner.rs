//! [`run_trial`]: sample, command, hold, integrate: one tick at a time, no clock. The
//! processes wrap the same structs, and the messages carry the `f64` values unchanged, so a
//! lockstep run over IPC reproduces this runner bit for bit.

use super::error::SimError;
use super::plant::PlantSim;
use super::trial::{TickInfo, TrialController};
use crate::learning::{Plan, TrialOutcome};
use crate::messages::StateSample;
use crate::path::Path;

/// Run one trial in process: reset the plant at the path start, then tick until the controller
/// reports the stop or `max_ticks` pass. Returns the outcome.
pub fn run_trial(
    plant: &mut PlantSim,
    ctrl: &mut TrialController,
    path: &Path,
    trial: u32,
    plan: &Plan,
    max_ticks: u64,
    mut on_tick: impl FnMut(&StateSample, &TickInfo),
) -> Result<TrialOutcome, SimError> {
    plant.reset_on_path(path, path.s0(), trial)?;
    ctrl.begin_plan(trial, plan);
    for _ in 0..max_ticks {
        let sample = plant.sample()?;
        let diag = plant.diagnostics()?;
        ctrl.observe_deviation(diag.path_deviation);
        let (cmd, info) = ctrl.step(&sample)?;
        on_tick(&sample, &info);
        if info.done {
            break;
        }
        plant.apply(&cmd)?;
        plant.tick()?;
    }
    Ok(ctrl.outcome())
}
