//! Planar two-link inverse kinematics (the building block of every arm here), its errors,
//! and angle wrapping. The leaf of the model layer: it imports nothing of the crate.

use thiserror::Error;

/// Tolerance on `|sin q2|` below which a two-link inverse kinematics is called singular
/// (the arm is stretched or folded: its Jacobian loses rank).
pub const SINGULAR_SIN_Q2: f64 = 1e-5;

/// Errors of kinematics along a path: each names the arm, the pose and the `s` where it failed.
#[derive(Debug, Error, Clone, PartialEq)]
pub enum KinematicsError {
    /// The pose is out of the arm's reach.
    #[error(
        "{arm} arm cannot reach pose (x = {:.4} m, y = {:.4} m, phi = {:.4} rad) at s = {s:.6}: \
         wrist distance {distance:.4} m outside [{min_reach:.4}, {max_reach:.4}] m",
        pose[0], pose[1], pose[2]
    )]
    Unreachable {
        arm: &'static str,
        pose: [f64; 3],
        s: f64,
        distance: f64,
        min_reach: f64,
        max_reach: f64,
    },
    /// The arm is at a singular configuration (stretched or folded elbow).
    #[error(
        "{arm} arm is singular at pose (x = {:.4} m, y = {:.4} m, phi = {:.4} rad) at s = {s:.6}: \
         |sin q2| = {:.2e} < {SINGULAR_SIN_Q2:e}",
        pose[0], pose[1], pose[2], sin_q2.abs()
    )]
    Singular {
        arm: &'static str,
        pose: [f64; 3],
        s: f64,
        sin_q2: f64,
    },
    /// Task-space paths need an arm with 2 or 3 links.
    #[error("task-space paths need a serial arm of 2 or 3 links, this one has {links}")]
    TaskSpaceUnsupported { links: usize },
    /// A 3D arm's task-space path needs 6 joints (pose) or 3 (position).
    #[error(
        "a task-space path of a 3D arm needs 6 joints (tool x, y, z, roll, pitch, yaw) or 3 \
         (tool x, y, z); this arm has {joints} joints and the path {dim} coordinates \
         (a redundant or underactuated arm takes a joint-space path)"
    )]
    ToolSpaceUnsupported { joints: usize, dim: usize },
    /// The inverse kinematics' seed has the wrong length or a non-finite entry.
    #[error(
        "`ik_seed` needs {expected} finite joint values (near the path's start pose), got {got}"
    )]
    IkSeed { expected: usize, got: usize },
    /// The damped least squares did not reach the tool pose.
    #[error(
        "the tool cannot reach (x, y, z, roll, pitch, yaw) = ({:.4}, {:.4}, {:.4}, {:.4}, {:.4}, \
         {:.4}) at s = {s:.6}: the inverse kinematics stopped {residual:.2e} (m, rad) away",
        pose[0], pose[1], pose[2], pose[3], pose[4], pose[5]
    )]
    ToolUnreachable {
        s: f64,
        pose: [f64; 6],
        residual: f64,
    },
    /// The path's pitch is at +-pi/2, where roll-pitch-yaw rates are undefined.
    #[error(
        "the tool's pitch {pitch:.6} rad at s = {s:.6} is within 0.01 rad of +-pi/2, where \
         roll-pitch-yaw rates are undefined (gimbal lock): keep |pitch| below pi/2 - 0.01 along \
         the path (turn the base frame or the tool frame so the pitch stays away from it)"
    )]
    ToolGimbal { pitch: f64, s: f64 },
    /// The inverse kinematics left the seed's branch.
    #[error(
        "the inverse kinematics jumped by {jump:.4} on joint {joint} (0-based) near s = {s:.6}: \
         the path passes close to a singular pose, or the seed is far from the path's start"
    )]
    IkBranchJump { joint: usize, jump: f64, s: f64 },
    /// `s` outside the inverse kinematics' continuation table.
    #[error(
        "s = {s:.6} is outside [{lo:.6}, {hi:.6}], where the tool path's inverse kinematics is \
         continued (the arm does not reach beyond)"
    )]
    ToolOutsideTable { s: f64, lo: f64, hi: f64 },
    /// The 3D arm's tool Jacobian is (nearly) singular.
    #[error(
        "the arm is singular at s = {s:.6}: its tool Jacobian's sigma_min / sigma_max = \
         {inverse_condition:.2e} < {SINGULAR_SIN_Q2:e}"
    )]
    ToolSingular { s: f64, inverse_condition: f64 },
    /// The path's dimension does not fit the robot.
    #[error("path has {got} coordinates but the robot needs {expected}")]
    PathDimension { expected: usize, got: usize },
    /// A non-finite value appeared (NaN state or torque).
    #[error("non-finite value in {what} at s = {s}")]
    NotFinite { what: &'static str, s: f64 },
    /// A joint-space path leaves a joint's position limits.
    #[error(
        "joint {joint} (0-based) at q = {q:.6} is outside its limits [{lower:.6}, {upper:.6}] at          s = {s:.6}"
    )]
    JointLimit {
        joint: usize,
        q: f64,
        lower: f64,
        upper: f64,
        s: f64,
    },
}

/// Failure of the two-link inverse kinematics before it knows the arm, pose and `s`.
#[derive(Debug, Clone, Copy, PartialEq)]
pub enum IkFail {
    /// Out of reach.
    Unreachable {
        distance: f64,
        min_reach: f64,
        max_reach: f64,
    },
    /// Singular.
    Singular { sin_q2: f64 },
}

impl IkFail {
    /// Attach the arm name, pose and path parameter.
    pub fn at(self, arm: &'static str, pose: [f64; 3], s: f64) -> KinematicsError {
        match self {
            IkFail::Unreachable {
                distance,
                min_reach,
                max_reach,
            } => KinematicsError::Unreachable {
                arm,
                pose,
                s,
                distance,
                min_reach,
                max_reach,
            },
            IkFail::Singular { sin_q2 } => KinematicsError::Singular {
                arm,
                pose,
                s,
                sin_q2,
            },
        }
    }
}

/// Closed-form inverse kinematics of a planar two-link arm from `base` to `target`:
/// returns `(q1, q2)` with `q1` absolute and `sign(q2) = elbow`.
pub fn two_link_ik(
    base: [f64; 2],
    target: [f64; 2],
    l1: f64,
    l2: f64,
    elbow: f64,
) -> Result<(f64, f64), IkFail> {
    two_link_ik_trig(base, target, l1, l2, elbow).map(|t| t.angles())
}

/// A two-link inverse kinematics solution in algebraic form: the sines and cosines of both
/// joint angles without a trigonometric call, and the pieces the angles follow from.
#[derive(Debug, Clone, Copy, PartialEq, Default)]
pub struct TwoLinkTrig {
    /// `target - base`.
    pub d: [f64; 2],
    /// `(l1 + l2 cos q2, l2 sin q2)`: the elbow-to-target direction in the first link's frame
    /// plus the first link; its length is `|d|`.
    pub k: [f64; 2],
    /// `sin q1`, `cos q1` (`q1` absolute).
    pub s1: f64,
    pub c1: f64,
    /// `sin q2`, `cos q2` (`q2` relative).
    pub s2: f64,
    pub c2: f64,
}

impl TwoLinkTrig {
    /// `(q1, q2)`: `q1 = atan2(d) - atan2(k)`, `q2 = atan2(s2, c2)`.
    pub fn angles(&self) -> (f64, f64) {
        let q2 = self.s2.atan2(self.c2);
        let q1 = self.d[1].atan2(self.d[0]) - self.k[1].atan2(self.k[0]);
        (q1, q2)
    }
}

/// [`two_link_ik`] without trigonometric calls: `q1 = angle(d) - angle(k)` gives
/// `cos q1 = (d . k) / (|d| |k|)` and `sin q1 = (d_y k_x - d_x k_y) / (|d| |k|)`.
/// The dynamics need only these sines and cosines; the angles follow on demand
/// ([`TwoLinkTrig::angles`], the same bits as [`two_link_ik`]).
pub fn two_link_ik_trig(
    base: [f64; 2],
    target: [f64; 2],
    l1: f64,
    l2: f64,
    elbow: f64,
) -> Result<TwoLinkTrig, IkFail> {
    let dx = target[0] - base[0];
    let dy = target[1] - base[1];
    let r2 = dx * dx + dy * dy;
    let c2 = (r2 - l1 * l1 - l2 * l2) / (2.0 * l1 * l2);
    let tol = 1e-12;
    if !c2.is_finite() || !(-1.0 - tol..=1.0 + tol).contains(&c2) {
        return Err(IkFail::Unreachable {
            distance: r2.sqrt(),
            min_reach: (l1 - l2).abs(),
            max_reach: l1 + l2,
        });
    }
    let c2 = c2.clamp(-1.0, 1.0);
    let s2 = elbow.signum() * (1.0 - c2 * c2).sqrt();
    if s2.abs() < SINGULAR_SIN_Q2 {
        return Err(IkFail::Singular { sin_q2: s2 });
    }
    let (kx, ky) = (l1 + l2 * c2, l2 * s2);
    // |k|^2 = l1^2 + 2 l1 l2 c2 + l2^2 = r2 up to rounding; dividing by |k||d| keeps
    // (c1, s1) on the unit circle to the last bit or two.
    let norm = (r2 * (kx * kx + ky * ky)).sqrt();
    Ok(TwoLinkTrig {
        d: [dx, dy],
        k: [kx, ky],
        s1: (dy * kx - dx * ky) / norm,
        c1: (dx * kx + dy * ky) / norm,
        s2,
        c2,
    })
}

/// `|sin q2|` of a two-link arm reaching from `base` to `target` (`None` when out of reach):
/// the distance from a stretched or folded elbow, without the singularity check.
pub fn two_link_sin_q2(base: [f64; 2], target: [f64; 2], l1: f64, l2: f64) -> Option<f64> {
    let (dx, dy) = (target[0] - base[0], target[1] - base[1]);
    let c2 = (dx * dx + dy * dy - l1 * l1 - l2 * l2) / (2.0 * l1 * l2);
    if !c2.is_finite() || !(-1.0 - 1e-12..=1.0 + 1e-12).contains(&c2) {
        return None;
    }
    let c2 = c2.clamp(-1.0, 1.0);
    Some((1.0 - c2 * c2).sqrt())
}

/// Wrap an angle to `(-pi, pi]`.
pub fn wrap_angle(a: f64) -> f64 {
    let two_pi = std::f64::consts::TAU;
    let mut r = a.rem_euclid(two_pi);
    if r > std::f64::consts::PI {
        r -= two_pi;
    }
    r
}
