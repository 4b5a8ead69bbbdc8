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
//!
//! Each service is opened-or-created by exactly one function here ([`state_service`],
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
//! Port counts are small (one publisher per data service, a few subscribers for loggers
//! or viewers) because the data segments are sized from them.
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
//!   the listener.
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
//! delete iceoryx2's files in `/dev/shm` by hand.
//!
//! Signals: opening ports leaves the signal dispositions alone (checked in
//! `/proc/PID/status`), but the first `Node::wait` (and so [`termination_requested`])
//! installs iceoryx2's capturing handler for SIGINT, SIGTERM, SIGTSTP, SIGUSR1 and other
//! non-fatal signals: from then on they only set a flag and the process keeps running. A
//! process that calls [`termination_requested`] once must keep polling it (between trials,
//! or every few hundred ticks) and exit when it returns true; a blocked event wait may
//! then also end with [`IpcError::Interrupted`].

use core::fmt;
use core::time::Duration;
use std::sync::{Once, OnceLock};
use std::time::Instant;

use iceoryx2::config::Config;
use iceoryx2::node::{Node, NodeBuilder, NodeState};
use iceoryx2::port::client::{Client, RequestSendError};
use iceoryx2::port::listener::{Listener, ListenerWaitError};
use iceoryx2::port::notifier::{Notifier, NotifierNotifyError};
use iceoryx2::port::publisher::Publisher;
use iceoryx2::port::server::Server;
use iceoryx2::port::subscriber::Subscriber;
use iceoryx2::port::update_connections::{ConnectionFailure, UpdateConnections};
use iceoryx2::port::{LoanError, ReceiveError, SendError};
use iceoryx2::prelude::{
    CallbackProgression, EventId, FilePath, LogLevel, NodeName, SemanticString, ServiceName, ipc,
    set_log_level_from_env_or,
};
use iceoryx2::service::port_factory::{event, publish_subscribe, request_response};
use thiserror::Error;

use crate::messages::{
    Diagnostics, MessageError, StateSample, TorqueCommand, TrialKind, TrialRequest, TrialResponse,
};

/// The iceoryx2 node type every port here is built on (single-threaded IPC service).
pub type IpcNode = Node<ipc::Service>;
/// Port factory of the state service.
pub type StateService = publish_subscribe::PortFactory<ipc::Service, StateSample, ()>;
/// Port factory of the command service.
pub type CommandService = publish_subscribe::PortFactory<ipc::Service, TorqueCommand, ()>;
/// Port factory of the diagnostics service.
pub type DiagnosticsService = publish_subscribe::PortFactory<ipc::Service, Diagnostics, ()>;
/// Port factory of the trial-control service.
pub type TrialService =
    request_response::PortFactory<ipc::Service, TrialRequest, (), TrialResponse, ()>;
/// Port factory of a wake-up event service.
pub type WakeService = event::PortFactory<ipc::Service>;

/// Environment variable naming an iceoryx2 config file (TOML) to use instead of the defaults.
pub const CONFIG_ENV: &str = "TOL_IOX2_CONFIG";

/// Event id on `wake/controller`: a state sample was published.
pub const EVENT_STATE: EventId = EventId::new(1);
/// Event id on `wake/controller`: a trial response was sent.
pub const EVENT_TRIAL_RESPONSE: EventId = EventId::new(2);
/// Event id on `wake/plant`: a torque command was published.
pub const EVENT_COMMAND: EventId = EventId::new(1);
/// Event id on `wake/plant`: a trial request was sent.
pub const EVENT_TRIAL_REQUEST: EventId = EventId::new(2);
/// Largest event id the wake-up services support.
const EVENT_ID_MAX: usize = 7;
/// Maximum number of nodes (processes) that may open one service.
const MAX_NODES: usize = 8;
/// Longest single block in an event wait; bounds how late a deadline is noticed when
/// notifications are lost or the peer does not notify (e.g. a driver that only publishes).
const MAX_WAIT_SLICE: Duration = Duration::from_millis(1);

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
        }
    }
}

impl fmt::Display for ServiceKind {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        f.write_str(self.suffix())
    }
}

/// How a receiving side waits for the next message.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default, serde::Serialize, serde::Deserialize)]
#[serde(rename_all = "lowercase")]
pub enum WakeMode {
    /// Busy-poll the subscriber: lowest latency, one core busy while waiting.
    Spin,
    /// Block on the wake-up event listener: a context switch per wake-up, no CPU while idle.
    #[default]
    Event,
}

/// Errors of the inter-process layer. Setup variants carry the full service name and
/// iceoryx2's error text; per-tick variants carry the [`ServiceKind`] and iceoryx2's
/// (`Copy`) error value, so that building them does not allocate.
#[derive(Debug, Error)]
pub enum IpcError {
    /// A node, instance or service name iceoryx2 does not accept (empty, too long, ...).
    #[error("invalid iceoryx2 name \"{name}\": {detail}")]
    InvalidName {
        /// The name as given.
        name: String,
        /// iceoryx2's error.
        detail: String,
    },
    /// The config file named by [`CONFIG_ENV`] could not be used.
    #[error("iceoryx2 config file \"{path}\": {detail}")]
    Config {
        /// The path as given.
        path: String,
        /// iceoryx2's error.
        detail: String,
    },
    /// The node could not be created.
    #[error("creating iceoryx2 node \"{name}\": {detail}")]
    Node {
        /// Node name.
        name: String,
        /// iceoryx2's error.
        detail: String,
    },
    /// Listing the nodes for dead-node cleanup failed.
    #[error("listing iceoryx2 nodes: {detail}")]
    NodeList {
        /// iceoryx2's error.
        detail: String,
    },
    /// A service could not be opened or created (e.g. `IncompatibleTypes` when the peer was
    /// built from another version of [`crate::messages`]).
    #[error("opening service \"{service}\": {detail}")]
    OpenService {
        /// Full service name.
        service: String,
        /// iceoryx2's error.
        detail: String,
    },
    /// A port could not be created (e.g. a second plant on one instance).
    #[error("creating {port} on service \"{service}\": {detail}")]
    CreatePort {
        /// Full service name.
        service: String,
        /// Port type, e.g. `"publisher"`.
        port: &'static str,
        /// iceoryx2's error.
        detail: String,
    },
    /// No shared-memory sample could be loaned for sending.
    #[error("loaning a sample on {service}: {source}")]
    Loan {
        /// The service.
        service: ServiceKind,
        /// iceoryx2's error.
        source: LoanError,
    },
    /// A sample or response could not be delivered.
    #[error("sending on {service}: {source}")]
    Send {
        /// The service.
        service: ServiceKind,
        /// iceoryx2's error.
        source: SendError,
    },
    /// Receiving failed.
    #[error("receiving on {service}: {source}")]
    Receive {
        /// The service.
        service: ServiceKind,
        /// iceoryx2's error.
        source: ReceiveError,
    },
    /// Connections to new peers could not be established.
    #[error("updating connections on {service}: {source}")]
    Connection {
        /// The service.
        service: ServiceKind,
        /// iceoryx2's error.
        source: ConnectionFailure,
    },
    /// A wake-up notification could not be sent.
    #[error("notifying on {service}: {source}")]
    Notify {
        /// The service.
        service: ServiceKind,
        /// iceoryx2's error.
        source: NotifierNotifyError,
    },
    /// Waiting on a wake-up listener failed.
    #[error("waiting on {service}: {source}")]
    Wait {
        /// The service.
        service: ServiceKind,
        /// iceoryx2's error.
        source: ListenerWaitError,
    },
    /// A blocking wait was interrupted by a signal (iceoryx2 captures SIGINT/SIGTERM): the
    /// caller should check [`termination_requested`] and usually stop.
    #[error("waiting on {service} was interrupted by a signal")]
    Interrupted {
        /// The service.
        service: ServiceKind,
    },
    /// A trial request could not be sent.
    #[error("sending a request on {service}: {source}")]
    Request {
        /// The service.
        service: ServiceKind,
        /// iceoryx2's error.
        source: RequestSendError,
    },
    /// No server (plant) was connected during the whole timeout.
    #[error("no server on {service} within {waited:?}")]
    NoServer {
        /// The service.
        service: ServiceKind,
        /// How long it was tried.
        waited: Duration,
    },
    /// The server did not answer in time.
    #[error("no response to request {id} on {service} within {waited:?}")]
    Timeout {
        /// The service.
        service: ServiceKind,
        /// The request id.
        id: u64,
        /// How long it was waited.
        waited: Duration,
    },
    /// The server dropped the request without answering.
    #[error("the server on {service} dropped request {id} without responding")]
    NoResponse {
        /// The service.
        service: ServiceKind,
        /// The request id.
        id: u64,
    },
    /// The response carries another request's id.
    #[error("response on {service} is for request {got} but request {expected} was sent")]
    ResponseMismatch {
        /// The service.
        service: ServiceKind,
        /// Id sent.
        expected: u64,
        /// Id received.
        got: u64,
    },
    /// A message to be sent failed validation.
    #[error("invalid message: {0}")]
    Message(#[from] MessageError),
}

/// The config every node of this project uses: iceoryx2's defaults, or the file named by
/// `$TOL_IOX2_CONFIG`. Loaded once per process.
pub fn ipc_config() -> Result<&'static Config, IpcError> {
    static CONFIG: OnceLock<Config> = OnceLock::new();
    if let Some(config) = CONFIG.get() {
        return Ok(config);
    }
    let config = match std::env::var(CONFIG_ENV) {
        Ok(path) => {
            let file = FilePath::new(path.as_bytes()).map_err(|e| IpcError::Config {
                path: path.clone(),
                detail: e.to_string(),
            })?;
            Config::from_file(&file).map_err(|e| IpcError::Config {
                path: path.clone(),
                detail: e.to_string(),
            })?
        }
        Err(_) => Config::default(),
    };
    Ok(CONFIG.get_or_init(|| config))
}

/// Creates the process's iceoryx2 node with [`ipc_config`] and sets iceoryx2's log level
/// once (from `IOX2_LOG_LEVEL`, default warn). Creating a node also removes the stale
/// resources of dead nodes.
pub fn make_node(name: &str) -> Result<IpcNode, IpcError> {
    static LOG_LEVEL: Once = Once::new();
    LOG_LEVEL.call_once(|| set_log_level_from_env_or(LogLevel::Warn));
    let config = ipc_config()?;
    let node_name = NodeName::new(name).map_err(|e| IpcError::InvalidName {
        name: name.to_owned(),
        detail: e.to_string(),
    })?;
    NodeBuilder::new()
        .name(&node_name)
        .config(config)
        .create::<ipc::Service>()
        .map_err(|e| IpcError::Node {
            name: name.to_owned(),
            detail: e.to_string(),
        })
}

/// Outcome of [`cleanup_dead_nodes`].
#[derive(Debug, Clone, Copy, Default, PartialEq, Eq)]
pub struct DeadNodeCleanup {
    /// Dead nodes whose resources were removed.
    pub removed: u64,
    /// Dead nodes whose resources could not be removed (permissions, or another process is
    /// removing them right now).
    pub failed: u64,
}

/// Removes the stale shared-memory resources of every dead node (a process that crashed or
/// was killed). Safe to call at any time; live nodes are left alone.
pub fn cleanup_dead_nodes() -> Result<DeadNodeCleanup, IpcError> {
    let config = ipc_config()?;
    let mut report = DeadNodeCleanup::default();
    IpcNode::list(config, |state| {
        if let NodeState::Dead(view) = state {
            match view.try_remove_stale_resources() {
                Ok(()) => report.removed += 1,
                Err(_) => report.failed += 1,
            }
        }
        CallbackProgression::Continue
    })
    .map_err(|e| IpcError::NodeList {
        detail: e.to_string(),
    })?;
    Ok(report)
}

/// Whether SIGINT or SIGTERM arrived since the last call. The first call installs
/// iceoryx2's capturing signal handlers (see the module docs): after it, those signals no
/// longer end the process, so keep polling. Reading clears the flag: latch the answer. Costs
/// a `nanosleep(0)` syscall: call it between trials or every few hundred ticks, not every
/// tick.
pub fn termination_requested(node: &IpcNode) -> bool {
    node.wait(Duration::ZERO).is_err()
}

/// The full name `{instance}/{kind.suffix()}`.
pub fn service_name(instance: &str, kind: ServiceKind) -> Result<ServiceName, IpcError> {
    let full = format!("{instance}/{}", kind.suffix());
    if instance.is_empty() {
        return Err(IpcError::InvalidName {
            name: full,
            detail: "empty instance name".to_owned(),
        });
    }
    ServiceName::new(&full).map_err(|e| IpcError::InvalidName {
        name: full,
        detail: e.to_string(),
    })
}

/// QoS of a publish-subscribe service; see the module docs for the values and reasons.
struct PubSubQos {
    history: usize,
    buffer: usize,
    publishers: usize,
    subscribers: usize,
}

const STATE_QOS: PubSubQos = PubSubQos {
    history: 1,
    buffer: 1,
    publishers: 1,
    subscribers: 4,
};
const COMMAND_QOS: PubSubQos = PubSubQos {
    history: 0,
    buffer: 1,
    publishers: 1,
    subscribers: 2,
};
const DIAGNOSTICS_QOS: PubSubQos = PubSubQos {
    history: 1,
    buffer: 8,
    publishers: 1,
    subscribers: 4,
};

fn open_error(name: &ServiceName, e: impl fmt::Display) -> IpcError {
    IpcError::OpenService {
        service: name.to_string(),
        detail: e.to_string(),
    }
}

fn port_error(
    instance: &str,
    kind: ServiceKind,
    port: &'static str,
    e: impl fmt::Display,
) -> IpcError {
    IpcError::CreatePort {
        service: format!("{instance}/{kind}"),
        port,
        detail: e.to_string(),
    }
}

fn pubsub<T>(
    node: &IpcNode,
    name: &ServiceName,
    qos: &PubSubQos,
) -> Result<publish_subscribe::PortFactory<ipc::Service, T, ()>, IpcError>
where
    T: fmt::Debug + iceoryx2::prelude::ZeroCopySend + 'static,
{
    node.service_builder(name)
        .publish_subscribe::<T>()
        .enable_safe_overflow(true)
        .history_size(qos.history)
        .subscriber_max_buffer_size(qos.buffer)
        .subscriber_max_borrowed_samples(1)
        .max_publishers(qos.publishers)
        .max_subscribers(qos.subscribers)
        .max_nodes(MAX_NODES)
        .open_or_create()
        .map_err(|e| open_error(name, e))
}

fn wake(node: &IpcNode, name: &ServiceName) -> Result<WakeService, IpcError> {
    node.service_builder(name)
        .event()
        .max_notifiers(4)
        .max_listeners(4)
        .max_nodes(MAX_NODES)
        .event_id_max_value(EVENT_ID_MAX)
        .disable_deadline()
        .disable_notifier_created_event()
        .disable_notifier_dropped_event()
        .disable_notifier_dead_event()
        .open_or_create()
        .map_err(|e| open_error(name, e))
}

/// Opens or creates `{instance}/tol/state` (plant -> controller, latest value).
pub fn state_service(node: &IpcNode, instance: &str) -> Result<StateService, IpcError> {
    pubsub(
        node,
        &service_name(instance, ServiceKind::State)?,
        &STATE_QOS,
    )
}

/// Opens or creates `{instance}/tol/command` (controller -> plant, latest value, no history).
pub fn command_service(node: &IpcNode, instance: &str) -> Result<CommandService, IpcError> {
    pubsub(
        node,
        &service_name(instance, ServiceKind::Command)?,
        &COMMAND_QOS,
    )
}

/// Opens or creates `{instance}/tol/diagnostics` (plant -> anyone, short FIFO).
pub fn diagnostics_service(node: &IpcNode, instance: &str) -> Result<DiagnosticsService, IpcError> {
    pubsub(
        node,
        &service_name(instance, ServiceKind::Diagnostics)?,
        &DIAGNOSTICS_QOS,
    )
}

/// Opens or creates `{instance}/tol/trial` (request-response, one server).
pub fn trial_service(node: &IpcNode, instance: &str) -> Result<TrialService, IpcError> {
    let name = service_name(instance, ServiceKind::Trial)?;
    node.service_builder(&name)
        .request_response::<TrialRequest, TrialResponse>()
        .enable_safe_overflow_for_requests(true)
        .enable_safe_overflow_for_responses(true)
        .enable_fire_and_forget_requests(false)
        .max_active_requests_per_client(2)
        .max_loaned_requests(1)
        .max_response_buffer_size(2)
        .max_borrowed_responses_per_pending_response(1)
        .max_servers(1)
        .max_clients(4)
        .max_nodes(MAX_NODES)
        .open_or_create()
        .map_err(|e| open_error(&name, e))
}

/// Opens or creates `{instance}/tol/wake/controller` (the plant wakes the controller).
pub fn controller_wake_service(node: &IpcNode, instance: &str) -> Result<WakeService, IpcError> {
    wake(node, &service_name(instance, ServiceKind::ControllerWake)?)
}

/// Opens or creates `{instance}/tol/wake/plant` (the controller wakes the plant).
pub fn plant_wake_service(node: &IpcNode, instance: &str) -> Result<WakeService, IpcError> {
    wake(node, &service_name(instance, ServiceKind::PlantWake)?)
}

/// One check of a wait loop.
enum Poll<T> {
    /// Data arrived: return it.
    Ready(T),
    /// Stop waiting early without data.
    Stop,
    /// Nothing yet.
    Pending,
}

/// Waits until `poll` is not pending or `timeout` has passed (`None` on timeout or stop).
/// Allocates nothing.
fn wait_until<T>(
    mode: WakeMode,
    timeout: Duration,
    listener: &Listener<ipc::Service>,
    wake_service: ServiceKind,
    mut poll: impl FnMut() -> Result<Poll<T>, IpcError>,
) -> Result<Option<T>, IpcError> {
    // `None`: a timeout too large to represent, i.e. wait forever.
    let deadline = Instant::now().checked_add(timeout);
    loop {
        match poll()? {
            Poll::Ready(value) => return Ok(Some(value)),
            Poll::Stop => return Ok(None),
            Poll::Pending => {}
        }
        let remaining = match deadline {
            Some(d) => d.saturating_duration_since(Instant::now()),
            None => MAX_WAIT_SLICE,
        };
        if remaining.is_zero() {
            return Ok(None);
        }
        match mode {
            WakeMode::Spin => core::hint::spin_loop(),
            WakeMode::Event => match listener.timed_wait(|_| {}, remaining.min(MAX_WAIT_SLICE)) {
                Ok(_) => {}
                Err(ListenerWaitError::InterruptSignal) => {
                    return Err(IpcError::Interrupted {
                        service: wake_service,
                    });
                }
                Err(source) => {
                    return Err(IpcError::Wait {
                        service: wake_service,
                        source,
                    });
                }
            },
        }
    }
}

/// Receives every queued sample and returns a copy of the last (newest) one.
fn newest<T>(
    subscriber: &Subscriber<ipc::Service, T, ()>,
    service: ServiceKind,
) -> Result<Option<T>, IpcError>
where
    T: Copy + fmt::Debug + iceoryx2::prelude::ZeroCopySend,
{
    let mut newest = None;
    while let Some(sample) = subscriber
        .receive()
        .map_err(|source| IpcError::Receive { service, source })?
    {
        newest = Some(*sample.payload());
    }
    Ok(newest)
}

/// Sends a copy of `value` through a loaned shared-memory sample (no heap allocation).
fn publish<T>(
    publisher: &Publisher<ipc::Service, T, ()>,
    service: ServiceKind,
    value: T,
) -> Result<(), IpcError>
where
    T: fmt::Debug + iceoryx2::prelude::ZeroCopySend,
{
    let sample = publisher
        .loan_uninit()
        .map_err(|source| IpcError::Loan { service, source })?;
    sample
        .write_payload(value)
        .send()
        .map_err(|source| IpcError::Send { service, source })?;
    Ok(())
}

fn notify(
    notifier: &Notifier<ipc::Service>,
    service: ServiceKind,
    id: EventId,
) -> Result<(), IpcError> {
    notifier
        .notify_with_custom_event_id(id)
        .map(|_| ())
        .map_err(|source| IpcError::Notify { service, source })
}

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
    state: Publisher<ipc::Service, StateSample, ()>,
    diagnostics: Publisher<ipc::Service, Diagnostics, ()>,
    command: Subscriber<ipc::Service, TorqueCommand, ()>,
    trial: Server<ipc::Service, TrialRequest, (), TrialResponse, ()>,
    /// Notifies the controller (`wake/controller`).
    wake_controller: Notifier<ipc::Service>,
    /// Woken by the controller (`wake/plant`).
    wake_me: Listener<ipc::Service>,
}

impl PlantPorts {
    /// Opens (or creates) all services of `instance` and the plant's ports on them.
    pub fn open(node: &IpcNode, instance: &str) -> Result<Self, IpcError> {
        let state_service = state_service(node, instance)?;
        let diagnostics_service = diagnostics_service(node, instance)?;
        let command_service = command_service(node, instance)?;
        let trial_service = trial_service(node, instance)?;
        let controller_wake = controller_wake_service(node, instance)?;
        let plant_wake = plant_wake_service(node, instance)?;

        let state = state_service
            .publisher_builder()
            .max_loaned_samples(1)
            .create()
            .map_err(|e| port_error(instance, ServiceKind::State, "publisher", e))?;
        let diagnostics = diagnostics_service
            .publisher_builder()
            .max_loaned_samples(1)
            .create()
            .map_err(|e| port_error(instance, ServiceKind::Diagnostics, "publisher", e))?;
        let command = command_service
            .subscriber_builder()
            .create()
            .map_err(|e| port_error(instance, ServiceKind::Command, "subscriber", e))?;
        let trial = trial_service
            .server_builder()
            .create()
            .map_err(|e| port_error(instance, ServiceKind::Trial, "server", e))?;
        let wake_controller = controller_wake
            .notifier_builder()
            .default_event_id(EVENT_STATE)
            .create()
            .map_err(|e| port_error(instance, ServiceKind::ControllerWake, "notifier", e))?;
        let wake_me = plant_wake
            .listener_builder()
            .create()
            .map_err(|e| port_error(instance, ServiceKind::PlantWake, "listener", e))?;
        Ok(Self {
            state,
            diagnostics,
            command,
            trial,
            wake_controller,
            wake_me,
        })
    }

    /// Publishes one state sample and wakes the controller. Per tick; no allocation.
    pub fn publish_state(&self, state: &StateSample) -> Result<(), IpcError> {
        publish(&self.state, ServiceKind::State, *state)?;
        notify(
            &self.wake_controller,
            ServiceKind::ControllerWake,
            EVENT_STATE,
        )
    }

    /// Publishes one diagnostics record (no wake-up: nobody blocks on diagnostics).
    pub fn publish_diagnostics(&self, diagnostics: &Diagnostics) -> Result<(), IpcError> {
        publish(&self.diagnostics, ServiceKind::Diagnostics, *diagnostics)
    }

    /// The newest command received since the last call, if any. Never blocks.
    pub fn try_receive_command(&self) -> Result<Option<TorqueCommand>, IpcError> {
        newest(&self.command, ServiceKind::Command)
    }

    /// Waits up to `timeout` for a command, returning early when a trial request arrives.
    /// Also delivers the state history to a controller that subscribed late (lockstep
    /// restart). No allocation.
    pub fn wait_command(&self, mode: WakeMode, timeout: Duration) -> Result<CommandWait, IpcError> {
        self.state
            .update_connections()
            .map_err(|source| IpcError::Connection {
                service: ServiceKind::State,
                source,
            })?;
        let mut trial_pending = false;
        let command = wait_until(mode, timeout, &self.wake_me, ServiceKind::PlantWake, || {
            if let Some(command) = self.try_receive_command()? {
                return Ok(Poll::Ready(command));
            }
            if self.trial_request_pending()? {
                trial_pending = true;
                return Ok(Poll::Stop);
            }
            Ok(Poll::Pending)
        })?;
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
        let service = ServiceKind::Trial;
        let mut served = 0;
        while let Some(active) = self
            .trial
            .receive()
            .map_err(|source| IpcError::Receive { service, source })?
        {
            let response = handler(active.payload());
            active
                .send_copy(response)
                .map_err(|source| IpcError::Send { service, source })?;
            served += 1;
        }
        if served > 0 {
            notify(
                &self.wake_controller,
                ServiceKind::ControllerWake,
                EVENT_TRIAL_RESPONSE,
            )?;
        }
        Ok(served)
    }

    /// Establishes connections to newly joined peers now (and delivers the state history).
    /// Sending does this implicitly; call it while idle for a long time.
    pub fn update_connections(&self) -> Result<(), IpcError> {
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
}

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
        let wake_plant = plant_wake
            .notifier_builder()
            .default_event_id(EVENT_TRIAL_REQUEST)
            .create()
            .map_err(|e| port_error(instance, ServiceKind::PlantWake, "notifier", e))?;
        let wake_me = controller_wake
            .listener_builder()
            .create()
            .map_err(|e| port_error(instance, ServiceKind::ControllerWake, "listener", e))?;
        Ok(Self {
            client,
            wake_plant,
            wake_me,
            next_id: 0,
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
        let service = ServiceKind::Trial;
        self.next_id = self.next_id.wrapping_add(1);
        let request = TrialRequest::new(self.next_id, kind, trial, q0, qd0)?;
        let start = Instant::now();
        let pending = loop {
            let pending = self
                .client
                .send_copy(request)
                .map_err(|source| IpcError::Request { service, source })?;
            if pending.number_of_server_connections() > 0 {
                break pending;
            }
            drop(pending);
            let waited = start.elapsed();
            if waited >= timeout {
                return Err(IpcError::NoServer { service, waited });
            }
            std::thread::sleep(MAX_WAIT_SLICE.min(timeout - waited));
        };
        notify(
            &self.wake_plant,
            ServiceKind::PlantWake,
            EVENT_TRIAL_REQUEST,
        )?;
        let remaining = timeout.saturating_sub(start.elapsed());
        let mut dropped = false;
        let response = wait_until(
            WakeMode::Event,
            remaining,
            &self.wake_me,
            ServiceKind::ControllerWake,
            || {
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
                    dropped = true;
                    return Ok(Poll::Stop);
                }
                Ok(Poll::Pending)
            },
        )?;
        match response {
            Some(response) if response.id == request.id => Ok(response),
            Some(response) => Err(IpcError::ResponseMismatch {
                service,
                expected: request.id,
                got: response.id,
            }),
            None if dropped => Err(IpcError::NoResponse {
                service,
                id: request.id,
            }),
            None => Err(IpcError::Timeout {
                service,
                id: request.id,
                waited: start.elapsed(),
            }),
        }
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
    state: Subscriber<ipc::Service, StateSample, ()>,
    diagnostics: Subscriber<ipc::Service, Diagnostics, ()>,
    command: Publisher<ipc::Service, TorqueCommand, ()>,
    /// Wakes the plant (`wake/plant`) after a command.
    wake_plant: Notifier<ipc::Service>,
    /// Woken by the plant (`wake/controller`) after a state.
    wake_me: Listener<ipc::Service>,
    trial: TrialClient,
}

impl ControllerPorts {
    /// Opens (or creates) all services of `instance` and the controller's ports on them.
    pub fn open(node: &IpcNode, instance: &str) -> Result<Self, IpcError> {
        let state_service = state_service(node, instance)?;
        let diagnostics_service = diagnostics_service(node, instance)?;
        let command_service = command_service(node, instance)?;
        let plant_wake = plant_wake_service(node, instance)?;
        let controller_wake = controller_wake_service(node, instance)?;
        let state = state_service
            .subscriber_builder()
            .create()
            .map_err(|e| port_error(instance, ServiceKind::State, "subscriber", e))?;
        let diagnostics = diagnostics_service
            .subscriber_builder()
            .create()
            .map_err(|e| port_error(instance, ServiceKind::Diagnostics, "subscriber", e))?;
        let command = command_service
            .publisher_builder()
            .max_loaned_samples(1)
            .create()
            .map_err(|e| port_error(instance, ServiceKind::Command, "publisher", e))?;
        let wake_plant = plant_wake
            .notifier_builder()
            .default_event_id(EVENT_COMMAND)
            .create()
            .map_err(|e| port_error(instance, ServiceKind::PlantWake, "notifier", e))?;
        let wake_me = controller_wake
            .listener_builder()
            .create()
            .map_err(|e| port_error(instance, ServiceKind::ControllerWake, "listener", e))?;
        let trial = TrialClient::open(node, instance)?;
        Ok(Self {
            state,
            diagnostics,
            command,
            wake_plant,
            wake_me,
            trial,
        })
    }

    /// The newest state received since the last call, if any. Never blocks. Not validated:
    /// use the [`StateSample`] accessors.
    pub fn try_receive_state(&self) -> Result<Option<StateSample>, IpcError> {
        newest(&self.state, ServiceKind::State)
    }

    /// Waits up to `timeout` for the next state (the newest, if several arrived). `None` on
    /// timeout. No allocation.
    pub fn wait_state(
        &self,
        mode: WakeMode,
        timeout: Duration,
    ) -> Result<Option<StateSample>, IpcError> {
        wait_until(
            mode,
            timeout,
            &self.wake_me,
            ServiceKind::ControllerWake,
            || {
                Ok(match self.try_receive_state()? {
                    Some(state) => Poll::Ready(state),
                    None => Poll::Pending,
                })
            },
        )
    }

    /// Publishes one command and wakes the plant. Per tick; no allocation. The command is
    /// sent as given (build it with [`TorqueCommand::new`] to have it checked first).
    pub fn send_command(&self, command: &TorqueCommand) -> Result<(), IpcError> {
        publish(&self.command, ServiceKind::Command, *command)?;
        notify(&self.wake_plant, ServiceKind::PlantWake, EVENT_COMMAND)
    }

    /// The oldest diagnostics record not yet received, if any (short FIFO, see module docs).
    pub fn try_receive_diagnostics(&self) -> Result<Option<Diagnostics>, IpcError> {
        self.diagnostics
            .receive()
            .map(|sample| sample.map(|s| *s.payload()))
            .map_err(|source| IpcError::Receive {
                service: ServiceKind::Diagnostics,
                source,
            })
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
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn service_names_carry_the_instance() {
        let name = service_name("inst-1", ServiceKind::State).map(|n| n.to_string());
        assert_eq!(name.ok().as_deref(), Some("inst-1/tol/state"));
        assert!(matches!(
            service_name("", ServiceKind::Command),
            Err(IpcError::InvalidName { .. })
        ));
        let long = "x".repeat(300);
        assert!(matches!(
            service_name(&long, ServiceKind::Trial),
            Err(IpcError::InvalidName { .. })
        ));
    }

    #[test]
    fn wake_mode_parses_from_config_text() {
        #[derive(serde::Deserialize)]
        struct Cfg {
            mode: WakeMode,
        }
        let cfg: Result<Cfg, _> = toml::from_str("mode = \"spin\"");
        assert_eq!(cfg.map(|c| c.mode).ok(), Some(WakeMode::Spin));
    }
}
