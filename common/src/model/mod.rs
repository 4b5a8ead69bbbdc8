//! The robot models behind one trait ([`Robot`], one kind a file in [`kinds`]), and the path
//! dynamics of the paper's equation (7):
//!
//! `c(s) sddot + d(s) sdot^2 + e(s) = B(s) tau`, `n` equations, `m` actuators.
//!
//! Every model has *generalized coordinates* `g` (the serial arm: its joint angles; the dual
//! arm: the payload pose `(x, y, phi)`, both arms being slaved to it by the rigid grasp), an
//! inverse dynamics `ID(g, gd, gdd) = M(g) gdd + h(g, gd)` in those coordinates and an input
//! matrix `B(g)`, so that the equations of motion are `ID(g, gd, gdd) = B(g) tau`. Along a
//! path `g = g(s)`, with `gd = g' sdot` and `gdd = g' sddot + g'' sdot^2`, this gives
//! (three inverse-dynamics calls, as in pinocchio's `rnea` identities):
//!
//! `c = ID(g, 0, g')` and `d = ID(g, g', g'')` without gravity, `e = ID(g, 0, 0)` with gravity.
//!
//! Evaluation is allocation-free; forward dynamics uses a preallocated [`ModelWorkspace`].
//!
//! Files, bottom up (each imports only the ones before it):
//! - [`kinematics`]: two-link inverse kinematics, [`KinematicsError`], angle wrapping;
//! - [`coeffs`]: [`PathCoeffs`] (equation (7) at one `s`), [`GenPoint`], [`MAX_DOF`],
//!   [`MassMatrix`];
//! - [`drives`]: the joint drives every joint-space kind shares ([`Drives`]: armature,
//!   Coulomb and viscous friction) and the speed profile the viscous rows are exact at
//!   ([`SpeedReference`]);
//! - [`chain`]: a planar serial chain: forward kinematics, Jacobian, RNEA, energy;
//! - [`serial`]: a fully actuated planar arm ([`SerialArm`]) and its forward dynamics;
//! - [`dual_arm`]: the paper's two arms holding one payload ([`DualArm`]);
//! - [`robot`]: the seam a robot kind implements ([`Robot`]) and [`Model`], the one type the
//!   rest of the crate uses (the kind and its drives);
//! - [`path_check`]: whether a whole path is reachable and away from singular poses;
//! - [`spatial`]: 3D rigid-body algebra (Featherstone's spatial vectors) on nalgebra types;
//! - [`urdf`]: a serial chain read from URDF, fixed joints merged ([`UrdfLoadError`]);
//! - [`arm3d`]: a serial arm in 3D ([`Arm3d`]): RNEA, CRBA, forward dynamics, energy,
//!   kinematics and Jacobian;
//! - [`tool_path`]: task-space paths of a 3D arm's tool ([`ToolPath`]: roll-pitch-yaw rates,
//!   damped least-squares inverse kinematics continued along the path, `J' q'`);
//! - [`kinds`]: the robot kinds, each implementing [`Robot`]: [`PlanarArm`] (planar serial
//!   arm), the paper's [`DualArm`], [`SpatialArm`] (a 3D arm, the robot kind `urdf` of
//!   `launch.toml`).
//!
//! Conventions of the paper's scenario (which its Table 1 leaves open; these readings
//! reproduce its published numbers best): vertical plane, gravity 9.81 m/s^2 along `-y`;
//! `q1` absolute from `+x`, `q2, q3` relative; links are uniform rods (centre of mass at
//! mid-length, `I = m L^2 / 12`). The dual arm's own conventions are in [`dual_arm`].

pub mod arm3d;
pub mod chain;
pub mod coeffs;
pub mod drives;
pub mod dual_arm;
pub mod kinds;
pub mod kinematics;
pub mod path_check;
pub mod robot;
pub mod serial;
pub mod spatial;
pub mod tool_path;
pub mod urdf;

pub use arm3d::{Arm3d, Arm3dWorkspace, DEFAULT_GRAVITY, Jacobian};
pub use chain::{Chain, Link};
pub use coeffs::{GenPoint, MAX_DOF, MassMatrix, PathCoeffs};
pub use drives::{Drives, DrivesError, SpeedReference};
pub use dual_arm::{DualArm, DualArmCache, DualArmParams};
pub use kinds::dh::{DhError, DhTable};
pub use kinds::planar::PlanarArm;
pub use kinds::spatial::{Arm3dSpace, SpatialArm};
pub use kinematics::{
    IkFail, KinematicsError, SINGULAR_SIN_Q2, TwoLinkTrig, two_link_ik, two_link_ik_trig,
    wrap_angle,
};
pub use path_check::{check_path_kinematics, singularity_margin};
pub use robot::{Drawing, FrictionState, MAX_DRAWN_SEGMENTS, Model, ModelWorkspace, Robot};
pub use serial::{PathSpace, SerialArm, SerialWorkspace};
pub use spatial::{Force, Motion, Pose, SpatialInertia, Transform, inertia_problem};
pub use tool_path::ToolPath;
pub use urdf::{ChainSpec, JointKind, JointLimits, JointModel, UrdfLoadError};
