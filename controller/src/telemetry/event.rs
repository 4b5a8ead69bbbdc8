//! What the control thread pushes ([`Tick`], [`Pose`]: `Copy`, no heap) and the rare events
//! sent between trials ([`Event`]).

use common::messages::MAX_JOINTS;

/// Most links a [`Pose`] carries.
pub const MAX_POSE_SEGMENTS: usize = 8;

/// Most points of a 3D arm's skeleton a [`Pose`] carries: the base, one frame origin per joint
/// (`MAX_DOF = 8`), the tool.
pub const MAX_POSE_POINTS3: usize = 10;

/// One control tick: what the control thread pushes at 1 kHz. `Copy`, no heap.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Tick {
    /// Trial number (1-based by convention; any `u32` works).
    pub trial: u32,
    /// Plant time, s.
    pub time: f64,
    /// Path parameter `s` (dimensionless, path units).
    pub s: f64,
    /// Path velocity `sdot`, 1/s.
    pub sdot: f64,
    /// Actuator torques, N m; the first `n_tau` are used.
    pub tau: [f64; MAX_JOINTS],
    /// How many entries of `tau` are valid (at most [`MAX_JOINTS`]).
    pub n_tau: u8,
    /// Distance of the plant from the path, m (simulation ground truth).
    pub path_deviation: f64,
}

/// The robot drawn in 2D at one instant, with fixed arrays (cheap enough to push per tick;
/// the logger keeps at most one per 20 ms of plant time).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Pose {
    /// Trial number.
    pub trial: u32,
    /// Plant time, s.
    pub time: f64,
    /// Links as `[start, end]` points in the world plane, m; the first `n_segments` are used.
    pub segments: [[[f64; 2]; 2]; MAX_POSE_SEGMENTS],
    /// How many entries of `segments` are valid.
    pub n_segments: u8,
    /// The payload as `[start, end]`, m.
    pub payload: [[f64; 2]; 2],
}

/// A 3D arm (URDF) drawn at one instant: fixed `f32` arrays, as cheap to push as a [`Pose`].
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Pose3d {
    /// Trial number.
    pub trial: u32,
    /// Plant time, s.
    pub time: f64,
    /// The skeleton: the base, each joint frame's origin, the tool frame's origin, m, in the
    /// base frame; the first `n_points` are used.
    pub points: [[f32; 3]; MAX_POSE_POINTS3],
    /// How many entries of `points` are valid.
    pub n_points: u8,
    /// The tool frame's x, y and z axes (unit vectors, base frame).
    pub tool_axes: [[f32; 3]; 3],
}

/// Everything the sink understands. Only [`Event::Tick`] and [`Event::Pose`] belong in the
/// control cycle; the others carry `Vec`s and are sent between trials.
#[derive(Debug, Clone, PartialEq)]
pub enum Event {
    /// One control tick.
    Tick(Tick),
    /// The robot's pose at one instant.
    Pose(Pose),
    /// A 3D arm's pose at one instant.
    Pose3d(Pose3d),
    /// A trial is over: logs its `(s, sdot)` path once and the learning curve. Send it before
    /// the next trial's first tick (a trial change logs the path too, but without the
    /// contact marker).
    TrialEnd {
        /// Trial number.
        trial: u32,
        /// Duration of the trial, s (the quantity the learning minimizes).
        time_s: f64,
        /// Final error `delta = s_end - sf`.
        final_error: f64,
        /// Where the trial touched the MVC, if it did (`s_c`).
        contact_s: Option<f64>,
    },
    /// The switch points `(s, sdot)` of a trial.
    Switches {
        /// Trial number.
        trial: u32,
        /// `(s, sdot)` of each switch.
        points: Vec<[f64; 2]>,
    },
    /// The maximum velocity curve `(s, MVC(s))`; non-finite values split the strip.
    Mvc(Vec<[f64; 2]>),
    /// The reference optimum's profile `(s, sdot(s))`.
    Optimal(Vec<[f64; 2]>),
    /// Joint names and torque limits, N m (same lengths; names become `torque/<name>`).
    TorqueLimits {
        /// One name per actuator.
        names: Vec<String>,
        /// Lower limits, N m.
        min: Vec<f64>,
        /// Upper limits, N m.
        max: Vec<f64>,
    },
    /// The robot at the latest tick's time: links and payload as `[start, end]`, m (planar
    /// robots), or a 3D arm's skeleton and tool frame ([`Pose::points3`], [`Pose::tool_axes`]).
    Robot {
        /// Links.
        segments: Vec<[[f64; 2]; 2]>,
        /// Payload.
        payload: [[f64; 2]; 2],
        /// A 3D arm's skeleton (as [`Pose3d::points`]; empty for planar robots).
        points3: Vec<[f32; 3]>,
        /// A 3D arm's tool frame axes.
        tool_axes: [[f32; 3]; 3],
    },
    /// A 3D arm's specified path as its tool traces it (m, base frame), drawn once.
    ToolPath3d(Vec<[f32; 3]>),
}

impl Event {
    /// Per-tick events are dropped when the channel is full; the others are held back.
    pub(super) fn is_per_tick(&self) -> bool {
        matches!(self, Self::Tick(_) | Self::Pose(_) | Self::Pose3d(_))
    }
}

impl From<Tick> for Event {
    fn from(tick: Tick) -> Self {
        Self::Tick(tick)
    }
}

impl From<Pose3d> for Event {
    fn from(pose: Pose3d) -> Self {
        Self::Pose3d(pose)
    }
}

impl From<Pose> for Event {
    fn from(pose: Pose) -> Self {
        Self::Pose(pose)
    }
}
