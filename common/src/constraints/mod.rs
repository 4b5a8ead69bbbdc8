//! Canonical constraint rows `a_k(s) u + b_k(s) x <= g_k(s)` with `u = sddot`, `x = sdot^2`
//! (toppra's form), built from equation (7) and the torque box `tau_min <= tau <= tau_max`.
//!
//! - Square `B` (fully actuated, `n = m`): `tau = B^-1 (c u + d x + e)`, `2m` rows.
//! - Redundant `B` with `n = 3 < m` (the dual arm): the set of generalized forces the actuators
//!   can produce, `{B tau : tau in box}`, is a zonotope with generators `r_j b_j` (`b_j` the
//!   columns of `B`, `r_j` the half-widths of the box). Its facet normals are the cross products
//!   `b_i x b_j` of pairs of generators; for a normal `nu` the support value is
//!   `h(nu) = nu . B tau_mid + sum_k r_k |nu . b_k|`. Each facet pair gives the two rows
//!   `+-nu . (c u + d x + e) <= h(+-nu)`: exact, no LP at run time.
//!
//! From the rows: the `sddot` bounds at `(s, sdot)`, the maximum velocity curve `MVC(s)` (the
//! boundary of the non-feasible region: the largest `sdot` at which some `sddot` is
//! admissible), and the torque that realizes a chosen `sddot` (redundant case: a small QP, solved
//! by an active set in the loop and by clarabel as its cross-check).
//!
//! Everything is evaluated allocation-free after construction; the QP solver is built once
//! and updated in place; [`TorqueAllocator`] solves the same QP exactly without a conic solver
//! (an active-set method warm-started from the previous tick, fixed-size, no heap).
//!
//! Files, bottom up: [`rows`] (the rows and what they alone give), [`error`], one producer of
//! rows per kind of constraint ([`viscous`]: a torque bound with a viscous friction term,
//! [`torque_box`], [`zonotope`], [`joint_limits`]: velocity and acceleration), [`builder`] ([`Constraints`]: the rows of a model along a path, from the
//! producers), [`torque_qp`] (the redundant case's torque allocation, clarabel),
//! [`allocation`] (the same allocation, active set).

pub mod allocation;
pub mod builder;
pub mod error;
pub mod joint_limits;
pub mod rows;
pub mod torque_box;
pub mod torque_qp;
pub mod viscous;
pub mod zonotope;

pub use allocation::TorqueAllocator;
pub use builder::Constraints;
pub use error::ConstraintError;
pub use rows::{AccelBounds, MAX_POINT_ROWS, MAX_ROWS, Rows, VelocityRange, accel_bounds_of};
pub use torque_qp::{QP_RHO, QpTorque, TorqueQp};
