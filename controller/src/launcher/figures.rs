//! The loop figures printed after the controller's table.

use common::config::Mode;
use common::reports::{LoopSummary, Summary};
use common::runtime::Percentiles;

fn per_tick(n: u64, ticks: u64) -> f64 {
    if ticks == 0 {
        0.0
    } else {
        n as f64 / ticks as f64
    }
}

/// The loop figures printed after the controller's table (against a user's plant, the
/// controller's side only: [`without_plant_text`]).
pub fn summary_text(s: &Summary) -> String {
    if !s.loop_.plant_measured {
        return without_plant_text(s);
    }
    let mut out = counts_line(s);
    out += &latency_rows(&s.loop_);
    out += &allocations_line(&s.loop_);
    out += &spin_window_line(&s.loop_);
    out += &threads_lines(&s.loop_);
    out
}

/// The first line: the mode, the rate and the loop's counts.
fn counts_line(s: &Summary) -> String {
    let lp = &s.loop_;
    let mut out = format!(
        "loop ({}, {} Hz): {} ticks, {} late commands ({} stale dropped), {} refused, {} watchdog trips, {} faults",
        s.mode.name(),
        lp.rate_hz,
        lp.ticks,
        lp.late_commands,
        lp.stale_commands,
        lp.refused_commands,
        lp.watchdog_trips,
        lp.faults
    );
    if s.mode == Mode::Realtime {
        out += &format!(", {} overruns", lp.overruns);
    }
    out.push('\n');
    out
}

/// One line a latency: the tick period (when measured) and the times of a tick.
fn latency_rows(lp: &LoopSummary) -> String {
    let row = |name: &str, q: &Percentiles| {
        format!(
            "  {name:<18} p50 {:8.1} us   p99 {:8.1} us   max {:8.1} us   ({} samples)\n",
            q.p50, q.p99, q.max, q.count
        )
    };
    let mut out = String::new();
    if let Some(period) = &lp.tick_period_us {
        out += &row("tick period", period);
    }
    out += &row("tick -> command", &lp.tick_to_command_us);
    out += &row("controller compute", &lp.controller_compute_us);
    out += &row("controller tick", &lp.controller_tick_us);
    out += &row("plant tick", &lp.plant_tick_us);
    out
}

/// The heap allocations of both processes, when both measured them (empty otherwise).
fn allocations_line(lp: &LoopSummary) -> String {
    let (pa, ca) = (&lp.allocations.plant, &lp.allocations.controller);
    if !(pa.measured && ca.measured) {
        return String::new();
    }
    format!(
        "  heap allocations   plant: ours {} in {} ticks, iceoryx2 {:.2} per sample sent; \
         controller: ours {} in {} ticks, iceoryx2 {:.2} per command sent, \
         TrialController::step {:.2} per tick\n",
        pa.ours + pa.lib,
        pa.ticks,
        per_tick(pa.ipc_send, pa.sends),
        ca.ours,
        ca.ticks,
        per_tick(ca.ipc_send, ca.sends),
        per_tick(ca.lib, ca.ticks),
    )
}

/// How the controller's waits ended, when it spun ahead of the samples (empty otherwise).
fn spin_window_line(lp: &LoopSummary) -> String {
    if let Some(w) = &lp.controller_spin_window
        && let Some(pct) = w.in_window_percent()
    {
        return format!(
            "  controller wait    {} of {} samples in the spin window ({pct:.1} %), {} by the \
             event (ipc.controller_spin_ahead_us)\n",
            w.in_window,
            w.in_window + w.by_event,
            w.by_event
        );
    }
    String::new()
}

/// The control threads' CPUs and how each process woke up.
fn threads_lines(lp: &LoopSummary) -> String {
    let cpu = |c: Option<usize>| c.map_or_else(|| "unpinned".to_string(), |c| format!("CPU {c}"));
    let mut out = format!(
        "  control threads    plant {}, controller {} (loop.cpus)\n",
        cpu(lp.rt.plant.cpu),
        cpu(lp.rt.controller.cpu)
    );
    out += &format!(
        "  wake-ups           plant {}, controller {} (ipc.*_wake, ipc.doorbell)\n",
        if lp.tick_period_us.is_some() {
            "on its own clock".to_string()
        } else {
            lp.wake.plant.to_string()
        },
        lp.wake.controller
    );
    out
}

/// The loop figures of a launch against a user's plant: what the controller measures on its
/// side, and what only the plant could.
fn without_plant_text(s: &Summary) -> String {
    let lp = &s.loop_;
    let row = |name: &str, q: &Percentiles| {
        format!(
            "  {name:<18} p50 {:8.1} us   p99 {:8.1} us   max {:8.1} us   ({} samples)\n",
            q.p50, q.p99, q.max, q.count
        )
    };
    let mut out = format!(
        "loop ({}, {} Hz, the plant not this launch's): the controller's side; the plant's own \
         figures (ticks, late and refused commands, watchdog trips, faults, tick -> command, \
         its simulation tick, its allocations and CPU) are its own to measure (null in the \
         summary)\n",
        s.mode.name(),
        lp.rate_hz
    );
    out += &row("controller compute", &lp.controller_compute_us);
    out += &row("controller tick", &lp.controller_tick_us);
    let ca = &lp.allocations.controller;
    if ca.measured {
        out += &format!(
            "  heap allocations   controller: ours {} in {} ticks, iceoryx2 {:.2} per command \
             sent, TrialController::step {:.2} per tick\n",
            ca.ours,
            ca.ticks,
            per_tick(ca.ipc_send, ca.sends),
            per_tick(ca.lib, ca.ticks),
        );
    }
    out += &spin_window_line(lp);
    out += &format!(
        "  control thread     controller {} (loop.cpus); wake-ups {}\n",
        lp.rt
            .controller
            .cpu
            .map_or_else(|| "unpinned".to_string(), |c| format!("CPU {c}")),
        lp.wake.controller
    );
    out
}
