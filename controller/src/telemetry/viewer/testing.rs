//! Test helpers of the rerun side: a recording into memory and what it holds.

use rerun::log::{Chunk, LogMsg};
use rerun::{RecordingStream, RecordingStreamBuilder};

/// A recording into memory, for tests.
pub(crate) fn memory() -> (RecordingStream, rerun::sink::MemorySinkStorage) {
    RecordingStreamBuilder::new("telemetry_test")
        .enabled(true)
        .memory()
        .expect("a memory recording always opens")
}

/// `(entity path, rows, static)` of every data chunk of the recording.
pub(crate) fn chunks(msgs: &[LogMsg]) -> Vec<(String, usize, bool)> {
    msgs.iter()
        .filter_map(|msg| match msg {
            LogMsg::ArrowMsg(store, arrow) if store.is_recording() => {
                Chunk::from_arrow_msg(arrow).ok()
            }
            _ => None,
        })
        .map(|chunk| {
            (
                chunk.entity_path().to_string(),
                chunk.num_rows(),
                chunk.is_static(),
            )
        })
        .collect()
}
