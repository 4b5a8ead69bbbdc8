//! The bridge process (`launch bridge --side plant|controller`): opens the Zenoh link, starts
//! the forwarding threads of its side ([`super::forward`]), watches the link, and ends on a
//! signal, a failure, or (controller's host, with `--plant-report`) once the plant it
//! stands in for has shut down and its report has come over the link.
//!
//! # The link
//! A listening bridge (the plant host's, normally) waits for its peer as long as it runs,
//! and when the link drops it says so and waits for the peer to come back: the plant, without
//! commands, brakes to rest by its watchdog, and the next launch from the controller's host
//! finds the link again. A connecting bridge waits `bridge.link_timeout_s` for the link at
//! start; once the link was up, losing it ends the bridge at once with an error naming the
//! link (exit 1), so the launcher that started it fails with that message instead of waiting
//! for the controller's timeouts.

use super::auth::Credentials;
use super::forward::{self, Params, Shared, Side};
use super::link::{self, Link};
use anyhow::{Context, Result, bail};
use clap::Parser;
use common::config::{BridgeSpec, Config, parse_instance};
use common::ipc;
use common::runtime::{InstanceLock, RoleEnd, role_main};
use common::{errln, outln};
use std::ffi::OsString;
use std::path::PathBuf;
use std::sync::atomic::{AtomicU64, Ordering};
use std::sync::{Arc, Mutex};
use std::time::{Duration, Instant};
use zenoh::Wait;
use zenoh::pubsub::{Publisher, Subscriber};

/// `launch bridge`: one instance's services between iceoryx2 and Zenoh.
#[derive(Debug, Clone, Parser)]
#[command(
    name = "bridge",
    about = "Forwards one instance's services between this host's iceoryx2 and a Zenoh link to the other host's bridge"
)]
pub struct BridgeArgs {
    /// Which host this is: `plant` (the bridge stands in for the controller) or
    /// `controller` (it stands in for the plant).
    #[arg(long, value_enum)]
    pub side: Side,
    /// Experiment configuration (its `[bridge]` and `[ipc]` sections; default ./launch.toml
    /// if present, else the built-in copy).
    #[arg(long)]
    pub config: Option<PathBuf>,
    /// Prefix of the iceoryx2 service names and of the Zenoh keys `tol/<instance>/...`
    /// (default: the config's ipc.instance).
    #[arg(long, value_parser = parse_instance)]
    pub instance: Option<String>,
    /// `listen=tcp/HOST:PORT`, `connect=tcp/HOST:PORT` or `on` (the config's bridge.mode and
    /// bridge.endpoints).
    #[arg(long, value_parser = BridgeSpec::parse, default_value = "on")]
    pub bridge: BridgeSpec,
    /// Plant's host: serve this file (the plant's `--report`) to the controller's host once
    /// the plant has written it. Controller's host: after a forwarded `REQ_SHUTDOWN`, fetch
    /// the plant's report into this file, then exit.
    #[arg(long)]
    pub plant_report: Option<PathBuf>,
    /// Plant's host: exit once the plant's report has been served.
    #[arg(long)]
    pub exit_after_report: bool,
}

/// Entry point of `launch bridge`.
pub fn main_with(args: impl IntoIterator<Item = OsString>) -> std::process::ExitCode {
    role_main(args, "bridge", run)
}

/// How often the main thread looks at the link, the signal flag and the threads.
const WATCH: Duration = Duration::from_millis(5);
/// How often a bridge tells the other it is alive.
const BEAT: Duration = Duration::from_millis(100);
/// A peer not heard for this long counts as gone (the link's lease).
const SILENCE: Duration = Duration::from_millis(1000);

/// Runs the bridge until a signal or a failure.
pub fn run(args: &BridgeArgs) -> Result<RoleEnd> {
    // Zenoh's runtime and link besides iceoryx2's ports: more than the plant's.
    common::runtime::ensure_open_files(256, "bridge")?;
    let cfg = load_config(args)?;
    let instance = cfg.ipc.instance.clone();
    let _lock = InstanceLock::acquire(&instance, &format!("bridge-{}", args.side.name()))?;
    let node = ipc::make_node(&format!("tol-bridge-{}", std::process::id()))?;
    if ipc::termination_requested(&node) {
        bail!("interrupted while starting");
    }
    common::runtime::hangup_as_termination();
    let credentials = super::auth::of_config(&cfg)?;
    super::auth::watch_handshakes();
    let link = Link::open(&cfg.bridge, &instance, credentials.as_ref())?;
    announce(args, &cfg, &link, credentials.as_ref());
    let shared = Shared::default();
    let params = Params {
        instance: instance.clone(),
        peer_timeout: Duration::from_secs_f64(cfg.ipc.peer_timeout_s),
        link_timeout: Duration::from_secs_f64(cfg.bridge.link_timeout_s),
        serve_report: match args.side {
            Side::Plant => args.plant_report.clone(),
            Side::Controller => None,
        },
        session: super::owner::new_token(),
    };
    let end = forward_and_watch(args, &link, &params, &shared, &node);
    let describe = link.describe.clone();
    let _ = link::close(link, link::CLOSE_WITHIN);
    errln!(
        "bridge: forwarded {} states, {} commands, {} trial requests ({} unreachable), dropped {} malformed frames, refused {} of other controller hosts",
        shared.states.load(Ordering::Relaxed),
        shared.commands.load(Ordering::Relaxed),
        shared.requests.load(Ordering::Relaxed),
        shared.unreachable.load(Ordering::Relaxed),
        shared.malformed.load(Ordering::Relaxed),
        shared.foreign.load(Ordering::Relaxed)
    );
    if let Some(why) = shared.failure() {
        bail!("link {describe}: {why}");
    }
    end
}

/// The bridge's configuration: `--config` (or the built-in copy) with `--instance` and
/// `--bridge` applied, checked.
fn load_config(args: &BridgeArgs) -> Result<Config> {
    let mut cfg =
        Config::load_or_builtin(args.config.as_deref()).context("loading the configuration")?;
    if let Some(i) = &args.instance {
        cfg.ipc.instance = i.clone();
    }
    cfg.apply_bridge(&args.bridge);
    cfg.validate().context("the configuration with --bridge")?;
    Ok(cfg)
}

/// Says which side of which instance this bridge is, over which link, and whom it admits.
fn announce(args: &BridgeArgs, cfg: &Config, link: &Link, credentials: Option<&Credentials>) {
    let instance = &cfg.ipc.instance;
    outln!(
        "bridge: {} side of instance {instance}, link {}, keys tol/{instance}/..., {}, pid {}",
        args.side.name(),
        link.describe,
        match (credentials, cfg.bridge.mode) {
            (Some(c), common::config::BridgeMode::Listen) => format!(
                "admitting only the peers of {} (user/password)",
                c.file.display()
            ),
            (Some(c), common::config::BridgeMode::Connect) => {
                format!("as user `{}` of {}", c.user, c.file.display())
            }
            (None, _) => "no credentials (the link admits anyone who reaches it)".to_string(),
        },
        std::process::id()
    );
}

/// Runs the side's three forwarding threads while the main thread [`watch`]es the link; once
/// the watch ends, stops them and waits for them (a thread that panicked fails the bridge).
fn forward_and_watch(
    args: &BridgeArgs,
    link: &Link,
    params: &Params,
    shared: &Shared,
    node: &ipc::IpcNode,
) -> Result<RoleEnd> {
    std::thread::scope(|s| -> Result<RoleEnd> {
        type Body = fn(&Link, &Params, &Shared) -> Result<()>;
        let bodies: [(&str, Body); 3] = match args.side {
            Side::Plant => [
                ("state thread", forward::plant_state_up),
                ("command thread", forward::plant_command_down),
                ("trial thread", forward::plant_trial),
            ],
            Side::Controller => [
                ("state thread", forward::controller_state_down),
                ("command thread", forward::controller_command_up),
                ("trial thread", forward::controller_trial),
            ],
        };
        let mut handles = Vec::new();
        for (name, body) in bodies {
            handles.push(s.spawn(move || {
                forward::thread_body(name, shared, || body(link, params, shared));
            }));
        }
        let result = watch(
            link,
            args,
            (shared, params.session),
            params.link_timeout,
            node,
        );
        shared.stop();
        for h in handles {
            if h.join().is_err() {
                shared.fail("a forwarding thread panicked".to_string());
            }
        }
        result
    })
}

/// The main thread's watch: the link's state, the signal flag, the threads' failures, and
/// the controller host's end after the plant's shutdown.
fn watch(
    link: &Link,
    args: &BridgeArgs,
    (shared, session): (&Shared, u64),
    link_timeout: Duration,
    node: &ipc::IpcNode,
) -> Result<RoleEnd> {
    let start = Instant::now();
    // Heartbeats both ways: Zenoh's own lease (1 s configured) was measured not to end a
    // silent link of the low-latency transport before about 10 s (a peer stopped with
    // SIGSTOP, its TCP connection open), so each bridge says it is alive every
    // `BEAT` and a peer not heard for `SILENCE` counts as gone.
    let (mine, theirs) = match args.side {
        Side::Plant => (&link.keys.alive_plant, &link.keys.alive_controller),
        Side::Controller => (&link.keys.alive_controller, &link.keys.alive_plant),
    };
    // Milliseconds after `start` of the last heartbeat heard (0: none yet).
    let heard = Arc::new(AtomicU64::new(0));
    let _heartbeats = hear_heartbeats(link, theirs, start, &heard, shared)?;
    // Heartbeats of other instances on the link: a bridge of another `--instance` at the
    // other end is named as such, not as a link that went down.
    let other_instance: Arc<Mutex<Option<String>>> = Default::default();
    let _other_heartbeats = hear_other_instances(link, args.side, &other_instance)?;
    let beat = heartbeat_publisher(link, mine)?;
    LinkWatch {
        link,
        args,
        shared,
        start,
        link_timeout,
        ends_on_loss: forward::link_loss_ends(link.mode),
        heard: &heard,
        other_instance: &other_instance,
        up: false,
        ever_up: false,
        up_ms: 0,
        other_said: false,
    }
    .run(&beat, session, node)
}

/// The publisher of this bridge's heartbeat on `mine` (dropped when congested, express).
fn heartbeat_publisher<'a>(link: &'a Link, mine: &'a str) -> Result<Publisher<'a>> {
    link.session
        .declare_publisher(mine)
        .congestion_control(zenoh::qos::CongestionControl::Drop)
        .express(true)
        .wait()
        .map_err(|e| anyhow::anyhow!("declaring the heartbeat publisher: {e}"))
}

/// Subscribes to the other bridge's heartbeat on `theirs`: each one heard is stored in
/// `heard` (milliseconds after `start`, at least 1), and a controller host's keeps its session
/// the plant's owner.
fn hear_heartbeats(
    link: &Link,
    theirs: &str,
    start: Instant,
    heard: &Arc<AtomicU64>,
    shared: &Shared,
) -> Result<Subscriber<()>> {
    let heard = heard.clone();
    let owner = shared.owner.clone();
    link.session
        .declare_subscriber(theirs)
        .callback(move |sample| {
            let ms = u64::try_from(start.elapsed().as_millis()).unwrap_or(u64::MAX);
            heard.store(ms.max(1), Ordering::Relaxed);
            // A controller host's heartbeat keeps its session the plant's owner.
            if let Some(token) = super::owner::token_of(sample.attachment()) {
                owner.heard(token);
            }
        })
        .wait()
        .map_err(|e| anyhow::anyhow!("declaring the heartbeat subscriber: {e}"))
}

/// Subscribes to the heartbeats of the other side's bridges of every instance: the first
/// instance heard other than this link's goes to `other`.
fn hear_other_instances(
    link: &Link,
    side: Side,
    other: &Arc<Mutex<Option<String>>>,
) -> Result<Subscriber<()>> {
    let other = other.clone();
    let ours = link.keys.instance.clone();
    let wildcard = match side {
        Side::Plant => "tol/*/alive/controller",
        Side::Controller => "tol/*/alive/plant",
    };
    link.session
        .declare_subscriber(wildcard)
        .callback(move |sample| {
            let key = sample.key_expr().as_str();
            let instance = key.split('/').nth(1).unwrap_or_default();
            if instance != ours
                && let Ok(mut o) = other.lock()
                && o.is_none()
            {
                *o = Some(instance.to_string());
            }
        })
        .wait()
        .map_err(|e| anyhow::anyhow!("declaring the heartbeat subscriber: {e}"))
}

/// What the watch knows of the link between two looks.
struct LinkWatch<'a> {
    link: &'a Link,
    args: &'a BridgeArgs,
    shared: &'a Shared,
    start: Instant,
    link_timeout: Duration,
    /// Losing the link ends the bridge (a connecting one).
    ends_on_loss: bool,
    /// Milliseconds after `start` of the last heartbeat heard (0: none yet).
    heard: &'a AtomicU64,
    /// A bridge of another instance heard at the other end.
    other_instance: &'a Mutex<Option<String>>,
    up: bool,
    ever_up: bool,
    /// Milliseconds after `start` of the link's last change.
    up_ms: u64,
    /// The other instance has been named.
    other_said: bool,
}

impl LinkWatch<'_> {
    /// Beats and looks every [`WATCH`] until the bridge ends: on a signal, when a thread
    /// stopped it, or as [`LinkWatch::look`] says.
    fn run(&mut self, beat: &Publisher<'_>, session: u64, node: &ipc::IpcNode) -> Result<RoleEnd> {
        let shared = self.shared;
        let mut last_beat: Option<Instant> = None;
        loop {
            if last_beat.is_none_or(|t| t.elapsed() >= BEAT) {
                // A lost heartbeat is what the watch is for: the put's own error is not.
                let _ = beat
                    .put([1u8].as_slice())
                    .attachment(super::owner::attachment(session))
                    .wait();
                last_beat = Some(Instant::now());
            }
            if ipc::termination_requested(node) {
                shared.interrupt();
            }
            if shared.interrupted() {
                return Ok(RoleEnd::Interrupted);
            }
            if shared.stopped() {
                return Ok(RoleEnd::Failed);
            }
            if let Some(end) = self.look()? {
                return Ok(end);
            }
            std::thread::sleep(WATCH);
        }
    }

    /// One look at the link and the bridge's end; `Some`: the bridge ends so.
    fn look(&mut self) -> Result<Option<RoleEnd>> {
        if let Some(end) = self.follow_link() {
            return Ok(Some(end));
        }
        if !self.other_said
            && self.args.side == Side::Plant
            && let Some(theirs) = self.other()
        {
            self.other_said = true;
            errln!(
                "bridge: {}",
                instance_mismatch(&self.link.keys.instance, &theirs, &self.link.describe)
            );
        }
        if self.ends_on_loss && !self.ever_up && self.start.elapsed() >= self.link_timeout {
            self.shared.fail(format!(
                "no bridge answered on the link ({}) within {:.1} s: is the other host's \
                 bridge running and listening there?",
                self.link.describe,
                self.link_timeout.as_secs_f64()
            ));
            return Ok(Some(RoleEnd::Failed));
        }
        self.finished()
    }

    /// The instance of a bridge of another instance heard at the other end, if any.
    fn other(&self) -> Option<String> {
        self.other_instance.lock().ok().and_then(|o| o.clone())
    }

    /// Follows the link up and down (peers, and heartbeats heard within [`SILENCE`]); a lost
    /// link ends a bridge that ends on its loss (`Some`), and is said otherwise.
    fn follow_link(&mut self) -> Option<RoleEnd> {
        let link = self.link;
        let peers = link.peers();
        let now_ms = u64::try_from(self.start.elapsed().as_millis()).unwrap_or(u64::MAX);
        let heard = self.heard.load(Ordering::Relaxed);
        let silent_ms = now_ms.saturating_sub(heard.max(self.up_ms));
        let silent = self.up && silent_ms >= SILENCE.as_millis() as u64;
        if peers > 0
            && !self.up
            && (self.heard.load(Ordering::Relaxed) > self.up_ms || self.up_ms == 0)
        {
            self.up = true;
            self.up_ms = now_ms;
            self.ever_up = true;
            outln!(
                "bridge: link up ({}, {peers} peer) after {:.2} s",
                link.describe,
                self.start.elapsed().as_secs_f64()
            );
        } else if (peers == 0 || silent) && self.up {
            self.up = false;
            self.up_ms = now_ms;
            if self.ends_on_loss
                && self.heard.load(Ordering::Relaxed) == 0
                && let Some(theirs) = self.other()
            {
                self.shared.fail(instance_mismatch(
                    &link.keys.instance,
                    &theirs,
                    &link.describe,
                ));
                return Some(RoleEnd::Failed);
            }
            if self.ends_on_loss {
                self.shared.fail(format!(
                    "the link to the other host's bridge was lost ({}): the other bridge or \
                     the network is down",
                    link.describe
                ));
                return Some(RoleEnd::Failed);
            }
            errln!(
                "bridge: the link to the other host's bridge was lost ({}); waiting for it to \
                 come back (the plant brakes to rest by its watchdog meanwhile)",
                link.describe
            );
        }
        None
    }

    /// The bridge's normal end: on the controller's host, the plant's report fetched after
    /// the plant acknowledged `REQ_SHUTDOWN`; on the plant's host with `--exit-after-report`,
    /// the report served.
    fn finished(&self) -> Result<Option<RoleEnd>> {
        let args = self.args;
        if args.side == Side::Controller
            && self.shared.plant_shut_down.load(Ordering::Relaxed)
            && let Some(out) = &args.plant_report
        {
            // The plant acknowledged REQ_SHUTDOWN: it writes its report as it exits.
            forward::fetch_report(
                self.link,
                out,
                self.link_timeout.max(Duration::from_secs(5)),
            )?;
            outln!("bridge: the plant's report is in {}", out.display());
            return Ok(Some(RoleEnd::Done));
        }
        if args.side == Side::Plant
            && args.exit_after_report
            && self.shared.report_served.load(Ordering::Relaxed)
        {
            // Let the reply leave before the session closes.
            std::thread::sleep(Duration::from_millis(100));
            return Ok(Some(RoleEnd::Done));
        }
        Ok(None)
    }
}

/// The message for a bridge of another instance at the other end of the link.
fn instance_mismatch(ours: &str, theirs: &str, link: &str) -> String {
    format!(
        "the other host's bridge on the link ({link}) serves instance `{theirs}`, this one \
         `{ours}`: give both hosts the same --instance"
    )
}
