//! The controller's ports ([`ControllerPorts`]) and the trial-control client they contain
//! ([`TrialClient`], also usable alone, e.g. by a launcher sending a shutdown).

use super::bridge_ports::{CommandInjector, StateTap};
use super::error::IpcError;
use super::kind::ServiceKind;
use super::services::{
    EVENT_TRIAL_REQUEST, IpcNode, MAX_WAIT_SLICE, controller_wake_service, listener, notifier,
    plant_wake_service, port_error, trial_service,
};
use super::wait::{Poll, SpinWindow, notify, wait_until};
use crate::config::WakeMode;
use crate::messages::{
    Diagnostics, FINGERPRINT_PARTS, StateSample, TorqueCommand, TrialKind, TrialRequest,
    TrialResponse,
};
use core::time::Duration;
use iceoryx2::pending_response::PendingResponse;
use iceoryx2::port::client::Client;
use iceoryx2::port::listener::Listener;
use iceoryx2::port::notifier::Notifier;
use iceoryx2::prelude::ipc;
use std::time::Instant;

/// A client of the trial-control service. Part of [`ControllerPorts`]; open one on its own
/// where only trial control is needed (e.g. a launcher sending [`TrialKind::Shutdown`]).
/// `!Send`: keep it on the thread that opened it.
#[derive(Debug)]
pub struct TrialClient {
    client: Client<ipc::Service, TrialRequest, (), TrialResponse, ()>,
    /// Wakes the plant (`wake/plant`) after a request.
    wake_plant: Notifier<ipc::Service>,
    /// Woken by the plant (`wake/controller`) after a response.
    wake_me: Listener<ipc::Service>,
    next_id: u64,
    /// Sent with every reset ([`TrialClient::set_fingerprint`]).
    fingerprint: Option<[u64; FINGERPRINT_PARTS]>,
}

impl TrialClient {
    /// Opens (or creates) the trial and wake-up services of `instance` and a client on them.
    pub fn open(node: &IpcNode, instance: &str) -> Result<Self, IpcError> {
        let trial = trial_service(node, instance)?;
        let plant_wake = plant_wake_service(node, instance)?;
        let controller_wake = controller_wake_service(node, instance)?;
        let client = trial
            .client_builder()
            .create()
            .map_err(|e| port_error(instance, ServiceKind::Trial, "client", e))?;
        let wake_plant = notifier(
            &plant_wake,
            instance,
            ServiceKind::PlantWake,
            EVENT_TRIAL_REQUEST,
        )?;
        let wake_me = listener(&controller_wake, instance, ServiceKind::ControllerWake)?;
        Ok(Self {
            client,
            wake_plant,
            wake_me,
            next_id: 0,
            fingerprint: None,
        })
    }

    /// Sends a trial request and waits up to `timeout` for its response. While no server
    /// (plant) is connected yet the request is re-sent every millisecond, so the plant may
    /// start after the controller. `q0`/`qd0` are used by [`TrialKind::Reset`] (pass empty
    /// slices otherwise). A refused request is an `Ok` response with `accepted == 0`.
    pub fn request(
        &mut self,
        kind: TrialKind,
        trial: u32,
        q0: &[f64],
        qd0: &[f64],
        timeout: Duration,
    ) -> Result<TrialResponse, IpcError> {
        self.next_id = self.next_id.wrapping_add(1);
        let mut request = TrialRequest::new(self.next_id, kind, trial, q0, qd0)?;
        if let (TrialKind::Reset, Some(f)) = (kind, self.fingerprint) {
            request = request.with_fingerprint(f);
        }
        self.forward(&request, timeout)
    }

    /// The fingerprint of the experiment this client expects the plant to simulate, sent with
    /// every reset (`common::config::Fingerprint`): a plant that knows its own refuses a
    /// reset of another experiment.
    pub fn set_fingerprint(&mut self, fingerprint: [u64; FINGERPRINT_PARTS]) {
        self.fingerprint = Some(fingerprint);
    }

    /// Sends `request` as it is (its id included: a bridge forwards another client's
    /// request) and waits up to `timeout` for its response, as [`TrialClient::request`] does.
    /// The request is not validated here: the plant refuses a malformed one.
    pub fn forward(
        &mut self,
        request: &TrialRequest,
        timeout: Duration,
    ) -> Result<TrialResponse, IpcError> {
        let request = *request;
        let start = Instant::now();
        let pending = self.send_until_served(request, start, timeout)?;
        notify(
            &self.wake_plant,
            ServiceKind::PlantWake,
            EVENT_TRIAL_REQUEST,
        )?;
        let remaining = timeout.saturating_sub(start.elapsed());
        let (response, dropped) = self.await_response(&pending, remaining)?;
        match_response(response, dropped, request.id, start)
    }

    /// Sends `request` until a server (plant) is connected to receive it, re-sending every
    /// slice until `timeout` has passed since `start`, or a stop.
    fn send_until_served(
        &self,
        request: TrialRequest,
        start: Instant,
        timeout: Duration,
    ) -> Result<PendingTrial, IpcError> {
        let service = ServiceKind::Trial;
        loop {
            let pending = self
                .client
                .send_copy(request)
                .map_err(|source| IpcError::Request { service, source })?;
            if pending.number_of_server_connections() > 0 {
                return Ok(pending);
            }
            drop(pending);
            let waited = start.elapsed();
            if waited >= timeout {
                return Err(IpcError::NoServer { service, waited });
            }
            // A stop while no plant serves (it died, or stopped first) ends the wait now.
            if iceoryx2_bb_posix::signal::SignalHandler::termination_requested() {
                return Err(IpcError::Interrupted {
                    service: ServiceKind::ControllerWake,
                });
            }
            std::thread::sleep(MAX_WAIT_SLICE.min(timeout - waited));
        }
    }

    /// Waits up to `remaining` for the response to `pending`; `None` on timeout, or when the
    /// server let go of the request without answering (then the flag is true).
    fn await_response(
        &self,
        pending: &PendingTrial,
        remaining: Duration,
    ) -> Result<(Option<TrialResponse>, bool), IpcError> {
        let mut dropped = false;
        let response = wait_until(
            WakeMode::Event,
            remaining,
            None,
            &self.wake_me,
            ServiceKind::ControllerWake,
            || poll_response(pending, &mut dropped),
        )?;
        Ok((response, dropped))
    }
}

/// A trial request sent, its response not yet received.
type PendingTrial = PendingResponse<ipc::Service, TrialRequest, (), TrialResponse, ()>;

/// One look for the response to `pending`: ready, pending, or stop (setting `dropped`) when
/// the server let go of the request without answering.
fn poll_response(
    pending: &PendingTrial,
    dropped: &mut bool,
) -> Result<Poll<TrialResponse>, IpcError> {
    let service = ServiceKind::Trial;
    if let Some(response) = pending
        .receive()
        .map_err(|source| IpcError::Receive { service, source })?
    {
        return Ok(Poll::Ready(*response.payload()));
    }
    if !pending.is_connected() {
        // The server let go of the request; a response sent just before that is
        // already in the buffer.
        if let Some(response) = pending
            .receive()
            .map_err(|source| IpcError::Receive { service, source })?
        {
            return Ok(Poll::Ready(*response.payload()));
        }
        *dropped = true;
        return Ok(Poll::Stop);
    }
    Ok(Poll::Pending)
}

/// The response to request `id`, or the error for a response to another request, for
/// none (`dropped`: the server let go of the request) or for a timeout since `start`.
fn match_response(
    response: Option<TrialResponse>,
    dropped: bool,
    id: u64,
    start: Instant,
) -> Result<TrialResponse, IpcError> {
    let service = ServiceKind::Trial;
    match response {
        Some(response) if response.id == id => Ok(response),
        Some(response) => Err(IpcError::ResponseMismatch {
            service,
            expected: id,
            got: response.id,
        }),
        None if dropped => Err(IpcError::NoResponse { service, id }),
        None => Err(IpcError::Timeout {
            service,
            id,
            waited: start.elapsed(),
        }),
    }
}

/// The controller's ports: receives states and diagnostics, sends commands, sends trial
/// requests. `!Send`: keep it on the thread that opened it.
///
/// ```compile_fail
/// fn needs_send<T: Send>() {}
/// needs_send::<common::ipc::ControllerPorts>();
/// ```
#[derive(Debug)]
pub struct ControllerPorts {
    /// State and diagnostics in, woken by the plant (`wake/controller`).
    tap: StateTap,
    /// Commands out, waking the plant (`wake/plant`).
    out: CommandInjector,
    trial: TrialClient,
}

impl ControllerPorts {
    /// Opens (or creates) all services of `instance` and the controller's ports on them.
    pub fn open(node: &IpcNode, instance: &str) -> Result<Self, IpcError> {
        Ok(Self {
            tap: StateTap::open(node, instance)?,
            out: CommandInjector::open(node, instance)?,
            trial: TrialClient::open(node, instance)?,
        })
    }

    /// The newest state received since the last call, if any. Never blocks. Not validated:
    /// use the [`StateSample`] accessors.
    pub fn try_receive_state(&self) -> Result<Option<StateSample>, IpcError> {
        self.tap.try_receive_state()
    }

    /// Waits up to `timeout` for the next state (the newest, if several arrived). `None` on
    /// timeout. No allocation.
    pub fn wait_state(
        &self,
        mode: WakeMode,
        timeout: Duration,
    ) -> Result<Option<StateSample>, IpcError> {
        self.tap.wait_state(mode, timeout)
    }

    /// [`Self::wait_state`], busy-polling in `spin` whatever `mode`: the realtime controller
    /// spins only around the time the next sample is due (see [`SpinWindow`]).
    pub fn wait_state_in(
        &self,
        mode: WakeMode,
        timeout: Duration,
        spin: Option<SpinWindow>,
    ) -> Result<Option<StateSample>, IpcError> {
        self.tap.wait_state_in(mode, timeout, spin)
    }

    /// Publishes one command and wakes the plant. Per tick; no allocation. The command is
    /// sent as given (build it with [`TorqueCommand::new`] to have it checked first).
    pub fn send_command(&self, command: &TorqueCommand) -> Result<(), IpcError> {
        self.out.send(command)
    }

    /// The oldest diagnostics record not yet received, if any (short FIFO, see module docs).
    pub fn try_receive_diagnostics(&self) -> Result<Option<Diagnostics>, IpcError> {
        self.tap.try_receive_diagnostics()
    }

    /// Sends a trial request and waits for its response; see [`TrialClient::request`].
    pub fn request(
        &mut self,
        kind: TrialKind,
        trial: u32,
        q0: &[f64],
        qd0: &[f64],
        timeout: Duration,
    ) -> Result<TrialResponse, IpcError> {
        self.trial.request(kind, trial, q0, qd0, timeout)
    }

    /// See [`TrialClient::set_fingerprint`].
    pub fn set_fingerprint(&mut self, fingerprint: [u64; FINGERPRINT_PARTS]) {
        self.trial.set_fingerprint(fingerprint);
    }
}
