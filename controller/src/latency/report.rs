//! The benchmark's results: one [`Measurement`] per key, the table, the ratios and the JSON.

use super::measurement::Measurement;
use serde::{Deserialize, Serialize};

/// Every measurement of one run, keyed as in the JSON.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct Report {
    /// Bare iceoryx2, busy-poll.
    pub iceoryx2_poll: Measurement,
    /// Bare iceoryx2, event wake-up.
    pub iceoryx2_event: Measurement,
    /// UDP loopback.
    pub udp: Measurement,
    /// Unix datagram socket.
    pub uds: Measurement,
    /// Our protocol without compute, event wake-up (as lockstep).
    pub loop_lockstep: Measurement,
    /// Our protocol without compute, both sides spinning.
    pub loop_lockstep_spin: Measurement,
    /// Our protocol without compute, event wake-up through the launch's futex doorbell (as a
    /// launch's plant and controller wait).
    #[serde(default)]
    pub loop_lockstep_doorbell: Measurement,
    /// The real lockstep loop with the dual arm's compute.
    pub loop_lockstep_compute: Measurement,
    /// Realtime at 1 kHz, telemetry off: tick to command.
    pub realtime_tick_to_command: Measurement,
    /// Realtime at 1 kHz, telemetry off: tick period.
    pub realtime_period: Measurement,
    /// Realtime at 1 kHz, telemetry off, `ipc.controller_wake = "spin"`: tick to command.
    #[serde(default)]
    pub realtime_spin_tick_to_command: Measurement,
    /// The same run: the controller's compute per tick.
    #[serde(default)]
    pub realtime_spin_controller_compute: Measurement,
    /// The same run: the plant's simulation tick.
    #[serde(default)]
    pub realtime_spin_plant_tick: Measurement,
    /// Realtime at 1 kHz, telemetry off, the controller blocking on its event for each
    /// sample (`ipc.controller_spin_ahead_us = 0`): tick to command.
    #[serde(default)]
    pub realtime_block_tick_to_command: Measurement,
    /// The same run: the controller's compute per tick.
    #[serde(default)]
    pub realtime_block_controller_compute: Measurement,
    /// Realtime at 1 kHz, recording to a file: tick to command.
    pub realtime_tick_to_command_rerun: Measurement,
    /// The lockstep run of `loop_lockstep_compute`: the controller's compute per tick (its
    /// wake-up on the sample to the command built).
    #[serde(default)]
    pub lockstep_controller_compute: Measurement,
    /// The same run: the plant's simulation tick (apply, integrate, measure).
    #[serde(default)]
    pub lockstep_plant_tick: Measurement,
    /// The realtime run (telemetry off): the controller's compute per tick.
    #[serde(default)]
    pub realtime_controller_compute: Measurement,
    /// The realtime run (telemetry off): the plant's simulation tick.
    #[serde(default)]
    pub realtime_plant_tick: Measurement,
    /// Our protocol through two Zenoh bridges on the loopback (plant's ports, bridge, TCP,
    /// bridge, controller's ports, and back); absent from a build without the bridge.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub bridge_loopback: Option<Measurement>,
    /// The same with the link authenticated (both bridges hold `bridge.credentials`).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub bridge_loopback_auth: Option<Measurement>,
    /// The ratios of the targets.
    pub ratios: Ratios,
    /// How much faster than real time lockstep runs, per wait mode.
    #[serde(default)]
    pub lockstep_speed: Vec<super::runs::SpeedRow>,
}

/// The comparisons the benchmark exists for (each `a / b` of two p50s or p99s).
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct Ratios {
    /// `loop_lockstep.p50 / iceoryx2_event.p50`: our protocol against bare iceoryx2 with the
    /// same payloads and the same wake-up (target <= 1.2).
    pub loop_over_iceoryx2_event_p50: f64,
    /// `loop_lockstep_spin.p50 / iceoryx2_poll.p50`: the same, both spinning.
    pub loop_spin_over_iceoryx2_poll_p50: f64,
    /// `udp.p50 / loop_lockstep.p50` (target >= 2).
    pub udp_over_loop_p50: f64,
    /// `uds.p50 / loop_lockstep.p50`.
    pub uds_over_loop_p50: f64,
    /// `realtime_tick_to_command_rerun.p99 / realtime_tick_to_command.p99`: what telemetry
    /// costs the loop (target <= 1.1).
    pub rerun_on_over_off_p99: f64,
}

impl Ratios {
    /// From the measurements.
    pub fn of(
        raw: (&Measurement, &Measurement),
        sockets: (&Measurement, &Measurement),
        lockstep: (&Measurement, &Measurement),
        realtime: (&Measurement, &Measurement),
    ) -> Self {
        let ratio = |a: f64, b: f64| if b > 0.0 { a / b } else { f64::NAN };
        let ((poll, event), (udp, uds), (lock, spin), (off, on)) =
            (raw, sockets, lockstep, realtime);
        Self {
            loop_over_iceoryx2_event_p50: ratio(lock.p50_us, event.p50_us),
            loop_spin_over_iceoryx2_poll_p50: ratio(spin.p50_us, poll.p50_us),
            udp_over_loop_p50: ratio(udp.p50_us, lock.p50_us),
            uds_over_loop_p50: ratio(uds.p50_us, lock.p50_us),
            rerun_on_over_off_p99: ratio(on.p99_us, off.p99_us),
        }
    }
}

impl Report {
    /// `(key, measurement)` in table order.
    pub fn rows(&self) -> Vec<(&'static str, &Measurement)> {
        let mut rows = vec![
            ("iceoryx2_poll", &self.iceoryx2_poll),
            ("iceoryx2_event", &self.iceoryx2_event),
            ("udp", &self.udp),
            ("uds", &self.uds),
            ("loop_lockstep", &self.loop_lockstep),
            ("loop_lockstep_spin", &self.loop_lockstep_spin),
            ("loop_lockstep_doorbell", &self.loop_lockstep_doorbell),
            ("loop_lockstep_compute", &self.loop_lockstep_compute),
            ("realtime_tick_to_command", &self.realtime_tick_to_command),
            ("realtime_period", &self.realtime_period),
            (
                "realtime_tick_to_command_rerun",
                &self.realtime_tick_to_command_rerun,
            ),
            (
                "lockstep_controller_compute",
                &self.lockstep_controller_compute,
            ),
            ("lockstep_plant_tick", &self.lockstep_plant_tick),
            (
                "realtime_controller_compute",
                &self.realtime_controller_compute,
            ),
            ("realtime_plant_tick", &self.realtime_plant_tick),
            (
                "realtime_spin_tick_to_command",
                &self.realtime_spin_tick_to_command,
            ),
            (
                "realtime_spin_controller_compute",
                &self.realtime_spin_controller_compute,
            ),
            ("realtime_spin_plant_tick", &self.realtime_spin_plant_tick),
            (
                "realtime_block_tick_to_command",
                &self.realtime_block_tick_to_command,
            ),
            (
                "realtime_block_controller_compute",
                &self.realtime_block_controller_compute,
            ),
        ];
        if let Some(b) = &self.bridge_loopback {
            rows.push(("bridge_loopback", b));
        }
        if let Some(b) = &self.bridge_loopback_auth {
            rows.push(("bridge_loopback_auth", b));
        }
        rows
    }

    /// The table and the ratios, as printed (Markdown, so that it pastes into
    /// `BENCHMARKS.md`).
    pub fn text(&self) -> String {
        let mut out = self.measurements_table();
        out += &self.ratios_table();
        out += &self.realtime_lines();
        out += &self.speed_table();
        out
    }

    /// One row a measurement: its percentiles and samples.
    fn measurements_table(&self) -> String {
        let mut out = String::from(
            "| measurement | p50 us | p90 us | p99 us | p99.9 us | max us | samples |\n\
             |---|---:|---:|---:|---:|---:|---:|\n",
        );
        for (key, m) in self.rows() {
            out += &format!(
                "| {key} | {:.1} | {:.1} | {:.1} | {:.1} | {:.1} | {} |\n",
                m.p50_us, m.p90_us, m.p99_us, m.p999_us, m.max_us, m.samples
            );
        }
        out
    }

    /// The ratios against their targets.
    fn ratios_table(&self) -> String {
        let r = &self.ratios;
        format!(
            "\n| ratio | value | target |\n|---|---:|---|\n\
             | loop_lockstep / iceoryx2_event (p50) | {:.2} | <= 1.2 |\n\
             | loop_lockstep_spin / iceoryx2_poll (p50) | {:.2} | |\n\
             | udp / loop_lockstep (p50) | {:.2} | >= 2 |\n\
             | uds / loop_lockstep (p50) | {:.2} | |\n\
             | rerun on / off (tick to command p99) | {:.2} | <= 1.1 |\n",
            r.loop_over_iceoryx2_event_p50,
            r.loop_spin_over_iceoryx2_poll_p50,
            r.udp_over_loop_p50,
            r.uds_over_loop_p50,
            r.rerun_on_over_off_p99,
        )
    }

    /// The realtime runs' late commands, and the samples met in the spin window.
    fn realtime_lines(&self) -> String {
        let rt = &self.realtime_tick_to_command;
        let rr = &self.realtime_tick_to_command_rerun;
        let rs = &self.realtime_spin_tick_to_command;
        let rb = &self.realtime_block_tick_to_command;
        let mut out = format!(
            "\nrealtime late commands: {} of {} ticks (telemetry off), {} of {} (on), {} of {} \
             (off, the controller spinning), {} of {} (off, the controller blocking)\n",
            rt.late_commands.unwrap_or(0),
            rt.ticks.unwrap_or(0),
            rr.late_commands.unwrap_or(0),
            rr.ticks.unwrap_or(0),
            rs.late_commands.unwrap_or(0),
            rs.ticks.unwrap_or(0),
            rb.late_commands.unwrap_or(0),
            rb.ticks.unwrap_or(0),
        );
        let share = |m: &Measurement| {
            m.spin_window
                .and_then(|w| w.in_window_percent())
                .map_or_else(|| "-".to_string(), |p| format!("{p:.1} %"))
        };
        out += &format!(
            "realtime samples the controller met in its spin window (the rest by the event): {} \
             (telemetry off), {} (on)\n",
            share(rt),
            share(rr)
        );
        out
    }

    /// The lockstep speed per wait (empty when it was not timed).
    fn speed_table(&self) -> String {
        if self.lockstep_speed.is_empty() {
            return String::new();
        }
        let mut out = format!(
            "\nlockstep speed: `launch --mode lockstep --scenario {} --trials {} \
             --all-trials`, wall clock of the whole launch (start-up included)\n\n\
             | wait | runs | wall median s | min s | max s | robot s | x real time |\n\
             |---|---:|---:|---:|---:|---:|---:|\n",
            super::runs::SPEED_SCENARIO,
            super::runs::SPEED_TRIALS
        );
        for r in &self.lockstep_speed {
            out += &format!(
                "| {} | {} | {:.3} | {:.3} | {:.3} | {:.2} | {:.1} |\n",
                r.wait,
                r.runs,
                r.wall_median_s,
                r.wall_min_s,
                r.wall_max_s,
                r.robot_s,
                r.times_real_time
            );
        }
        out
    }
}
