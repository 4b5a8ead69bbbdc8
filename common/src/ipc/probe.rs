//! What a launch against a user's plant (`launch --plant external`) and the conformance check
//! of a plant (`launch check-plant`) ask of an instance's services without taking a place in
//! the loop: whether a service exists (nothing is created), which processes serve the trial
//! service, and a listener that counts the wake-ups the plant sends.

use super::error::IpcError;
use super::kind::ServiceKind;
use super::node::ipc_config;
use super::services::{EVENT_STATE, EVENT_TRIAL_RESPONSE};
use super::services::{IpcNode, TrialService, controller_wake_service, port_error, service_name};
use iceoryx2::port::listener::Listener;
use iceoryx2::prelude::{CallbackProgression, MessagingPattern, ipc};
use iceoryx2::service::Service as _;

/// The messaging pattern of `kind`'s service.
const fn pattern(kind: ServiceKind) -> MessagingPattern {
    match kind {
        ServiceKind::State
        | ServiceKind::Command
        | ServiceKind::Diagnostics
        | ServiceKind::ObserveState
        | ServiceKind::ObserveDiagnostics => MessagingPattern::PublishSubscribe,
        ServiceKind::Trial => MessagingPattern::RequestResponse,
        ServiceKind::ControllerWake | ServiceKind::PlantWake => MessagingPattern::Event,
    }
}

/// Whether `instance`'s service of `kind` exists now (with its pattern), without creating it.
pub fn service_exists(instance: &str, kind: ServiceKind) -> Result<bool, IpcError> {
    let name = service_name(instance, kind)?;
    ipc::Service::does_exist(&name, ipc_config()?, pattern(kind)).map_err(|e| {
        IpcError::OpenService {
            service: name.to_string(),
            detail: format!("looking whether it exists: {e:?}"),
        }
    })
}

/// The process ids of the servers of the trial service (the plant, or a bridge in its place);
/// empty when none serves, or where iceoryx2 cannot tell a server's process.
pub fn trial_server_pids(service: &TrialService) -> Vec<u32> {
    use iceoryx2::service::port_factory::PortFactory as _;
    let mut pids = Vec::new();
    service.dynamic_config().list_servers(|server| {
        if let Ok(pid) = server.node_id.pid::<ipc::Service>()
            && let Ok(pid) = u32::try_from(pid.value())
            && !pids.contains(&pid)
        {
            pids.push(pid);
        }
        CallbackProgression::Continue
    });
    pids
}

/// The wake-ups a [`WakeCounter`] saw since it last looked.
#[derive(Debug, Clone, Copy, Default, PartialEq, Eq)]
pub struct WakeCounts {
    /// `wake/controller` with [`EVENT_STATE`] (a state sample was published).
    pub samples: u64,
    /// `wake/controller` with [`EVENT_TRIAL_RESPONSE`] (a trial response was sent).
    pub responses: u64,
    /// Other event ids.
    pub other: u64,
}

/// A listener of its own on `wake/controller`: it sees every notification the plant sends the
/// controller, beside the controller's own listeners (each listener gets every
/// notification). Notifications of one id coalesce until it looks: a count is "at least one
/// since the last look".
#[derive(Debug)]
pub struct WakeCounter {
    listener: Listener<ipc::Service>,
}

impl WakeCounter {
    /// Opens the listener on `instance`'s `wake/controller`.
    pub fn open(node: &IpcNode, instance: &str) -> Result<Self, IpcError> {
        let listener = controller_wake_service(node, instance)?
            .listener_builder()
            .create()
            .map_err(|e| port_error(instance, ServiceKind::ControllerWake, "listener", e))?;
        Ok(Self { listener })
    }

    /// The wake-ups pending now (without waiting), by id.
    pub fn take(&self) -> Result<WakeCounts, IpcError> {
        let mut counts = WakeCounts::default();
        self.listener
            .try_wait(|activation| {
                if activation.id == EVENT_STATE {
                    counts.samples += 1;
                } else if activation.id == EVENT_TRIAL_RESPONSE {
                    counts.responses += 1;
                } else {
                    counts.other += 1;
                }
            })
            .map_err(|source| IpcError::Wait {
                service: ServiceKind::ControllerWake,
                source,
            })?;
        Ok(counts)
    }
}
