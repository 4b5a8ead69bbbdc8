//! Where telemetry goes: [`Sink`], parsed from `off | auto | save=PATH | connect[=URL]`.

use std::fmt;
use std::path::PathBuf;
use std::str::FromStr;

/// The URL `connect` (alone) stands for: a viewer on this machine, rerun's default port.
pub const DEFAULT_CONNECT_URL: &str = "rerun+http://127.0.0.1:9876/proxy";

/// Where telemetry goes. Parses from `off | auto | save=PATH | connect[=URL]`.
#[derive(Debug, Clone, PartialEq, Eq)]
pub enum Sink {
    /// No telemetry: no thread, pushes are no-ops.
    Off,
    /// Spawn a viewer (`auto`); falls back to saving an `.rrd` when none starts.
    Spawn,
    /// Write an `.rrd` file.
    Save(PathBuf),
    /// Stream to a running viewer at this URL (`rerun+http://HOST:PORT/proxy`).
    Connect(String),
}

/// A sink string that does not parse; each variant names the offending value.
#[derive(Debug, Clone, PartialEq, Eq)]
pub enum SinkParseError {
    /// Not one of `off`, `auto`, `save=PATH`, `connect[=URL]`.
    Unknown {
        /// The string given.
        value: String,
    },
    /// `save=` with no path.
    EmptyPath {
        /// The string given.
        value: String,
    },
    /// `connect=` with nothing after it.
    EmptyUrl {
        /// The string given.
        value: String,
    },
}

impl fmt::Display for SinkParseError {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        match self {
            Self::Unknown { value } => write!(
                f,
                "unknown telemetry sink {value:?}: expected off, auto, save=PATH or connect=URL"
            ),
            Self::EmptyPath { value } => {
                write!(f, "telemetry sink {value:?}: save= needs a file path")
            }
            Self::EmptyUrl { value } => write!(
                f,
                "telemetry sink {value:?}: connect= needs a URL such as {DEFAULT_CONNECT_URL}"
            ),
        }
    }
}

impl std::error::Error for SinkParseError {}

impl FromStr for Sink {
    type Err = SinkParseError;

    fn from_str(text: &str) -> Result<Self, Self::Err> {
        let value = text.trim();
        match value {
            "off" => return Ok(Self::Off),
            "auto" => return Ok(Self::Spawn),
            "connect" => return Ok(Self::Connect(DEFAULT_CONNECT_URL.to_owned())),
            _ => {}
        }
        if let Some(path) = value.strip_prefix("save=") {
            let path = path.trim();
            if path.is_empty() {
                return Err(SinkParseError::EmptyPath {
                    value: text.to_owned(),
                });
            }
            return Ok(Self::Save(PathBuf::from(path)));
        }
        if let Some(url) = value.strip_prefix("connect=") {
            let url = url.trim();
            if url.is_empty() {
                return Err(SinkParseError::EmptyUrl {
                    value: text.to_owned(),
                });
            }
            // A bare HOST:PORT is completed to rerun's proxy URL.
            let url = if url.contains("://") {
                url.to_owned()
            } else {
                format!("rerun+http://{url}/proxy")
            };
            return Ok(Self::Connect(url));
        }
        Err(SinkParseError::Unknown {
            value: text.to_owned(),
        })
    }
}

impl fmt::Display for Sink {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        match self {
            Self::Off => f.write_str("off"),
            Self::Spawn => f.write_str("auto"),
            Self::Save(path) => write!(f, "save={}", path.display()),
            Self::Connect(url) => write!(f, "connect={url}"),
        }
    }
}
