//! The logging thread: drains the channel, batches the ticks into columns
//! (`send_columns`, one chunk per entity per batch), logs each trial's phase path once at its
//! end, the robot at most every [`POSE_PERIOD`] of plant time, the learning curve, and keeps
//! the `time` timeline monotonic when the plant restarts its clock at each trial.

use super::blueprint::blueprint;
use super::phase::{
    Axes, PhaseFrame, TrialPath, axes, curve_strips, finite_points, legend_positions,
};
use super::style::{
    ARM_COLOR, AXIS_COLOR, BATCH_TICKS, CONTACT_COLOR, FLUSH_PERIOD, LIMIT_COLOR, MVC_COLOR,
    OPTIMAL_COLOR, PALETTE, PAYLOAD_COLOR, POLL_PERIOD, POSE_PERIOD, SWITCH_COLOR, TIME,
    TOOL_PATH_COLOR, TRIAL,
};
use crate::telemetry::event::{Event, Pose, Pose3d, Tick};
use common::errln;
use common::messages::MAX_JOINTS;
use rerun::blueprint::BlueprintActivation;
use rerun::components::{MarkerShape, Radius};
use rerun::{
    Arrows3D, EntityPath, EntityPathPart, LineStrips2D, LineStrips3D, Points2D, Points3D,
    RecordingStream, Scalars, SeriesLines, SeriesPoints, TimeCell, TimeColumn, Transform3D,
};
use std::sync::mpsc::{Receiver, TryRecvError};
use std::time::{Duration, Instant};

/// Per-tick columns since the last flush.
struct Batch {
    time_ns: Vec<i64>,
    trial: Vec<i64>,
    n_tau: usize,
    tau: Vec<Vec<f64>>,
    deviation: Vec<f64>,
    last_phase: Option<[f32; 2]>,
}

impl Batch {
    fn new() -> Self {
        Self {
            time_ns: Vec::with_capacity(BATCH_TICKS),
            trial: Vec::with_capacity(BATCH_TICKS),
            n_tau: 0,
            tau: (0..MAX_JOINTS)
                .map(|_| Vec::with_capacity(BATCH_TICKS))
                .collect(),
            deviation: Vec::with_capacity(BATCH_TICKS),
            last_phase: None,
        }
    }

    fn len(&self) -> usize {
        self.time_ns.len()
    }

    fn clear(&mut self) {
        self.time_ns.clear();
        self.trial.clear();
        self.tau.iter_mut().for_each(Vec::clear);
        self.deviation.clear();
        self.last_phase = None;
    }
}

pub(in crate::telemetry) struct Logger {
    rec: RecordingStream,
    batch: Batch,
    last_flush: Instant,
    names: Vec<String>,
    torque_paths: Vec<EntityPath>,
    /// Limits per joint `(min, max)`, if known.
    limits: Vec<Option<(f64, f64)>>,
    styled_joints: usize,
    blueprint_names: Option<Vec<String>>,
    /// The robot is a 3D arm (a 3D pose arrived): the blueprint draws it in a 3D view.
    three_d: bool,
    /// `three_d` when the blueprint was last sent.
    blueprint_three_d: bool,
    path: Option<TrialPath>,
    phase_frame: Option<(PhaseFrame, bool)>,
    /// Shift added to plant time so the `time` timeline stays monotonic.
    time_offset: f64,
    last_raw_time: Option<f64>,
    last_dt: f64,
    /// Latest logged time (ns) and trial, for events that carry none.
    now_ns: i64,
    now_trial: u32,
    last_pose_ns: Option<i64>,
    pose_trial: u32,
    /// Phase-plane legend: label and colour of each curve.
    legend: Vec<(String, [u8; 3])>,
    errors: u64,
}

impl Logger {
    pub(in crate::telemetry) fn new(rec: RecordingStream) -> Self {
        rec.log_static("robot", &Transform3D::from_scale([1.0_f32, -1.0, 1.0]))
            .ok();
        rec.log_static(
            "plant/path_deviation",
            &SeriesLines::new()
                .with_names(["path deviation [m]"])
                .with_colors([[230, 230, 230]])
                .with_widths([1.5_f32]),
        )
        .ok();
        for (entity, name, color) in [
            ("learning/trial_time", "trial time [s]", PALETTE[0]),
            ("learning/final_error", "final error s_end - sf", PALETTE[1]),
        ] {
            // Lines and markers: there are only a few trials.
            rec.log_static(
                entity,
                &SeriesLines::new()
                    .with_names([name])
                    .with_colors([color])
                    .with_widths([2.0_f32]),
            )
            .ok();
            rec.log_static(
                entity,
                &SeriesPoints::new()
                    .with_names([name])
                    .with_colors([color])
                    .with_markers([MarkerShape::Circle])
                    .with_marker_sizes([4.0_f32]),
            )
            .ok();
        }
        Self {
            rec,
            batch: Batch::new(),
            last_flush: Instant::now(),
            names: Vec::new(),
            torque_paths: Vec::new(),
            limits: Vec::new(),
            styled_joints: 0,
            blueprint_names: None,
            three_d: false,
            blueprint_three_d: false,
            path: None,
            phase_frame: None,
            time_offset: 0.0,
            last_raw_time: None,
            last_dt: 1e-3,
            now_ns: 0,
            now_trial: 0,
            last_pose_ns: None,
            pose_trial: 0,
            legend: Vec::new(),
            errors: 0,
        }
    }

    pub(in crate::telemetry) fn run(mut self, rx: Receiver<Event>) {
        loop {
            match rx.try_recv() {
                Ok(event) => {
                    self.handle(event);
                    if self.batch.len() >= BATCH_TICKS || self.last_flush.elapsed() >= FLUSH_PERIOD
                    {
                        self.flush_batch();
                    }
                }
                Err(TryRecvError::Empty) => {
                    if self.last_flush.elapsed() >= FLUSH_PERIOD {
                        self.flush_batch();
                    }
                    // Poll rather than block in `recv`: a parked receiver makes every
                    // push pay a futex wake-up (about 5 us instead of 50 ns).
                    std::thread::sleep(POLL_PERIOD);
                }
                Err(TryRecvError::Disconnected) => break,
            }
        }
        self.finish();
    }

    /// Flushes everything and closes the stream (the last handle: writes the footer).
    pub(in crate::telemetry) fn finish(mut self) {
        self.flush_batch();
        self.log_trial_path(None);
        self.ensure_blueprint();
        if let Err(err) = self.rec.flush_with_timeout(Duration::from_secs(10)) {
            errln!("telemetry: flushing the recording failed: {err}");
        }
        if self.errors > 0 {
            errln!("telemetry: {} rerun calls failed", self.errors);
        }
    }

    fn check<E: std::fmt::Display>(&mut self, result: Result<(), E>) {
        if let Err(err) = result {
            if self.errors == 0 {
                errln!("telemetry: rerun call failed: {err}");
            }
            self.errors += 1;
        }
    }

    fn set_now(&self) {
        self.rec
            .set_time(TIME, TimeCell::from_duration_nanos(self.now_ns));
        self.rec.set_time_sequence(TRIAL, i64::from(self.now_trial));
    }

    /// Plant time to timeline nanoseconds, keeping the timeline monotonic.
    fn map_time(&mut self, raw: f64) -> i64 {
        if let Some(last) = self.last_raw_time {
            if raw < last {
                self.time_offset += last - raw + self.last_dt;
            } else if raw > last {
                self.last_dt = raw - last;
            }
        }
        self.last_raw_time = Some(raw);
        secs_to_nanos(raw + self.time_offset)
    }

    pub(in crate::telemetry) fn handle(&mut self, event: Event) {
        match event {
            Event::Tick(tick) => self.on_tick(&tick),
            Event::Pose(pose) => self.on_pose(&pose),
            Event::Pose3d(pose) => self.on_pose3d(&pose),
            Event::TrialEnd {
                trial,
                time_s,
                final_error,
                contact_s,
            } => {
                self.flush_batch();
                self.on_trial_end(trial, time_s, final_error, contact_s);
            }
            Event::Switches { trial, points } => self.on_switches(trial, &points),
            Event::Mvc(points) => {
                // Under the trials: they run along it where they touch it.
                self.log_curve("phase/mvc", &points, (MVC_COLOR, 2.0, 5.0), "MVC");
                if let Some(frame) = PhaseFrame::of(&points) {
                    self.set_phase_frame(frame, true);
                }
            }
            Event::Optimal(points) => {
                // Over the trials, thin: the reference they are compared against.
                self.log_curve(
                    "phase/optimal",
                    &points,
                    (OPTIMAL_COLOR, 1.0, 15.0),
                    "optimal",
                );
                if let Some(frame) = PhaseFrame::of(&points) {
                    self.set_phase_frame(frame, false);
                }
            }
            Event::TorqueLimits { names, min, max } => self.on_torque_limits(&names, &min, &max),
            Event::ToolPath3d(points) => self.on_tool_path3d(points),
            Event::Robot {
                segments,
                payload,
                points3,
                tool_axes,
            } => {
                self.flush_batch();
                self.set_now();
                if points3.is_empty() {
                    self.log_robot(&segments, payload);
                } else {
                    self.log_robot3d(&points3, tool_axes);
                }
            }
        }
    }

    /// Logs the switch points trial `trial` went through on the phase plane.
    fn on_switches(&mut self, trial: u32, points: &[[f64; 2]]) {
        self.flush_batch();
        self.set_now();
        self.rec.set_time_sequence(TRIAL, i64::from(trial));
        let positions = finite_points(points);
        let result = self.rec.log(
            "phase/switches",
            &Points2D::new(positions)
                .with_colors([SWITCH_COLOR])
                .with_radii([Radius::new_ui_points(5.0)])
                .with_draw_order(30.0_f32),
        );
        self.check(result);
    }

    /// Names the joints and keeps their finite torque limits `(min, max)`, drawn as series.
    fn on_torque_limits(&mut self, names: &[String], min: &[f64], max: &[f64]) {
        self.flush_batch();
        self.set_joints(names);
        self.limits = (0..names.len())
            .map(|j| match (min.get(j), max.get(j)) {
                (Some(&lo), Some(&hi)) if lo.is_finite() && hi.is_finite() => Some((lo, hi)),
                _ => None,
            })
            .collect();
        self.style_limits();
        self.ensure_blueprint();
    }

    /// Logs the 3D tool path (the blueprint then draws the robot in a 3D view).
    fn on_tool_path3d(&mut self, points: Vec<[f32; 3]>) {
        self.flush_batch();
        if !self.three_d {
            self.three_d = true;
            self.ensure_blueprint();
        }
        let result = self.rec.log_static(
            "robot3d/path",
            &LineStrips3D::new([points])
                .with_colors([TOOL_PATH_COLOR])
                .with_radii([0.008_f32]),
        );
        self.check(result);
    }

    fn on_tick(&mut self, tick: &Tick) {
        let n_tau = usize::from(tick.n_tau).min(MAX_JOINTS);
        if self.batch.len() > 0 && n_tau != self.batch.n_tau {
            self.flush_batch();
        }
        if self.path.as_ref().is_some_and(|p| p.trial != tick.trial) {
            self.flush_batch();
            self.log_trial_path(None);
        }
        let time_ns = self.map_time(tick.time);
        self.now_ns = time_ns;
        self.now_trial = tick.trial;
        let batch = &mut self.batch;
        batch.n_tau = n_tau;
        batch.time_ns.push(time_ns);
        batch.trial.push(i64::from(tick.trial));
        for (column, &tau) in batch.tau.iter_mut().zip(&tick.tau[..n_tau]) {
            column.push(tau);
        }
        batch.deviation.push(tick.path_deviation);
        if tick.s.is_finite() && tick.sdot.is_finite() {
            let point = [tick.s as f32, tick.sdot as f32];
            batch.last_phase = Some(point);
            self.path
                .get_or_insert_with(|| TrialPath::new(tick.trial))
                .push(point);
        }
    }

    fn on_pose(&mut self, pose: &Pose) {
        if !self.pose_due(pose.trial, pose.time) {
            return;
        }
        let n = usize::from(pose.n_segments).min(pose.segments.len());
        self.log_robot(&pose.segments[..n], pose.payload);
    }

    fn on_pose3d(&mut self, pose: &Pose3d) {
        if !self.pose_due(pose.trial, pose.time) {
            return;
        }
        let n = usize::from(pose.n_points).min(pose.points.len());
        self.log_robot3d(&pose.points[..n], pose.tool_axes);
    }

    /// Whether a pose at `time` of `trial` is due (at most one per [`POSE_PERIOD`] of plant
    /// time); if so, sets the timelines to it.
    fn pose_due(&mut self, trial: u32, time: f64) -> bool {
        let time_ns = secs_to_nanos(time + self.time_offset);
        let due = match self.last_pose_ns {
            None => true,
            Some(last) => {
                trial != self.pose_trial
                    || time_ns < last
                    || time_ns - last >= secs_to_nanos(POSE_PERIOD)
            }
        };
        if !due {
            return false;
        }
        self.last_pose_ns = Some(time_ns);
        self.pose_trial = trial;
        self.rec
            .set_time(TIME, TimeCell::from_duration_nanos(time_ns));
        self.rec.set_time_sequence(TRIAL, i64::from(trial));
        true
    }

    /// A 3D arm: the skeleton through its joint frames' origins, the joints, the tool frame.
    fn log_robot3d(&mut self, points: &[[f32; 3]], tool_axes: [[f32; 3]; 3]) {
        if !self.three_d {
            self.three_d = true;
            self.ensure_blueprint();
        }
        let pts = points.to_vec();
        let result = self.rec.log(
            "robot3d/links",
            &LineStrips3D::new([pts.clone()])
                .with_colors([ARM_COLOR])
                .with_radii([0.02_f32]),
        );
        self.check(result);
        let result = self.rec.log(
            "robot3d/joints",
            &Points3D::new(pts.clone())
                .with_colors([[230, 230, 230]])
                .with_radii([0.03_f32]),
        );
        self.check(result);
        if let Some(tool) = pts.last() {
            let vectors: Vec<[f32; 3]> = tool_axes
                .iter()
                .map(|a| [0.1 * a[0], 0.1 * a[1], 0.1 * a[2]])
                .collect();
            let result = self.rec.log(
                "robot3d/tool",
                &Arrows3D::from_vectors(vectors)
                    .with_origins([*tool; 3])
                    .with_colors([[230, 60, 60], [60, 200, 60], [70, 110, 240]]),
            );
            self.check(result);
        }
    }

    fn log_robot(&mut self, segments: &[[[f64; 2]; 2]], payload: [[f64; 2]; 2]) {
        let strips: Vec<[[f32; 2]; 2]> = segments.iter().map(|seg| to_f32_seg(*seg)).collect();
        let joints: Vec<[f32; 2]> = strips.iter().flat_map(|seg| [seg[0], seg[1]]).collect();
        let arms = LineStrips2D::new(strips)
            .with_colors([ARM_COLOR])
            .with_radii([0.015_f32]);
        let result = self.rec.log("robot/arms", &arms);
        self.check(result);
        let result = self.rec.log(
            "robot/joints",
            &Points2D::new(joints)
                .with_colors([[230, 230, 230]])
                .with_radii([0.022_f32])
                .with_draw_order(20.0_f32),
        );
        self.check(result);
        let result = self.rec.log(
            "robot/payload",
            &LineStrips2D::new([to_f32_seg(payload)])
                .with_colors([PAYLOAD_COLOR])
                .with_radii([0.025_f32])
                .with_draw_order(25.0_f32),
        );
        self.check(result);
    }

    fn on_trial_end(&mut self, trial: u32, time_s: f64, final_error: f64, contact_s: Option<f64>) {
        let contact = contact_s.and_then(|s_c| {
            let path = self.path.as_ref().filter(|p| p.trial == trial)?;
            let sc = s_c as f32;
            path.points
                .iter()
                .min_by(|a, b| (a[0] - sc).abs().total_cmp(&(b[0] - sc).abs()))
                .copied()
        });
        self.log_trial_path(Some(trial));
        self.now_trial = trial;
        self.set_now();
        let result = self
            .rec
            .log("learning/trial_time", &Scalars::single(time_s));
        self.check(result);
        let result = self
            .rec
            .log("learning/final_error", &Scalars::single(final_error));
        self.check(result);
        if let Some(point) = contact {
            let result = self.rec.log(
                "phase/contacts",
                &Points2D::new([point])
                    .with_colors([CONTACT_COLOR])
                    .with_radii([Radius::new_ui_points(6.0)])
                    .with_labels([format!("contact, trial {trial}")])
                    .with_draw_order(40.0_f32),
            );
            self.check(result);
        }
    }

    /// Logs the buffered path of the trial in progress once, as `phase/trial/<k>`.
    /// `Some(k)` logs it only if it belongs to trial `k`; `None` logs whatever is there.
    fn log_trial_path(&mut self, trial: Option<u32>) {
        let Some(path) = self.path.take() else { return };
        if trial.is_some_and(|k| k != path.trial) {
            self.path = Some(path);
            return;
        }
        if path.points.is_empty() {
            return;
        }
        if self.phase_frame.is_none()
            && let Some(frame) = PhaseFrame::of_f32(&path.points)
        {
            self.set_phase_frame(frame, false);
        }
        let k = path.trial;
        let color = PALETTE[k as usize % PALETTE.len()];
        let entity = EntityPath::new(vec![
            EntityPathPart::from("phase"),
            EntityPathPart::from("trial"),
            EntityPathPart::from(k.to_string()),
        ]);
        self.set_now();
        self.rec.set_time_sequence(TRIAL, i64::from(k));
        let result = self.rec.log(
            entity,
            &LineStrips2D::new([path.points])
                .with_colors([color])
                .with_radii([Radius::new_ui_points(1.25)])
                .with_draw_order(10.0_f32),
        );
        self.check(result);
        self.add_legend(format!("trial {k}"), color);
    }

    fn add_legend(&mut self, label: String, color: [u8; 3]) {
        match self.legend.iter_mut().find(|(l, _)| *l == label) {
            Some(entry) => entry.1 = color,
            None => self.legend.push((label, color)),
        }
        self.log_legend();
    }

    /// The legend as coloured labels right of the phase plane (rerun's 2D view has
    /// none; labels placed by rerun on the strips themselves pile up in the middle).
    /// Temporal, so that scrubbing back hides the trials not yet run.
    fn log_legend(&mut self) {
        let Some((frame, _)) = self.phase_frame else {
            return;
        };
        if self.legend.is_empty() {
            return;
        }
        let positions = legend_positions(&frame, self.legend.len());
        let labels = self.legend.iter().map(|(l, _)| l.clone());
        let colors = self.legend.iter().map(|(_, c)| *c);
        self.set_now();
        let result = self.rec.log(
            "phase/legend",
            &Points2D::new(positions)
                .with_labels(labels)
                .with_show_labels(true)
                .with_colors(colors)
                .with_radii([Radius::new_ui_points(0.1)]),
        );
        self.check(result);
    }

    /// A static curve of the phase plane.
    fn log_curve(
        &mut self,
        entity: &str,
        points: &[[f64; 2]],
        (color, radius, draw_order): ([u8; 3], f32, f32),
        label: &str,
    ) {
        let strips = curve_strips(points);
        let result = self.rec.log_static(
            entity,
            &LineStrips2D::new(strips)
                .with_colors([color])
                .with_radii([Radius::new_ui_points(radius)])
                .with_draw_order(draw_order),
        );
        self.check(result);
        self.add_legend(label.to_owned(), color);
    }

    fn set_joints(&mut self, names: &[String]) {
        if names == self.names.as_slice() {
            return;
        }
        self.names = names.to_vec();
        self.torque_paths = names
            .iter()
            .map(|name| {
                EntityPath::new(vec![
                    EntityPathPart::from("torque"),
                    EntityPathPart::new(name.as_str()),
                ])
            })
            .collect();
        self.styled_joints = 0;
        self.style_joints();
    }

    /// Default names `j0, j1, ...` for joints that no `TorqueLimits` named.
    fn ensure_joints(&mut self, n: usize) {
        if self.names.len() < n {
            let mut names = self.names.clone();
            names.extend((names.len()..n).map(|j| format!("j{j}")));
            self.set_joints(&names);
        }
    }

    fn style_joints(&mut self) {
        for j in self.styled_joints..self.names.len() {
            let result = self.rec.log_static(
                self.torque_paths[j].clone(),
                &SeriesLines::new()
                    .with_names([format!("{} [N m]", self.names[j])])
                    .with_colors([PALETTE[j % PALETTE.len()]])
                    .with_widths([1.5_f32]),
            );
            self.check(result);
        }
        self.styled_joints = self.names.len();
    }

    fn style_limits(&mut self) {
        for j in 0..self.limits.len().min(self.torque_paths.len()) {
            if self.limits[j].is_none() {
                continue;
            }
            for bound in ["max", "min"] {
                let entity = self.torque_paths[j].join(&EntityPath::from(bound));
                let result = self.rec.log_static(
                    entity,
                    &SeriesLines::new()
                        .with_names([bound])
                        .with_colors([LIMIT_COLOR])
                        .with_widths([1.0_f32]),
                );
                self.check(result);
            }
        }
    }

    pub(in crate::telemetry) fn flush_batch(&mut self) {
        self.last_flush = Instant::now();
        let len = self.batch.len();
        if len == 0 {
            return;
        }
        let n_tau = self.batch.n_tau;
        self.ensure_joints(n_tau);
        self.ensure_blueprint();
        let time = TimeColumn::new_duration_nanos(TIME, self.batch.time_ns.iter().copied());
        let trial = TimeColumn::new_sequence(TRIAL, self.batch.trial.iter().copied());
        for j in 0..n_tau {
            let result = send_scalars(
                &self.rec,
                self.torque_paths[j].clone(),
                [time.clone(), trial.clone()],
                self.batch.tau[j].iter().copied(),
            );
            self.check(result);
        }
        let result = send_scalars(
            &self.rec,
            EntityPath::from("plant/path_deviation"),
            [time, trial],
            self.batch.deviation.iter().copied(),
        );
        self.check(result);

        self.send_limits(n_tau);
        self.log_current_phase();
        self.batch.clear();
    }

    /// The torque limits of the batch's first `n_tau` joints as two-point series spanning
    /// the batch.
    fn send_limits(&mut self, n_tau: usize) {
        let len = self.batch.len();
        let ends_time = [self.batch.time_ns[0], self.batch.time_ns[len - 1]];
        let ends_trial = [self.batch.trial[0], self.batch.trial[len - 1]];
        for j in 0..n_tau.min(self.limits.len()) {
            let Some((lo, hi)) = self.limits[j] else {
                continue;
            };
            for (bound, value) in [("max", hi), ("min", lo)] {
                let result = send_scalars(
                    &self.rec,
                    self.torque_paths[j].join(&EntityPath::from(bound)),
                    [
                        TimeColumn::new_duration_nanos(TIME, ends_time),
                        TimeColumn::new_sequence(TRIAL, ends_trial),
                    ],
                    [value, value],
                );
                self.check(result);
            }
        }
    }

    /// Marks the batch's last point on the phase plane, if it has one.
    fn log_current_phase(&mut self) {
        if let Some(point) = self.batch.last_phase {
            self.set_now();
            let result = self.rec.log(
                "phase/current",
                &Points2D::new([point])
                    .with_colors([[255, 255, 255]])
                    .with_radii([Radius::new_ui_points(4.0)])
                    .with_draw_order(50.0_f32),
            );
            self.check(result);
        }
    }

    /// Logs the phase plane's transform and axes. `authoritative` (the MVC) replaces an
    /// earlier frame; the others only set one when there is none.
    fn set_phase_frame(&mut self, frame: PhaseFrame, authoritative: bool) {
        if let Some((current, _)) = self.phase_frame
            && (!authoritative || current == frame)
        {
            if authoritative {
                self.phase_frame = Some((frame, true));
            }
            return;
        }
        self.phase_frame = Some((frame, authoritative));
        let (kx, _) = frame.scale();
        let result = self
            .rec
            .log_static("phase", &Transform3D::from_scale([kx as f32, -1.0, 1.0]));
        self.check(result);
        let Axes {
            strips,
            positions,
            labels,
        } = axes(&frame);
        let result = self.rec.log_static(
            "phase/axes",
            &LineStrips2D::new(strips)
                .with_colors([AXIS_COLOR])
                .with_radii([Radius::new_ui_points(0.75)])
                .with_draw_order(1.0_f32),
        );
        self.check(result);
        let result = self.rec.log_static(
            "phase/axes/labels",
            &Points2D::new(positions)
                .with_labels(labels)
                .with_show_labels(true)
                .with_colors([AXIS_COLOR])
                .with_radii([Radius::new_ui_points(0.1)])
                .with_draw_order(1.0_f32),
        );
        self.check(result);
        self.log_legend();
    }

    /// Sends the blueprint when the joint names are known and whenever they change.
    fn ensure_blueprint(&mut self) {
        if self.names.is_empty()
            || (self.blueprint_names.as_ref() == Some(&self.names)
                && self.blueprint_three_d == self.three_d)
        {
            return;
        }
        self.blueprint_names = Some(self.names.clone());
        self.blueprint_three_d = self.three_d;
        let blueprint = blueprint(&self.names, &self.torque_paths, self.three_d);
        let result = blueprint.send(&self.rec, BlueprintActivation::default());
        self.check(result);
    }
}

/// One `Scalars` row per index entry, as one chunk.
fn send_scalars(
    rec: &RecordingStream,
    entity: EntityPath,
    indexes: [TimeColumn; 2],
    values: impl IntoIterator<Item = f64>,
) -> Result<(), String> {
    let columns = Scalars::new(values)
        .columns_of_unit_batches()
        .map_err(|err| err.to_string())?;
    rec.send_columns(entity, indexes, columns)
        .map_err(|err| err.to_string())
}

fn to_f32_seg(seg: [[f64; 2]; 2]) -> [[f32; 2]; 2] {
    [
        [seg[0][0] as f32, seg[0][1] as f32],
        [seg[1][0] as f32, seg[1][1] as f32],
    ]
}

/// Seconds to integer nanoseconds (rerun's duration unit), saturating.
fn secs_to_nanos(secs: f64) -> i64 {
    let nanos = (secs * 1e9).round();
    if nanos.is_nan() {
        0
    } else {
        // `as` saturates for out-of-range floats.
        nanos as i64
    }
}
