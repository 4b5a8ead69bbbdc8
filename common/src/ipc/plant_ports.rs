//! The plant's ports: publishes states and diagnostics, receives commands, serves trial
//! requests.

use super::bridge_ports::StateInjector;
use super::error::IpcError;
use super::kind::ServiceKind;
use super::services::{
    IpcNode, command_service, listener, plant_wake_service, port_error, subscriber, trial_service,
};
use super::wait::{Poll, newest, wait_until};
use crate::config::WakeMode;
use crate::messages::{Diagnostics, StateSample, TorqueCommand, TrialRequest, TrialResponse};
use core::time::Duration;
use iceoryx2::active_request::ActiveRequest;
use iceoryx2::port::listener::Listener;
use iceoryx2::port::server::Server;
use iceoryx2::port::subscriber::Subscriber;
use iceoryx2::prelude::ipc;

/// What [`PlantPorts::wait_command`] ended with.
#[derive(Debug, Clone, Copy, PartialEq)]
pub enum CommandWait {
    /// The newest command (not yet validated: call [`TorqueCommand::torques`]).
    Command(TorqueCommand),
    /// A trial request is waiting: call [`PlantPorts::serve_trial_requests`].
    TrialRequestPending,
    /// Nothing arrived within the timeout.
    TimedOut,
}

/// The plant's ports: publishes states and diagnostics, receives commands, serves trial
/// requests. `!Send`: keep it on the thread that opened it.
///
/// ```compile_fail
/// fn needs_send<T: Send>() {}
/// needs_send::<common::ipc::PlantPorts>();
/// ```
#[derive(Debug)]
pub struct PlantPorts {
    /// State and diagnostics out (also on `tol/observe/*`), waking the controller
    /// (`wake/controller`).
    out: StateInjector,
    command: Subscriber<ipc::Service, TorqueCommand, ()>,
    trial: Server<ipc::Service, TrialRequest, (), TrialResponse, ()>,
    /// Woken by the controller (`wake/plant`).
    wake_me: Listener<ipc::Service>,
}

/// A trial request received and not answered yet (the client waits for its answer).
#[derive(Debug)]
pub struct PendingRequest(ActiveRequest<ipc::Service, TrialRequest, (), TrialResponse, ()>);

impl PendingRequest {
    /// The request.
    pub fn request(&self) -> &TrialRequest {
        self.0.payload()
    }

    /// Sends `response` (wake the client with [`PlantPorts::notify_trial_response`]).
    pub fn answer(self, response: TrialResponse) -> Result<(), IpcError> {
        self.0.send_copy(response).map_err(|source| IpcError::Send {
            service: ServiceKind::Trial,
            source,
        })
    }
}

impl PlantPorts {
    /// Opens (or creates) all services of `instance` and the plant's ports on them.
    pub fn open(node: &IpcNode, instance: &str) -> Result<Self, IpcError> {
        let out = StateInjector::open(node, instance)?;
        let command = subscriber(
            &command_service(node, instance)?,
            instance,
            ServiceKind::Command,
        )?;
        let trial = trial_service(node, instance)?
            .server_builder()
            .create()
            .map_err(|e| port_error(instance, ServiceKind::Trial, "server", e))?;
        let wake_me = listener(
            &plant_wake_service(node, instance)?,
            instance,
            ServiceKind::PlantWake,
        )?;
        Ok(Self {
            out,
            command,
            trial,
            wake_me,
        })
    }

    /// Why the `tol/observe/*` services could not be opened (the loop runs without them:
    /// observers see nothing), if so.
    pub fn observers_unavailable(&self) -> Option<&IpcError> {
        self.out.observers_unavailable()
    }

    /// Publishes one state sample and wakes the controller. Per tick; no allocation.
    pub fn publish_state(&self, state: &StateSample) -> Result<(), IpcError> {
        self.out.publish_state(state)
    }

    /// Publishes one diagnostics record (no wake-up: nobody blocks on diagnostics).
    pub fn publish_diagnostics(&self, diagnostics: &Diagnostics) -> Result<(), IpcError> {
        self.out.publish_diagnostics(diagnostics)
    }

    /// The newest command received since the last call, if any. Never blocks.
    pub fn try_receive_command(&self) -> Result<Option<TorqueCommand>, IpcError> {
        newest(&self.command, ServiceKind::Command)
    }

    /// Waits up to `timeout` for a command, returning early when a trial request arrives.
    /// Also delivers the state history to a controller that subscribed late (lockstep
    /// restart). No allocation.
    pub fn wait_command(&self, mode: WakeMode, timeout: Duration) -> Result<CommandWait, IpcError> {
        self.out.update_connections()?;
        let mut trial_pending = false;
        let command = wait_until(
            mode,
            timeout,
            None,
            &self.wake_me,
            ServiceKind::PlantWake,
            || {
                if let Some(command) = self.try_receive_command()? {
                    return Ok(Poll::Ready(command));
                }
                if self.trial_request_pending()? {
                    trial_pending = true;
                    return Ok(Poll::Stop);
                }
                Ok(Poll::Pending)
            },
        )?;
        Ok(match command {
            Some(command) => CommandWait::Command(command),
            None if trial_pending => CommandWait::TrialRequestPending,
            None => CommandWait::TimedOut,
        })
    }

    /// Whether a trial request is waiting to be served.
    pub fn trial_request_pending(&self) -> Result<bool, IpcError> {
        self.trial
            .has_requests()
            .map_err(|source| IpcError::Connection {
                service: ServiceKind::Trial,
                source,
            })
    }

    /// Serves every waiting trial request with `handler` (which must not block) and sends
    /// its response; returns how many were served. Non-blocking. The handler gets the raw
    /// request: validate it ([`TrialRequest::kind`], [`TrialRequest::initial_state`]) and
    /// answer a malformed one with [`TrialResponse::refuse`] and [`MessageError::code`].
    pub fn serve_trial_requests<F>(&self, mut handler: F) -> Result<usize, IpcError>
    where
        F: FnMut(&TrialRequest) -> TrialResponse,
    {
        let mut served = 0;
        while let Some(pending) = self.receive_trial_request()? {
            let response = handler(pending.request());
            pending.answer(response)?;
            served += 1;
        }
        if served > 0 {
            self.out.notify_trial_response()?;
        }
        Ok(served)
    }

    /// The next trial request, to answer later with [`PendingRequest::answer`] (then
    /// [`PlantPorts::notify_trial_response`]): a plant that brakes a moving robot to rest
    /// before it acknowledges a stop holds the request meanwhile.
    pub fn receive_trial_request(&self) -> Result<Option<PendingRequest>, IpcError> {
        let service = ServiceKind::Trial;
        Ok(self
            .trial
            .receive()
            .map_err(|source| IpcError::Receive { service, source })?
            .map(PendingRequest))
    }

    /// Wakes the client for the responses sent.
    pub fn notify_trial_response(&self) -> Result<(), IpcError> {
        self.out.notify_trial_response()
    }

    /// Establishes connections to newly joined peers now (and delivers the state history).
    /// Sending does this implicitly; call it while idle for a long time.
    pub fn update_connections(&self) -> Result<(), IpcError> {
        self.out.update_connections()
    }
}
