//! Two-process round trips: this process sends a [`StateSample`] (the ping) and times the
//! [`TorqueCommand`] that answers it (the pong); the peer, this same binary started as
//! `latency peer TRANSPORT ENDPOINT`, answers every ping at once. Strict alternation, so
//! nothing queues; the first round trips (warm-up) are not counted.
//!
//! Start-up: the first ping is re-sent every 10 ms until a pong comes back (a ping sent before
//! the peer listens is lost on every transport), so no side waits for a fixed time.

use super::wire::{bytes_of, from_bytes};
use anyhow::{Context, Result, bail};
use common::config::WakeMode;
use common::ipc::{self, CommandWait, ControllerPorts, IpcNode, PlantPorts};
use common::messages::{StateSample, TorqueCommand};
use common::runtime::LatencyHistogram;
use iceoryx2::port::listener::Listener;
use iceoryx2::port::notifier::Notifier;
use iceoryx2::port::publisher::Publisher;
use iceoryx2::port::subscriber::Subscriber;
use iceoryx2::prelude::{ServiceName, ipc as iox};
use iceoryx2::service::port_factory::publish_subscribe::PortFactory as PubSubFactory;
use std::net::UdpSocket;
use std::os::unix::net::UnixDatagram;
use std::path::{Path, PathBuf};
use std::process::{Child, Command, Stdio};
use std::time::{Duration, Instant};

/// Sequence number of the ping that tells the peer to exit.
const STOP: u64 = u64::MAX;
/// Longest wait for one pong (or ping, in the peer) before giving up.
const WAIT: Duration = Duration::from_secs(10);
/// How often the first ping is re-sent while the peer starts.
const RETRY: Duration = Duration::from_millis(10);
/// The peer exits after this long whatever happens.
const PEER_LIFETIME: Duration = Duration::from_secs(300);

/// What carries the round trips.
#[derive(Debug, Clone, Copy, PartialEq, Eq, clap::ValueEnum)]
pub enum Transport {
    /// Bare iceoryx2 publish-subscribe, both sides busy-polling.
    Iceoryx2Poll,
    /// Bare iceoryx2 publish-subscribe, an event notification each way.
    Iceoryx2Event,
    /// A UDP socket on the loopback, blocking receive.
    Udp,
    /// A Unix datagram socket, blocking receive.
    Uds,
    /// The project's ports (this side the plant's, the peer the controller's), event wake-up.
    Protocol,
    /// The project's ports, both sides spinning.
    ProtocolSpin,
    /// The project's ports, event wake-up through a doorbell this process creates and
    /// passes to the peer as the launcher does (`common::ipc::doorbell`). Installs the
    /// doorbell in this process: measure it after the other in-process transports.
    ProtocolDoorbell,
    /// The project's ports through two Zenoh bridges on the loopback: this side the plant's
    /// ports and `bridge --side plant` (listening) in this process's iceoryx2 domain, the
    /// peer the controller's ports and `bridge --side controller` (connecting) in a domain of
    /// their own, so the round trip crosses both bridges and the TCP link twice.
    BridgeLoopback,
    /// [`Transport::BridgeLoopback`] with the link authenticated (`bridge.credentials` on
    /// both bridges: Zenoh's user/password handshake when the link comes up).
    BridgeLoopbackAuth,
}

impl Transport {
    /// The name on the peer's command line.
    pub fn name(self) -> &'static str {
        match self {
            Self::Iceoryx2Poll => "iceoryx2-poll",
            Self::Iceoryx2Event => "iceoryx2-event",
            Self::Udp => "udp",
            Self::Uds => "uds",
            Self::Protocol => "protocol",
            Self::ProtocolSpin => "protocol-spin",
            Self::ProtocolDoorbell => "protocol-doorbell",
            Self::BridgeLoopback => "bridge-loopback",
            Self::BridgeLoopbackAuth => "bridge-loopback-auth",
        }
    }
}

/// One side of a transport: send a ping or pong, wait for the other.
trait Side {
    /// Sends the ping (this process) or the pong (the peer).
    fn send(&mut self, seq: u64) -> Result<()>;
    /// Waits up to `timeout` for the other side's message; its sequence number (the ping's
    /// `seq`, or the pong's `state_seq`).
    fn receive(&mut self, timeout: Duration) -> Result<Option<u64>>;
}

fn ping(seq: u64) -> StateSample {
    StateSample {
        seq,
        trial: 1,
        joint_count: 6,
        actuator_count: 6,
        plant_time: seq as f64 * 1e-3,
        ..StateSample::default()
    }
}

fn pong(state_seq: u64) -> TorqueCommand {
    TorqueCommand {
        seq: state_seq,
        trial: 1,
        actuator_count: 6,
        state_seq,
        ..TorqueCommand::default()
    }
}

// ---------------------------------------------------------------------------------------
// Bare iceoryx2

fn raw_name(instance: &str, what: &str) -> Result<ServiceName> {
    ServiceName::new(&format!("{instance}/raw/{what}"))
        .map_err(|e| anyhow::anyhow!("service name {instance}/raw/{what}: {e}"))
}

/// Bare iceoryx2: one publish-subscribe service each way (history 0, buffer 1, safe
/// overflow: latest value, like ours) and, for the event variant, one event service each way.
struct RawSide<
    Out: std::fmt::Debug + iceoryx2::prelude::ZeroCopySend + 'static,
    In: std::fmt::Debug + iceoryx2::prelude::ZeroCopySend + 'static,
> {
    publisher: Publisher<iox::Service, Out, ()>,
    subscriber: Subscriber<iox::Service, In, ()>,
    notifier: Option<Notifier<iox::Service>>,
    listener: Option<Listener<iox::Service>>,
    make: fn(u64) -> Out,
    seq_of: fn(&In) -> u64,
}

/// This side of the bare iceoryx2 pair: publishes on `out_name`, subscribes to `in_name`
/// and, with `event`, notifies the event `wake.0` and listens on `wake.1`.
fn raw_side<Out, In>(
    node: &IpcNode,
    instance: &str,
    (out_name, in_name): (&str, &str),
    wake: (&str, &str),
    event: bool,
    make: fn(u64) -> Out,
    seq_of: fn(&In) -> u64,
) -> Result<RawSide<Out, In>>
where
    Out: std::fmt::Debug + iceoryx2::prelude::ZeroCopySend + 'static,
    In: std::fmt::Debug + iceoryx2::prelude::ZeroCopySend + 'static,
{
    let out = raw_pubsub::<Out>(node, instance, out_name)?;
    let inn = raw_pubsub::<In>(node, instance, in_name)?;
    let publisher = out
        .publisher_builder()
        .create()
        .map_err(|e| anyhow::anyhow!("raw publisher: {e}"))?;
    let subscriber = inn
        .subscriber_builder()
        .create()
        .map_err(|e| anyhow::anyhow!("raw subscriber: {e}"))?;
    let (notifier, listener) = if event {
        let (notifier, listener) = raw_events(node, instance, wake)?;
        (Some(notifier), Some(listener))
    } else {
        (None, None)
    };
    Ok(RawSide {
        publisher,
        subscriber,
        notifier,
        listener,
        make,
        seq_of,
    })
}

/// The bare publish-subscribe service `{instance}/raw/{name}` of `T` (history 0, buffer 1,
/// safe overflow).
fn raw_pubsub<T>(
    node: &IpcNode,
    instance: &str,
    name: &str,
) -> Result<PubSubFactory<iox::Service, T, ()>>
where
    T: std::fmt::Debug + iceoryx2::prelude::ZeroCopySend + 'static,
{
    node.service_builder(&raw_name(instance, name)?)
        .publish_subscribe::<T>()
        .history_size(0)
        .subscriber_max_buffer_size(1)
        .enable_safe_overflow(true)
        .open_or_create()
        .map_err(|e| anyhow::anyhow!("raw {name} service: {e}"))
}

/// The event variant's wake-ups: a notifier of the other side's event service and a
/// listener on this side's.
fn raw_events(
    node: &IpcNode,
    instance: &str,
    (wake_other, wake_me): (&str, &str),
) -> Result<(Notifier<iox::Service>, Listener<iox::Service>)> {
    let other = node
        .service_builder(&raw_name(instance, wake_other)?)
        .event()
        .open_or_create()
        .map_err(|e| anyhow::anyhow!("raw event {wake_other}: {e}"))?;
    let me = node
        .service_builder(&raw_name(instance, wake_me)?)
        .event()
        .open_or_create()
        .map_err(|e| anyhow::anyhow!("raw event {wake_me}: {e}"))?;
    Ok((
        other
            .notifier_builder()
            .create()
            .map_err(|e| anyhow::anyhow!("raw notifier: {e}"))?,
        me.listener_builder()
            .create()
            .map_err(|e| anyhow::anyhow!("raw listener: {e}"))?,
    ))
}

impl<Out, In> Side for RawSide<Out, In>
where
    Out: std::fmt::Debug + iceoryx2::prelude::ZeroCopySend + 'static,
    In: std::fmt::Debug + iceoryx2::prelude::ZeroCopySend + 'static,
{
    fn send(&mut self, seq: u64) -> Result<()> {
        self.publisher
            .send_copy((self.make)(seq))
            .map_err(|e| anyhow::anyhow!("raw send: {e}"))?;
        if let Some(n) = &self.notifier {
            n.notify().map_err(|e| anyhow::anyhow!("raw notify: {e}"))?;
        }
        Ok(())
    }

    fn receive(&mut self, timeout: Duration) -> Result<Option<u64>> {
        let deadline = Instant::now() + timeout;
        loop {
            if let Some(sample) = self
                .subscriber
                .receive()
                .map_err(|e| anyhow::anyhow!("raw receive: {e}"))?
            {
                return Ok(Some((self.seq_of)(sample.payload())));
            }
            let now = Instant::now();
            if now >= deadline {
                return Ok(None);
            }
            match &self.listener {
                Some(l) => {
                    l.timed_wait(|_| {}, (deadline - now).min(Duration::from_millis(1)))
                        .map_err(|e| anyhow::anyhow!("raw wait: {e}"))?;
                }
                None => std::hint::spin_loop(),
            }
        }
    }
}

// ---------------------------------------------------------------------------------------
// The project's ports

/// This process as the plant: publish the sample, wait for the command.
struct PlantSide {
    ports: PlantPorts,
    wake: WakeMode,
}

impl Side for PlantSide {
    fn send(&mut self, seq: u64) -> Result<()> {
        Ok(self.ports.publish_state(&ping(seq))?)
    }

    fn receive(&mut self, timeout: Duration) -> Result<Option<u64>> {
        match self.ports.wait_command(self.wake, timeout)? {
            CommandWait::Command(c) => Ok(Some(c.state_seq)),
            CommandWait::TrialRequestPending | CommandWait::TimedOut => Ok(None),
        }
    }
}

/// The peer as the controller: wait for the sample, send the command.
struct ControllerSide {
    ports: ControllerPorts,
    wake: WakeMode,
}

impl Side for ControllerSide {
    fn send(&mut self, seq: u64) -> Result<()> {
        Ok(self.ports.send_command(&pong(seq))?)
    }

    fn receive(&mut self, timeout: Duration) -> Result<Option<u64>> {
        Ok(self.ports.wait_state(self.wake, timeout)?.map(|s| s.seq))
    }
}

// ---------------------------------------------------------------------------------------
// Sockets

/// A datagram socket either side (`ping` says which message this side sends).
struct SocketSide<S> {
    socket: S,
    ping: bool,
    buf: [u8; 1024],
}

/// What UDP and Unix datagram sockets have in common here.
trait Datagram {
    fn send_bytes(&self, bytes: &[u8]) -> std::io::Result<usize>;
    fn recv_bytes(&self, buf: &mut [u8]) -> std::io::Result<usize>;
    fn set_timeout(&self, timeout: Duration) -> std::io::Result<()>;
}

impl Datagram for UdpSocket {
    fn send_bytes(&self, bytes: &[u8]) -> std::io::Result<usize> {
        self.send(bytes)
    }
    fn recv_bytes(&self, buf: &mut [u8]) -> std::io::Result<usize> {
        self.recv(buf)
    }
    fn set_timeout(&self, timeout: Duration) -> std::io::Result<()> {
        self.set_read_timeout(Some(timeout))
    }
}

impl Datagram for UnixDatagram {
    fn send_bytes(&self, bytes: &[u8]) -> std::io::Result<usize> {
        self.send(bytes)
    }
    fn recv_bytes(&self, buf: &mut [u8]) -> std::io::Result<usize> {
        self.recv(buf)
    }
    fn set_timeout(&self, timeout: Duration) -> std::io::Result<()> {
        self.set_read_timeout(Some(timeout))
    }
}

impl<S: Datagram> Side for SocketSide<S> {
    fn send(&mut self, seq: u64) -> Result<()> {
        let sent = if self.ping {
            self.socket.send_bytes(bytes_of(&ping(seq)))
        } else {
            self.socket.send_bytes(bytes_of(&pong(seq)))
        };
        match sent {
            Ok(_) => Ok(()),
            // The peer's socket is not bound yet (Unix datagram) or was closed: a lost message,
            // as on a real network; the start-up retry covers it.
            Err(e) if e.kind() == std::io::ErrorKind::ConnectionRefused => Ok(()),
            Err(e) if e.kind() == std::io::ErrorKind::NotFound => Ok(()),
            Err(e) => Err(e).context("sending a datagram"),
        }
    }

    fn receive(&mut self, timeout: Duration) -> Result<Option<u64>> {
        self.socket
            .set_timeout(timeout.max(Duration::from_micros(1)))
            .context("setting the receive timeout")?;
        let n = match self.socket.recv_bytes(&mut self.buf) {
            Ok(n) => n,
            Err(e)
                if matches!(
                    e.kind(),
                    std::io::ErrorKind::WouldBlock
                        | std::io::ErrorKind::TimedOut
                        | std::io::ErrorKind::ConnectionRefused
                ) =>
            {
                return Ok(None);
            }
            Err(e) => return Err(e).context("receiving a datagram"),
        };
        let bytes = &self.buf[..n];
        Ok(if self.ping {
            from_bytes::<TorqueCommand>(bytes).map(|c| c.state_seq)
        } else {
            from_bytes::<StateSample>(bytes).map(|s| s.seq)
        })
    }
}

// ---------------------------------------------------------------------------------------
// The two roles

/// A peer process, killed if it is still running when dropped.
struct Peer(Option<Child>);

/// How long a peer has to exit on SIGTERM before it is killed (a bridge closes its Zenoh
/// session within 0.5 s).
const PEER_EXIT: Duration = Duration::from_secs(2);

impl Drop for Peer {
    /// SIGTERM, then SIGKILL after [`PEER_EXIT`]: a peer that exits by itself removes its
    /// iceoryx2 resources; a killed one leaves them for a dead-node cleanup.
    fn drop(&mut self) {
        let Some(mut c) = self.0.take() else {
            return;
        };
        if let Ok(pid) = libc::pid_t::try_from(c.id()) {
            // SAFETY: a signal to our own child, not yet reaped (its pid is still ours).
            unsafe { libc::kill(pid, libc::SIGTERM) };
            let start = Instant::now();
            while start.elapsed() < PEER_EXIT {
                if matches!(c.try_wait(), Ok(Some(_)) | Err(_)) {
                    return;
                }
                std::thread::sleep(Duration::from_millis(5));
            }
        }
        let _ = c.kill();
        let _ = c.wait();
    }
}

fn start_peer(exe: &Path, transport: Transport, endpoint: &str) -> Result<Peer> {
    start_peer_env(exe, transport, endpoint, &[], None)
}

/// [`start_peer`] with `env` set and, with `doorbell`, that descriptor inherited as the
/// launcher's children inherit theirs.
fn start_peer_env(
    exe: &Path,
    transport: Transport,
    endpoint: &str,
    env: &[(&str, String)],
    doorbell: Option<i32>,
) -> Result<Peer> {
    let mut cmd = Command::new(exe);
    cmd.args(["peer", transport.name(), endpoint])
        .envs(env.iter().map(|(k, v)| (*k, v.as_str())))
        .stdin(Stdio::null())
        .stdout(Stdio::null())
        .stderr(Stdio::inherit());
    if let Some(fd) = doorbell {
        ipc::doorbell::pass_to(&mut cmd, fd);
    }
    let child = cmd
        .spawn()
        .with_context(|| format!("starting the {} peer", transport.name()))?;
    Ok(Peer(Some(child)))
}

/// Runs `warmup + count` round trips over `transport` with a peer started from `exe` (this
/// binary) and returns the last `count` round trips' times.
pub fn measure(
    exe: &Path,
    transport: Transport,
    count: usize,
    warmup: usize,
) -> Result<LatencyHistogram> {
    let tag = format!("tol-latency-{}-{}", std::process::id(), transport.name());
    let node = ipc::make_node(&tag)?;
    let scratch = std::env::temp_dir().join(&tag);
    let mut bridged = Bridged::default();
    let (mut side, peer) = open_side(exe, transport, &node, (&tag, &scratch), &mut bridged)?;
    let result = round_trips(side.as_mut(), count, warmup);
    stop_peer(side.as_mut(), peer)?;
    bridged.stop();
    let _ = std::fs::remove_dir_all(&scratch);
    result.with_context(|| format!("{} round trips", transport.name()))
}

/// The two bridges of `BridgeLoopback` (stopped on drop), and the iceoryx2 config of the
/// controller side's private domain.
#[derive(Default)]
struct Bridged {
    bridges: Vec<Peer>,
    private_domain: Option<String>,
}

impl Bridged {
    /// Stops the bridges, the connecting side first (the listening one waits quietly for a
    /// new link, while the other would report the lost link as an error), then cleans up the
    /// private domain.
    fn stop(&mut self) {
        while let Some(bridge) = self.bridges.pop() {
            drop(bridge);
        }
        if let Some(path) = self.private_domain.take() {
            // No later process uses that domain: what a killed peer left there goes now, before
            // its root path (in `scratch`) is removed.
            clean_private_domain(&path);
        }
    }
}

/// This side of `transport` and the peer answering it (with the bridges in `bridged`):
/// names and files under `tag` and `scratch`.
fn open_side(
    exe: &Path,
    transport: Transport,
    node: &IpcNode,
    (tag, scratch): (&str, &Path),
    bridged: &mut Bridged,
) -> Result<(Box<dyn Side>, Peer)> {
    let opened: (Box<dyn Side>, Peer) = match transport {
        Transport::BridgeLoopback | Transport::BridgeLoopbackAuth => {
            bridge_side(exe, transport, node, (tag, scratch), bridged)?
        }
        Transport::Iceoryx2Poll | Transport::Iceoryx2Event => {
            let event = transport == Transport::Iceoryx2Event;
            let side = raw_side(
                node,
                tag,
                ("ping", "pong"),
                ("wake_peer", "wake_main"),
                event,
                ping,
                |c: &TorqueCommand| c.state_seq,
            )?;
            (Box::new(side), start_peer(exe, transport, tag)?)
        }
        Transport::Protocol | Transport::ProtocolSpin => {
            let wake = if transport == Transport::Protocol {
                WakeMode::Event
            } else {
                WakeMode::Spin
            };
            let ports = PlantPorts::open(node, tag)?;
            (
                Box::new(PlantSide { ports, wake }),
                start_peer(exe, transport, tag)?,
            )
        }
        Transport::ProtocolDoorbell => {
            let fd = ipc::doorbell::install_new()?
                .context("this process holds a doorbell it cannot pass on")?;
            let ports = PlantPorts::open(node, tag)?;
            let peer = start_peer_env(exe, transport, tag, &[], Some(fd))?;
            (
                Box::new(PlantSide {
                    ports,
                    wake: WakeMode::Event,
                }),
                peer,
            )
        }
        Transport::Udp => udp_side(exe, transport)?,
        Transport::Uds => uds_side(exe, transport, scratch)?,
    };
    Ok(opened)
}

/// This side as the plant behind the plant's bridge, the peer behind the controller's (in
/// its private domain).
fn bridge_side(
    exe: &Path,
    transport: Transport,
    node: &IpcNode,
    (tag, scratch): (&str, &Path),
    bridged: &mut Bridged,
) -> Result<(Box<dyn Side>, Peer)> {
    let ports = PlantPorts::open(node, tag)?;
    let auth = transport == Transport::BridgeLoopbackAuth;
    let (env, bridge_peers) = start_bridges(exe, tag, scratch, auth)?;
    bridged.bridges = bridge_peers;
    bridged.private_domain = env
        .iter()
        .find(|(k, _)| *k == ipc::CONFIG_ENV)
        .map(|(_, v)| v.clone());
    let peer = start_peer_env(exe, transport, tag, &env, None)?;
    let side: Box<dyn Side> = Box::new(PlantSide {
        ports,
        wake: WakeMode::Event,
    });
    Ok((side, peer))
}

/// This side's UDP socket on the loopback, connected to the peer's once its first datagram
/// told its address.
fn udp_side(exe: &Path, transport: Transport) -> Result<(Box<dyn Side>, Peer)> {
    let socket = UdpSocket::bind("127.0.0.1:0").context("binding a UDP socket")?;
    let addr = socket.local_addr()?.to_string();
    let peer = start_peer(exe, transport, &addr)?;
    // The peer's first datagram tells us its address.
    socket.set_read_timeout(Some(WAIT))?;
    let mut buf = [0u8; 64];
    let (_, from) = socket
        .recv_from(&mut buf)
        .context("waiting for the UDP peer's hello")?;
    socket.connect(from)?;
    let side: Box<dyn Side> = Box::new(SocketSide {
        socket,
        ping: true,
        buf: [0; 1024],
    });
    Ok((side, peer))
}

/// This side's Unix datagram socket in `scratch`, connected to the peer's once its first
/// datagram told its path.
fn uds_side(exe: &Path, transport: Transport, scratch: &Path) -> Result<(Box<dyn Side>, Peer)> {
    std::fs::create_dir_all(scratch).with_context(|| format!("creating {}", scratch.display()))?;
    let main = scratch.join("main.sock");
    let _ = std::fs::remove_file(&main);
    let socket = UnixDatagram::bind(&main).context("binding a Unix datagram socket")?;
    let peer = start_peer(exe, transport, &scratch.display().to_string())?;
    socket.set_read_timeout(Some(WAIT))?;
    let mut buf = [0u8; 64];
    let (_, from) = socket
        .recv_from(&mut buf)
        .context("waiting for the Unix socket peer's hello")?;
    let path = from
        .as_pathname()
        .map(Path::to_path_buf)
        .context("the peer's socket has no path")?;
    socket.connect(&path)?;
    let side: Box<dyn Side> = Box::new(SocketSide {
        socket,
        ping: true,
        buf: [0; 1024],
    });
    Ok((side, peer))
}

/// Tells the peer to go, then reaps it (killed on drop if it does not exit within 5 s).
fn stop_peer(side: &mut dyn Side, mut peer: Peer) -> Result<()> {
    let _ = side.send(STOP);
    if let Some(mut child) = peer.0.take() {
        let start = Instant::now();
        while start.elapsed() < Duration::from_secs(5) {
            if child.try_wait()?.is_some() {
                break;
            }
            std::thread::sleep(Duration::from_millis(5));
        }
        peer.0 = Some(child);
    }
    drop(peer);
    Ok(())
}

/// Removes the stale resources of the dead nodes of the iceoryx2 domain configured in the
/// file `path` (a failure is printed, never fatal: it only leaves files behind).
fn clean_private_domain(path: &str) {
    use iceoryx2::prelude::SemanticString as _;
    let config = iceoryx2::prelude::FilePath::new(path.as_bytes())
        .map_err(|e| format!("{e:?}"))
        .and_then(|file| iceoryx2::config::Config::from_file(&file).map_err(|e| format!("{e:?}")));
    let result = config
        .map_err(anyhow::Error::msg)
        .and_then(|config| ipc::cleanup_dead_nodes_in(&config).map_err(anyhow::Error::from));
    if let Err(e) = result {
        common::errln!("latency: cleaning up the bridges' iceoryx2 domain ({path}): {e:#}");
    }
}

/// Environment variables of a child process.
type Env = Vec<(&'static str, String)>;

/// Starts the two bridges of `instance` on a free loopback port: the plant's (listening) in
/// this process's iceoryx2 domain, the controller's (connecting) in a domain of its own
/// (an iceoryx2 config in `scratch` naming the root path and prefix of the benchmark's
/// domain: one for every run, so that iceoryx2's files of the domain, which stay, are one
/// set, and a run cleans up what a killed earlier one left; two runs at once use services of
/// different names in it). Returns the environment of that domain (for the peer) and the
/// bridge processes. With `auth`, both bridges hold one credentials file (a config in
/// `scratch` names it): the link is authenticated as a plant host's beyond loopback is.
fn start_bridges(
    exe: &Path,
    instance: &str,
    scratch: &Path,
    auth: bool,
) -> Result<(Env, Vec<Peer>)> {
    if cfg!(not(feature = "bridge")) {
        bail!("this build has no Zenoh bridge (the controller crate's `bridge` feature)");
    }
    let config = write_domain_config(scratch)?;
    let port = std::net::TcpListener::bind("127.0.0.1:0")
        .and_then(|l| l.local_addr())
        .context("finding a free loopback port")?
        .port();
    let endpoint = format!("tcp/127.0.0.1:{port}");
    let env = vec![
        (ipc::CONFIG_ENV, config.display().to_string()),
        ("XDG_RUNTIME_DIR", scratch.display().to_string()),
    ];
    let config_args = if auth {
        auth_config_args(scratch)?
    } else {
        Vec::new()
    };
    let bridge = BridgeCommand {
        exe,
        instance,
        config_args: &config_args,
    };
    let plant = bridge.start("plant", format!("listen={endpoint}"), &[])?;
    let controller = bridge.start("controller", format!("connect={endpoint}"), &env)?;
    Ok((env, vec![plant, controller]))
}

/// Writes the iceoryx2 config of the benchmark's private domain into `scratch`; its path.
fn write_domain_config(scratch: &Path) -> Result<PathBuf> {
    let root = std::env::temp_dir().join("tol-latency-iceoryx2");
    std::fs::create_dir_all(&root).with_context(|| format!("creating {}", root.display()))?;
    std::fs::create_dir_all(scratch).with_context(|| format!("creating {}", scratch.display()))?;
    let config = scratch.join("iceoryx2.toml");
    std::fs::write(
        &config,
        format!(
            "[global]\nroot-path = \"{}/\"\nprefix = \"tollat_\"\n",
            root.display()
        ),
    )
    .with_context(|| format!("writing {}", config.display()))?;
    Ok(config)
}

/// Writes a credentials file and a configuration naming it into `scratch`; the bridges'
/// arguments that select that configuration.
fn auth_config_args(scratch: &Path) -> Result<Vec<String>> {
    use std::os::unix::fs::PermissionsExt;
    let creds = scratch.join("tol-bridge.credentials");
    std::fs::write(&creds, "tol:latency-benchmark-0123456789abcdef\n")
        .with_context(|| format!("writing {}", creds.display()))?;
    std::fs::set_permissions(&creds, std::fs::Permissions::from_mode(0o600))
        .with_context(|| format!("making {} private", creds.display()))?;
    let text = common::config::DEFAULT_CONFIG.replace(
        "[bridge]",
        &format!("[bridge]\ncredentials = {:?}", creds.display().to_string()),
    );
    let file = scratch.join("launch-auth.toml");
    std::fs::write(&file, text).with_context(|| format!("writing {}", file.display()))?;
    Ok(vec!["--config".to_string(), file.display().to_string()])
}

/// The command line both bridges of a run share.
struct BridgeCommand<'a> {
    exe: &'a Path,
    instance: &'a str,
    config_args: &'a [String],
}

impl BridgeCommand<'_> {
    /// Starts the bridge of `side` with `--bridge spec` and `env`.
    fn start(&self, side: &str, spec: String, env: &[(&str, String)]) -> Result<Peer> {
        let child = Command::new(self.exe)
            .args([
                "bridge",
                "--side",
                side,
                "--instance",
                self.instance,
                "--bridge",
            ])
            .arg(spec)
            .args(self.config_args)
            .envs(env.iter().map(|(k, v)| (*k, v.as_str())))
            .stdin(Stdio::null())
            .stdout(Stdio::null())
            .stderr(Stdio::inherit())
            .spawn()
            .with_context(|| format!("starting the {side} side's bridge"))?;
        Ok(Peer(Some(child)))
    }
}

fn round_trips(side: &mut dyn Side, count: usize, warmup: usize) -> Result<LatencyHistogram> {
    // Start-up: ping 0 until a pong answers it.
    let start = Instant::now();
    loop {
        side.send(0)?;
        if side.receive(RETRY)? == Some(0) {
            break;
        }
        if start.elapsed() > WAIT {
            bail!("the peer did not answer within {} s", WAIT.as_secs());
        }
    }
    let mut hist = LatencyHistogram::new();
    for k in 1..=(warmup + count) as u64 {
        let t0 = Instant::now();
        side.send(k)?;
        loop {
            match side.receive(WAIT)? {
                Some(seq) if seq == k => break,
                Some(_) => continue, // a late answer to an earlier ping
                None => bail!("no answer to ping {k} within {} s", WAIT.as_secs()),
            }
        }
        let dt = t0.elapsed();
        if k as usize > warmup {
            hist.record(dt);
        }
    }
    Ok(hist)
}

/// The peer role: answers every ping over `transport` at `endpoint` until the stop ping.
pub fn peer(transport: Transport, endpoint: &str) -> Result<()> {
    let node = ipc::make_node(&format!("tol-latency-peer-{}", std::process::id()))?;
    let mut side = peer_side(&node, transport, endpoint)?;
    let give_up = Instant::now() + PEER_LIFETIME;
    while Instant::now() < give_up {
        match side.receive(Duration::from_millis(100))? {
            Some(STOP) => return Ok(()),
            Some(seq) => side.send(seq)?,
            None => {}
        }
    }
    bail!("peer: no stop within {} s", PEER_LIFETIME.as_secs())
}

/// The peer's side of `transport` at `endpoint` (a socket peer says hello first).
fn peer_side(node: &IpcNode, transport: Transport, endpoint: &str) -> Result<Box<dyn Side>> {
    Ok(match transport {
        Transport::Iceoryx2Poll | Transport::Iceoryx2Event => Box::new(raw_side(
            node,
            endpoint,
            ("pong", "ping"),
            ("wake_main", "wake_peer"),
            transport == Transport::Iceoryx2Event,
            pong,
            |s: &StateSample| s.seq,
        )?),
        Transport::ProtocolDoorbell => {
            if !ipc::doorbell::install_inherited()? {
                bail!("peer protocol-doorbell: no doorbell inherited");
            }
            Box::new(ControllerSide {
                ports: ControllerPorts::open(node, endpoint)?,
                wake: WakeMode::Event,
            })
        }
        Transport::Protocol
        | Transport::ProtocolSpin
        | Transport::BridgeLoopback
        | Transport::BridgeLoopbackAuth => Box::new(ControllerSide {
            ports: ControllerPorts::open(node, endpoint)?,
            wake: if transport == Transport::ProtocolSpin {
                WakeMode::Spin
            } else {
                WakeMode::Event
            },
        }),
        Transport::Udp => {
            let socket = UdpSocket::bind("127.0.0.1:0")?;
            socket.connect(endpoint)?;
            socket.send(b"hello")?;
            Box::new(SocketSide {
                socket,
                ping: false,
                buf: [0; 1024],
            })
        }
        Transport::Uds => {
            let dir = PathBuf::from(endpoint);
            let me = dir.join("peer.sock");
            let _ = std::fs::remove_file(&me);
            let socket = UnixDatagram::bind(&me)?;
            socket.connect(dir.join("main.sock"))?;
            socket.send(b"hello")?;
            Box::new(SocketSide {
                socket,
                ping: false,
                buf: [0; 1024],
            })
        }
    })
}
