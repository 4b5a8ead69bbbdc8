//! The look of the recording: timelines, periods, colours.

use std::time::Duration;

/// The plant-time timeline.
pub(super) const TIME: &str = "time";
/// The trial-number timeline.
pub(super) const TRIAL: &str = "trial";
/// Longest wall time between two batches sent to rerun.
pub(super) const FLUSH_PERIOD: Duration = Duration::from_millis(100);
/// How long the logger sleeps when the channel is empty.
pub(super) const POLL_PERIOD: Duration = Duration::from_millis(2);
/// Plant seconds between two logged poses.
pub(super) const POSE_PERIOD: f64 = 0.02;
/// Width / height the phase plane is scaled to.
pub(super) const PHASE_ASPECT: f64 = 1.6;

pub(super) const MVC_COLOR: [u8; 3] = [235, 80, 70];
pub(super) const OPTIMAL_COLOR: [u8; 3] = [120, 220, 120];
pub(super) const SWITCH_COLOR: [u8; 3] = [255, 210, 60];
pub(super) const CONTACT_COLOR: [u8; 3] = [255, 70, 255];
pub(super) const AXIS_COLOR: [u8; 3] = [150, 150, 150];
pub(super) const LIMIT_COLOR: [u8; 3] = [140, 140, 140];
pub(super) const ARM_COLOR: [u8; 3] = [90, 160, 235];
pub(super) const PAYLOAD_COLOR: [u8; 3] = [255, 190, 40];
/// A 3D arm's specified tool path: near white, to stand out on the 3D view's green and brown.
pub(super) const TOOL_PATH_COLOR: [u8; 3] = [245, 245, 220];
/// Trial paths and joints cycle through these.
pub(super) const PALETTE: [[u8; 3]; 8] = [
    [80, 170, 255],
    [255, 150, 60],
    [180, 120, 255],
    [60, 210, 200],
    [255, 110, 150],
    [200, 200, 90],
    [140, 190, 255],
    [255, 200, 150],
];

/// Ticks per batch sent to rerun (also flushed every [`FLUSH_PERIOD`] wall time).
pub(super) const BATCH_TICKS: usize = 256;
/// Points kept per trial path before decimating by two.
pub(super) const MAX_TRIAL_POINTS: usize = 20_000;
