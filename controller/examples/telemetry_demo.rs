//! A fake learning run through the telemetry sink, and the cost of a push.
//!
//! Synthesizes what the controller would send: the torque limits of a dual arm (6 actuators),
//! an MVC `sdot_max(s) = 14 - 4 (s - 0.5)^2`, a reference profile, and three bang-bang trials
//! (maximum acceleration to `s1`, cruise, maximum deceleration) integrated at 1 kHz, with
//! torques, path deviation, the robot's pose and the switch points. The plant clock restarts
//! at every trial, as after a plant reset. Trial 3 touches the MVC.
//!
//! Then measures [`Telemetry::push`] on the calling thread: the median over 100 000 ticks
//! pushed at 40 kHz (the channel never fills) and over 100 000 pushed in a burst (the channel
//! fills and drops).
//!
//! ```text
//! cargo run --release -p controller --example telemetry_demo [SINK]
//! ```
//! `SINK` defaults to `save=/tmp/telemetry_demo.rrd`; try `auto` with a viewer installed
//! (`pip install rerun-sdk==0.36.3`). Open the file with `rerun /tmp/telemetry_demo.rrd`.

use std::path::PathBuf;
use std::time::{Duration, Instant};

use controller::telemetry::{
    Event, MAX_JOINTS, MAX_POSE_SEGMENTS, Pose, Sink, Telemetry, TelemetryOptions, Tick,
};

const DT: f64 = 1e-3;
/// Maximum path acceleration and deceleration of the fake plant, 1/s^2.
const ACCEL: f64 = 200.0;
const DECEL: f64 = 200.0;
const SF: f64 = 1.0;
const LIMITS: [f64; 6] = [70.0, 50.0, 20.0, 70.0, 50.0, 20.0];
const NAMES: [&str; 6] = [
    "left_q1", "left_q2", "left_q3", "right_q1", "right_q2", "right_q3",
];

fn mvc(s: f64) -> f64 {
    14.0 - 4.0 * (s - 0.5) * (s - 0.5)
}

fn optimal(s: f64) -> f64 {
    (2.0 * ACCEL * s.max(0.0))
        .sqrt()
        .min(mvc(s))
        .min((2.0 * DECEL * (SF - s).max(0.0)).sqrt())
}

/// Torques of a made-up model `tau = c sddot + d sdot^2 + g(s)`, saturated.
fn torques(s: f64, sdot: f64, sddot: f64) -> [f64; MAX_JOINTS] {
    const C: [f64; 6] = [0.32, 0.22, 0.09, -0.32, -0.22, -0.09];
    const D: [f64; 6] = [0.08, -0.05, 0.02, -0.08, 0.05, -0.02];
    const G: [f64; 6] = [12.0, 6.0, 1.5, -12.0, -6.0, -1.5];
    let mut tau = [0.0; MAX_JOINTS];
    for j in 0..6 {
        let raw = C[j] * sddot + D[j] * sdot * sdot + G[j] * (1.0 + 0.3 * (3.0 * s).sin());
        tau[j] = raw.clamp(-LIMITS[j], LIMITS[j]);
    }
    tau
}

/// The dual arm holding the payload whose centre is at `s` along a line.
fn pose(trial: u32, time: f64, s: f64) -> Pose {
    let centre = [-0.15 + 0.3 * s, 0.75 + 0.1 * s];
    let half = 0.2; // payload half length, m
    let link3 = 0.2;
    let (l1, l2) = (0.5, 0.5);
    let mut segments = [[[0.0; 2]; 2]; MAX_POSE_SEGMENTS];
    let mut n = 0;
    let mut grasps = [[0.0; 2]; 2];
    for (side, sign) in [(0usize, -1.0), (1, 1.0)] {
        let base = [0.7 * sign, 0.0];
        let grasp = [centre[0] + sign * half, centre[1]];
        let wrist = [grasp[0] + sign * link3, grasp[1]];
        let (dx, dy) = (wrist[0] - base[0], wrist[1] - base[1]);
        let d = dx.hypot(dy).min(l1 + l2 - 1e-6);
        let alpha = ((l1 * l1 + d * d - l2 * l2) / (2.0 * l1 * d))
            .clamp(-1.0, 1.0)
            .acos();
        // Elbows outward: rotate away from the centre.
        let theta = dy.atan2(dx) - sign * alpha;
        let elbow = [base[0] + l1 * theta.cos(), base[1] + l1 * theta.sin()];
        for seg in [[base, elbow], [elbow, wrist], [wrist, grasp]] {
            segments[n] = seg;
            n += 1;
        }
        grasps[side] = grasp;
    }
    Pose {
        trial,
        time,
        segments,
        n_segments: u8::try_from(n).unwrap_or(0),
        payload: grasps,
    }
}

struct TrialResult {
    duration: f64,
    s_end: f64,
    contact: Option<f64>,
    switches: Vec<[f64; 2]>,
}

/// One bang-bang trial at 1 kHz: accelerate to `s1`, cruise, decelerate from `s2`.
fn run_trial(telemetry: &mut Telemetry, trial: u32, s1: f64, s2_error: f64) -> TrialResult {
    let (mut s, mut sdot, mut t) = (0.0_f64, 0.0_f64, 0.0_f64);
    let mut phase = 0; // 0 accel, 1 cruise, 2 decel
    let mut contact = None;
    let mut switches = Vec::new();
    loop {
        if phase == 0 && s >= s1 {
            phase = 1;
            switches.push([s, sdot]);
        }
        if phase == 1 && s >= SF - sdot * sdot / (2.0 * DECEL) + s2_error {
            phase = 2;
            switches.push([s, sdot]);
        }
        let ripple = 1.0 + 0.04 * (40.0 * t).sin();
        let mut sddot = match phase {
            0 => ACCEL * ripple,
            1 => 0.0,
            _ => -DECEL * ripple,
        };
        // The plant cannot go above the MVC: it is held there (a contact).
        if sdot >= mvc(s) && sddot >= 0.0 {
            contact.get_or_insert(s);
            sdot = mvc(s);
            sddot = 0.0;
        }
        let tau = torques(s, sdot, sddot);
        let deviation = 2e-4 * (25.0 * t).sin().abs()
            + if tau[..6].iter().zip(LIMITS).any(|(x, l)| x.abs() >= l) {
                5e-4
            } else {
                0.0
            };
        telemetry.push(Tick {
            trial,
            time: t,
            s,
            sdot,
            tau,
            n_tau: 6,
            path_deviation: deviation,
        });
        telemetry.push(pose(trial, t, s));
        if phase == 2 && sdot <= 0.0 {
            break;
        }
        sdot = (sdot + sddot * DT).max(0.0);
        s += sdot * DT;
        t += DT;
        if t > 2.0 {
            break;
        }
    }
    TrialResult {
        duration: t,
        s_end: s,
        contact,
        switches,
    }
}

fn demo(sink: &Sink) -> anyhow::Result<()> {
    let options = TelemetryOptions {
        application_id: "telemetry_demo".to_owned(),
        recording_name: Some("fake learning run".to_owned()),
        fallback_rrd: PathBuf::from("/tmp/telemetry_demo.rrd"),
        ..TelemetryOptions::default()
    };
    let mut telemetry = Telemetry::start(sink, &options)?;
    telemetry.push(Event::TorqueLimits {
        names: NAMES.iter().map(|n| (*n).to_owned()).collect(),
        min: LIMITS.iter().map(|l| -l).collect(),
        max: LIMITS.to_vec(),
    });
    let grid: Vec<f64> = (0..=200).map(|i| f64::from(i) / 200.0).collect();
    telemetry.push(Event::Mvc(grid.iter().map(|&s| [s, mvc(s)]).collect()));
    telemetry.push(Event::Optimal(
        grid.iter().map(|&s| [s, optimal(s)]).collect(),
    ));

    println!("trial   s1      s2      sdot@s1  final error  contact  time [s]");
    for (k, (s1, s2_error)) in [(0.2, 0.06), (0.35, -0.03), (0.5, 0.008)]
        .into_iter()
        .enumerate()
    {
        let trial = u32::try_from(k + 1)?;
        let start = pose(trial, 0.0, 0.0);
        let n = usize::from(start.n_segments);
        telemetry.push(Event::Robot {
            segments: start.segments[..n].to_vec(),
            payload: start.payload,
            points3: Vec::new(),
            tool_axes: [[0.0; 3]; 3],
        });
        let result = run_trial(&mut telemetry, trial, s1, s2_error);
        let final_error = result.s_end - SF;
        let s2 = result.switches.get(1).map_or(f64::NAN, |p| p[0]);
        let sdot1 = result.switches.first().map_or(f64::NAN, |p| p[1]);
        println!(
            "{trial:>5}  {s1:6.3}  {s2:6.3}  {sdot1:7.3}  {final_error:+11.4}  {:>7}  {:8.4}",
            result
                .contact
                .map_or_else(|| "-".to_owned(), |s| format!("{s:.3}")),
            result.duration
        );
        telemetry.push(Event::Switches {
            trial,
            points: result.switches,
        });
        telemetry.push(Event::TrialEnd {
            trial,
            time_s: result.duration,
            final_error,
            contact_s: result.contact,
        });
        // Between trials the real controller resets the plant; give the logger a moment
        // so that the live view shows trials one by one.
        std::thread::sleep(Duration::from_millis(50));
    }
    let path = telemetry.rrd_path().map(|p| p.display().to_string());
    let dropped = telemetry.close();
    match path {
        Some(path) => {
            println!("wrote {path} ({dropped} events dropped); open it with: rerun {path}")
        }
        None => println!("streamed to the viewer ({dropped} events dropped)"),
    }
    Ok(())
}

fn median(samples: &mut [u32]) -> u32 {
    samples.sort_unstable();
    samples[samples.len() / 2]
}

fn percentile(sorted: &[u32], p: f64) -> u32 {
    let index = ((sorted.len() - 1) as f64 * p).round() as usize;
    sorted[index]
}

fn nanos(d: Duration) -> u32 {
    u32::try_from(d.as_nanos()).unwrap_or(u32::MAX)
}

/// Median cost of `push` on this thread, through a real logging thread into a scratch file.
fn measure_push() -> anyhow::Result<()> {
    const N: usize = 100_000;
    let scratch = std::env::temp_dir().join("telemetry_demo_push_bench.rrd");
    let options = TelemetryOptions {
        application_id: "telemetry_push_bench".to_owned(),
        ..TelemetryOptions::default()
    };
    let mut tick = Tick {
        trial: 1,
        time: 0.0,
        s: 0.0,
        sdot: 0.0,
        tau: [1.0; MAX_JOINTS],
        n_tau: 6,
        path_deviation: 0.0,
    };
    let mut samples = vec![0_u32; N];

    // What `Instant::now()` twice costs by itself.
    for sample in &mut samples {
        let start = Instant::now();
        let end = Instant::now();
        *sample = nanos(end - start);
    }
    let overhead = median(&mut samples);

    for (label, period) in [
        ("paced at 40 kHz", Some(Duration::from_micros(25))),
        ("burst", None),
    ] {
        let mut telemetry = Telemetry::start(&Sink::Save(scratch.clone()), &options)?;
        let mut next = Instant::now();
        for (i, sample) in samples.iter_mut().enumerate() {
            tick.time = i as f64 * DT;
            tick.s = i as f64 / N as f64;
            tick.tau[0] = (i as f64 * 1e-3).sin();
            let start = Instant::now();
            telemetry.push(tick);
            let end = Instant::now();
            *sample = nanos(end - start);
            if let Some(period) = period {
                next += period;
                while Instant::now() < next {
                    std::hint::spin_loop();
                }
            }
        }
        let dropped = telemetry.close();
        samples.sort_unstable();
        let med = samples[N / 2];
        println!(
            "push ({label}): median {med} ns (of which ~{overhead} ns is Instant::now), \
             p99 {} ns, max {} ns, dropped {dropped} of {N}",
            percentile(&samples, 0.99),
            samples[N - 1],
        );
    }
    std::fs::remove_file(&scratch).ok();
    Ok(())
}

fn main() -> anyhow::Result<()> {
    let sink: Sink = match std::env::args().nth(1) {
        Some(arg) => arg.parse()?,
        None => Sink::Save(PathBuf::from("/tmp/telemetry_demo.rrd")),
    };
    demo(&sink)?;
    measure_push()
}
