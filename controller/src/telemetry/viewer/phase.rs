//! The phase plane's geometry, without rerun: the frame the plane is drawn in (its `s` range
//! and `sdot` top, the display scale), the axes with their ticks and labels, where the legend
//! goes, curves split at non-finite points, and a trial's decimated `(s, sdot)` path.
//!
//! Rerun's 2D view has y pointing down and one scale for both axes, while `s` spans about 1
//! and `sdot` about 10: the entity `phase` carries a static transform `scale = (kx, -1, 1)`
//! ([`PhaseFrame::scale`]), so that sdot points up and the plane has a readable aspect; the
//! logged positions stay the true `(s, sdot)`.

use super::style::{MAX_TRIAL_POINTS, PHASE_ASPECT};

/// A "nice" tick step (1, 2 or 5 times a power of ten) giving about `count` ticks on `span`.
pub(super) fn nice_step(span: f64, count: f64) -> f64 {
    if !(span.is_finite() && span > 0.0) {
        return 1.0;
    }
    let raw = span / count;
    let magnitude = 10f64.powf(raw.log10().floor());
    let fraction = raw / magnitude;
    let nice = if fraction < 1.5 {
        1.0
    } else if fraction < 3.5 {
        2.0
    } else if fraction < 7.5 {
        5.0
    } else {
        10.0
    };
    nice * magnitude
}

/// The `(s, sdot)` path of the trial in progress, decimated by `stride`.
#[derive(Debug)]
pub(super) struct TrialPath {
    /// Trial number.
    pub trial: u32,
    /// Points kept.
    pub points: Vec<[f32; 2]>,
    stride: usize,
    seen: usize,
}

impl TrialPath {
    /// An empty path of `trial`.
    pub fn new(trial: u32) -> Self {
        Self {
            trial,
            points: Vec::with_capacity(4096),
            stride: 1,
            seen: 0,
        }
    }

    /// Adds a point; beyond [`MAX_TRIAL_POINTS`] every other point is dropped and the stride
    /// doubles.
    pub fn push(&mut self, point: [f32; 2]) {
        if self.seen.is_multiple_of(self.stride) {
            if self.points.len() >= MAX_TRIAL_POINTS {
                let mut keep = 0;
                for i in (0..self.points.len()).step_by(2) {
                    self.points[keep] = self.points[i];
                    keep += 1;
                }
                self.points.truncate(keep);
                self.stride *= 2;
            }
            if self.seen.is_multiple_of(self.stride) {
                self.points.push(point);
            }
        }
        self.seen += 1;
    }
}

/// How the phase plane is drawn: `s` range and `sdot` maximum.
#[derive(Debug, Clone, Copy, PartialEq)]
pub(super) struct PhaseFrame {
    /// Smallest `s`.
    pub s0: f64,
    /// Largest `s`.
    pub s1: f64,
    /// Largest `sdot`.
    pub sdot_max: f64,
}

impl PhaseFrame {
    /// `(kx, y_top)`: the x scale of the transform and the top of the sdot axis.
    pub fn scale(&self) -> (f64, f64) {
        let s_span = (self.s1 - self.s0).max(1e-9);
        let y_step = nice_step(self.sdot_max, 6.0);
        let y_top = ((self.sdot_max / y_step).ceil() * y_step).max(1e-9);
        // Display width = kx * s_span = PHASE_ASPECT * height.
        (PHASE_ASPECT * y_top / s_span, y_top)
    }

    /// The frame of the finite points of a curve (`None` when they span nothing).
    pub fn of(points: &[[f64; 2]]) -> Option<Self> {
        let mut frame: Option<PhaseFrame> = None;
        for p in points
            .iter()
            .filter(|p| p[0].is_finite() && p[1].is_finite())
        {
            let f = frame.get_or_insert(PhaseFrame {
                s0: p[0],
                s1: p[0],
                sdot_max: 0.0,
            });
            f.s0 = f.s0.min(p[0]);
            f.s1 = f.s1.max(p[0]);
            f.sdot_max = f.sdot_max.max(p[1]);
        }
        frame.filter(|f| f.s1 > f.s0 && f.sdot_max > 0.0)
    }

    /// [`Self::of`] for `f32` points.
    pub fn of_f32(points: &[[f32; 2]]) -> Option<Self> {
        let points: Vec<[f64; 2]> = points
            .iter()
            .map(|p| [f64::from(p[0]), f64::from(p[1])])
            .collect();
        Self::of(&points)
    }
}

/// The axes of a frame: line strips, and labels at positions.
#[derive(Debug, Default)]
pub(super) struct Axes {
    /// The two axes and their ticks.
    pub strips: Vec<Vec<[f32; 2]>>,
    /// Label positions.
    pub positions: Vec<[f32; 2]>,
    /// Label texts.
    pub labels: Vec<String>,
}

/// The axes of `frame`: `s` along the bottom, `sdot` up the left, "nice" ticks.
pub(super) fn axes(frame: &PhaseFrame) -> Axes {
    let s_span = (frame.s1 - frame.s0).max(1e-9);
    let y_step = nice_step(frame.sdot_max, 6.0);
    let (kx, y_top) = frame.scale();
    let height = y_top;
    let x_step = nice_step(s_span, 5.0);
    let tick_y = 0.02 * height; // display units: same in data units along y
    let tick_x = tick_y / kx; // along x, data units
    let mut axes = Axes {
        strips: vec![
            vec![
                [frame.s0 as f32, 0.0],
                [(frame.s0 + 1.04 * s_span) as f32, 0.0],
            ],
            vec![
                [frame.s0 as f32, 0.0],
                [frame.s0 as f32, (1.04 * y_top) as f32],
            ],
        ],
        ..Axes::default()
    };
    let first = (frame.s0 / x_step).ceil() as i64;
    let last = (frame.s1 / x_step + 1e-9).floor() as i64;
    for i in first..=last {
        let x = i as f64 * x_step;
        axes.strips
            .push(vec![[x as f32, 0.0], [x as f32, -tick_y as f32]]);
        axes.positions.push([x as f32, (-3.0 * tick_y) as f32]);
        axes.labels.push(trim_number(x, x_step));
    }
    let y_count = (y_top / y_step).round() as i64;
    for i in 1..=y_count {
        let y = i as f64 * y_step;
        axes.strips.push(vec![
            [frame.s0 as f32, y as f32],
            [(frame.s0 - tick_x) as f32, y as f32],
        ]);
        axes.positions
            .push([(frame.s0 - 4.0 * tick_x) as f32, y as f32]);
        axes.labels.push(trim_number(y, y_step));
    }
    axes.positions
        .push([(frame.s0 + 1.04 * s_span + 2.0 * tick_x) as f32, 0.0]);
    axes.labels.push("s".to_owned());
    axes.positions
        .push([frame.s0 as f32, (1.04 * y_top + 3.0 * tick_y) as f32]);
    axes.labels.push("sdot [1/s]".to_owned());
    axes
}

/// Where the `n` legend labels go: right of the plane, in columns of 14 rows.
pub(super) fn legend_positions(frame: &PhaseFrame, n: usize) -> Vec<[f32; 2]> {
    let (kx, y_top) = frame.scale();
    let height = y_top;
    let s_span = frame.s1 - frame.s0;
    const ROWS: usize = 14;
    (0..n)
        .map(|i| {
            let (column, row) = (i / ROWS, i % ROWS);
            // Label centres: 0.18 of the plane's height right of the axis end, then columns
            // 0.35 height apart (display units, divided by kx into s units).
            let x = frame.s0 + 1.04 * s_span + (0.18 + 0.35 * column as f64) * height / kx;
            let y = y_top * (1.0 - 0.075 * row as f64);
            [x as f32, y as f32]
        })
        .collect()
}

/// A curve as line strips, split where a point is not finite (single points dropped).
pub(super) fn curve_strips(points: &[[f64; 2]]) -> Vec<Vec<[f32; 2]>> {
    let mut strips: Vec<Vec<[f32; 2]>> = vec![Vec::new()];
    for p in points {
        if p[0].is_finite() && p[1].is_finite() {
            if let Some(last) = strips.last_mut() {
                last.push([p[0] as f32, p[1] as f32]);
            }
        } else if strips.last().is_some_and(|s| !s.is_empty()) {
            strips.push(Vec::new());
        }
    }
    strips.retain(|s| s.len() > 1);
    strips
}

/// The finite points, as `f32`.
pub(super) fn finite_points(points: &[[f64; 2]]) -> Vec<[f32; 2]> {
    points
        .iter()
        .filter(|p| p[0].is_finite() && p[1].is_finite())
        .map(|p| [p[0] as f32, p[1] as f32])
        .collect()
}

/// `value` printed with as many decimals as `step` needs.
fn trim_number(value: f64, step: f64) -> String {
    let decimals = if step >= 1.0 {
        0
    } else {
        (-step.log10()).ceil().max(0.0) as usize
    };
    format!("{value:.decimals$}")
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn nice_steps() {
        assert!((nice_step(1.0, 5.0) - 0.2).abs() < 1e-12);
        assert!((nice_step(14.0, 6.0) - 2.0).abs() < 1e-12);
        assert!((nice_step(140.0, 6.0) - 20.0).abs() < 1e-12);
        assert!((nice_step(0.0, 5.0) - 1.0).abs() < 1e-12);
    }

    #[test]
    fn curves_split_at_non_finite_points() {
        let strips = curve_strips(&[
            [0.0, 1.0],
            [0.5, 2.0],
            [0.6, f64::NAN],
            [0.7, 1.0],
            [0.8, 1.0],
            [0.9, 2.0],
        ]);
        assert_eq!(strips.len(), 2);
        assert_eq!(strips[0].len(), 2);
        assert_eq!(strips[1].len(), 3);
    }
}
