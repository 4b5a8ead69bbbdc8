//! The inter-process layer: iceoryx2 services and port bundles for the plant and the
//! controller. Nothing else in the workspace touches iceoryx2 directly.
//!
//! # Services
//! Every service name is prefixed by an instance name from the config (or a test), so two
//! launches or two tests on one machine never meet:
//!
//! | service                          | pattern          | payload                          | direction            |
//! |----------------------------------|------------------|----------------------------------|----------------------|
//! | `{instance}/tol/state`           | publish-subscribe| [`StateSample`]                  | plant -> controller  |
//! | `{instance}/tol/command`         | publish-subscribe| [`TorqueCommand`]                | controller -> plant  |
//! | `{instance}/tol/diagnostics`     | publish-subscribe| [`Diagnostics`]                  | plant -> anyone      |
//! | `{instance}/tol/trial`           | request-response | [`TrialRequest`] / [`TrialResponse`] | controller -> plant |
//! | `{instance}/tol/wake/controller` | event            | [`EVENT_STATE`], [`EVENT_TRIAL_RESPONSE`] | plant -> controller |
//! | `{instance}/tol/wake/plant`      | event            | [`EVENT_COMMAND`], [`EVENT_TRIAL_REQUEST`] | controller -> plant |
//! | `{instance}/tol/observe/state`   | publish-subscribe| [`StateSample`]                  | plant -> observers   |
//! | `{instance}/tol/observe/diagnostics` | publish-subscribe | [`Diagnostics`]             | plant -> observers   |
//!
//! # Observers
//! The loop's own services have room for exactly the loop: one subscriber on `tol/state`
//! and `tol/diagnostics` (the controller), one publisher on `tol/command`. Third-party
//! clients (a logger, a dashboard, a Python script) subscribe to the `tol/observe/*`
//! services instead, where the plant publishes every sample again (latest value, up to
//! [`OBSERVE_SUBSCRIBERS`] subscribers): whatever observers do, they cannot take the
//! controller's place, and a slow observer never slows the loop. Observers must *open* the
//! services (the plant creates them; in a launch the loop's own are created by the launcher
//! first, [`InstanceServices`]), never create them; a service created first by another
//! program with other QoS is refused by ours with an error naming the service and the cause
//! (for the loop's own, by the launcher before it starts anything), and an observe service
//! the plant cannot open costs the observers only (the plant says so once and runs).
//! `tests/clients/observe_state.py` is such a client.
//!
//! Each service is opened-or-created by exactly one function in [`services`] ([`state_service`],
//! [`command_service`], ...), used by both sides: when a service already exists iceoryx2
//! treats the requested QoS as *minimums* and refuses to open it if the existing one offers
//! less, so two hand-written builders that drift apart fail at run time.
//!
//! # QoS and why
//! - State: latest value. History 1 (a subscriber that connects late, e.g. a restarted
//!   controller in lockstep, still gets the sample the plant is waiting on: the plant calls
//!   `update_connections` while it waits), subscriber buffer 1 with safe overflow (the
//!   publisher overwrites an unread sample instead of blocking: the plant never waits for a
//!   slow controller, and a reader always gets the newest sample).
//! - Command: latest value, buffer 1, safe overflow, but **history 0**: a command only makes
//!   sense for the state it answers, and a freshly started plant must not act on a command
//!   left over from a previous run. (The plant also checks `state_seq`.)
//! - Diagnostics: history 1, buffer 8, safe overflow: a logger that reads a little less
//!   often than 1 kHz loses nothing; one that stalls loses the oldest records, never blocks
//!   the plant.
//! - Trial control: request-response, one server (a second plant on the same instance fails
//!   loudly), fire-and-forget *disabled*: a request whose client stopped waiting (timed out) is
//!   dropped by the server instead of being carried out late (a late reset in the middle of
//!   a trial would be wrong).
//! - Wake-up events: no deadline, small event id range; the notifier of each side coalesces
//!   notifications while the listener has not drained them, so notifying a peer that spins
//!   costs one syscall and then only atomics.
//!
//! Port counts are small (one publisher per data service, the controller as the only
//! subscriber of the loop's services, observers on their own services) because the data
//! segments are sized from them.
//!
//! # Wake modes
//! The receiving side waits for data in one of two ways ([`WakeMode`]):
//! - [`WakeMode::Spin`]: busy-poll the subscriber until data or timeout. Lowest latency
//!   (a few microseconds), burns one core per waiting process; on the two-core target use it
//!   for one side at most, or when the machine is otherwise idle.
//! - [`WakeMode::Event`]: block on the wake-up event listener (a Unix datagram socket inside
//!   iceoryx2) and re-check the subscriber on every wake-up. Costs a context switch per
//!   wake-up (a few microseconds more per round trip than spinning) but no CPU while idle.
//!   The default. Correct against lost wake-ups: data is always
//!   checked before blocking, and a notification sent after the check is still pending in
//!   the listener. In a process that holds its launch's [`doorbell`] (the plant and the
//!   controller a launcher starts), the same wait sleeps on the doorbell's futex word of
//!   the wake-up service instead (one system call a wait and one a notification, against
//!   about eight for the socket), woken by the same notifications.
//!
//! - A [`SpinWindow`] on top of either: busy-poll within it (the caller sleeps to its
//!   start). The realtime controller knows when the next sample is due (the plant's clock,
//!   estimated from the samples) and spins only around then (`ipc.controller_spin_ahead_us`):
//!   a spinning wait's latency for a few percent of a core, where an event wake-up across
//!   CPUs costs tens of microseconds (`BENCHMARKS.md`).
//!
//! The sender always notifies after sending, so each side can choose independently.
//!
//! # Threads and allocation
//! All ports are built on `ipc::Service`, whose ports use `Rc` internally: they are `!Send`
//! and must stay on the thread that opened them (the compiler enforces it). Open the port
//! bundle on the control thread. Use `ipc_threadsafe::Service` if that ever has to change.
//!
//! Per-tick heap use, measured by a counting global allocator in `tests/ipc_processes.rs`:
//! receiving ([`PlantPorts::try_receive_command`], [`ControllerPorts::try_receive_state`]),
//! waiting in either mode ([`PlantPorts::wait_command`], [`ControllerPorts::wait_state`]) and
//! notifying allocate nothing; payloads are copied out of received samples, and the
//! per-tick error variants of [`IpcError`] hold only `Copy` data. Sending
//! ([`PlantPorts::publish_state`], [`ControllerPorts::send_command`]) makes exactly **one**
//! small heap allocation per sample, inside iceoryx2 0.10: `Publisher::loan_uninit` wraps
//! every loaned shared-memory chunk in a fresh `Rc` (`ChunkMutSharedState::new` in
//! `iceoryx2-0.10.0/src/port/details/chunk_mut_shared_state.rs`), and `send_copy` is only
//! `loan_uninit` + `write_payload` + `send`, so neither path avoids it. It is a fixed-size
//! block freed on send (served by the allocator's thread cache: no lock, no syscall); the
//! test pins the budget at one per send. Opening services and ports, trial
//! requests and setup errors allocate freely.
//!
//! # Node, config, signals
//! [`make_node`] builds the node with an explicit config ([`ipc_config`]: iceoryx2's defaults,
//! or the file named by `$TOL_IOX2_CONFIG`), which avoids iceoryx2's "no config file was
//! loaded" warning at its source instead of muting the logger. The log level is set once to
//! `$IOX2_LOG_LEVEL` or, by default, warn: warnings and errors stay visible, only iceoryx2's
//! info chatter is hidden. New nodes remove the stale resources of dead
//! nodes on creation (iceoryx2's default); [`cleanup_dead_nodes`] does it on demand. Never
//! delete iceoryx2's files in `/dev/shm` by hand (a test's private domain is removed with
//! [`remove_private_domain_shm`] once its processes are gone).
//!
//! Signals: opening ports leaves the signal dispositions alone (checked in
//! `/proc/PID/status`), but the first `Node::wait` (and so [`termination_requested`])
//! installs iceoryx2's capturing handler for SIGINT, SIGTERM, SIGTSTP, SIGUSR1 and other
//! non-fatal signals: from then on they only set a flag and the process keeps running. A
//! process that calls [`termination_requested`] once must keep polling it (between trials,
//! or every few hundred ticks) and exit when it returns true; a blocked event wait may
//! then also end with [`IpcError::Interrupted`].
//!
//! Files, bottom up: [`kind`] (the services by kind), [`error`], [`services`] (names, QoS,
//! one opener per service), [`node`]
//! (config, node, dead-node cleanup, signals), [`doorbell`] (a launch's futex words for the
//! wake-ups), [`wait`] (waiting, newest sample, publish, notify), [`plant_ports`] and
//! [`controller_ports`] (the two sides' bundles), [`bridge_ports`] (the small bundles a
//! bridge to another host uses in place of the absent peer), [`probe`] (a service's
//! existence, the trial server's process, a wake-up counter: what a launch against a user's
//! plant and its conformance check ask without taking part in the loop).

pub mod bridge_ports;
pub mod controller_ports;
pub mod doorbell;
pub mod error;
pub mod kind;
pub mod node;
pub mod observe;
pub mod plant_ports;
pub mod probe;
pub mod services;
pub mod wait;

pub use crate::config::WakeMode;
pub use bridge_ports::{CommandInjector, CommandTap, StateInjector, StateTap, TrialServer};
pub use controller_ports::{ControllerPorts, TrialClient};
pub use doorbell::{DOORBELL_ENV, Doorbell, DoorbellError};
pub use error::IpcError;
pub use kind::ServiceKind;
pub use node::{
    CONFIG_ENV, DeadNodeCleanup, cleanup_dead_nodes, cleanup_dead_nodes_in, ipc_config, make_node,
    remove_private_domain_shm, termination_flag, termination_requested,
};
pub use plant_ports::{CommandWait, PendingRequest, PlantPorts};
pub use probe::{WakeCounter, WakeCounts, service_exists, trial_server_pids};
pub use services::{
    CommandService, DiagnosticsService, EVENT_COMMAND, EVENT_STATE, EVENT_TRIAL_REQUEST,
    EVENT_TRIAL_RESPONSE, InstanceServices, IpcNode, OBSERVE_SUBSCRIBERS, StateService,
    TrialService, WakeService, command_service, controller_wake_service, diagnostics_service,
    observe_diagnostics_service, observe_state_service, plant_wake_service, requested_qos,
    service_name, state_service, trial_served, trial_service,
};
pub use wait::SpinWindow;

#[cfg(test)]
mod tests;
