//! The payloads exchanged between the plant and the controller over iceoryx2 shared memory.
//!
//! Every type here is defined once, in this crate, and used by both processes: iceoryx2
//! identifies a payload by its type name, size and alignment, and a type defined twice (or
//! renamed by a refactor) fails to connect with `IncompatibleTypes`. Each payload therefore
//! carries an explicit, versioned `#[type_name("tol::...v1")]`, so the wire identity does not
//! depend on the Rust module path, and a process built from another language (a real robot
//! driver) can name the same type. Bump the suffix when a layout changes.
//!
//! Layout rules (what makes a type safe to place in shared memory):
//! - `#[repr(C)]`, only `u32`/`u64`/`f64` and fixed arrays of them: no `Vec`, `String`, `Box`,
//!   pointers or enums (an invalid discriminant written by a peer would be undefined
//!   behaviour; kinds are plain `u32` codes, checked on read).
//! - Fixed arrays sized by [`MAX_JOINTS`] / [`MAX_ACTUATORS`] plus a count of used entries.
//!   Fields are ordered so that no payload has padding (the field order is the agreed one).
//!
//! A peer is never trusted: every count and every float that can drive an index or a
//! computation is checked by the accessors ([`TorqueCommand::torques`],
//! [`StateSample::positions`], [`TrialRequest::kind`], ...), which return a typed
//! [`MessageError`] naming the field and the offending value instead of panicking or
//! indexing out of bounds. The raw fields stay public so that a test (or a fuzzer) can
//! build a malformed message on purpose.
//!
//! Units: positions in rad, velocities in rad/s, torques in N m, times in seconds of plant
//! time (the plant owns the clock).

use iceoryx2::prelude::ZeroCopySend;
use thiserror::Error;

/// Largest number of joints a [`StateSample`] or [`TrialRequest`] can carry.
pub const MAX_JOINTS: usize = 12;
/// Largest number of actuators a [`TorqueCommand`] or [`StateSample`] can carry.
pub const MAX_ACTUATORS: usize = 12;
/// Largest number of payload pose coordinates in [`Diagnostics`] (a rigid body in 3D).
pub const MAX_POSE: usize = 6;

/// [`StateSample::flags`]: at least one commanded torque was clipped to its limit.
pub const FLAG_SATURATED: u32 = 1 << 0;
/// [`StateSample::flags`]: the watchdog fired (no command for too long); safe stop active.
pub const FLAG_WATCHDOG: u32 = 1 << 1;
/// [`StateSample::flags`]: the plant is in a fault state (e.g. its integration diverged).
pub const FLAG_FAULT: u32 = 1 << 2;
/// [`StateSample::flags`]: the last command was refused (non-finite or malformed).
pub const FLAG_REFUSED: u32 = 1 << 3;
/// [`StateSample::flags`]: no fresh command arrived for this tick (the last one was held).
pub const FLAG_LATE: u32 = 1 << 4;
/// [`StateSample::flags`]: the plant applied its safe stop's brake over this tick instead of
/// a command (commands missing for longer than `loop.hold_ticks`, or a stop in progress).
pub const FLAG_STOPPING: u32 = 1 << 5;
/// All flag bits defined so far; other bits are reserved and must be zero.
pub const FLAG_ALL: u32 =
    FLAG_SATURATED | FLAG_WATCHDOG | FLAG_FAULT | FLAG_REFUSED | FLAG_LATE | FLAG_STOPPING;

/// [`TrialRequest::kind`]: reset to `q0`/`qd0` (the path start at rest: our plant refuses any
/// other) and hold there, clock paused.
pub const REQ_RESET: u32 = 1;
/// [`TrialRequest::kind`]: start ticking trial `trial` from the held state.
pub const REQ_START: u32 = 2;
/// [`TrialRequest::kind`]: stop ticking: a moving robot is braked to rest first (the response
/// waits for it), then held, clock paused.
pub const REQ_STOP: u32 = 3;
/// [`TrialRequest::kind`]: acknowledge, then end the plant process.
pub const REQ_SHUTDOWN: u32 = 4;

/// [`TrialResponse::error_code`]: no error.
pub const ERR_NONE: u32 = 0;
/// [`TrialResponse::error_code`]: a count field exceeds its array
/// ([`MessageError::CountOutOfRange`]).
pub const ERR_COUNT_OUT_OF_RANGE: u32 = 1;
/// [`TrialResponse::error_code`]: a value is NaN or infinite ([`MessageError::NonFinite`]).
pub const ERR_NON_FINITE: u32 = 2;
/// [`TrialResponse::error_code`]: two slices that must have equal lengths differ
/// ([`MessageError::LengthMismatch`]).
pub const ERR_LENGTH_MISMATCH: u32 = 3;
/// [`TrialResponse::error_code`]: unknown request kind ([`MessageError::UnknownKind`]).
pub const ERR_UNKNOWN_KIND: u32 = 4;
/// [`TrialResponse::error_code`]: the request is well formed but the peer refuses it in its
/// current state (e.g. `REQ_START` before any `REQ_RESET`, or a joint count that does not
/// match the robot).
pub const ERR_REFUSED: u32 = 5;
/// [`TrialResponse::error_code`]: a bridge could not carry the request to the plant or its
/// answer back (the link between the hosts is down, or the plant behind the other bridge does
/// not answer). Never sent by a plant itself.
pub const ERR_UNREACHABLE: u32 = 6;
/// [`TrialResponse::error_code`]: the reset's fingerprint is not the plant's: the controller
/// runs another experiment (robot, path, plant noise or mismatch, tick rate) than the plant
/// simulates. The response carries the plant's fingerprint.
pub const ERR_MISMATCH: u32 = 7;
/// [`TrialResponse::error_code`]: the plant is driven by another controller (across the
/// bridges: another controller host holds the link to this plant).
pub const ERR_BUSY: u32 = 8;

/// [`TrialResponse::error_code`]: the plant could not bring the robot to rest after a stop
/// (its simulation faulted while braking, or its brake gave up): the stop failed.
pub const ERR_STOP_FAILED: u32 = 9;

/// The parts of a [`TrialRequest::fingerprint`]: robot, path, plant noise and mismatch, tick
/// rate and integrator (`common::config::Fingerprint`).
pub const FINGERPRINT_PARTS: usize = 4;

/// What an `ERR_*` code means, for messages to the user.
#[must_use]
pub const fn error_text(code: u32) -> &'static str {
    match code {
        ERR_NONE => "no error",
        ERR_COUNT_OUT_OF_RANGE => "a count exceeds its array",
        ERR_NON_FINITE => "a value is not finite",
        ERR_LENGTH_MISMATCH => "a length does not match the robot",
        ERR_UNKNOWN_KIND => "unknown request kind",
        ERR_REFUSED => "refused in the plant's current state",
        ERR_UNREACHABLE => "the plant could not be reached through the bridge",
        ERR_MISMATCH => "the plant simulates another experiment (its fingerprint differs)",
        ERR_BUSY => "the plant is driven by another controller",
        ERR_STOP_FAILED => "the plant could not bring the robot to rest",
        _ => "unknown error code",
    }
}

/// A peer's message failed validation. Carries the offending field and value.
#[derive(Debug, Clone, Copy, PartialEq, Error)]
pub enum MessageError {
    /// A count is larger than the array it counts entries of.
    #[error("{field} = {value} exceeds the maximum of {max}")]
    CountOutOfRange {
        /// Name of the count field, e.g. `"actuator_count"`.
        field: &'static str,
        /// The value found in the message.
        value: u64,
        /// The largest allowed value.
        max: usize,
    },
    /// A value is NaN or infinite.
    #[error("{field}[{index}] = {value} is not finite")]
    NonFinite {
        /// Name of the array (or scalar) field, e.g. `"tau"`.
        field: &'static str,
        /// Index into the array (0 for a scalar).
        index: usize,
        /// The value found.
        value: f64,
    },
    /// Two slices passed to a constructor must have the same length.
    #[error("{field} has {len} entries but {expected} were expected")]
    LengthMismatch {
        /// Name of the slice whose length is wrong, e.g. `"qd0"`.
        field: &'static str,
        /// Its length.
        len: usize,
        /// The length it must have.
        expected: usize,
    },
    /// A `kind` code that is not one of the `REQ_*` constants.
    #[error("kind = {value} is not a known request kind")]
    UnknownKind {
        /// The code found.
        value: u32,
    },
}

impl MessageError {
    /// The `ERR_*` code a [`TrialResponse`] uses to report this error to the peer.
    #[must_use]
    pub const fn code(&self) -> u32 {
        match self {
            Self::CountOutOfRange { .. } => ERR_COUNT_OUT_OF_RANGE,
            Self::NonFinite { .. } => ERR_NON_FINITE,
            Self::LengthMismatch { .. } => ERR_LENGTH_MISMATCH,
            Self::UnknownKind { .. } => ERR_UNKNOWN_KIND,
        }
    }
}

/// The used part of `values`, checked: `count <= N` and every entry finite.
fn checked<'a, const N: usize>(
    count_field: &'static str,
    count: u32,
    field: &'static str,
    values: &'a [f64; N],
) -> Result<&'a [f64], MessageError> {
    let used = usize::try_from(count)
        .ok()
        .and_then(|n| values.get(..n))
        .ok_or(MessageError::CountOutOfRange {
            field: count_field,
            value: u64::from(count),
            max: N,
        })?;
    check_finite(field, used)?;
    Ok(used)
}

fn check_finite(field: &'static str, values: &[f64]) -> Result<(), MessageError> {
    match values.iter().position(|v| !v.is_finite()) {
        None => Ok(()),
        Some(index) => Err(MessageError::NonFinite {
            field,
            index,
            value: values[index],
        }),
    }
}

fn check_scalar(field: &'static str, value: f64) -> Result<(), MessageError> {
    if value.is_finite() {
        Ok(())
    } else {
        Err(MessageError::NonFinite {
            field,
            index: 0,
            value,
        })
    }
}

/// Copies `src` into the front of a zeroed array, after checking its length and values.
fn fill<const N: usize>(
    count_field: &'static str,
    field: &'static str,
    src: &[f64],
) -> Result<([f64; N], u32), MessageError> {
    let mut out = [0.0; N];
    let dst = out
        .get_mut(..src.len())
        .ok_or(MessageError::CountOutOfRange {
            field: count_field,
            value: src.len() as u64,
            max: N,
        })?;
    check_finite(field, src)?;
    dst.copy_from_slice(src);
    // `src.len() <= N <= u32::MAX` here, so the cast is lossless.
    Ok((out, src.len() as u32))
}

fn same_len(field: &'static str, len: usize, expected: usize) -> Result<(), MessageError> {
    if len == expected {
        Ok(())
    } else {
        Err(MessageError::LengthMismatch {
            field,
            len,
            expected,
        })
    }
}

/// Controller -> plant: the torques answering one state sample.
#[repr(C)]
#[derive(Debug, Clone, Copy, Default, PartialEq, ZeroCopySend)]
#[type_name("tol::TorqueCommand.v1")]
pub struct TorqueCommand {
    /// Sequence number of this command (the controller's counter).
    pub seq: u64,
    /// Trial this command belongs to.
    pub trial: u32,
    /// Used entries of `tau`.
    pub actuator_count: u32,
    /// `seq` of the [`StateSample`] this command answers.
    pub state_seq: u64,
    /// Plant time of that sample, s.
    pub plant_time: f64,
    /// Commanded actuator torques, N m (first `actuator_count` entries).
    pub tau: [f64; MAX_ACTUATORS],
}

impl TorqueCommand {
    /// Builds a command; fails if `tau` has more than [`MAX_ACTUATORS`] entries or a
    /// non-finite one (so a bug in the controller is caught before it leaves the process).
    pub fn new(
        seq: u64,
        trial: u32,
        state_seq: u64,
        plant_time: f64,
        tau: &[f64],
    ) -> Result<Self, MessageError> {
        let (tau, actuator_count) = fill("actuator_count", "tau", tau)?;
        Ok(Self {
            seq,
            trial,
            actuator_count,
            state_seq,
            plant_time,
            tau,
        })
    }

    /// The commanded torques, N m: `actuator_count` entries, all finite.
    pub fn torques(&self) -> Result<&[f64], MessageError> {
        checked("actuator_count", self.actuator_count, "tau", &self.tau)
    }

    /// Checks the whole message (counts and torques).
    pub fn validate(&self) -> Result<(), MessageError> {
        self.torques().map(|_| ())
    }
}

/// Plant -> controller: one tick's measured state (what a real robot's encoders give).
#[repr(C)]
#[derive(Debug, Clone, Copy, Default, PartialEq, ZeroCopySend)]
#[type_name("tol::StateSample.v1")]
pub struct StateSample {
    /// Sequence number of this sample (the plant's tick counter).
    pub seq: u64,
    /// Trial being run.
    pub trial: u32,
    /// Used entries of `q` and `qd`.
    pub joint_count: u32,
    /// Used entries of `tau_applied`.
    pub actuator_count: u32,
    /// `FLAG_*` bits.
    pub flags: u32,
    /// Plant time at which `q`, `qd` were sampled, s.
    pub plant_time: f64,
    /// Joint positions, rad.
    pub q: [f64; MAX_JOINTS],
    /// Joint velocities, rad/s.
    pub qd: [f64; MAX_JOINTS],
    /// Torques actually applied over the tick that ended here (after saturation), N m.
    pub tau_applied: [f64; MAX_ACTUATORS],
    /// Ticks, since the plant started, for which no fresh command arrived.
    pub late_commands: u64,
    /// Commands refused since the plant started (non-finite or malformed).
    pub refused_commands: u64,
}

impl StateSample {
    /// Builds a sample with zero flags and counters; fails on length mismatch (`qd` must
    /// have as many entries as `q`), too many entries or non-finite values.
    pub fn new(
        seq: u64,
        trial: u32,
        plant_time: f64,
        q: &[f64],
        qd: &[f64],
        tau_applied: &[f64],
    ) -> Result<Self, MessageError> {
        same_len("qd", qd.len(), q.len())?;
        check_scalar("plant_time", plant_time)?;
        let (q, joint_count) = fill("joint_count", "q", q)?;
        let (qd, _) = fill("joint_count", "qd", qd)?;
        let (tau_applied, actuator_count) = fill("actuator_count", "tau_applied", tau_applied)?;
        Ok(Self {
            seq,
            trial,
            joint_count,
            actuator_count,
            flags: 0,
            plant_time,
            q,
            qd,
            tau_applied,
            late_commands: 0,
            refused_commands: 0,
        })
    }

    /// Joint positions, rad: `joint_count` entries, all finite.
    pub fn positions(&self) -> Result<&[f64], MessageError> {
        checked("joint_count", self.joint_count, "q", &self.q)
    }

    /// Joint velocities, rad/s: `joint_count` entries, all finite.
    pub fn velocities(&self) -> Result<&[f64], MessageError> {
        checked("joint_count", self.joint_count, "qd", &self.qd)
    }

    /// Applied torques, N m: `actuator_count` entries, all finite.
    pub fn applied_torques(&self) -> Result<&[f64], MessageError> {
        checked(
            "actuator_count",
            self.actuator_count,
            "tau_applied",
            &self.tau_applied,
        )
    }

    /// Whether all bits of `flag` (one or more `FLAG_*`) are set.
    #[must_use]
    pub const fn has(&self, flag: u32) -> bool {
        self.flags & flag == flag
    }

    /// Checks the whole message: counts, finiteness of time, positions, velocities and torques.
    pub fn validate(&self) -> Result<(), MessageError> {
        check_scalar("plant_time", self.plant_time)?;
        self.positions()?;
        self.velocities()?;
        self.applied_torques()?;
        Ok(())
    }
}

/// Plant -> anyone: simulation ground truth, not available from a real robot.
#[repr(C)]
#[derive(Debug, Clone, Copy, Default, PartialEq, ZeroCopySend)]
#[type_name("tol::Diagnostics.v1")]
pub struct Diagnostics {
    /// `seq` of the [`StateSample`] published on the same tick.
    pub seq: u64,
    /// Trial being run.
    pub trial: u32,
    /// Used entries of `pose` and `pose_rate`.
    pub count: u32,
    /// Plant time, s.
    pub plant_time: f64,
    /// Payload (or end-effector) pose `X`, m and rad (the path's task coordinates).
    pub pose: [f64; MAX_POSE],
    /// Its time derivative, m/s and rad/s.
    pub pose_rate: [f64; MAX_POSE],
    /// Path parameter of the closest path point, `s`.
    pub path_s: f64,
    /// Distance from the path, m.
    pub path_deviation: f64,
    /// Total mechanical energy, J.
    pub energy: f64,
}

impl Diagnostics {
    /// Builds a record with `path_s`, `path_deviation`, `energy` zero; fails on length
    /// mismatch, too many entries or non-finite values.
    pub fn new(
        seq: u64,
        trial: u32,
        plant_time: f64,
        pose: &[f64],
        pose_rate: &[f64],
    ) -> Result<Self, MessageError> {
        same_len("pose_rate", pose_rate.len(), pose.len())?;
        let (pose, count) = fill("count", "pose", pose)?;
        let (pose_rate, _) = fill("count", "pose_rate", pose_rate)?;
        Ok(Self {
            seq,
            trial,
            count,
            plant_time,
            pose,
            pose_rate,
            path_s: 0.0,
            path_deviation: 0.0,
            energy: 0.0,
        })
    }

    /// Pose, `count` entries, all finite.
    pub fn pose(&self) -> Result<&[f64], MessageError> {
        checked("count", self.count, "pose", &self.pose)
    }

    /// Pose rate, `count` entries, all finite.
    pub fn pose_rate(&self) -> Result<&[f64], MessageError> {
        checked("count", self.count, "pose_rate", &self.pose_rate)
    }
}

/// The trial-control request kinds, the typed view of the `REQ_*` codes.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash)]
pub enum TrialKind {
    /// [`REQ_RESET`]: reset to `q0`/`qd0` and hold, clock paused.
    Reset,
    /// [`REQ_START`]: start ticking trial `trial`.
    Start,
    /// [`REQ_STOP`]: stop ticking.
    Stop,
    /// [`REQ_SHUTDOWN`]: acknowledge, then end the plant process.
    Shutdown,
}

impl TrialKind {
    /// The wire code (`REQ_*`).
    #[must_use]
    pub const fn code(self) -> u32 {
        match self {
            Self::Reset => REQ_RESET,
            Self::Start => REQ_START,
            Self::Stop => REQ_STOP,
            Self::Shutdown => REQ_SHUTDOWN,
        }
    }

    /// Parses a wire code.
    pub const fn from_code(code: u32) -> Result<Self, MessageError> {
        match code {
            REQ_RESET => Ok(Self::Reset),
            REQ_START => Ok(Self::Start),
            REQ_STOP => Ok(Self::Stop),
            REQ_SHUTDOWN => Ok(Self::Shutdown),
            value => Err(MessageError::UnknownKind { value }),
        }
    }
}

/// Controller -> plant: a trial-control request (request-response service).
#[repr(C)]
#[derive(Debug, Clone, Copy, Default, PartialEq, ZeroCopySend)]
#[type_name("tol::TrialRequest.v2")]
pub struct TrialRequest {
    /// Request id chosen by the client; echoed in the response.
    pub id: u64,
    /// `REQ_*` code.
    pub kind: u32,
    /// Trial the request is about.
    pub trial: u32,
    /// Initial joint positions for `REQ_RESET`, rad.
    pub q0: [f64; MAX_JOINTS],
    /// Initial joint velocities for `REQ_RESET`, rad/s.
    pub qd0: [f64; MAX_JOINTS],
    /// Used entries of `q0` and `qd0` (0 for kinds other than reset).
    pub joint_count: u32,
    /// Used entries of `fingerprint`: [`FINGERPRINT_PARTS`] on a reset from this project's
    /// controller, 0 where the sender has none (then no check is made).
    pub fingerprint_count: u32,
    /// `REQ_RESET`: the fingerprint of what the controller expects the plant to simulate;
    /// a plant that knows its own refuses a reset whose fingerprint differs
    /// ([`ERR_MISMATCH`]).
    pub fingerprint: [u64; FINGERPRINT_PARTS],
}

impl TrialRequest {
    /// Builds a request; `q0` and `qd0` must have the same length (empty for kinds other
    /// than [`TrialKind::Reset`]), at most [`MAX_JOINTS`], all finite.
    pub fn new(
        id: u64,
        kind: TrialKind,
        trial: u32,
        q0: &[f64],
        qd0: &[f64],
    ) -> Result<Self, MessageError> {
        same_len("qd0", qd0.len(), q0.len())?;
        let (q0, joint_count) = fill("joint_count", "q0", q0)?;
        let (qd0, _) = fill("joint_count", "qd0", qd0)?;
        Ok(Self {
            id,
            kind: kind.code(),
            trial,
            q0,
            qd0,
            joint_count,
            fingerprint_count: 0,
            fingerprint: [0; FINGERPRINT_PARTS],
        })
    }

    /// With the controller's fingerprint of the experiment (for a reset).
    #[must_use]
    pub const fn with_fingerprint(mut self, fingerprint: [u64; FINGERPRINT_PARTS]) -> Self {
        self.fingerprint = fingerprint;
        self.fingerprint_count = FINGERPRINT_PARTS as u32;
        self
    }

    /// The fingerprint, if the request carries one (`Err`: a count that is neither 0 nor
    /// [`FINGERPRINT_PARTS`]).
    pub fn fingerprint(&self) -> Result<Option<&[u64; FINGERPRINT_PARTS]>, MessageError> {
        match self.fingerprint_count as usize {
            0 => Ok(None),
            FINGERPRINT_PARTS => Ok(Some(&self.fingerprint)),
            _ => Err(MessageError::CountOutOfRange {
                field: "fingerprint_count",
                value: u64::from(self.fingerprint_count),
                max: FINGERPRINT_PARTS,
            }),
        }
    }

    /// The request kind; fails on an unknown code.
    pub const fn kind(&self) -> Result<TrialKind, MessageError> {
        TrialKind::from_code(self.kind)
    }

    /// `(q0, qd0)`: `joint_count` entries each, all finite.
    pub fn initial_state(&self) -> Result<(&[f64], &[f64]), MessageError> {
        Ok((
            checked("joint_count", self.joint_count, "q0", &self.q0)?,
            checked("joint_count", self.joint_count, "qd0", &self.qd0)?,
        ))
    }

    /// Checks the whole request (kind, counts, finiteness).
    pub fn validate(&self) -> Result<(), MessageError> {
        self.kind()?;
        self.initial_state().map(|_| ())
    }
}

/// Plant -> controller: the acknowledgement of one [`TrialRequest`].
#[repr(C)]
#[derive(Debug, Clone, Copy, Default, PartialEq, ZeroCopySend)]
#[type_name("tol::TrialResponse.v2")]
pub struct TrialResponse {
    /// `id` of the request answered.
    pub id: u64,
    /// `kind` of the request answered (echoed even when unknown).
    pub kind: u32,
    /// 1 when the request was carried out, 0 when refused.
    pub accepted: u32,
    /// `trial` of the request answered.
    pub trial: u32,
    /// `ERR_*` code; [`ERR_NONE`] when accepted.
    pub error_code: u32,
    /// Plant time when the request was handled, s.
    pub plant_time: f64,
    /// Used entries of `fingerprint`: [`FINGERPRINT_PARTS`] from a plant that knows what it
    /// simulates, else 0.
    pub fingerprint_count: u32,
    /// Reserved, zero (keeps the layout free of padding).
    pub reserved: u32,
    /// The plant's own fingerprint (see [`TrialRequest::fingerprint`]), on every response
    /// of a plant that has one; with [`ERR_MISMATCH`] it says what differs.
    pub fingerprint: [u64; FINGERPRINT_PARTS],
}

impl TrialResponse {
    /// Acceptance of `request`.
    #[must_use]
    pub const fn accept(request: &TrialRequest, plant_time: f64) -> Self {
        Self {
            id: request.id,
            kind: request.kind,
            accepted: 1,
            trial: request.trial,
            error_code: ERR_NONE,
            plant_time,
            fingerprint_count: 0,
            reserved: 0,
            fingerprint: [0; FINGERPRINT_PARTS],
        }
    }

    /// With the plant's own fingerprint.
    #[must_use]
    pub const fn with_fingerprint(mut self, fingerprint: [u64; FINGERPRINT_PARTS]) -> Self {
        self.fingerprint = fingerprint;
        self.fingerprint_count = FINGERPRINT_PARTS as u32;
        self
    }

    /// The plant's fingerprint, if the response carries one.
    pub fn fingerprint(&self) -> Option<&[u64; FINGERPRINT_PARTS]> {
        (self.fingerprint_count as usize == FINGERPRINT_PARTS).then_some(&self.fingerprint)
    }

    /// Refusal of `request` with an `ERR_*` code.
    #[must_use]
    pub const fn refuse(request: &TrialRequest, error_code: u32, plant_time: f64) -> Self {
        Self {
            id: request.id,
            kind: request.kind,
            accepted: 0,
            trial: request.trial,
            error_code,
            plant_time,
            fingerprint_count: 0,
            reserved: 0,
            fingerprint: [0; FINGERPRINT_PARTS],
        }
    }

    /// Whether the request was carried out.
    #[must_use]
    pub const fn is_accepted(&self) -> bool {
        self.accepted != 0
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn torque_command_round_trips_its_torques() {
        let cmd = TorqueCommand::new(7, 1, 6, 0.006, &[1.0, -2.0, 3.5]);
        assert_eq!(
            cmd.map(|c| c.torques().map(<[f64]>::to_vec)),
            Ok(Ok(vec![1.0, -2.0, 3.5]))
        );
    }

    #[test]
    fn actuator_count_99_is_a_typed_error() {
        let cmd = TorqueCommand {
            actuator_count: 99,
            ..TorqueCommand::default()
        };
        assert_eq!(
            cmd.torques(),
            Err(MessageError::CountOutOfRange {
                field: "actuator_count",
                value: 99,
                max: MAX_ACTUATORS
            })
        );
        let cmd = TorqueCommand {
            actuator_count: u32::MAX,
            ..TorqueCommand::default()
        };
        assert!(matches!(
            cmd.torques(),
            Err(MessageError::CountOutOfRange { .. })
        ));
    }

    #[test]
    fn nan_torque_is_a_typed_error() {
        let mut cmd = TorqueCommand {
            actuator_count: 3,
            ..TorqueCommand::default()
        };
        cmd.tau[2] = f64::NAN;
        assert!(
            matches!(cmd.torques(), Err(MessageError::NonFinite { field: "tau", index: 2, value }) if value.is_nan())
        );
        // Garbage beyond the count is not looked at.
        let mut cmd = TorqueCommand {
            actuator_count: 2,
            ..TorqueCommand::default()
        };
        cmd.tau[5] = f64::INFINITY;
        assert!(cmd.validate().is_ok());
    }

    #[test]
    fn constructors_reject_oversized_and_non_finite_input() {
        let long = [0.0; MAX_ACTUATORS + 1];
        assert!(matches!(
            TorqueCommand::new(0, 0, 0, 0.0, &long),
            Err(MessageError::CountOutOfRange {
                field: "actuator_count",
                value: 13,
                ..
            })
        ));
        assert!(matches!(
            StateSample::new(0, 0, 0.0, &[0.0, 1.0], &[0.0], &[]),
            Err(MessageError::LengthMismatch {
                field: "qd",
                len: 1,
                expected: 2
            })
        ));
        assert!(matches!(
            StateSample::new(0, 0, f64::NAN, &[], &[], &[]),
            Err(MessageError::NonFinite {
                field: "plant_time",
                ..
            })
        ));
        assert!(matches!(
            TrialRequest::new(0, TrialKind::Reset, 0, &[f64::INFINITY], &[0.0]),
            Err(MessageError::NonFinite {
                field: "q0",
                index: 0,
                ..
            })
        ));
    }

    #[test]
    fn trial_kinds_round_trip_and_unknown_is_typed() {
        for kind in [
            TrialKind::Reset,
            TrialKind::Start,
            TrialKind::Stop,
            TrialKind::Shutdown,
        ] {
            assert_eq!(TrialKind::from_code(kind.code()), Ok(kind));
        }
        let req = TrialRequest {
            kind: 0,
            ..TrialRequest::default()
        };
        assert_eq!(req.kind(), Err(MessageError::UnknownKind { value: 0 }));
        assert_eq!(
            MessageError::UnknownKind { value: 0 }.code(),
            ERR_UNKNOWN_KIND
        );
    }

    #[test]
    fn state_accessors_check_counts() {
        let s = StateSample::new(1, 2, 0.5, &[0.1, 0.2], &[1.0, 2.0], &[3.0]);
        let s = s.unwrap_or_default();
        assert_eq!(s.positions(), Ok(&[0.1, 0.2][..]));
        assert_eq!(s.velocities(), Ok(&[1.0, 2.0][..]));
        assert_eq!(s.applied_torques(), Ok(&[3.0][..]));
        let bad = StateSample {
            joint_count: 13,
            ..s
        };
        assert!(matches!(
            bad.validate(),
            Err(MessageError::CountOutOfRange {
                field: "joint_count",
                value: 13,
                ..
            })
        ));
        assert!(
            StateSample {
                flags: FLAG_LATE | FLAG_REFUSED,
                ..s
            }
            .has(FLAG_REFUSED)
        );
    }

    #[test]
    fn error_messages_name_field_and_value() {
        let e = MessageError::CountOutOfRange {
            field: "actuator_count",
            value: 99,
            max: 12,
        };
        assert_eq!(
            e.to_string(),
            "actuator_count = 99 exceeds the maximum of 12"
        );
        let e = MessageError::NonFinite {
            field: "tau",
            index: 1,
            value: f64::NAN,
        };
        assert_eq!(e.to_string(), "tau[1] = NaN is not finite");
    }

    /// The field offsets PROTOCOL.md states ("Payloads"), for implementers in other languages.
    #[test]
    fn payload_offsets_are_those_of_protocol_md() {
        use core::mem::{align_of, offset_of, size_of};
        let command = [
            offset_of!(TorqueCommand, seq),
            offset_of!(TorqueCommand, trial),
            offset_of!(TorqueCommand, actuator_count),
            offset_of!(TorqueCommand, state_seq),
            offset_of!(TorqueCommand, plant_time),
            offset_of!(TorqueCommand, tau),
        ];
        assert_eq!(command, [0, 8, 12, 16, 24, 32]);
        let state = [
            offset_of!(StateSample, seq),
            offset_of!(StateSample, trial),
            offset_of!(StateSample, joint_count),
            offset_of!(StateSample, actuator_count),
            offset_of!(StateSample, flags),
            offset_of!(StateSample, plant_time),
            offset_of!(StateSample, q),
            offset_of!(StateSample, qd),
            offset_of!(StateSample, tau_applied),
            offset_of!(StateSample, late_commands),
            offset_of!(StateSample, refused_commands),
        ];
        assert_eq!(state, [0, 8, 12, 16, 20, 24, 32, 128, 224, 320, 328]);
        let diagnostics = [
            offset_of!(Diagnostics, seq),
            offset_of!(Diagnostics, trial),
            offset_of!(Diagnostics, count),
            offset_of!(Diagnostics, plant_time),
            offset_of!(Diagnostics, pose),
            offset_of!(Diagnostics, pose_rate),
            offset_of!(Diagnostics, path_s),
            offset_of!(Diagnostics, path_deviation),
            offset_of!(Diagnostics, energy),
        ];
        assert_eq!(diagnostics, [0, 8, 12, 16, 24, 72, 120, 128, 136]);
        let request = [
            offset_of!(TrialRequest, id),
            offset_of!(TrialRequest, kind),
            offset_of!(TrialRequest, trial),
            offset_of!(TrialRequest, q0),
            offset_of!(TrialRequest, qd0),
            offset_of!(TrialRequest, joint_count),
            offset_of!(TrialRequest, fingerprint_count),
            offset_of!(TrialRequest, fingerprint),
        ];
        assert_eq!(request, [0, 8, 12, 16, 112, 208, 212, 216]);
        let response = [
            offset_of!(TrialResponse, id),
            offset_of!(TrialResponse, kind),
            offset_of!(TrialResponse, accepted),
            offset_of!(TrialResponse, trial),
            offset_of!(TrialResponse, error_code),
            offset_of!(TrialResponse, plant_time),
            offset_of!(TrialResponse, fingerprint_count),
            offset_of!(TrialResponse, reserved),
            offset_of!(TrialResponse, fingerprint),
        ];
        assert_eq!(response, [0, 8, 12, 16, 20, 24, 32, 36, 40]);
        let sizes = [
            (size_of::<TorqueCommand>(), align_of::<TorqueCommand>()),
            (size_of::<StateSample>(), align_of::<StateSample>()),
            (size_of::<Diagnostics>(), align_of::<Diagnostics>()),
            (size_of::<TrialRequest>(), align_of::<TrialRequest>()),
            (size_of::<TrialResponse>(), align_of::<TrialResponse>()),
        ];
        assert_eq!(sizes, [(128, 8), (336, 8), (144, 8), (248, 8), (72, 8)]);
    }

    #[test]
    fn payload_layouts_are_fixed() {
        // The wire layout others (and other languages) rely on.
        assert_eq!(
            core::mem::size_of::<TorqueCommand>(),
            32 + 8 * MAX_ACTUATORS
        );
        assert_eq!(
            core::mem::size_of::<StateSample>(),
            32 + 8 * (2 * MAX_JOINTS + MAX_ACTUATORS) + 16
        );
        assert_eq!(
            core::mem::size_of::<Diagnostics>(),
            24 + 8 * 2 * MAX_POSE + 24
        );
        assert_eq!(
            core::mem::size_of::<TrialRequest>(),
            16 + 8 * 2 * MAX_JOINTS + 8 + 8 * FINGERPRINT_PARTS
        );
        assert_eq!(
            core::mem::size_of::<TrialResponse>(),
            40 + 8 * FINGERPRINT_PARTS
        );
    }
}
