//! The services of one instance by kind: the name suffix after `{instance}/`. The leaf of the
//! IPC layer: errors and service builders both name services by it.

use core::fmt;

/// The services of one instance, for error messages and name building.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash)]
pub enum ServiceKind {
    /// `tol/state`
    State,
    /// `tol/command`
    Command,
    /// `tol/diagnostics`
    Diagnostics,
    /// `tol/trial`
    Trial,
    /// `tol/wake/controller`
    ControllerWake,
    /// `tol/wake/plant`
    PlantWake,
    /// `tol/observe/state`: the plant's states again, for observers (many subscribers).
    ObserveState,
    /// `tol/observe/diagnostics`: the plant's diagnostics again, for observers.
    ObserveDiagnostics,
}

impl ServiceKind {
    /// The name suffix after `{instance}/`.
    #[must_use]
    pub const fn suffix(self) -> &'static str {
        match self {
            Self::State => "tol/state",
            Self::Command => "tol/command",
            Self::Diagnostics => "tol/diagnostics",
            Self::Trial => "tol/trial",
            Self::ControllerWake => "tol/wake/controller",
            Self::PlantWake => "tol/wake/plant",
            Self::ObserveState => "tol/observe/state",
            Self::ObserveDiagnostics => "tol/observe/diagnostics",
        }
    }
}

impl fmt::Display for ServiceKind {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        f.write_str(self.suffix())
    }
}
