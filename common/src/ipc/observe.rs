//! The plant's publishers on the `tol/observe/*` services: every sample again, for observers
//! (a logger, a dashboard), which never take the controller's place on the loop's own
//! services.

use super::error::IpcError;
use super::kind::ServiceKind;
use super::services::{IpcNode, observe_diagnostics_service, observe_state_service, publisher};
use crate::messages::{Diagnostics, StateSample};
use iceoryx2::port::publisher::Publisher;
use iceoryx2::prelude::ipc;

/// The plant's publishers on the observe services.
#[derive(Debug)]
pub(super) struct Observe {
    pub(super) state: Publisher<ipc::Service, StateSample, ()>,
    pub(super) diagnostics: Publisher<ipc::Service, Diagnostics, ()>,
}

impl Observe {
    pub(super) fn open(node: &IpcNode, instance: &str) -> Result<Self, IpcError> {
        let state = publisher(
            &observe_state_service(node, instance)?,
            instance,
            ServiceKind::ObserveState,
        )?;
        let diagnostics = publisher(
            &observe_diagnostics_service(node, instance)?,
            instance,
            ServiceKind::ObserveDiagnostics,
        )?;
        Ok(Self { state, diagnostics })
    }
}
