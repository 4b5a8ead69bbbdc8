//! The forwarding threads of both sides. Each owns its iceoryx2 node and ports (they are
//! `!Send`) and shares the Zenoh session; each waits in slices of [`SLICE`] so that a stop is
//! seen within one.
//!
//! | thread | plant's host (stands in for the controller) | controller's host (stands in for the plant) |
//! |---|---|---|
//! | state | `tol/state` + `tol/diagnostics` -> key `state` | key `state` -> `tol/diagnostics`, `tol/state`, `wake/controller` |
//! | command | key `command` -> `tol/command`, `wake/plant` | `tol/command` -> key `command` |
//! | trial | queryable `trial` -> `tol/trial` (a client) | `tol/trial` (the server) -> query `trial` |
//!
//! Samples are latest-value end to end: iceoryx2's buffers of one with overflow on each
//! host, Zenoh publishers that drop under congestion (`CongestionControl::Drop`, express,
//! `Priority::RealTime`), subscribers with a ring of one (`RingChannel::new(1)`): a sample
//! that a newer one overtook is dropped, never queued. The diagnostics records of a tick
//! travel in the same frame as its state sample (diagnostics first), so the controller finds
//! them when the sample wakes it, as on one host.
//!
//! Trial control is a Zenoh query per request (reliable: TCP, and the query's reply comes
//! back on the same session): the controller host's bridge sends a request only while the
//! plant host's queryable and command subscriber are matched (declared and reachable), and
//! the plant host's bridge carries it out only once the controller host's state subscriber
//! is matched (so that the sample a start publishes, and the command answering it, are not
//! dropped for want of a route while the link comes up: seen once in a lockstep test, where
//! the first trial then waited out its watchdog); exactly once, and answers the
//! iceoryx2 client exactly once: with the plant's response, or, when the link or the plant
//! behind it does not answer, with a refusal coded [`ERR_UNREACHABLE`] (never a retry that
//! could carry out a request twice). A client that stopped waiting gets no answer (iceoryx2
//! drops it, as for a local plant).
//!
//! Malformed frames from the link (wrong tag, size, byte order: [`common::wire`]) are
//! dropped with a message (the first of each kind, then every 1000th), never forwarded,
//! never a panic; a malformed trial request is answered with an error naming what was wrong.

use super::link::Link;
use super::owner::{self, Admission, Owner};
use anyhow::{Context, Result, anyhow};
use common::config::{BridgeMode, WakeMode};
use common::ipc::{
    self, CommandInjector, CommandTap, IpcError, StateInjector, StateTap, TrialClient, TrialServer,
};
use common::messages::{
    Diagnostics, ERR_BUSY, ERR_UNREACHABLE, StateSample, TorqueCommand, TrialKind, TrialRequest,
    TrialResponse,
};
use common::wire::{self, Wire};
use common::{errln, outln};
use std::ops::ControlFlow;
use std::path::PathBuf;
use std::sync::Mutex;
use std::sync::atomic::{AtomicBool, AtomicU64, Ordering};
use std::time::{Duration, Instant};
use zenoh::Wait;
use zenoh::handlers::{FifoChannelHandler, RingChannel};
use zenoh::qos::{CongestionControl, Priority};
use zenoh::query::Reply;

/// Longest single wait of a forwarding thread.
pub const SLICE: Duration = Duration::from_millis(10);

/// Which host's bridge this is.
#[derive(Debug, Clone, Copy, PartialEq, Eq, clap::ValueEnum)]
#[value(rename_all = "lowercase")]
pub enum Side {
    /// On the plant's host: stands in for the controller.
    Plant,
    /// On the controller's host: stands in for the plant.
    Controller,
}

impl Side {
    /// The name on the command line.
    pub fn name(self) -> &'static str {
        match self {
            Self::Plant => "plant",
            Self::Controller => "controller",
        }
    }
}

/// What the threads share: the stop flag, the first failure, counters.
#[derive(Debug, Default)]
pub struct Shared {
    stop: AtomicBool,
    interrupted: AtomicBool,
    failure: Mutex<Option<String>>,
    /// State frames forwarded.
    pub states: AtomicU64,
    /// Commands forwarded.
    pub commands: AtomicU64,
    /// Trial requests forwarded (answered either way).
    pub requests: AtomicU64,
    /// Requests answered with [`ERR_UNREACHABLE`].
    pub unreachable: AtomicU64,
    /// Malformed frames dropped.
    pub malformed: AtomicU64,
    /// The kinds of malformed frames seen (each is reported the first time).
    malformed_kinds: Mutex<Vec<&'static str>>,
    /// A `REQ_SHUTDOWN` forwarded and accepted by the plant (controller's host).
    pub plant_shut_down: AtomicBool,
    /// Plant's host: which controller host's session drives the plant.
    pub owner: std::sync::Arc<Owner>,
    /// Requests and commands of another controller host refused or dropped (plant's host).
    pub foreign: AtomicU64,
    /// The plant's report was served (plant's host).
    pub report_served: AtomicBool,
}

impl Shared {
    /// Whether the threads must stop.
    pub fn stopped(&self) -> bool {
        self.stop.load(Ordering::Relaxed)
    }

    /// Asks every thread to stop.
    pub fn stop(&self) {
        self.stop.store(true, Ordering::Relaxed);
    }

    /// A signal arrived (seen by a thread's wait or by the main loop).
    pub fn interrupt(&self) {
        self.interrupted.store(true, Ordering::Relaxed);
        self.stop();
    }

    /// Whether a signal ended the bridge.
    pub fn interrupted(&self) -> bool {
        self.interrupted.load(Ordering::Relaxed)
    }

    /// Records the first failure and stops everything.
    pub fn fail(&self, why: String) {
        if let Ok(mut f) = self.failure.lock() {
            f.get_or_insert(why);
        }
        self.stop();
    }

    /// The first failure, if any.
    pub fn failure(&self) -> Option<String> {
        self.failure.lock().ok().and_then(|f| f.clone())
    }

    fn malformed(&self, what: &'static str, e: impl std::fmt::Display) {
        let n = self.malformed.fetch_add(1, Ordering::Relaxed) + 1;
        let first_of_its_kind = self.malformed_kinds.lock().is_ok_and(|mut kinds| {
            let new = !kinds.contains(&what);
            if new {
                kinds.push(what);
            }
            new
        });
        if first_of_its_kind || n.is_multiple_of(1000) {
            errln!("bridge: dropped a malformed {what} from the link: {e} ({n} so far)");
        }
    }
}

/// What the threads need besides the link.
#[derive(Debug, Clone)]
pub struct Params {
    /// The instance.
    pub instance: String,
    /// The plant host's bridge: the longest wait for the plant's answer to a request.
    pub peer_timeout: Duration,
    /// The controller host's bridge: the longest wait for the link before a request is
    /// answered unreachable.
    pub link_timeout: Duration,
    /// Plant's host: the plant's report file to serve on `tol/<instance>/plant/report`.
    pub serve_report: Option<PathBuf>,
    /// Controller's host: this bridge's session token, attached to what it sends
    /// ([`super::owner`]).
    pub session: u64,
}

/// Runs `body` as a thread body: an error is recorded as the bridge's failure (and stops
/// the others); an interruption stops them.
pub fn thread_body(name: &str, shared: &Shared, body: impl FnOnce() -> Result<()>) {
    if let Err(e) = body() {
        if matches!(
            e.downcast_ref::<IpcError>(),
            Some(IpcError::Interrupted { .. })
        ) {
            shared.interrupt();
        } else {
            shared.fail(format!("{name}: {e:#}"));
        }
    }
}

fn node(role: &str) -> Result<ipc::IpcNode> {
    Ok(ipc::make_node(&format!(
        "tol-bridge-{role}-{}",
        std::process::id()
    ))?)
}

fn zerr(what: &str) -> impl Fn(zenoh::Error) -> anyhow::Error + '_ {
    move |e| anyhow!("{what}: {e}")
}

/// A Zenoh publisher for samples: latest value, lowest latency.
fn sample_publisher<'a>(link: &'a Link, key: &'a str) -> Result<zenoh::pubsub::Publisher<'a>> {
    link.session
        .declare_publisher(key)
        .congestion_control(CongestionControl::Drop)
        .priority(Priority::RealTime)
        .express(true)
        .wait()
        .map_err(zerr("declaring a Zenoh publisher"))
}

/// Plant's host, state thread: the plant's state and diagnostics to the link.
pub fn plant_state_up(link: &Link, p: &Params, shared: &Shared) -> Result<()> {
    let node = node("state")?;
    let tap = StateTap::open(&node, &p.instance)
        .context("opening the state subscribers (is a controller running on this host?)")?;
    let publisher = sample_publisher(link, &link.keys.state)?;
    let mut frame = Vec::with_capacity(4096);
    while !shared.stopped() {
        let Some(state) = tap.wait_state(WakeMode::Event, SLICE)? else {
            continue;
        };
        frame.clear();
        while let Some(d) = tap.try_receive_diagnostics()? {
            wire::push_record(&mut frame, &d);
        }
        wire::push_record(&mut frame, &state);
        publisher
            .put(frame.as_slice())
            .wait()
            .map_err(zerr("publishing a state frame"))?;
        shared.states.fetch_add(1, Ordering::Relaxed);
    }
    Ok(())
}

/// Plant's host, command thread: commands from the link to the plant.
pub fn plant_command_down(link: &Link, p: &Params, shared: &Shared) -> Result<()> {
    let node = node("command")?;
    let injector = CommandInjector::open(&node, &p.instance)
        .context("opening the command publisher (is a controller running on this host?)")?;
    let subscriber = link
        .session
        .declare_subscriber(&link.keys.command)
        .with(RingChannel::new(1))
        .wait()
        .map_err(zerr("declaring the command subscriber"))?;
    while !shared.stopped() {
        let sample = match subscriber.recv_timeout(SLICE) {
            Ok(Some(s)) => s,
            Ok(None) => continue,
            Err(e) => return Err(anyhow!("receiving commands from the link: {e}")),
        };
        let bytes = sample.payload().to_bytes();
        let command = match wire::decode::<TorqueCommand>(&bytes) {
            Ok(command) => command,
            Err(e) => {
                shared.malformed("command", e);
                continue;
            }
        };
        let token = owner::token_of(sample.attachment());
        if let Err(first) = shared.owner.command(token) {
            shared.foreign.fetch_add(1, Ordering::Relaxed);
            if first {
                errln!(
                    "bridge: dropped the commands of a controller host that does not drive \
                     this plant (session {}): another one does",
                    token.map_or_else(|| "none".to_string(), |t| format!("{t:016x}"))
                );
            }
            continue;
        }
        injector.send(&command)?;
        shared.commands.fetch_add(1, Ordering::Relaxed);
    }
    Ok(())
}

/// Plant's host, trial thread: requests from the link to the plant, its answers back; and
/// the plant's report when asked for it.
pub fn plant_trial(link: &Link, p: &Params, shared: &Shared) -> Result<()> {
    let node = node("trial")?;
    let mut client = TrialClient::open(&node, &p.instance)?;
    let queryable = link
        .session
        .declare_queryable(&link.keys.trial)
        .wait()
        .map_err(zerr("declaring the trial queryable"))?;
    let report = link
        .session
        .declare_queryable(&link.keys.report)
        .wait()
        .map_err(zerr("declaring the report queryable"))?;
    // Matched once the controller host's bridge subscribes to the states: a request is
    // carried out only then, so the sample a start publishes is not lost on the way.
    let state_probe = link
        .session
        .declare_publisher(&link.keys.state)
        .wait()
        .map_err(zerr("declaring the state probe"))?;
    while !shared.stopped() {
        if let Ok(Some(query)) = report.try_recv() {
            serve_report(&query, p, shared);
        }
        let query = match queryable.recv_timeout(SLICE) {
            Ok(Some(q)) => q,
            Ok(None) => continue,
            Err(e) => return Err(anyhow!("receiving trial requests from the link: {e}")),
        };
        let routes = (&mut client, &state_probe);
        if answer_trial_query(&query, routes, p, shared).is_break() {
            break;
        }
    }
    Ok(())
}

/// Plant's host: carries out one trial query from the link (a request of the controller host
/// that drives the plant, once that host subscribes to the states) and answers it. `Break`:
/// the bridge is stopping.
fn answer_trial_query(
    query: &zenoh::query::Query,
    (client, state_probe): (&mut TrialClient, &zenoh::pubsub::Publisher<'_>),
    p: &Params,
    shared: &Shared,
) -> ControlFlow<()> {
    let Some((request, token)) = read_trial_query(query, shared) else {
        return ControlFlow::Continue(());
    };
    if !admit_controller_host(query, &request, token, shared) {
        return ControlFlow::Continue(());
    }
    if !wait_matched(state_probe, p.link_timeout, shared) {
        let _ = query
            .reply_err(format!(
                "the controller host's bridge did not subscribe to the states within \
                 {:.1} s",
                p.link_timeout.as_secs_f64()
            ))
            .wait();
        return ControlFlow::Continue(());
    }
    let reply = match client.forward(&request, p.peer_timeout) {
        Ok(response) => query
            .reply(query.key_expr().clone(), wire::encode(&response))
            .wait(),
        Err(IpcError::Interrupted { .. }) => {
            let _ = query
                .reply_err("the plant host's bridge is stopping".to_string())
                .wait();
            shared.interrupt();
            return ControlFlow::Break(());
        }
        Err(e) => query
            .reply_err(format!(
                "the plant host's bridge got no answer from the plant: {e}"
            ))
            .wait(),
    };
    if let Err(e) = reply {
        errln!("bridge: answering a trial request over the link: {e}");
    }
    ControlFlow::Continue(())
}

/// The trial request of `query` and the session of the controller host that sent it; `None`
/// (the query answered with an error) when it is malformed or comes without a session.
fn read_trial_query(query: &zenoh::query::Query, shared: &Shared) -> Option<(TrialRequest, u64)> {
    let request = match query.payload().map(|b| b.to_bytes()) {
        None => Err("an empty trial query".to_string()),
        Some(bytes) => wire::decode::<TrialRequest>(&bytes).map_err(|e| e.to_string()),
    };
    let request = match request {
        Ok(r) => r,
        Err(e) => {
            shared.malformed("trial request", &e);
            let _ = query
                .reply_err(format!("the plant host's bridge refused the request: {e}"))
                .wait();
            return None;
        }
    };
    shared.requests.fetch_add(1, Ordering::Relaxed);
    let Some(token) = owner::token_of(query.attachment()) else {
        let _ = query
            .reply_err(
                "the plant host's bridge refused a trial request without a controller \
                 host's session (a bridge of another version?)"
                    .to_string(),
            )
            .wait();
        return None;
    };
    Some((request, token))
}

/// Whether the controller host of session `token` drives the plant (said when it starts to);
/// another one's `request` is refused with [`ERR_BUSY`].
fn admit_controller_host(
    query: &zenoh::query::Query,
    request: &TrialRequest,
    token: u64,
    shared: &Shared,
) -> bool {
    match shared.owner.admit(token) {
        Admission::Owner { new: true } => {
            outln!("bridge: the controller host of session {token:016x} drives the plant");
            true
        }
        Admission::Owner { new: false } => true,
        Admission::Busy {
            owner,
            heard,
            first,
        } => {
            shared.foreign.fetch_add(1, Ordering::Relaxed);
            if first {
                errln!(
                    "bridge: refused the trial requests of a second controller host \
                     (session {token:016x}): the one of session {owner:016x} drives this \
                     plant (heard {:.0} ms ago)",
                    heard.as_secs_f64() * 1e3
                );
            }
            let refusal = TrialResponse::refuse(request, ERR_BUSY, 0.0);
            if let Err(e) = query
                .reply(query.key_expr().clone(), wire::encode(&refusal))
                .wait()
            {
                errln!("bridge: answering a trial request over the link: {e}");
            }
            false
        }
    }
}

/// Waits up to `timeout` until `publisher` has a subscriber on the link; whether it has.
fn wait_matched(
    publisher: &zenoh::pubsub::Publisher<'_>,
    timeout: Duration,
    shared: &Shared,
) -> bool {
    let deadline = Instant::now() + timeout;
    loop {
        if publisher
            .matching_status()
            .wait()
            .is_ok_and(|m| m.matching())
        {
            return true;
        }
        if Instant::now() >= deadline || shared.stopped() {
            return false;
        }
        std::thread::sleep(Duration::from_millis(1));
    }
}

fn serve_report(query: &zenoh::query::Query, p: &Params, shared: &Shared) {
    let reply = match &p.serve_report {
        None => query
            .reply_err("this bridge serves no plant report".to_string())
            .wait(),
        Some(path) => match std::fs::read(path) {
            Ok(bytes) => match compact_report(&bytes) {
                Ok(bytes) => {
                    let r = query.reply(query.key_expr().clone(), bytes).wait();
                    shared.report_served.store(r.is_ok(), Ordering::Relaxed);
                    r
                }
                Err(e) => query
                    .reply_err(format!(
                        "the plant's report {} is unreadable: {e}",
                        path.display()
                    ))
                    .wait(),
            },
            Err(e) => query
                .reply_err(format!(
                    "the plant's report {} is not there (yet): {e}",
                    path.display()
                ))
                .wait(),
        },
    };
    if let Err(e) = reply {
        errln!("bridge: answering a report query: {e}");
    }
}

/// Largest report sent in one reply: the low-latency transport does not fragment, and a
/// batch holds at most 64 KiB.
const MAX_REPORT_BYTES: usize = 60_000;

/// The plant's report as compact JSON, within [`MAX_REPORT_BYTES`] (the distributions are
/// left out, as empty lists, if it would not fit; the percentiles stay).
fn compact_report(bytes: &[u8]) -> Result<Vec<u8>, serde_json::Error> {
    let mut value: serde_json::Value = serde_json::from_slice(bytes)?;
    let mut out = serde_json::to_vec(&value)?;
    if out.len() > MAX_REPORT_BYTES {
        for key in ["tick_to_command_cdf", "tick_period_cdf"] {
            if let Some(v) = value.get_mut(key)
                && v.is_array()
            {
                *v = serde_json::Value::Array(Vec::new());
            }
        }
        out = serde_json::to_vec(&value)?;
    }
    Ok(out)
}

/// The records of one state frame, checked: diagnostics first, then one state sample.
pub fn parse_state_frame(
    mut bytes: &[u8],
    diagnostics: &mut Vec<Diagnostics>,
) -> Result<StateSample, wire::WireError> {
    diagnostics.clear();
    loop {
        wire::check_byte_order::<StateSample>(bytes)?;
        let (tag, payload, rest) = wire::split_record(bytes)?;
        if tag == <Diagnostics as Wire>::TAG {
            diagnostics.push(wire::decode_payload(tag, payload)?);
            bytes = rest;
            continue;
        }
        let state = wire::decode_payload::<StateSample>(tag, payload)?;
        if !rest.is_empty() {
            return Err(wire::WireError::Trailing { extra: rest.len() });
        }
        return Ok(state);
    }
}

/// Controller's host, state thread: state frames from the link to the controller.
pub fn controller_state_down(link: &Link, p: &Params, shared: &Shared) -> Result<()> {
    let node = node("state")?;
    let injector = StateInjector::open(&node, &p.instance)
        .context("opening the state publishers (is a plant running on this host?)")?;
    if let Some(e) = injector.observers_unavailable() {
        errln!("bridge: running without observers on this host (tol/observe/* unavailable): {e}");
    }
    let subscriber = link
        .session
        .declare_subscriber(&link.keys.state)
        .with(RingChannel::new(1))
        .wait()
        .map_err(zerr("declaring the state subscriber"))?;
    let mut diagnostics = Vec::with_capacity(8);
    while !shared.stopped() {
        let sample = match subscriber.recv_timeout(SLICE) {
            Ok(Some(s)) => s,
            Ok(None) => continue,
            Err(e) => return Err(anyhow!("receiving states from the link: {e}")),
        };
        let bytes = sample.payload().to_bytes();
        match parse_state_frame(&bytes, &mut diagnostics) {
            Ok(state) => {
                for d in &diagnostics {
                    injector.publish_diagnostics(d)?;
                }
                injector.publish_state(&state)?;
                shared.states.fetch_add(1, Ordering::Relaxed);
            }
            Err(e) => shared.malformed("state frame", e),
        }
    }
    Ok(())
}

/// Controller's host, command thread: the controller's commands to the link.
pub fn controller_command_up(link: &Link, p: &Params, shared: &Shared) -> Result<()> {
    let node = node("command")?;
    let tap = CommandTap::open(&node, &p.instance)
        .context("opening the command subscriber (is a plant running on this host?)")?;
    let publisher = sample_publisher(link, &link.keys.command)?;
    while !shared.stopped() {
        let Some(command) = tap.wait_command(WakeMode::Event, SLICE)? else {
            continue;
        };
        publisher
            .put(wire::encode(&command))
            .attachment(owner::attachment(p.session))
            .wait()
            .map_err(zerr("publishing a command"))?;
        shared.commands.fetch_add(1, Ordering::Relaxed);
    }
    Ok(())
}

/// Controller's host, trial thread: serves `tol/trial` in the plant's place, each request
/// carried by one query.
pub fn controller_trial(link: &Link, p: &Params, shared: &Shared) -> Result<()> {
    let node = node("trial")?;
    let server = TrialServer::open(&node, &p.instance)
        .context("opening the trial server (is a plant running on this host?)")?;
    // The plant host's bridge waits up to the peer timeout for the plant: a little more.
    let query_timeout = p.peer_timeout + Duration::from_secs(1);
    let querier = link
        .session
        .declare_querier(&link.keys.trial)
        .timeout(query_timeout)
        .wait()
        .map_err(zerr("declaring the trial querier"))?;
    // Matched once the plant host's bridge subscribes to the commands.
    let command_probe = link
        .session
        .declare_publisher(&link.keys.command)
        .wait()
        .map_err(zerr("declaring the command probe"))?;
    while !shared.stopped() {
        if !server.wait_request(SLICE)? {
            continue;
        }
        server.serve(|request, waiting| {
            shared.requests.fetch_add(1, Ordering::Relaxed);
            let answer = query_plant(
                (&querier, &command_probe),
                request,
                waiting,
                (p.link_timeout, p.session),
                shared,
            );
            match answer {
                Some(Ok(response)) => {
                    if request.kind == TrialKind::Shutdown.code() && response.is_accepted() {
                        shared.plant_shut_down.store(true, Ordering::Relaxed);
                    }
                    Some(response)
                }
                Some(Err(why)) => {
                    shared.unreachable.fetch_add(1, Ordering::Relaxed);
                    errln!(
                        "bridge: trial request {:?} (trial {}) not carried to the plant: {why}",
                        request
                            .kind()
                            .map_or("unknown".to_string(), |k| format!("{k:?}")),
                        request.trial
                    );
                    Some(TrialResponse::refuse(request, ERR_UNREACHABLE, 0.0))
                }
                None => None,
            }
        })?;
    }
    Ok(())
}

/// One request to the plant through the link: `None` when the client stopped waiting before
/// it was sent, else the plant's response or why there is none.
fn query_plant(
    (querier, command_probe): (&zenoh::query::Querier<'_>, &zenoh::pubsub::Publisher<'_>),
    request: &TrialRequest,
    waiting: &dyn Fn() -> bool,
    (link_timeout, session): (Duration, u64),
    shared: &Shared,
) -> Option<Result<TrialResponse, String>> {
    if let Err(why) = wait_routes((querier, command_probe), waiting, link_timeout, shared)? {
        return Some(Err(why));
    }
    let replies = match querier
        .get()
        .payload(wire::encode(request))
        .attachment(owner::attachment(session))
        .wait()
    {
        Ok(r) => r,
        Err(e) => return Some(Err(format!("sending the query: {e}"))),
    };
    Some(read_replies(&replies, request, shared))
}

/// Waits until the plant host's queryable and its command subscriber are matched: a request
/// is not sent before (a request sent into a link that is down would be lost, or, worse,
/// carried out after we gave up; the answer to the sample a start publishes would be lost).
/// `None` when the client stopped waiting; `Err`: why the request cannot be sent.
fn wait_routes(
    (querier, command_probe): (&zenoh::query::Querier<'_>, &zenoh::pubsub::Publisher<'_>),
    waiting: &dyn Fn() -> bool,
    link_timeout: Duration,
    shared: &Shared,
) -> Option<Result<(), String>> {
    let deadline = Instant::now() + link_timeout;
    loop {
        if !waiting() {
            return None;
        }
        let matched =
            |m: zenoh::Result<zenoh::matching::MatchingStatus>| m.is_ok_and(|m| m.matching());
        if matched(querier.matching_status().wait())
            && matched(command_probe.matching_status().wait())
        {
            return Some(Ok(()));
        }
        if shared.stopped() {
            return Some(Err(
                "this bridge is stopping (its message says why)".to_string()
            ));
        }
        if Instant::now() >= deadline {
            return Some(Err(format!(
                "no plant host's bridge on the link for {:.1} s",
                link_timeout.as_secs_f64()
            )));
        }
        std::thread::sleep(Duration::from_millis(1));
    }
}

/// The plant's response among the replies to `request`, or why there is none. The querier's
/// timeout ends the replies; this loop ends when they do.
fn read_replies(
    replies: &FifoChannelHandler<Reply>,
    request: &TrialRequest,
    shared: &Shared,
) -> Result<TrialResponse, String> {
    let mut why = "no reply (the link or the plant host's bridge went down)".to_string();
    while let Ok(reply) = replies.recv() {
        match reply.result() {
            Ok(sample) => match wire::decode::<TrialResponse>(&sample.payload().to_bytes()) {
                Ok(response) if response.id == request.id => return Ok(response),
                Ok(response) => {
                    why = format!(
                        "a reply for request {} to request {}",
                        response.id, request.id
                    );
                }
                Err(e) => {
                    shared.malformed("trial response", e);
                    why = format!("a malformed reply: {e}");
                }
            },
            Err(e) => {
                why = e
                    .payload()
                    .try_to_string()
                    .map_or_else(|_| "an error reply".to_string(), |s| s.into_owned());
            }
        }
    }
    Err(why)
}

/// Controller's host: fetches the plant's report from the plant host's bridge (retrying
/// while the plant writes it) into `out`.
pub fn fetch_report(link: &Link, out: &std::path::Path, timeout: Duration) -> Result<()> {
    let start = Instant::now();
    let mut last = String::from("no answer");
    while start.elapsed() < timeout {
        let replies = link
            .session
            .get(&link.keys.report)
            .timeout(Duration::from_millis(500))
            .wait()
            .map_err(zerr("asking for the plant's report"))?;
        while let Ok(reply) = replies.recv() {
            match reply.result() {
                Ok(sample) => {
                    let bytes = sample.payload().to_bytes();
                    if let Some(dir) = out.parent().filter(|d| !d.as_os_str().is_empty()) {
                        std::fs::create_dir_all(dir)
                            .with_context(|| format!("creating {}", dir.display()))?;
                    }
                    std::fs::write(out, &bytes)
                        .with_context(|| format!("writing the plant's report {}", out.display()))?;
                    return Ok(());
                }
                Err(e) => {
                    last = e
                        .payload()
                        .try_to_string()
                        .map_or_else(|_| "an error reply".to_string(), |s| s.into_owned());
                }
            }
        }
        std::thread::sleep(Duration::from_millis(50));
    }
    Err(anyhow!(
        "the plant's report did not come over the link within {:.1} s: {last}",
        timeout.as_secs_f64()
    ))
}

/// Whether a lost link ends this bridge (the connecting side's) or it waits for the peer to
/// come back (the listening side's).
pub fn link_loss_ends(mode: BridgeMode) -> bool {
    mode == BridgeMode::Connect
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn state_frames_parse_and_malformed_ones_are_refused() {
        let mut frame = Vec::new();
        let d = Diagnostics {
            seq: 4,
            ..Diagnostics::default()
        };
        let s = StateSample {
            seq: 4,
            ..StateSample::default()
        };
        wire::push_record(&mut frame, &d);
        wire::push_record(&mut frame, &s);
        let mut diags = Vec::new();
        assert_eq!(parse_state_frame(&frame, &mut diags), Ok(s));
        assert_eq!(diags, vec![d]);
        // A frame with no state, a truncated one, a trailing byte: refused.
        let only_diag = wire::encode(&d);
        assert!(parse_state_frame(&only_diag, &mut diags).is_err());
        assert!(parse_state_frame(&frame[..frame.len() - 1], &mut diags).is_err());
        let mut long = frame.clone();
        long.push(1);
        assert!(parse_state_frame(&long, &mut diags).is_err());
        assert!(parse_state_frame(&wire::encode(&TorqueCommand::default()), &mut diags).is_err());
    }

    #[test]
    fn a_large_report_loses_its_distributions_only() {
        let cdf: Vec<[f64; 2]> = (0..8000).map(|i| [f64::from(i) * 1.5, 0.5]).collect();
        let report = serde_json::json!({
            "pid": 7,
            "tick_to_command_cdf": cdf,
            "tick_period_cdf": null,
            "tick_to_command_us": { "p50": 1.0 },
        });
        let text = serde_json::to_vec_pretty(&report).expect("json");
        let out = compact_report(&text).expect("valid");
        assert!(out.len() <= MAX_REPORT_BYTES, "{}", out.len());
        let back: serde_json::Value = serde_json::from_slice(&out).expect("json");
        assert_eq!(back["pid"], 7);
        assert_eq!(back["tick_to_command_cdf"], serde_json::json!([]));
        assert_eq!(back["tick_to_command_us"]["p50"], 1.0);
        assert!(compact_report(b"{ not json").is_err());
        let small = serde_json::to_vec_pretty(
            &serde_json::json!({ "pid": 1, "tick_to_command_cdf": [[1.0, 1.0]] }),
        )
        .expect("json");
        let kept: serde_json::Value =
            serde_json::from_slice(&compact_report(&small).expect("valid")).expect("json");
        assert_eq!(kept["tick_to_command_cdf"], serde_json::json!([[1.0, 1.0]]));
    }
}
