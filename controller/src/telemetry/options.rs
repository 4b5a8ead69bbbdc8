//! How to start a [`super::Telemetry`], and why it could not start.

use std::fmt;
use std::path::PathBuf;
use std::time::Duration;

/// Default channel capacity in events (about 4 s of ticks and poses at 1 kHz each; an
/// [`Event`] is about 300 bytes, so about 2.5 MB).
pub const DEFAULT_CAPACITY: usize = 8192;

/// How to start a [`Telemetry`].
#[derive(Debug, Clone)]
pub struct TelemetryOptions {
    /// Rerun application id (groups recordings in the viewer).
    pub application_id: String,
    /// Recording name shown in the viewer, if any.
    pub recording_name: Option<String>,
    /// Where `auto` saves when no viewer can be started.
    pub fallback_rrd: PathBuf,
    /// Channel capacity in events.
    pub capacity: usize,
    /// How long `auto` waits for a spawned viewer to listen.
    pub spawn_timeout: Duration,
    /// How long [`Telemetry::close`] waits for the logging thread to finish.
    pub close_timeout: Duration,
    /// CPUs the logging thread (and rerun's threads and a viewer it starts) keeps off: the
    /// control threads' (when they are pinned and another CPU is left).
    pub avoid_cpus: Vec<usize>,
}

impl Default for TelemetryOptions {
    fn default() -> Self {
        Self {
            application_id: "controller".to_owned(),
            recording_name: None,
            fallback_rrd: PathBuf::from("telemetry.rrd"),
            capacity: DEFAULT_CAPACITY,
            spawn_timeout: Duration::from_secs(5),
            close_timeout: Duration::from_secs(20),
            avoid_cpus: Vec::new(),
        }
    }
}

/// The sink could not be opened.
#[derive(Debug, Clone, PartialEq, Eq)]
pub enum TelemetryError {
    /// The `.rrd` file could not be created.
    Save {
        /// The file.
        path: PathBuf,
        /// Rerun's message.
        reason: String,
    },
    /// The viewer URL was refused.
    Connect {
        /// The URL.
        url: String,
        /// Rerun's message.
        reason: String,
    },
    /// The logging thread could not be started.
    Thread {
        /// The OS message.
        reason: String,
    },
}

impl fmt::Display for TelemetryError {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        match self {
            Self::Save { path, reason } => {
                write!(f, "telemetry: cannot save {}: {reason}", path.display())
            }
            Self::Connect { url, reason } => {
                write!(f, "telemetry: cannot connect to {url}: {reason}")
            }
            Self::Thread { reason } => {
                write!(f, "telemetry: cannot start the logging thread: {reason}")
            }
        }
    }
}

impl std::error::Error for TelemetryError {}
