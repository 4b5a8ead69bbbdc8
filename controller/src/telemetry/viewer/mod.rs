//! The rerun side of the telemetry (the `viewer` feature): the look ([`style`]), the phase
//! plane's geometry ([`phase`]), the layout ([`blueprint`]), opening the recording ([`open`])
//! and the logging thread ([`logger`]).

pub(super) mod blueprint;
pub(super) mod logger;
pub(super) mod open;
pub(super) mod phase;
pub(super) mod style;

pub(super) use logger::Logger;
pub(super) use open::open;

#[cfg(test)]
pub(super) mod testing {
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
}
