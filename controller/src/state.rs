//! The persisted learning state (`output.dir/<instance>-<scenario>-<learner>.json`): what
//! `--resume` reads back, checked against the experiment it is resumed into: same version,
//! scenario and learner, the same learning parameters and path as the configuration (an
//! edited launch.toml is not silently overridden by the file: the differing keys are named
//! and the resume refused), and a learner state inside its ranges (switch points within the
//! path and its overshoot margin, in order). A refused file is never modified.
//!
//! The session saves it after every trial through a [`StateWriter`]: its own thread
//! serializes and writes the file (a temporary file and a rename) while the next trial runs.
//! The rename alone can cost a large part of a millisecond on ext4 (the file's data is
//! flushed first), against about 3 ms for a lockstep trial's ticks of the paper circle. A newer state handed
//! over before the older one is written replaces it (it holds every trial of the older). The
//! session ends by waiting for the last one ([`StateWriter::finish`]); every other way out
//! (an error, a signal) writes it on the way out too ([`Drop`]). A failed write is returned
//! by the next hand-over or by `finish`, and ends the session there.

use crate::experiment::Experiment;
use anyhow::{Context, Result, bail};
use common::learning::{History, Learner};
use common::runtime::write_json;
use serde::{Deserialize, Serialize};
use std::path::PathBuf;
use std::sync::{Arc, Condvar, Mutex, PoisonError};
use std::thread::JoinHandle;

/// Version of the learning state file.
pub const STATE_VERSION: u32 = 1;

/// The persisted learning state (`--resume` reads it back).
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct LearningState {
    /// File format version.
    pub version: u32,
    /// Scenario learned.
    pub scenario: String,
    /// The learner after the last trial.
    pub learner: Learner,
    /// Every trial so far.
    pub history: History,
}

impl LearningState {
    /// The state after the trials of `history`.
    pub fn new(exp: &Experiment, learner: &Learner, history: &History) -> Self {
        Self {
            version: STATE_VERSION,
            scenario: exp.scenario.clone(),
            learner: learner.clone(),
            history: history.clone(),
        }
    }

    /// Writes it (atomically: a reader never sees half a file).
    pub fn save(&self, path: &std::path::Path) -> Result<()> {
        write_json(path, self).context("saving the learning state")
    }

    /// Reads the state at `path` for `exp` (refused, and the file left alone, when it is from
    /// another version, scenario or learner, or inconsistent).
    pub fn load(path: &std::path::Path, exp: &Experiment) -> Result<Self> {
        load_state(path, exp)
    }
}

fn load_state(path: &std::path::Path, exp: &Experiment) -> Result<LearningState> {
    let text = std::fs::read_to_string(path).with_context(|| {
        format!(
            "--resume: cannot read the learning state {} (run without --resume first)",
            path.display()
        )
    })?;
    let mut state: LearningState = serde_json::from_str(&text)
        .with_context(|| format!("--resume: invalid learning state {}", path.display()))?;
    if state.version != STATE_VERSION {
        bail!(
            "--resume: {} has version {}, this controller reads version {STATE_VERSION}",
            path.display(),
            state.version
        );
    }
    if state.scenario != exp.scenario {
        bail!(
            "--resume: {} learned scenario `{}`, not `{}`",
            path.display(),
            state.scenario,
            exp.scenario
        );
    }
    let kind = state.learner.kind();
    if kind != exp.learner {
        bail!(
            "--resume: {} holds the {} learner, not {}",
            path.display(),
            kind.name(),
            exp.learner.name()
        );
    }
    if state.history.trials.len() != state.history.rows.len() {
        bail!(
            "--resume: {} is inconsistent ({} trials, {} table rows)",
            path.display(),
            state.history.trials.len(),
            state.history.rows.len()
        );
    }
    exp.attach(&mut state.learner)?;
    let problems = state.learner.resume_problems(&exp.new_learner()?);
    if !problems.is_empty() {
        bail!(
            "--resume: {} cannot continue this experiment:\n  - {}\n(restore the \
             configuration it was learned with, or run without --resume to start over; the \
             file is left as it is)",
            path.display(),
            problems.join("\n  - ")
        );
    }
    Ok(state)
}

/// Checks that `exp`'s learning state can be resumed (what the controller will check, done by
/// the launcher before it starts anything); returns the number of trials it holds.
pub fn check_resumable(exp: &Experiment) -> Result<u32> {
    let state = load_state(&exp.state_path(), exp)?;
    Ok(u32::try_from(state.history.trials.len()).unwrap_or(u32::MAX))
}

/// Writes the learning state on its own thread, behind the learning (see the module docs).
#[derive(Debug)]
pub struct StateWriter {
    shared: Arc<(Mutex<Slot>, Condvar)>,
    thread: Option<JoinHandle<()>>,
}

/// What the session and the writer thread share.
#[derive(Debug, Default)]
struct Slot {
    /// The newest state not yet taken by the writer.
    next: Option<LearningState>,
    /// The first write that failed (returned once).
    error: Option<anyhow::Error>,
    /// No more states: write the last one and end.
    closed: bool,
}

impl StateWriter {
    /// A writer of `path`. Spawn it before the control thread pins itself to a CPU (a thread
    /// inherits its creator's CPUs): it should run beside the loop, not on its CPU.
    pub fn spawn(path: PathBuf) -> Result<Self> {
        let shared = Arc::new((Mutex::new(Slot::default()), Condvar::new()));
        let theirs = Arc::clone(&shared);
        let thread = std::thread::Builder::new()
            .name("state-writer".into())
            .spawn(move || write_loop(&path, &theirs))
            .context("starting the learning state's writer thread")?;
        Ok(Self {
            shared,
            thread: Some(thread),
        })
    }

    /// Hands `state` over to be written (replacing one not yet written). Returns the failure
    /// of an earlier write, if one failed.
    pub fn save(&self, state: LearningState) -> Result<()> {
        let (lock, ready) = &*self.shared;
        let mut slot = lock.lock().unwrap_or_else(PoisonError::into_inner);
        if let Some(e) = slot.error.take() {
            return Err(e);
        }
        slot.next = Some(state);
        ready.notify_all();
        Ok(())
    }

    /// Waits until the last state handed over is written; its failure (or an earlier one).
    pub fn finish(mut self) -> Result<()> {
        self.close()
    }

    fn close(&mut self) -> Result<()> {
        let Some(thread) = self.thread.take() else {
            return Ok(());
        };
        {
            let (lock, ready) = &*self.shared;
            lock.lock().unwrap_or_else(PoisonError::into_inner).closed = true;
            ready.notify_all();
        }
        if thread.join().is_err() {
            bail!("the learning state's writer thread panicked");
        }
        let (lock, _) = &*self.shared;
        match lock
            .lock()
            .unwrap_or_else(PoisonError::into_inner)
            .error
            .take()
        {
            Some(e) => Err(e),
            None => Ok(()),
        }
    }
}

impl Drop for StateWriter {
    fn drop(&mut self) {
        if let Err(e) = self.close() {
            common::errln!("controller: error: {e:#}");
        }
    }
}

/// The writer thread: takes the newest state and writes it, until closed with none left.
fn write_loop(path: &std::path::Path, shared: &(Mutex<Slot>, Condvar)) {
    let (lock, ready) = shared;
    let mut slot = lock.lock().unwrap_or_else(PoisonError::into_inner);
    loop {
        if let Some(state) = slot.next.take() {
            drop(slot);
            let written = state.save(path);
            slot = lock.lock().unwrap_or_else(PoisonError::into_inner);
            if let Err(e) = written
                && slot.error.is_none()
            {
                slot.error = Some(e);
            }
            ready.notify_all();
        } else if slot.closed {
            return;
        } else {
            slot = ready.wait(slot).unwrap_or_else(PoisonError::into_inner);
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use common::learning::{PaperLaw, PaperParams};

    fn state(scenario: &str) -> LearningState {
        LearningState {
            version: STATE_VERSION,
            scenario: scenario.to_string(),
            learner: Learner::from_law(Box::new(
                PaperLaw::new(PaperParams::default(), 0.0, 1.0).expect("the default law"),
            )),
            history: History::default(),
        }
    }

    fn scratch(name: &str) -> PathBuf {
        let dir =
            std::env::temp_dir().join(format!("tol-state-writer-{}-{name}", std::process::id()));
        let _ = std::fs::remove_dir_all(&dir);
        std::fs::create_dir_all(&dir).expect("scratch folder");
        dir
    }

    fn scenario_on_disk(path: &std::path::Path) -> String {
        let text = std::fs::read_to_string(path).expect("the state file");
        serde_json::from_str::<LearningState>(&text)
            .expect("a whole state file")
            .scenario
    }

    #[test]
    fn the_last_state_handed_over_is_on_disk_after_finish() {
        let dir = scratch("last");
        let path = dir.join("state.json");
        let writer = StateWriter::spawn(path.clone()).expect("writer");
        for k in 0..50 {
            writer
                .save(state(&format!("s{k}")))
                .expect("no write failed");
        }
        writer.finish().expect("written");
        assert_eq!(scenario_on_disk(&path), "s49");
        assert!(!path.with_extension("json.tmp").exists());
        let _ = std::fs::remove_dir_all(&dir);
    }

    #[test]
    fn dropping_the_writer_still_writes_the_last_state() {
        let dir = scratch("drop");
        let path = dir.join("state.json");
        {
            let writer = StateWriter::spawn(path.clone()).expect("writer");
            writer.save(state("first")).expect("handed over");
            writer.save(state("second")).expect("handed over");
        }
        assert_eq!(scenario_on_disk(&path), "second");
        let _ = std::fs::remove_dir_all(&dir);
    }

    #[test]
    fn a_failed_write_is_returned_and_names_the_file() {
        let dir = scratch("fail");
        // A folder where the file should be: the write fails.
        let path = dir.join("state.json");
        std::fs::create_dir_all(&path).expect("the folder in the way");
        let writer = StateWriter::spawn(path.clone()).expect("writer");
        writer
            .save(state("x"))
            .expect("the first hand-over cannot know yet");
        let err = writer.finish().expect_err("the write must fail");
        let text = format!("{err:#}");
        assert!(
            text.contains("saving the learning state") && text.contains("state.json"),
            "{text}"
        );
        let _ = std::fs::remove_dir_all(&dir);
    }
}
