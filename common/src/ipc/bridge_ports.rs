//! The ports of a bridge to another host: each side's bridge stands in for the peer that is
//! not on its host, on the same services, with the same QoS and the same wake-up events.
//!
//! - On the plant's host the bridge is the controller: [`StateTap`] (subscribes to state and
//!   diagnostics, woken by `wake/controller`), [`CommandInjector`] (publishes commands and
//!   notifies `wake/plant`), and a [`TrialClient`](super::TrialClient) that forwards requests
//!   ([`TrialClient::forward`](super::TrialClient::forward)).
//! - On the controller's host the bridge is the plant: [`StateInjector`] (publishes state and
//!   diagnostics, also on `tol/observe/*`, and notifies `wake/controller`), [`CommandTap`] (subscribes to commands,
//!   woken by `wake/plant`) and [`TrialServer`] (serves trial requests, notifies
//!   `wake/controller` after each response).
//!
//! The plant's and the controller's own ports are built from the same halves
//! ([`PlantPorts`](super::PlantPorts) publishes through a [`StateInjector`],
//! [`ControllerPorts`](super::ControllerPorts) is a [`StateTap`], a [`CommandInjector`] and a
//! [`TrialClient`](super::TrialClient)), so a bridge's stand-in does exactly what the peer does.
//!
//! Each bundle is small so that a bridge can give each direction its own thread (the ports are
//! `!Send`: open each bundle on the thread that uses it, on that thread's own node). Waiting
//! and receiving allocate nothing, as for the plant's and the controller's ports.

use super::error::IpcError;
use super::kind::ServiceKind;
use super::observe::Observe;
use super::services::{
    EVENT_COMMAND, EVENT_STATE, EVENT_TRIAL_RESPONSE, IpcNode, command_service,
    controller_wake_service, diagnostics_service, listener, notifier, plant_wake_service,
    port_error, publisher, state_service, subscriber, trial_service,
};
use super::wait::{Poll, SpinWindow, newest, notify, publish, wait_until};
use crate::config::WakeMode;
use crate::messages::{Diagnostics, StateSample, TorqueCommand, TrialRequest, TrialResponse};
use core::time::Duration;
use iceoryx2::port::listener::Listener;
use iceoryx2::port::notifier::Notifier;
use iceoryx2::port::publisher::Publisher;
use iceoryx2::port::server::Server;
use iceoryx2::port::subscriber::Subscriber;
use iceoryx2::port::update_connections::UpdateConnections;
use iceoryx2::prelude::ipc;

/// Plant host: the controller's subscriptions, for a bridge (state and diagnostics in).
#[derive(Debug)]
pub struct StateTap {
    state: Subscriber<ipc::Service, StateSample, ()>,
    diagnostics: Subscriber<ipc::Service, Diagnostics, ()>,
    wake_me: Listener<ipc::Service>,
}

impl StateTap {
    /// Opens the state and diagnostics subscribers of `instance` (the controller's places:
    /// a controller on this host cannot run beside it) and a `wake/controller` listener.
    pub fn open(node: &IpcNode, instance: &str) -> Result<Self, IpcError> {
        let state = subscriber(
            &state_service(node, instance)?,
            instance,
            ServiceKind::State,
        )?;
        let diagnostics = subscriber(
            &diagnostics_service(node, instance)?,
            instance,
            ServiceKind::Diagnostics,
        )?;
        let wake_me = listener(
            &controller_wake_service(node, instance)?,
            instance,
            ServiceKind::ControllerWake,
        )?;
        Ok(Self {
            state,
            diagnostics,
            wake_me,
        })
    }

    /// The newest state received since the last call, if any. Never blocks.
    pub fn try_receive_state(&self) -> Result<Option<StateSample>, IpcError> {
        newest(&self.state, ServiceKind::State)
    }

    /// Waits up to `timeout` for the next state (the newest if several arrived).
    pub fn wait_state(
        &self,
        mode: WakeMode,
        timeout: Duration,
    ) -> Result<Option<StateSample>, IpcError> {
        self.wait_state_in(mode, timeout, None)
    }

    /// [`Self::wait_state`], busy-polling in `spin` whatever `mode` (see [`SpinWindow`]).
    pub fn wait_state_in(
        &self,
        mode: WakeMode,
        timeout: Duration,
        spin: Option<SpinWindow>,
    ) -> Result<Option<StateSample>, IpcError> {
        wait_until(
            mode,
            timeout,
            spin,
            &self.wake_me,
            ServiceKind::ControllerWake,
            || {
                Ok(match newest(&self.state, ServiceKind::State)? {
                    Some(s) => Poll::Ready(s),
                    None => Poll::Pending,
                })
            },
        )
    }

    /// The oldest diagnostics record not yet received, if any.
    pub fn try_receive_diagnostics(&self) -> Result<Option<Diagnostics>, IpcError> {
        self.diagnostics
            .receive()
            .map(|sample| sample.map(|s| *s.payload()))
            .map_err(|source| IpcError::Receive {
                service: ServiceKind::Diagnostics,
                source,
            })
    }
}

/// Plant host: the controller's command publisher, for a bridge (commands out).
#[derive(Debug)]
pub struct CommandInjector {
    command: Publisher<ipc::Service, TorqueCommand, ()>,
    wake_plant: Notifier<ipc::Service>,
}

impl CommandInjector {
    /// Opens the command publisher of `instance` (the controller's one place) and a
    /// `wake/plant` notifier.
    pub fn open(node: &IpcNode, instance: &str) -> Result<Self, IpcError> {
        let command = publisher(
            &command_service(node, instance)?,
            instance,
            ServiceKind::Command,
        )?;
        let wake_plant = notifier(
            &plant_wake_service(node, instance)?,
            instance,
            ServiceKind::PlantWake,
            EVENT_COMMAND,
        )?;
        Ok(Self {
            command,
            wake_plant,
        })
    }

    /// Publishes `command` and wakes the plant, as the controller does.
    pub fn send(&self, command: &TorqueCommand) -> Result<(), IpcError> {
        publish(&self.command, ServiceKind::Command, *command)?;
        notify(&self.wake_plant, ServiceKind::PlantWake, EVENT_COMMAND)
    }
}

/// Controller host: the plant's state and diagnostics publishers, for a bridge (state in),
/// and the plant's `tol/observe/*` publishers, so observers on this host see the same
/// samples as on the plant's.
#[derive(Debug)]
pub struct StateInjector {
    state: Publisher<ipc::Service, StateSample, ()>,
    diagnostics: Publisher<ipc::Service, Diagnostics, ()>,
    wake_controller: Notifier<ipc::Service>,
    observe: Option<Observe>,
    observe_error: Option<IpcError>,
}

impl StateInjector {
    /// Opens the state and diagnostics publishers of `instance` (the plant's places: a plant
    /// on this host cannot run beside it) and a `wake/controller` notifier.
    pub fn open(node: &IpcNode, instance: &str) -> Result<Self, IpcError> {
        let state = publisher(
            &state_service(node, instance)?,
            instance,
            ServiceKind::State,
        )?;
        let diagnostics = publisher(
            &diagnostics_service(node, instance)?,
            instance,
            ServiceKind::Diagnostics,
        )?;
        let wake_controller = notifier(
            &controller_wake_service(node, instance)?,
            instance,
            ServiceKind::ControllerWake,
            EVENT_STATE,
        )?;
        let (observe, observe_error) = match Observe::open(node, instance) {
            Ok(o) => (Some(o), None),
            Err(e) => (None, Some(e)),
        };
        Ok(Self {
            state,
            diagnostics,
            wake_controller,
            observe,
            observe_error,
        })
    }

    /// Why the `tol/observe/*` services could not be opened here, if so.
    pub fn observers_unavailable(&self) -> Option<&IpcError> {
        self.observe_error.as_ref()
    }

    /// Publishes one diagnostics record (no wake-up, as the plant).
    pub fn publish_diagnostics(&self, diagnostics: &Diagnostics) -> Result<(), IpcError> {
        publish(&self.diagnostics, ServiceKind::Diagnostics, *diagnostics)?;
        if let Some(o) = &self.observe {
            publish(
                &o.diagnostics,
                ServiceKind::ObserveDiagnostics,
                *diagnostics,
            )?;
        }
        Ok(())
    }

    /// Wakes the controller for a trial response (the plant's ports serve the requests).
    pub(super) fn notify_trial_response(&self) -> Result<(), IpcError> {
        notify(
            &self.wake_controller,
            ServiceKind::ControllerWake,
            EVENT_TRIAL_RESPONSE,
        )
    }

    /// Connects newly joined subscribers now (and delivers the state history to them).
    pub(super) fn update_connections(&self) -> Result<(), IpcError> {
        self.state
            .update_connections()
            .map_err(|source| IpcError::Connection {
                service: ServiceKind::State,
                source,
            })?;
        self.diagnostics
            .update_connections()
            .map_err(|source| IpcError::Connection {
                service: ServiceKind::Diagnostics,
                source,
            })
    }

    /// Publishes one state sample and wakes the controller, as the plant does.
    pub fn publish_state(&self, state: &StateSample) -> Result<(), IpcError> {
        publish(&self.state, ServiceKind::State, *state)?;
        if let Some(o) = &self.observe {
            publish(&o.state, ServiceKind::ObserveState, *state)?;
        }
        notify(
            &self.wake_controller,
            ServiceKind::ControllerWake,
            EVENT_STATE,
        )
    }
}

/// Controller host: the plant's command subscriber, for a bridge (commands out).
#[derive(Debug)]
pub struct CommandTap {
    command: Subscriber<ipc::Service, TorqueCommand, ()>,
    wake_me: Listener<ipc::Service>,
}

impl CommandTap {
    /// Opens a command subscriber of `instance` and a `wake/plant` listener.
    pub fn open(node: &IpcNode, instance: &str) -> Result<Self, IpcError> {
        let command = subscriber(
            &command_service(node, instance)?,
            instance,
            ServiceKind::Command,
        )?;
        let wake_me = listener(
            &plant_wake_service(node, instance)?,
            instance,
            ServiceKind::PlantWake,
        )?;
        Ok(Self { command, wake_me })
    }

    /// Waits up to `timeout` for the next command (the newest if several arrived).
    pub fn wait_command(
        &self,
        mode: WakeMode,
        timeout: Duration,
    ) -> Result<Option<TorqueCommand>, IpcError> {
        wait_until(
            mode,
            timeout,
            None,
            &self.wake_me,
            ServiceKind::PlantWake,
            || {
                Ok(match newest(&self.command, ServiceKind::Command)? {
                    Some(c) => Poll::Ready(c),
                    None => Poll::Pending,
                })
            },
        )
    }
}

/// Controller host: the plant's trial server, for a bridge.
#[derive(Debug)]
pub struct TrialServer {
    trial: Server<ipc::Service, TrialRequest, (), TrialResponse, ()>,
    wake_me: Listener<ipc::Service>,
    wake_controller: Notifier<ipc::Service>,
}

impl TrialServer {
    /// Opens the trial server of `instance` (the one server: no plant can run beside it on
    /// this host), a `wake/plant` listener and a `wake/controller` notifier.
    pub fn open(node: &IpcNode, instance: &str) -> Result<Self, IpcError> {
        let trial = trial_service(node, instance)?
            .server_builder()
            .create()
            .map_err(|e| port_error(instance, ServiceKind::Trial, "server", e))?;
        let wake_me = listener(
            &plant_wake_service(node, instance)?,
            instance,
            ServiceKind::PlantWake,
        )?;
        let wake_controller = notifier(
            &controller_wake_service(node, instance)?,
            instance,
            ServiceKind::ControllerWake,
            EVENT_TRIAL_RESPONSE,
        )?;
        Ok(Self {
            trial,
            wake_me,
            wake_controller,
        })
    }

    /// Waits up to `timeout` until a request is waiting; whether one is.
    pub fn wait_request(&self, timeout: Duration) -> Result<bool, IpcError> {
        let got = wait_until(
            WakeMode::Event,
            timeout,
            None,
            &self.wake_me,
            ServiceKind::PlantWake,
            || {
                let pending = self
                    .trial
                    .has_requests()
                    .map_err(|source| IpcError::Connection {
                        service: ServiceKind::Trial,
                        source,
                    })?;
                Ok(if pending {
                    Poll::Ready(())
                } else {
                    Poll::Pending
                })
            },
        )?;
        Ok(got.is_some())
    }

    /// Serves every waiting request with `handler`, which may block (it forwards the request
    /// to the other host) and gets a probe of whether the client still waits; `None` from
    /// it sends no response (the client sees the request dropped). Notifies the controller
    /// after each response. Returns how many were answered.
    pub fn serve<F>(&self, mut handler: F) -> Result<usize, IpcError>
    where
        F: FnMut(&TrialRequest, &dyn Fn() -> bool) -> Option<TrialResponse>,
    {
        let service = ServiceKind::Trial;
        let mut served = 0;
        while let Some(active) = self
            .trial
            .receive()
            .map_err(|source| IpcError::Receive { service, source })?
        {
            let request = *active.payload();
            let waiting = || active.is_connected();
            if let Some(response) = handler(&request, &waiting) {
                active
                    .send_copy(response)
                    .map_err(|source| IpcError::Send { service, source })?;
                notify(
                    &self.wake_controller,
                    ServiceKind::ControllerWake,
                    EVENT_TRIAL_RESPONSE,
                )?;
                served += 1;
            }
        }
        Ok(served)
    }
}
