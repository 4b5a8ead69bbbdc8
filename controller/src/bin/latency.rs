//! `latency`: the loop's latency against bare iceoryx2, UDP and Unix sockets, in one run (see
//! [`controller::latency`] for what each measurement times).
//!
//! `cargo run --release --bin latency -- [--seconds N] [--json PATH] [--plot PATH]`
//!
//! The binary also runs, hidden, the roles it starts: `latency peer TRANSPORT ENDPOINT` (the
//! other end of a round trip), `latency launch ...` (the `launch` command line, for the
//! lockstep and realtime runs) and `latency plant ...` / `latency controller ...` (their
//! processes).

#[global_allocator]
static ALLOC: common::runtime::CountingAlloc = common::runtime::CountingAlloc;

use anyhow::{Context, Result};
use clap::Parser;
use controller::latency::pingpong::{self, Transport};
use controller::latency::report::Ratios;
use controller::latency::runs::{self, RunSpec};
use controller::latency::{Measurement, Report, plot};
use std::ffi::OsString;
use std::path::{Path, PathBuf};
use std::time::Instant;

/// The benchmark's command line.
#[derive(Debug, Parser)]
#[command(
    name = "latency",
    about = "Latency of the plant-controller loop against bare iceoryx2, UDP and Unix sockets"
)]
struct Cli {
    /// Realtime runs last about this long each (telemetry off, then on); the round-trip
    /// measurements take 2000 round trips per second of this. 1..=600.
    #[arg(long, default_value_t = 10, value_parser = clap::value_parser!(u32).range(1..=600))]
    seconds: u32,
    /// Also write the results as JSON to this file.
    #[arg(long)]
    json: Option<PathBuf>,
    /// Also plot the distributions to this SVG file.
    #[arg(long)]
    plot: Option<PathBuf>,
}

/// Timed lockstep runs per wait mode ([`runs::lockstep_speed`]).
const SPEED_RUNS: usize = 5;

/// The hidden peer role.
#[derive(Debug, Parser)]
#[command(name = "latency peer")]
struct PeerCli {
    /// The transport.
    #[arg(value_enum)]
    transport: Transport,
    /// Where the main process listens (an instance name, an address or a directory).
    endpoint: String,
}

fn main() -> std::process::ExitCode {
    let args: Vec<OsString> = std::env::args_os().collect();
    if let Some(code) = controller::launcher::dispatch_role(&args, "latency") {
        return code;
    }
    let role = args.get(1).and_then(|a| a.to_str());
    let result = match role {
        Some("launch") => {
            let rest =
                std::iter::once(OsString::from("latency launch")).chain(args[2..].iter().cloned());
            return controller::cli::main_with(rest.collect());
        }
        Some("peer") => {
            let rest =
                std::iter::once(OsString::from("latency peer")).chain(args[2..].iter().cloned());
            PeerCli::try_parse_from(rest)
                .map_err(anyhow::Error::from)
                .and_then(|p| pingpong::peer(p.transport, &p.endpoint))
        }
        _ => run(Cli::parse_from(args)),
    };
    match result {
        Ok(()) => std::process::ExitCode::SUCCESS,
        Err(e) => {
            eprintln!("latency: error: {e:#}");
            std::process::ExitCode::FAILURE
        }
    }
}

/// Runs every measurement, prints the report and writes the files asked for.
fn run(cli: Cli) -> Result<()> {
    let start = Instant::now();
    let exe = std::env::current_exe().context("locating the latency executable")?;
    let config = runs::local_config();
    let round = RoundTrips::measure(&exe, 2000 * cli.seconds as usize, 200)?;
    let launches = LaunchRuns::run(&exe, config.as_deref(), cli.seconds)?;
    eprintln!(
        "latency: lockstep speed ({} x {} trials of {}, event / event unpinned / spin)",
        SPEED_RUNS,
        runs::SPEED_TRIALS,
        runs::SPEED_SCENARIO
    );
    let lockstep_speed = runs::lockstep_speed(&exe, config.as_deref(), SPEED_RUNS)?;
    let report = build_report(round, launches, lockstep_speed)?;
    print!("{}", report.text());
    if let Some(path) = &cli.json {
        common::runtime::write_json(path, &report)?;
        println!("latency: JSON written to {}", path.display());
    }
    if let Some(path) = &cli.plot {
        plot::write_svg(&report, path)?;
        println!("latency: plot written to {}", path.display());
    }
    println!("latency: done in {:.1} s", start.elapsed().as_secs_f64());
    Ok(())
}

/// The two-process round trips, one measurement a transport.
struct RoundTrips {
    iceoryx2_poll: Measurement,
    iceoryx2_event: Measurement,
    udp: Measurement,
    uds: Measurement,
    loop_lockstep: Measurement,
    loop_lockstep_spin: Measurement,
    bridge_loopback: Option<Measurement>,
    bridge_loopback_auth: Option<Measurement>,
    loop_lockstep_doorbell: Measurement,
}

impl RoundTrips {
    /// `warmup + count` round trips over each transport with a peer started from `exe`, the
    /// doorbell's last (it installs a doorbell in this process).
    fn measure(exe: &Path, count: usize, warmup: usize) -> Result<Self> {
        let round_trip = |t: Transport| -> Result<Measurement> {
            eprintln!("latency: {} ({count} round trips)", t.name());
            Ok(Measurement::from_histogram(&pingpong::measure(
                exe, t, count, warmup,
            )?))
        };
        let iceoryx2_poll = round_trip(Transport::Iceoryx2Poll)?;
        let iceoryx2_event = round_trip(Transport::Iceoryx2Event)?;
        let udp = round_trip(Transport::Udp)?;
        let uds = round_trip(Transport::Uds)?;
        let loop_lockstep = round_trip(Transport::Protocol)?;
        let loop_lockstep_spin = round_trip(Transport::ProtocolSpin)?;
        let (bridge_loopback, bridge_loopback_auth) = if cfg!(feature = "bridge") {
            (
                Some(round_trip(Transport::BridgeLoopback)?),
                Some(round_trip(Transport::BridgeLoopbackAuth)?),
            )
        } else {
            (None, None)
        };
        // Last of the round trips: it installs a doorbell in this process.
        let loop_lockstep_doorbell = round_trip(Transport::ProtocolDoorbell)?;
        Ok(Self {
            iceoryx2_poll,
            iceoryx2_event,
            udp,
            uds,
            loop_lockstep,
            loop_lockstep_spin,
            bridge_loopback,
            bridge_loopback_auth,
            loop_lockstep_doorbell,
        })
    }
}

/// The `launch` runs: lockstep, and realtime four ways.
struct LaunchRuns {
    lockstep: runs::LoopRun,
    realtime: runs::LoopRun,
    realtime_spin: runs::LoopRun,
    realtime_block: runs::LoopRun,
    realtime_rerun: runs::LoopRun,
}

impl LaunchRuns {
    /// Runs `launch` from `exe` (with `config`): lockstep with 30 trials, then realtime for
    /// about `seconds` each, telemetry off, the controller spinning, the controller blocking,
    /// and recording to a file.
    fn run(exe: &Path, config: Option<&Path>, seconds: u32) -> Result<Self> {
        // The paper's line lasts about 0.17 s a trial plus a few ms between trials.
        let realtime_trials = (seconds * 5).max(1);
        eprintln!("latency: launch --mode lockstep (30 trials, real compute)");
        let lockstep = runs::run(
            exe,
            config,
            &RunSpec {
                mode: "lockstep",
                trials: 30,
                rerun: false,
                tag: "lockstep",
                scenario: None,
            },
        )?;
        // The four realtime runs differ in telemetry and the controller's wait only.
        let realtime_spec = |tag, rerun| RunSpec {
            mode: "realtime",
            trials: realtime_trials,
            rerun,
            tag,
            scenario: None,
        };
        eprintln!("latency: launch --mode realtime ({realtime_trials} trials, telemetry off)");
        let realtime = runs::run(exe, config, &realtime_spec("realtime", false))?;
        eprintln!(
            "latency: launch --mode realtime ({realtime_trials} trials, telemetry off, the \
             controller spinning)"
        );
        let realtime_spin =
            runs::run_controller_spinning(exe, config, &realtime_spec("realtime-spin", false))?;
        eprintln!(
            "latency: launch --mode realtime ({realtime_trials} trials, telemetry off, the \
             controller blocking on its event: ipc.controller_spin_ahead_us = 0)"
        );
        let realtime_block =
            runs::run_controller_blocking(exe, config, &realtime_spec("realtime-block", false))?;
        eprintln!(
            "latency: launch --mode realtime ({realtime_trials} trials, recording to a file)"
        );
        let realtime_rerun = runs::run(exe, config, &realtime_spec("realtime-rerun", true))?;
        Ok(Self {
            lockstep,
            realtime,
            realtime_spin,
            realtime_block,
            realtime_rerun,
        })
    }
}

/// The report of the round trips, the `launch` runs and the lockstep speed, with the ratios.
fn build_report(
    round: RoundTrips,
    launches: LaunchRuns,
    lockstep_speed: Vec<runs::SpeedRow>,
) -> Result<Report> {
    let LaunchRuns {
        lockstep,
        realtime,
        realtime_spin,
        realtime_block,
        realtime_rerun,
    } = launches;
    let realtime_period = realtime
        .period
        .clone()
        .context("the realtime run reported no tick period")?;
    let ratios = Ratios::of(
        (&round.iceoryx2_poll, &round.iceoryx2_event),
        (&round.udp, &round.uds),
        (&round.loop_lockstep, &round.loop_lockstep_spin),
        (&realtime.tick_to_command, &realtime_rerun.tick_to_command),
    );
    Ok(Report {
        iceoryx2_poll: round.iceoryx2_poll,
        iceoryx2_event: round.iceoryx2_event,
        udp: round.udp,
        uds: round.uds,
        loop_lockstep: round.loop_lockstep,
        loop_lockstep_spin: round.loop_lockstep_spin,
        loop_lockstep_doorbell: round.loop_lockstep_doorbell,
        loop_lockstep_compute: lockstep.tick_to_command,
        lockstep_controller_compute: lockstep.controller_compute,
        lockstep_plant_tick: lockstep.plant_tick,
        realtime_tick_to_command: realtime.tick_to_command,
        realtime_controller_compute: realtime.controller_compute,
        realtime_plant_tick: realtime.plant_tick,
        realtime_period,
        realtime_spin_tick_to_command: realtime_spin.tick_to_command,
        realtime_spin_controller_compute: realtime_spin.controller_compute,
        realtime_spin_plant_tick: realtime_spin.plant_tick,
        realtime_block_tick_to_command: realtime_block.tick_to_command,
        realtime_block_controller_compute: realtime_block.controller_compute,
        realtime_tick_to_command_rerun: realtime_rerun.tick_to_command,
        bridge_loopback: round.bridge_loopback,
        bridge_loopback_auth: round.bridge_loopback_auth,
        ratios,
        lockstep_speed,
    })
}
