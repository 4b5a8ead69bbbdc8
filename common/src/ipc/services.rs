//! The services of one instance: their names, their QoS, and the one function per service
//! that opens or creates it (used by both sides, so their QoS cannot drift apart).

use super::error::IpcError;
use super::kind::ServiceKind;
use crate::messages::{Diagnostics, StateSample, TorqueCommand, TrialRequest, TrialResponse};
use core::fmt;
use core::time::Duration;
use iceoryx2::node::Node;
use iceoryx2::port::listener::Listener;
use iceoryx2::port::notifier::Notifier;
use iceoryx2::port::publisher::Publisher;
use iceoryx2::port::subscriber::Subscriber;
use iceoryx2::prelude::{EventId, ServiceName, ZeroCopySend, ipc};
use iceoryx2::service::port_factory::{event, publish_subscribe, request_response};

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
pub(super) const MAX_WAIT_SLICE: Duration = Duration::from_millis(1);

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
    nodes: usize,
}

/// The loop's state service: the plant publishes, the controller alone subscribes.
const STATE_QOS: PubSubQos = PubSubQos {
    history: 1,
    buffer: 1,
    publishers: 1,
    subscribers: 1,
    nodes: MAX_NODES,
};

const COMMAND_QOS: PubSubQos = PubSubQos {
    history: 0,
    buffer: 1,
    publishers: 1,
    subscribers: 2,
    nodes: MAX_NODES,
};

/// The loop's diagnostics service: the plant publishes, the controller alone subscribes.
const DIAGNOSTICS_QOS: PubSubQos = PubSubQos {
    history: 1,
    buffer: 8,
    publishers: 1,
    subscribers: 1,
    nodes: MAX_NODES,
};

/// Subscribers each `tol/observe/*` service has room for.
pub const OBSERVE_SUBSCRIBERS: usize = 16;

/// Nodes that may open one observe service (the plant and its observers).
const OBSERVE_NODES: usize = OBSERVE_SUBSCRIBERS + 2;

/// `tol/observe/state`: latest value for any number of observers.
const OBSERVE_STATE_QOS: PubSubQos = PubSubQos {
    history: 1,
    buffer: 1,
    publishers: 1,
    subscribers: OBSERVE_SUBSCRIBERS,
    nodes: OBSERVE_NODES,
};

/// `tol/observe/diagnostics`: a short FIFO, as the loop's.
const OBSERVE_DIAGNOSTICS_QOS: PubSubQos = PubSubQos {
    history: 1,
    buffer: 8,
    publishers: 1,
    subscribers: OBSERVE_SUBSCRIBERS,
    nodes: OBSERVE_NODES,
};

impl PubSubQos {
    /// In words, for a user whose plant created the service itself.
    fn text(&self, payload: &str) -> String {
        format!(
            "publish-subscribe of {payload}, history >= {}, subscriber buffer >= {}, safe \
             overflow, room for {} publisher(s), {} subscriber(s) and {} nodes",
            self.history, self.buffer, self.publishers, self.subscribers, self.nodes
        )
    }
}

/// What the opener of `kind`'s service asks of an existing one, in words: a plant that
/// creates the service itself must offer at least this (iceoryx2 refuses to open a service
/// that offers less, or another payload type).
pub fn requested_qos(kind: ServiceKind) -> String {
    fn payload<T>(name: &str) -> String {
        format!(
            "{name} ({} bytes, alignment {})",
            core::mem::size_of::<T>(),
            core::mem::align_of::<T>()
        )
    }
    let state = payload::<StateSample>("tol::StateSample.v1");
    let diagnostics = payload::<Diagnostics>("tol::Diagnostics.v1");
    match kind {
        ServiceKind::State => STATE_QOS.text(&state),
        ServiceKind::Command => {
            COMMAND_QOS.text(&payload::<TorqueCommand>("tol::TorqueCommand.v1"))
        }
        ServiceKind::Diagnostics => DIAGNOSTICS_QOS.text(&diagnostics),
        ServiceKind::ObserveState => OBSERVE_STATE_QOS.text(&state),
        ServiceKind::ObserveDiagnostics => OBSERVE_DIAGNOSTICS_QOS.text(&diagnostics),
        ServiceKind::Trial => format!(
            "request-response of {} / {}, safe overflow both ways, no fire-and-forget \
             requests, 2 active requests per client, 1 loaned request, response buffer >= 2, 1 \
             borrowed response, room for 1 server, 4 clients and {MAX_NODES} nodes",
            payload::<TrialRequest>("tol::TrialRequest.v2"),
            payload::<TrialResponse>("tol::TrialResponse.v2"),
        ),
        ServiceKind::ControllerWake | ServiceKind::PlantWake => format!(
            "event, event ids up to {EVENT_ID_MAX}, no deadline, no notifier created / dropped \
             / dead events, room for 4 notifiers, 4 listeners and {MAX_NODES} nodes"
        ),
    }
}

fn open_error(name: &ServiceName, e: impl fmt::Display) -> IpcError {
    let detail = e.to_string();
    let hint = if detail.contains("DoesNotSupportRequested")
        || detail.contains("Incompatible")
        || detail.contains("ExceedsMaxNumberOfNodes")
    {
        " (the service exists with other types or QoS than this project's: another program \
         created it, e.g. an observer that created a service instead of opening it, or a build \
         of another version; stop that program and start again, or choose another --instance)"
    } else {
        ""
    };
    IpcError::OpenService {
        service: name.to_string(),
        detail: format!("{detail}{hint}"),
    }
}

/// What a port-creation failure most likely means, for the user.
fn port_hint(kind: ServiceKind, detail: &str) -> &'static str {
    let publishers = detail.contains("ExceedsMaxSupportedPublishers");
    let subscribers = detail.contains("ExceedsMaxSupportedSubscribers");
    match kind {
        ServiceKind::Command if publishers => {
            " (another controller is already commanding this instance's plant)"
        }
        ServiceKind::State | ServiceKind::Diagnostics if publishers => {
            " (another plant is already running on this instance)"
        }
        ServiceKind::Trial if detail.contains("ExceedsMaxSupportedServers") => {
            " (another plant is already running on this instance)"
        }
        ServiceKind::State | ServiceKind::Diagnostics if subscribers => {
            " (its one subscriber is taken: another controller, or an observer that subscribed \
             to the loop's service; observers subscribe to tol/observe/state and \
             tol/observe/diagnostics)"
        }
        ServiceKind::Command if subscribers => {
            " (another plant is already running on this instance)"
        }
        ServiceKind::ObserveState | ServiceKind::ObserveDiagnostics if subscribers => {
            " (all observer places are taken)"
        }
        _ => "",
    }
}

pub(super) fn port_error(
    instance: &str,
    kind: ServiceKind,
    port: &'static str,
    e: impl fmt::Display,
) -> IpcError {
    let detail = e.to_string();
    let hint = port_hint(kind, &detail);
    IpcError::CreatePort {
        service: format!("{instance}/{kind}"),
        port,
        detail: format!("{detail}{hint}"),
    }
}

/// A subscriber on `svc`, its failure named by the service and the port.
pub(super) fn subscriber<T>(
    svc: &publish_subscribe::PortFactory<ipc::Service, T, ()>,
    instance: &str,
    kind: ServiceKind,
) -> Result<Subscriber<ipc::Service, T, ()>, IpcError>
where
    T: fmt::Debug + ZeroCopySend + 'static,
{
    svc.subscriber_builder()
        .create()
        .map_err(|e| port_error(instance, kind, "subscriber", e))
}

/// A publisher on `svc` that loans one sample at a time (what every publisher here sends:
/// the newest value).
pub(super) fn publisher<T>(
    svc: &publish_subscribe::PortFactory<ipc::Service, T, ()>,
    instance: &str,
    kind: ServiceKind,
) -> Result<Publisher<ipc::Service, T, ()>, IpcError>
where
    T: fmt::Debug + ZeroCopySend + 'static,
{
    svc.publisher_builder()
        .max_loaned_samples(1)
        .create()
        .map_err(|e| port_error(instance, kind, "publisher", e))
}

/// A listener on a wake-up service.
pub(super) fn listener(
    svc: &WakeService,
    instance: &str,
    kind: ServiceKind,
) -> Result<Listener<ipc::Service>, IpcError> {
    svc.listener_builder()
        .create()
        .map_err(|e| port_error(instance, kind, "listener", e))
}

/// A notifier on a wake-up service that sends `id`.
pub(super) fn notifier(
    svc: &WakeService,
    instance: &str,
    kind: ServiceKind,
    id: EventId,
) -> Result<Notifier<ipc::Service>, IpcError> {
    svc.notifier_builder()
        .default_event_id(id)
        .create()
        .map_err(|e| port_error(instance, kind, "notifier", e))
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
        .max_nodes(qos.nodes)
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

/// Opens or creates `{instance}/tol/observe/state` (plant -> observers, latest value).
pub fn observe_state_service(node: &IpcNode, instance: &str) -> Result<StateService, IpcError> {
    pubsub(
        node,
        &service_name(instance, ServiceKind::ObserveState)?,
        &OBSERVE_STATE_QOS,
    )
}

/// Opens or creates `{instance}/tol/observe/diagnostics` (plant -> observers, short FIFO).
pub fn observe_diagnostics_service(
    node: &IpcNode,
    instance: &str,
) -> Result<DiagnosticsService, IpcError> {
    pubsub(
        node,
        &service_name(instance, ServiceKind::ObserveDiagnostics)?,
        &OBSERVE_DIAGNOSTICS_QOS,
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

/// Whether a server (a plant) serves the trial service `service` now. Clean up dead nodes
/// before opening it ([`super::cleanup_dead_nodes`]), so that a dead plant's server is not
/// counted.
pub fn trial_served(service: &TrialService) -> bool {
    use iceoryx2::service::port_factory::PortFactory as _;
    service.dynamic_config().number_of_servers() > 0
}

/// Opens or creates `{instance}/tol/wake/controller` (the plant wakes the controller).
pub fn controller_wake_service(node: &IpcNode, instance: &str) -> Result<WakeService, IpcError> {
    wake(node, &service_name(instance, ServiceKind::ControllerWake)?)
}

/// Opens or creates `{instance}/tol/wake/plant` (the controller wakes the plant).
pub fn plant_wake_service(node: &IpcNode, instance: &str) -> Result<WakeService, IpcError> {
    wake(node, &service_name(instance, ServiceKind::PlantWake)?)
}

/// The services of an instance that both the plant and the controller open (state,
/// command, diagnostics, trial, both wake-ups), opened (or created) through the functions
/// above and held: while a value lives they exist, so processes started after it only open
/// them. The launcher holds one for its children (`controller::launcher`): two processes that
/// start together otherwise race to create the same service, and iceoryx2 makes the one that
/// finds it half-created sleep 25 ms before it looks again (its `IO_TICK_TIME`), about a seventh of a
/// lockstep launch. The `tol/observe/*` services are left to the plant, their one creator
/// among the two (each service held costs the holder about 1.5 ms here).
pub struct InstanceServices {
    _state: StateService,
    _command: CommandService,
    _diagnostics: DiagnosticsService,
    trial: TrialService,
    _wake_controller: WakeService,
    _wake_plant: WakeService,
}

impl fmt::Debug for InstanceServices {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        f.debug_struct("InstanceServices").finish_non_exhaustive()
    }
}

impl InstanceServices {
    /// Opens (or creates) the services of `instance` that both sides open, on `node`.
    pub fn open(node: &IpcNode, instance: &str) -> Result<Self, IpcError> {
        Ok(Self {
            _state: state_service(node, instance)?,
            _command: command_service(node, instance)?,
            _diagnostics: diagnostics_service(node, instance)?,
            trial: trial_service(node, instance)?,
            _wake_controller: controller_wake_service(node, instance)?,
            _wake_plant: plant_wake_service(node, instance)?,
        })
    }

    /// Whether a plant serves the instance's trial service now ([`trial_served`]).
    pub fn plant_serving(&self) -> bool {
        trial_served(&self.trial)
    }
}
