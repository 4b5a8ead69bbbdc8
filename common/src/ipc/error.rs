//! Errors of the inter-process layer. Setup variants carry the full service name and
//! iceoryx2's error text; per-tick variants carry the [`ServiceKind`] and iceoryx2's (`Copy`)
//! error value, so that building them does not allocate.

use super::kind::ServiceKind;
use crate::messages::MessageError;
use core::time::Duration;
use iceoryx2::port::client::RequestSendError;
use iceoryx2::port::listener::ListenerWaitError;
use iceoryx2::port::notifier::NotifierNotifyError;
use iceoryx2::port::update_connections::ConnectionFailure;
use iceoryx2::port::{LoanError, ReceiveError, SendError};
use thiserror::Error;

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
