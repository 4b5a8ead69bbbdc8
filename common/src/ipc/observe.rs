//! The plant's publishers on the `tol/observe/*` services: every sample again, for observers
//! (a logger, a dashboard), which never take the controller's place on the loop's own
//! services.

use super::error::IpcError;
use super::kind::ServiceKind;
use super::services::{IpcNode, observe_diagnostics_service, observe_state_service, port_error};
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
        let state = observe_state_service(node, instance)?
            .publisher_builder()
            .max_loaned_samples(1)
            .create()
            .map_err(|e| port_error(instance, ServiceKind::ObserveState, "publisher", e))?;
        let diagnostics = observe_diagnostics_service(node, instance)?
            .publisher_builder()
            .max_loaned_samples(1)
            .create()
            .map_err(|e| port_error(instance, ServiceKind::ObserveDiagnostics, "publisher", e))?;
        Ok(Self { state, diagnostics })
    }
}
