//! Two-process tests of `common::ipc`: the test binary re-executes itself as a plant-like
//! echo peer (the ignored test `child_plant_echo`, selected with `--exact --ignored` and an
//! environment variable) and drives it through the controller's ports.
//!
//! Checked: trial requests (reset, start, stop, shutdown) are acknowledged, a refused
//! request comes back refused; 1000 state/command round trips flow both ways with matching
//! sequence numbers and echoed torques; malformed commands (`actuator_count = 99`, a NaN
//! torque) give the typed `MessageError` in the peer, which keeps running; the per-tick
//! send/receive calls allocate nothing on either side (a counting global allocator).
//! Printed, not asserted: round-trip latency p50/p99/max for both wake modes.
//!
//! Every test uses its own instance name (pid + counter), and the two-process tests run one
//! at a time (they spin, and the machine has two cores). A child that does not finish in
//! time is killed, as is any child of a failing test.

use std::error::Error;
use std::io::{BufRead, BufReader, Read};
use std::process::{Child, Command, ExitStatus, Stdio};
use std::sync::Mutex;
use std::sync::atomic::{AtomicU64, Ordering};
use std::time::{Duration, Instant};

use common::ipc::{self, CommandWait, ControllerPorts, IpcError, PlantPorts, WakeMode};
use common::messages::{
    ERR_REFUSED, FLAG_LATE, FLAG_REFUSED, MAX_ACTUATORS, MessageError, REQ_RESET, REQ_SHUTDOWN,
    REQ_START, REQ_STOP, StateSample, TorqueCommand, TrialKind, TrialResponse,
};

type TestResult = Result<(), Box<dyn Error>>;

/// Environment variable that turns `child_plant_echo` on and names the instance.
const CHILD_ENV: &str = "TOL_IPC_TEST_CHILD_INSTANCE";
/// Environment variable that turns `child_hold_plant_ports` on and names the instance.
const HOLD_ENV: &str = "TOL_IPC_TEST_HOLD_INSTANCE";
/// Environment variable with the child's wake mode (`spin` or `event`).
const WAKE_ENV: &str = "TOL_IPC_TEST_CHILD_WAKE";
/// Round trips per wake mode.
const ROUND_TRIPS: usize = 1000;
/// Round trips not counted for allocations (first connections may allocate).
const WARMUP: usize = 10;
/// Heap allocations iceoryx2 0.10 makes per published sample: `Publisher::loan_uninit`
/// (also behind `send_copy`) wraps every loaned chunk in a fresh `Rc`
/// (`port/details/chunk_mut_shared_state.rs`, `ChunkMutSharedState::new`). Receiving,
/// waiting and notifying allocate nothing. If this budget is exceeded, something in our
/// per-tick path started allocating; if iceoryx2 stops allocating, lower it to 0.
const ALLOCATIONS_PER_SEND: u64 = 1;
/// Sends per `PlantPorts::publish_state`: the loop's `tol/state` and the observers' copy on
/// `tol/observe/state`.
const SENDS_PER_STATE: u64 = 2;
/// Generous bound for one wait; only reached when something is broken.
const WAIT: Duration = Duration::from_secs(10);
/// How long a child may live at most before it is killed (it also stops itself).
const CHILD_LIFETIME: Duration = Duration::from_secs(60);
/// Trial number used by the tests.
const TRIAL: u32 = 3;

// ---------------------------------------------------------------------------------------------
// Allocation counting: per thread, so the test harness's other threads do not interfere.

#[global_allocator]
static GLOBAL: common::runtime::CountingAlloc = common::runtime::CountingAlloc;

/// Allocations made by the current thread so far.
fn allocations() -> u64 {
    common::runtime::thread_allocations()
}

// ---------------------------------------------------------------------------------------------
// Helpers.

/// Two-process tests run one at a time.
static SERIAL: Mutex<()> = Mutex::new(());
static COUNTER: AtomicU64 = AtomicU64::new(0);

fn unique_instance(tag: &str) -> String {
    format!(
        "tol-ipc-test-{}-{}-{tag}",
        std::process::id(),
        COUNTER.fetch_add(1, Ordering::Relaxed)
    )
}

fn mode_name(mode: WakeMode) -> &'static str {
    match mode {
        WakeMode::Spin => "spin",
        WakeMode::Event => "event",
    }
}

/// A child process that is killed when dropped unless it finished.
struct ChildGuard {
    child: Option<Child>,
}

impl ChildGuard {
    fn spawn_echo(instance: &str, mode: WakeMode) -> Result<Self, Box<dyn Error>> {
        let child = Command::new(std::env::current_exe()?)
            .args([
                "child_plant_echo",
                "--exact",
                "--ignored",
                "--nocapture",
                "--test-threads=1",
            ])
            .env(CHILD_ENV, instance)
            .env(WAKE_ENV, mode_name(mode))
            .stdin(Stdio::null())
            .stdout(Stdio::piped())
            .stderr(Stdio::inherit())
            .spawn()?;
        Ok(Self { child: Some(child) })
    }

    /// Waits for the child to exit (killing it after `timeout`) and returns its status and
    /// standard output.
    fn finish(mut self, timeout: Duration) -> Result<(ExitStatus, String), Box<dyn Error>> {
        let mut child = self.child.take().ok_or("child already finished")?;
        let start = Instant::now();
        let status = loop {
            if let Some(status) = child.try_wait()? {
                break status;
            }
            if start.elapsed() > timeout {
                let _ = child.kill();
                let _ = child.wait();
                return Err(format!("child did not exit within {timeout:?}; killed").into());
            }
            std::thread::sleep(Duration::from_millis(5));
        };
        let mut out = String::new();
        if let Some(mut stdout) = child.stdout.take() {
            stdout.read_to_string(&mut out)?;
        }
        Ok((status, out))
    }
}

impl Drop for ChildGuard {
    fn drop(&mut self) {
        if let Some(mut child) = self.child.take() {
            let _ = child.kill();
            let _ = child.wait();
        }
    }
}

fn percentile(sorted: &[Duration], p: f64) -> Duration {
    if sorted.is_empty() {
        return Duration::ZERO;
    }
    let rank = (p / 100.0 * (sorted.len() - 1) as f64).round() as usize;
    sorted[rank.min(sorted.len() - 1)]
}

fn print_latencies(label: &str, latencies: &mut [Duration]) {
    latencies.sort_unstable();
    let us = |d: Duration| d.as_secs_f64() * 1e6;
    println!(
        "{label}: round trip over {} samples: p50 {:.1} us, p99 {:.1} us, max {:.1} us",
        latencies.len(),
        us(percentile(latencies, 50.0)),
        us(percentile(latencies, 99.0)),
        us(latencies.last().copied().unwrap_or_default()),
    );
}

fn ack(response: &TrialResponse, kind: u32) -> TestResult {
    if !response.is_accepted() || response.kind != kind || response.trial != TRIAL {
        return Err(format!("request {kind} not acknowledged: {response:?}").into());
    }
    Ok(())
}

// ---------------------------------------------------------------------------------------------
// The child role: a plant-like echo peer.

/// Not a test on its own: the plant-like peer of the two-process tests, started by them.
#[test]
#[ignore = "child role of the two-process tests; they start it"]
fn child_plant_echo() -> TestResult {
    let Ok(instance) = std::env::var(CHILD_ENV) else {
        return Ok(());
    };
    let mode = match std::env::var(WAKE_ENV).as_deref() {
        Ok("spin") => WakeMode::Spin,
        _ => WakeMode::Event,
    };
    run_echo(&instance, mode)
}

/// Echoes each command's torques as `tau_applied` of the next state. Counts allocations of
/// its per-tick calls (`wait_command`, `publish_state`) and prints a report on shutdown.
fn run_echo(instance: &str, mode: WakeMode) -> TestResult {
    let node = ipc::make_node(&format!("ipc-test-echo-{}", std::process::id()))?;
    let ports = PlantPorts::open(&node, instance)?;
    // As the plant does before its loop: installs iceoryx2's signal handler, whose first use
    // allocates. Left to the waits, a spinning wait polls it only every 4096 spins, and its
    // first poll could fall in a counted tick (a wait made long by a busy machine).
    let _ = ipc::termination_requested(&node);
    let give_up = Instant::now() + CHILD_LIFETIME;
    let mut state = StateSample::default();
    let (mut running, mut shutdown, mut publish_now, mut reset_done) = (false, false, false, false);
    let (mut ticks, mut wait_total, mut publish_total) = (0_usize, 0_u64, 0_u64);

    while !shutdown {
        if Instant::now() > give_up {
            return Err("echo: lifetime exceeded".into());
        }
        ports.serve_trial_requests(|request| {
            let kind = match request.kind() {
                Ok(kind) => kind,
                Err(e) => return TrialResponse::refuse(request, e.code(), state.plant_time),
            };
            match kind {
                TrialKind::Reset => {
                    let initial = request.initial_state().and_then(|(q0, qd0)| {
                        StateSample::new(0, request.trial, 0.0, q0, qd0, &[])
                    });
                    match initial {
                        Ok(initial) => {
                            state = initial;
                            running = false;
                            reset_done = true;
                            TrialResponse::accept(request, state.plant_time)
                        }
                        Err(e) => TrialResponse::refuse(request, e.code(), state.plant_time),
                    }
                }
                TrialKind::Start if !reset_done || request.trial != state.trial => {
                    TrialResponse::refuse(request, ERR_REFUSED, state.plant_time)
                }
                TrialKind::Start => {
                    running = true;
                    publish_now = true;
                    TrialResponse::accept(request, state.plant_time)
                }
                TrialKind::Stop => {
                    running = false;
                    TrialResponse::accept(request, state.plant_time)
                }
                TrialKind::Shutdown => {
                    shutdown = true;
                    TrialResponse::accept(request, state.plant_time)
                }
            }
        })?;
        if publish_now {
            publish_now = false;
            ports.publish_state(&state)?;
        }
        if !running {
            if let CommandWait::Command(c) = ports.wait_command(mode, Duration::from_millis(10))? {
                println!("ECHO: ignored command {} while not running", c.seq);
            }
            continue;
        }

        let before_wait = allocations();
        let command = match ports.wait_command(mode, Duration::from_millis(100))? {
            CommandWait::Command(command) => command,
            CommandWait::TrialRequestPending | CommandWait::TimedOut => continue,
        };
        let wait_allocations = allocations() - before_wait;

        state.seq += 1;
        state.plant_time += 1e-3;
        state.flags = 0;
        if command.state_seq + 1 != state.seq {
            state.flags |= FLAG_LATE;
            state.late_commands += 1;
        }
        let refused = match command.torques() {
            Ok(tau) => {
                state.actuator_count = tau.len() as u32;
                state.tau_applied[..tau.len()].copy_from_slice(tau);
                false
            }
            Err(e) => {
                state.flags |= FLAG_REFUSED;
                state.refused_commands += 1;
                println!("ECHO: refused seq={} error={e}", command.seq);
                true
            }
        };
        let before_publish = allocations();
        ports.publish_state(&state)?;
        let publish_allocations = allocations() - before_publish;
        if !refused {
            ticks += 1;
            if ticks > WARMUP {
                wait_total += wait_allocations;
                publish_total += publish_allocations;
            }
        }
    }
    println!(
        "ECHO: ticks={ticks} refused={} counted={} wait_allocations={wait_total} \
         publish_allocations={publish_total}",
        state.refused_commands,
        ticks.saturating_sub(WARMUP),
    );
    Ok(())
}

// ---------------------------------------------------------------------------------------------
// The controller side.

/// Sends one command answering `state` and returns the plant's next state.
fn round_trip(
    ports: &ControllerPorts,
    mode: WakeMode,
    command: &TorqueCommand,
) -> Result<StateSample, Box<dyn Error>> {
    ports.send_command(command)?;
    Ok(ports
        .wait_state(mode, WAIT)?
        .ok_or("no state after a command")?)
}

/// The full scenario: `mode` is the controller's (this process's) wake mode, `plant_mode`
/// the echo child's.
fn run_two_process_scenario(mode: WakeMode, plant_mode: WakeMode) -> TestResult {
    let _serial = SERIAL
        .lock()
        .unwrap_or_else(std::sync::PoisonError::into_inner);
    let label = format!(
        "controller {}, plant {}",
        mode_name(mode),
        mode_name(plant_mode)
    );
    let instance = unique_instance(&format!("{}-{}", mode_name(mode), mode_name(plant_mode)));
    let node = ipc::make_node(&format!("ipc-test-ctrl-{}", std::process::id()))?;
    let mut ports = ControllerPorts::open(&node, &instance)?;
    let child = ChildGuard::spawn_echo(&instance, plant_mode)?;

    // Trial control. The first request also covers "plant not up yet": it is re-sent until
    // the child's server exists.
    let q0 = [0.1, -0.2, 0.3];
    let qd0 = [0.0; 3];
    ack(
        &ports.request(TrialKind::Reset, TRIAL, &q0, &qd0, WAIT)?,
        REQ_RESET,
    )?;
    let refused = ports.request(TrialKind::Start, TRIAL + 1, &[], &[], WAIT)?;
    assert!(
        !refused.is_accepted(),
        "start of another trial must be refused: {refused:?}"
    );
    assert_eq!(refused.error_code, ERR_REFUSED);
    ack(
        &ports.request(TrialKind::Start, TRIAL, &[], &[], WAIT)?,
        REQ_START,
    )?;

    let mut state = ports
        .wait_state(mode, WAIT)?
        .ok_or("no first state after start")?;
    assert_eq!(state.seq, 0);
    assert_eq!(state.trial, TRIAL);
    assert_eq!(state.positions()?, &q0);

    // Round trips, timed and allocation-counted on this thread.
    let mut latencies = Vec::with_capacity(ROUND_TRIPS);
    let (mut send_allocations, mut wait_allocations) = (0, 0);
    for k in 0..ROUND_TRIPS {
        let tau = [k as f64, -0.5 * k as f64, 1.0];
        let command = TorqueCommand::new(k as u64 + 1, TRIAL, state.seq, state.plant_time, &tau)?;
        let before_send = allocations();
        let start = Instant::now();
        ports.send_command(&command)?;
        let before_wait = allocations();
        let next = ports.wait_state(mode, WAIT)?;
        let elapsed = start.elapsed();
        let after_wait = allocations();
        let next = next.ok_or_else(|| format!("no state after command {k}"))?;
        assert_eq!(next.seq, state.seq + 1, "state seq after command {k}");
        assert_eq!(
            next.applied_torques()?,
            &tau,
            "echoed torques after command {k}"
        );
        assert_eq!(
            next.flags & (FLAG_LATE | FLAG_REFUSED),
            0,
            "flags after command {k}"
        );
        if k >= WARMUP {
            send_allocations += before_wait - before_send;
            wait_allocations += after_wait - before_wait;
        }
        latencies.push(elapsed);
        state = next;
    }
    let counted = (ROUND_TRIPS - WARMUP) as u64;
    println!(
        "{label}: controller heap allocations over {counted} ticks: \
         send_command {send_allocations}, wait_state {wait_allocations}"
    );
    assert_eq!(wait_allocations, 0, "wait_state allocated");
    assert!(
        send_allocations <= ALLOCATIONS_PER_SEND * counted,
        "send_command allocated more than iceoryx2's loan"
    );

    // Malformed commands: typed errors here, refusals (not a panic) in the peer.
    let mut bad_count = TorqueCommand {
        seq: 5001,
        trial: TRIAL,
        ..TorqueCommand::default()
    };
    bad_count.actuator_count = 99;
    bad_count.state_seq = state.seq;
    assert_eq!(
        bad_count.torques(),
        Err(MessageError::CountOutOfRange {
            field: "actuator_count",
            value: 99,
            max: MAX_ACTUATORS
        })
    );
    state = round_trip(&ports, mode, &bad_count)?;
    assert!(
        state.has(FLAG_REFUSED),
        "actuator_count = 99 must be refused: {state:?}"
    );
    assert_eq!(state.refused_commands, 1);

    let mut bad_value = TorqueCommand::new(5002, TRIAL, state.seq, state.plant_time, &[1.0, 2.0])?;
    bad_value.tau[1] = f64::NAN;
    assert!(matches!(
        bad_value.torques(),
        Err(MessageError::NonFinite { field: "tau", index: 1, value }) if value.is_nan()
    ));
    state = round_trip(&ports, mode, &bad_value)?;
    assert!(
        state.has(FLAG_REFUSED),
        "a NaN torque must be refused: {state:?}"
    );
    assert_eq!(state.refused_commands, 2);

    let good = TorqueCommand::new(5003, TRIAL, state.seq, state.plant_time, &[4.0])?;
    state = round_trip(&ports, mode, &good)?;
    assert!(
        !state.has(FLAG_REFUSED),
        "the peer must keep working after refusals: {state:?}"
    );
    assert_eq!(state.applied_torques()?, &[4.0]);

    ack(
        &ports.request(TrialKind::Stop, TRIAL, &[], &[], WAIT)?,
        REQ_STOP,
    )?;
    ack(
        &ports.request(TrialKind::Shutdown, TRIAL, &[], &[], WAIT)?,
        REQ_SHUTDOWN,
    )?;

    let (status, out) = child.finish(WAIT)?;
    assert!(
        status.success(),
        "echo child failed ({status}); its output:\n{out}"
    );
    assert!(
        out.contains("ECHO: refused seq=5001 error=actuator_count = 99 exceeds the maximum of 12"),
        "child output:\n{out}"
    );
    assert!(
        out.contains("ECHO: refused seq=5002 error=tau[1] = NaN is not finite"),
        "{out}"
    );
    let report = out
        .lines()
        .find(|l| l.starts_with("ECHO: ticks="))
        .ok_or("no child report")?;
    println!("{label}: plant {report}");
    let field = |name: &str| -> Result<u64, Box<dyn Error>> {
        let value = report
            .split_whitespace()
            .find_map(|kv| kv.strip_prefix(name).and_then(|v| v.strip_prefix('=')))
            .ok_or_else(|| format!("no {name} in {report}"))?;
        Ok(value.parse()?)
    };
    assert_eq!(field("ticks")?, ROUND_TRIPS as u64 + 1);
    assert_eq!(field("refused")?, 2);
    let counted = field("counted")?;
    assert_eq!(
        field("wait_allocations")?,
        0,
        "wait_command allocated in the child"
    );
    assert!(
        field("publish_allocations")? <= ALLOCATIONS_PER_SEND * SENDS_PER_STATE * counted,
        "publish_state allocated more than iceoryx2's loan"
    );

    print_latencies(&label, &mut latencies);
    Ok(())
}

#[test]
fn two_process_round_trips_spin() -> TestResult {
    run_two_process_scenario(WakeMode::Spin, WakeMode::Spin)
}

#[test]
fn two_process_round_trips_event() -> TestResult {
    run_two_process_scenario(WakeMode::Event, WakeMode::Event)
}

/// The controller spins, the plant blocks on its wake-up event: one busy core, not two.
#[test]
fn two_process_round_trips_controller_spins() -> TestResult {
    run_two_process_scenario(WakeMode::Spin, WakeMode::Event)
}

// ---------------------------------------------------------------------------------------------
// In-process checks of the service contracts.

#[test]
fn a_second_plant_on_one_instance_is_refused() -> TestResult {
    let instance = unique_instance("second-plant");
    let node = ipc::make_node(&format!("ipc-test-second-{}", std::process::id()))?;
    let _first = PlantPorts::open(&node, &instance)?;
    match PlantPorts::open(&node, &instance) {
        Err(IpcError::CreatePort { service, port, .. }) => {
            assert_eq!(service, format!("{instance}/tol/state"));
            assert_eq!(port, "publisher");
            Ok(())
        }
        other => Err(format!("expected CreatePort error, got {other:?}").into()),
    }
}

#[test]
fn request_without_plant_times_out_with_no_server() -> TestResult {
    let instance = unique_instance("no-plant");
    let node = ipc::make_node(&format!("ipc-test-noplant-{}", std::process::id()))?;
    let mut ports = ControllerPorts::open(&node, &instance)?;
    let timeout = Duration::from_millis(20);
    match ports.request(TrialKind::Stop, TRIAL, &[], &[], timeout) {
        Err(IpcError::NoServer { waited, .. }) => {
            assert!(waited >= timeout);
            Ok(())
        }
        other => Err(format!("expected NoServer, got {other:?}").into()),
    }
}

#[test]
fn invalid_request_is_rejected_before_sending() -> TestResult {
    let instance = unique_instance("bad-request");
    let node = ipc::make_node(&format!("ipc-test-badreq-{}", std::process::id()))?;
    let mut ports = ControllerPorts::open(&node, &instance)?;
    let q0 = [0.0; 13];
    match ports.request(TrialKind::Reset, TRIAL, &q0, &q0, WAIT) {
        Err(IpcError::Message(MessageError::CountOutOfRange {
            field: "joint_count",
            ..
        })) => Ok(()),
        other => Err(format!("expected a joint_count error, got {other:?}").into()),
    }
}

/// Not a test on its own: a plant that opens its ports and waits to be killed.
#[test]
#[ignore = "child role of plant_restart_after_kill; it starts it"]
fn child_hold_plant_ports() -> TestResult {
    let Ok(instance) = std::env::var(HOLD_ENV) else {
        return Ok(());
    };
    let node = ipc::make_node(&format!("ipc-test-hold-{}", std::process::id()))?;
    let _ports = PlantPorts::open(&node, &instance)?;
    println!("HOLD: ready");
    std::thread::sleep(CHILD_LIFETIME);
    Ok(())
}

/// A plant killed with SIGKILL leaves its ports behind (one publisher slot per data
/// service); cleaning up dead nodes must free them so that a new plant can open.
#[test]
fn plant_restart_after_kill() -> TestResult {
    let _serial = SERIAL
        .lock()
        .unwrap_or_else(std::sync::PoisonError::into_inner);
    let instance = unique_instance("restart");
    let mut child = ChildGuard {
        child: Some(
            Command::new(std::env::current_exe()?)
                .args([
                    "child_hold_plant_ports",
                    "--exact",
                    "--ignored",
                    "--nocapture",
                ])
                .env(HOLD_ENV, &instance)
                .stdin(Stdio::null())
                .stdout(Stdio::piped())
                .stderr(Stdio::inherit())
                .spawn()?,
        ),
    };
    let stdout = child
        .child
        .as_mut()
        .and_then(|c| c.stdout.take())
        .ok_or("no child stdout")?;
    let (tx, rx) = std::sync::mpsc::channel();
    std::thread::spawn(move || {
        for line in BufReader::new(stdout).lines().map_while(Result::ok) {
            if line == "HOLD: ready" {
                let _ = tx.send(());
            }
        }
    });
    rx.recv_timeout(WAIT)
        .map_err(|_| "the holding child did not get ready")?;
    let pid = child.child.as_ref().map(Child::id).ok_or("no child")?;
    drop(child); // SIGKILL: no destructor runs in the child.

    // What this test owns: the killed node and its ports. Other dead nodes on the machine
    // (another test's, a user's) are not this test's to judge.
    let report = ipc::cleanup_dead_nodes()?;
    println!("dead-node cleanup after kill: {report:?}");
    let name = format!("ipc-test-hold-{pid}");
    assert_eq!(
        nodes_named(&name)?,
        0,
        "the killed node {name} is still listed after the cleanup"
    );
    // Its publisher slots are free again: a new plant opens on the same instance (with the
    // slots taken this fails with ExceedsMaxSupportedPublishers).
    let node = ipc::make_node(&format!("ipc-test-restart-{}", std::process::id()))?;
    PlantPorts::open(&node, &instance)?;
    Ok(())
}

/// Nodes (alive or dead) whose details name them `name`.
fn nodes_named(name: &str) -> Result<usize, Box<dyn Error>> {
    use iceoryx2::node::{NodeState, NodeView};
    use iceoryx2::prelude::CallbackProgression;
    let mut found = 0;
    ipc::IpcNode::list(ipc::ipc_config()?, |state| {
        let details = match &state {
            NodeState::Alive(v) => v.details().clone(),
            NodeState::Dead(v) => v.details().clone(),
            _ => None,
        };
        if details.is_some_and(|d| d.name().as_str() == name) {
            found += 1;
        }
        CallbackProgression::Continue
    })?;
    Ok(found)
}

/// Environment variable that turns `child_cleanup_and_open` on and names the instance.
const CLEANUP_ENV: &str = "TOL_IPC_TEST_CLEANUP_INSTANCE";

/// Not a test on its own: cleans up dead nodes, then opens a plant's ports (what every
/// process of the project does at start), and reports; started by
/// `half_removed_dead_node_neither_breaks_nor_warns`.
#[test]
#[ignore = "child role of half_removed_dead_node_neither_breaks_nor_warns; it starts it"]
fn child_cleanup_and_open() -> TestResult {
    let Ok(instance) = std::env::var(CLEANUP_ENV) else {
        return Ok(());
    };
    let report = ipc::cleanup_dead_nodes()?;
    let node = ipc::make_node(&format!("ipc-test-cleanup-{}", std::process::id()))?;
    let _ports = PlantPorts::open(&node, &instance)?;
    println!(
        "CLEANUP: removed {} failed {} open ok",
        report.removed, report.failed
    );
    Ok(())
}

/// Regression (a half-removed dead node broke the suite and made every process warn): a
/// node of a killed process, in a test-owned iceoryx2 root, with its directory left holding
/// only one service tag (its details and port tags gone) and its monitor files beside it.
/// A process that then cleans up dead nodes and opens its ports must succeed, twice, and
/// print no iceoryx2 "No config file was loaded" warning.
#[test]
fn half_removed_dead_node_neither_breaks_nor_warns() -> TestResult {
    let _serial = SERIAL
        .lock()
        .unwrap_or_else(std::sync::PoisonError::into_inner);
    let root = std::env::temp_dir().join(unique_instance("iox-root"));
    let nodes = root.join("nodes");
    std::fs::create_dir_all(&root)?;
    let config = root.join("iceoryx2.toml");
    // A prefix of its own too: the half-removed node's shared memory can be found by no
    // cleanup (that is the point), so the test removes it by its prefix at the end.
    let prefix = format!("tolhalf{}_", std::process::id() % 100_000);
    std::fs::write(
        &config,
        format!(
            "[global]\nroot-path = \"{}/\"\nprefix = \"{prefix}\"\n",
            root.display()
        ),
    )?;
    let spawn = |role: &str, env: &str, instance: &str| -> Result<Child, Box<dyn Error>> {
        Ok(Command::new(std::env::current_exe()?)
            .args([role, "--exact", "--ignored", "--nocapture"])
            .env(env, instance)
            .env(ipc::CONFIG_ENV, &config)
            .stdin(Stdio::null())
            .stdout(Stdio::piped())
            .stderr(Stdio::piped())
            .spawn()?)
    };
    // A holder, killed with SIGKILL once its ports are open.
    let mut holder = ChildGuard {
        child: Some(spawn(
            "child_hold_plant_ports",
            HOLD_ENV,
            &unique_instance("half"),
        )?),
    };
    let stdout = holder
        .child
        .as_mut()
        .and_then(|c| c.stdout.take())
        .ok_or("no child stdout")?;
    let ready = BufReader::new(stdout)
        .lines()
        .map_while(Result::ok)
        .any(|line| line == "HOLD: ready");
    assert!(ready, "the holding child did not get ready");
    drop(holder);
    // Half remove it: keep one service tag in its directory, and its monitor files.
    let mut half_removed = 0;
    for entry in std::fs::read_dir(&nodes)? {
        let dir = entry?.path();
        if !dir.is_dir() {
            continue;
        }
        let mut kept = false;
        for file in std::fs::read_dir(&dir)? {
            let file = file?.path();
            let is_tag = file.to_string_lossy().ends_with(".service_tag");
            if is_tag && !kept {
                kept = true;
            } else {
                std::fs::remove_file(&file)?;
            }
        }
        half_removed += 1;
    }
    assert_eq!(
        half_removed,
        1,
        "one node directory under {}",
        nodes.display()
    );
    // The next processes run other instances (as the launches after the original leftover
    // did): the services whose tags were taken away above keep the dead node's ports, which
    // a real interrupted cleanup (it removes a service's tag only after cleaning the service)
    // does not leave behind.
    for run in 1..=2 {
        let out = spawn(
            "child_cleanup_and_open",
            CLEANUP_ENV,
            &unique_instance(&format!("after-{run}")),
        )?
        .wait_with_output()?;
        let (stdout, stderr) = (
            String::from_utf8_lossy(&out.stdout),
            String::from_utf8_lossy(&out.stderr),
        );
        println!(
            "run {run}: {}{stderr}",
            stdout
                .lines()
                .find(|l| l.starts_with("CLEANUP"))
                .unwrap_or("(no report)")
        );
        assert!(
            out.status.success(),
            "run {run} failed:\n{stdout}\n{stderr}"
        );
        assert!(stdout.contains("CLEANUP: removed"), "run {run}:\n{stdout}");
        assert!(
            !stderr.contains("No config file was loaded"),
            "run {run} warned about the iceoryx2 config:\n{stderr}"
        );
    }
    let _ = std::fs::remove_dir_all(&root);
    ipc::remove_private_domain_shm(&prefix);
    Ok(())
}
