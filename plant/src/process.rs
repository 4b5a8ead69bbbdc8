//! The plant process (`plant` binary, and `launch plant`): loads the config, builds the
//! [`PlantCore`] of the scenario, opens the ports, runs [`PlantLoop`] in the configured mode,
//! and writes its report.
//!
//! # Ending
//! `REQ_SHUTDOWN` (acknowledged first), SIGINT or SIGTERM (iceoryx2's handler turns them into
//! a flag that the loops poll). The report is written (`--report PATH`, JSON) and one summary
//! line printed either way.

use crate::core::PlantCore;
use crate::loops::{LoopFigures, PlantLoop};
use anyhow::{Context, Result, bail};
use clap::Parser;
use common::config::{Config, ControlRole, ExperimentArgs, Mode};
use common::ipc::{self, IpcNode, PlantPorts};
use common::reports::{PlantEnd, PlantReport, WakeReport};
use common::runtime::{
    InstanceLock, RoleEnd, RtStatus, check_writable, configure_thread, role_main, write_json,
};
use common::sim::plant_sim;
use common::{errln, outln};
use std::ffi::OsString;
use std::path::PathBuf;

/// `plant`: the simulated robot, driven over iceoryx2.
#[derive(Debug, Clone, Parser)]
#[command(
    name = "plant",
    about = "The plant process: simulates the robot of a scenario under the torques it receives over iceoryx2",
    long_about = None
)]
pub struct PlantArgs {
    /// The experiment (configuration, scenario, mode, instance).
    #[command(flatten)]
    pub experiment: ExperimentArgs,
    /// Write the plant's report (counters, timing, allocations) to this JSON file on exit.
    #[arg(long)]
    pub report: Option<PathBuf>,
}

/// The descriptors the plant may hold at once: about 70 at its peak (iceoryx2's segments,
/// sockets and ports, the report), with room to spare.
const OPEN_FILES: u64 = 160;

/// Entry point of the `plant` binary and of `launch plant`: `args` as from
/// `std::env::args_os()` (the first is the program name).
pub fn main_with(args: impl IntoIterator<Item = OsString>) -> std::process::ExitCode {
    role_main(args, "plant", |a: &PlantArgs| {
        run(a).map(|report| match report.end {
            PlantEnd::Shutdown => RoleEnd::Done,
            PlantEnd::Signal => RoleEnd::Interrupted,
        })
    })
}

/// Runs the plant until `REQ_SHUTDOWN` or a signal; returns (and writes) its report.
pub fn run(args: &PlantArgs) -> Result<PlantReport> {
    common::runtime::ensure_open_files(OPEN_FILES, "plant")?;
    let exp = &args.experiment;
    // Only this run's scenario is checked in depth (the launcher checked the whole file).
    let cfg = exp.load_own().context("loading the configuration")?;
    let scenario = exp.scenario_in(&cfg);
    cfg.scenario(&scenario)?;
    let mode = exp.mode.unwrap_or(cfg.loop_.mode);
    let instance = exp.instance_in(&cfg);
    let core = build_core(&cfg, &scenario)?;
    // This process is the instance's plant (a second one is refused here, by name), and its
    // report's place is checked before anything moves.
    let _lock = InstanceLock::acquire(&instance, "plant")?;
    if let Some(path) = &args.report {
        check_writable(path).with_context(|| format!("--report {}", path.display()))?;
    }
    // The launcher's doorbell, if it started this plant (see `common::ipc::doorbell`).
    let wake = WakeReport {
        wait: cfg.ipc.plant_wake,
        doorbell: ipc::doorbell::install_inherited().context("the plant's wake-ups")?,
    };
    let node = ipc::make_node(&format!("tol-plant-{}", std::process::id()))?;
    let ports = open_ports(&node, &instance)?;
    // Installs iceoryx2's SIGINT/SIGTERM handler: from here on the loops poll it.
    if ipc::termination_requested(&node) {
        bail!("interrupted while starting");
    }
    // A closed terminal (SIGHUP) stops it like SIGTERM: cleanly, with its report.
    common::runtime::hangup_as_termination();
    let rt = configure_loop_thread(&cfg, mode);
    outln!(
        "plant: scenario {scenario}, {} at {} Hz ({} substeps), instance {instance}, pid {}; wake-ups: {}",
        mode.name(),
        cfg.loop_.rate_hz,
        cfg.loop_.substeps,
        std::process::id(),
        wake
    );
    let figures = PlantLoop::new(core, &ports, &cfg).run(mode);
    // The loop is over: the report and the ports' teardown may run on any CPU.
    common::runtime::release_thread();
    let figures = figures.context("plant loop")?;
    let run = RunInfo {
        scenario,
        mode,
        rate_hz: cfg.loop_.rate_hz,
        instance,
        rt,
        wake,
    };
    let report = plant_report(run, figures);
    print_summary(&report);
    if let Some(path) = &args.report {
        write_json(path, &report)?;
    }
    Ok(report)
}

/// The plant of `scenario`, at its path's start, knowing the experiment's fingerprint.
fn build_core(cfg: &Config, scenario: &str) -> Result<PlantCore> {
    let (sim, path) =
        plant_sim(cfg, scenario).with_context(|| format!("the plant of scenario `{scenario}`"))?;
    let mut core = PlantCore::new(sim, path, cfg.loop_.watchdog_ticks, cfg.loop_.hold_ticks)
        .with_context(|| format!("the start of scenario `{scenario}`'s path"))?;
    core.set_fingerprint(cfg.fingerprint(scenario)?);
    Ok(core)
}

/// Opens the plant's ports on `instance`, saying so when the observers are unavailable.
fn open_ports(node: &IpcNode, instance: &str) -> Result<PlantPorts> {
    let ports = PlantPorts::open(node, instance)
        .with_context(|| format!("opening the plant's ports on instance `{instance}`"))?;
    if let Some(e) = ports.observers_unavailable() {
        errln!("plant: running without observers (tol/observe/* unavailable): {e}");
    }
    Ok(ports)
}

/// Pins the loop thread to its CPU and sets its real-time scheduling, printing what was
/// refused.
fn configure_loop_thread(cfg: &Config, mode: Mode) -> RtStatus {
    let cpu = cfg.loop_.cpus.cpu_of(
        ControlRole::Plant,
        mode,
        &cfg.ipc,
        common::runtime::last_allowed_cpu(),
    );
    let rt = configure_thread(cfg.loop_.rt_priority, cpu);
    for w in &rt.warnings {
        errln!("plant: warning: {w}");
    }
    rt
}

/// What names a plant run in its report, besides what its loop measured.
struct RunInfo {
    scenario: String,
    mode: Mode,
    rate_hz: f64,
    instance: String,
    rt: RtStatus,
    wake: WakeReport,
}

/// The report of `run`, with what its loop measured.
fn plant_report(run: RunInfo, figures: LoopFigures) -> PlantReport {
    PlantReport {
        pid: std::process::id(),
        scenario: run.scenario,
        mode: run.mode,
        rate_hz: run.rate_hz,
        instance: run.instance,
        counters: figures.counters,
        overruns: figures.overruns,
        tick_period_us: figures.tick_period_us,
        tick_to_command_us: figures.tick_to_command_us,
        tick_to_command_cdf: figures.tick_to_command_cdf,
        tick_us: figures.tick_us,
        tick_period_cdf: figures.tick_period_cdf,
        allocations: figures.allocations,
        rt: run.rt,
        wake: run.wake,
        braked_on_exit: figures.braked,
        stops: figures.stops,
        last_sample: figures.last_sample,
        end: if figures.shutdown {
            PlantEnd::Shutdown
        } else {
            PlantEnd::Signal
        },
    }
}

fn print_summary(r: &PlantReport) {
    let c = &r.counters;
    let mut line = format!(
        "plant: {} ticks in {} trials, late commands {} (stale dropped {}), refused {}, watchdog trips {}, faults {}",
        c.ticks,
        c.trials_started,
        c.late_commands,
        c.stale_commands,
        c.refused_commands,
        c.watchdog_trips,
        c.faults
    );
    if let Some(p) = &r.tick_period_us {
        line += &format!(
            "; tick period p50 {:.1} / p99 {:.1} / max {:.1} us, overruns {}",
            p.p50, p.p99, p.max, r.overruns
        );
    }
    let l = &r.tick_to_command_us;
    line += &format!(
        "; tick->command p50 {:.1} / p99 {:.1} / max {:.1} us",
        l.p50, l.p99, l.max
    );
    let t = &r.tick_us;
    line += &format!(
        "; simulation tick p50 {:.1} / p99 {:.1} / max {:.1} us",
        t.p50, t.p99, t.max
    );
    if !r.stops.is_empty() {
        let moving = r.stops.iter().filter(|s| !s.at_rest).count();
        let fastest = r.stops.iter().fold(0.0_f64, |m, s| m.max(s.from_speed));
        line += &format!(
            "; safe stops {} (from up to {fastest:.3} rad/s), {}",
            r.stops.len(),
            if moving == 0 {
                "all to rest".to_string()
            } else {
                format!("{moving} NOT at rest")
            }
        );
    }
    let a = &r.allocations;
    if a.measured {
        line += &format!(
            "; heap allocations over {} ticks: ours {}, iceoryx2 send {} ({} sends), other iceoryx2 {}",
            a.ticks, a.ours, a.ipc_send, a.sends, a.ipc_other
        );
    }
    outln!("{line}");
}
