//! [`WithDrives`]: a robot kind with the drives' own dynamics added to another kind's rigid
//! bodies: per joint a motor inertia (armature, reflected through the gear: `arm_i qdd_i`),
//! Coulomb friction `fc_i sign(qd_i)` and viscous friction `fv_i qd_i`. What the
//! identification ([`super::identify`]) finds where the model has none of them; when the model
//! itself carries armature and friction (as it now can), this wrapper
//! should go: the identified drives then belong in the model's own ([`crate::model::Drives`],
//! the same parameters), whose rows also carry the viscous term.
//!
//! Along a path (`qd = q' sdot`, `qdd = q' sddot + q'' sdot^2`, `sdot >= 0`) the armature adds
//! `arm_i q'_i` to `c_i` and `arm_i q''_i` to `d_i`, and Coulomb friction `fc_i sign(q'_i)` to
//! `e_i`, so the constraint rows and the reference optimum see them exactly. Viscous friction,
//! `fv_i q'_i sdot`, is linear in `sdot`, not in `sdot^2`, and has no place in the rows
//! `a u + b sdot^2 <= g`: it is in the inverse and forward dynamics (the plant-side torque)
//! but not in the path coefficients (documented limitation; the identification reports it).
//!
//! Only for kinds whose generalized coordinates are the joints with `B = I` (serial arms):
//! [`WithDrives::new`] refuses others.

use crate::model::{
    Drawing, Drives, GenPoint, KinematicsError, MAX_DOF, Model, ModelWorkspace, PathCoeffs, Robot,
};
use crate::path::{Path, PathPoint};
use nalgebra::{Cholesky, SMatrix, SVector};

/// Joint speeds below this count as at rest for Coulomb friction (rad/s or m/s): its sign is
/// taken as zero there, as a drive's static friction holds whatever it must.
pub const FRICTION_REST_SPEED: f64 = 1e-3;

/// The sign of a joint speed for Coulomb friction (0 at rest, [`FRICTION_REST_SPEED`]).
pub fn friction_sign(v: f64) -> f64 {
    if v > FRICTION_REST_SPEED {
        1.0
    } else if v < -FRICTION_REST_SPEED {
        -1.0
    } else {
        0.0
    }
}

/// `tau_i += arm_i qdd_i + fc_i sign(qd_i) + fv_i qd_i` for the first `n` joints.
fn add_torque(d: &Drives, n: usize, gd: &[f64], gdd: &[f64], out: &mut [f64]) {
    for i in 0..n {
        out[i] +=
            d.armature[i] * gdd[i] + d.coulomb[i] * friction_sign(gd[i]) + d.viscous[i] * gd[i];
    }
}

/// A robot kind with [`Drives`] added (module docs).
#[derive(Debug, Clone, PartialEq)]
pub struct WithDrives {
    inner: Model,
    drives: Drives,
}

impl WithDrives {
    /// `inner` with `drives`; `None` for a kind whose generalized coordinates are not its
    /// joints or whose input matrix is not the identity.
    pub fn new(inner: Model, drives: Drives) -> Option<Self> {
        (inner.gen_are_joints() && inner.input_is_identity() && inner.n() == inner.m())
            .then_some(Self { inner, drives })
    }

    /// The model: `inner` itself when `drives` are all zero, else the wrapper.
    pub fn model(inner: Model, drives: Drives) -> Option<Model> {
        if drives.is_none() {
            return Some(inner);
        }
        Self::new(inner, drives).map(Model::new)
    }

    /// The rigid bodies' model.
    pub fn inner(&self) -> &Model {
        &self.inner
    }

    /// The drives.
    pub fn drives(&self) -> &Drives {
        &self.drives
    }
}

impl Robot for WithDrives {
    fn n(&self) -> usize {
        self.inner.n()
    }
    fn m(&self) -> usize {
        self.inner.m()
    }
    fn joints(&self) -> usize {
        self.inner.joints()
    }
    fn path_dim(&self) -> usize {
        self.inner.path_dim()
    }
    fn path_is_gen(&self) -> bool {
        self.inner.path_is_gen()
    }
    fn wrapped_path_coords(&self) -> &'static [usize] {
        self.inner.wrapped_path_coords()
    }
    fn gen_are_joints(&self) -> bool {
        self.inner.gen_are_joints()
    }
    fn input_is_identity(&self) -> bool {
        self.inner.input_is_identity()
    }
    fn velocity_limits(&self) -> [Option<f64>; MAX_DOF] {
        self.inner.velocity_limits()
    }
    fn acceleration_limits(&self) -> [Option<f64>; MAX_DOF] {
        self.inner.acceleration_limits()
    }
    fn tau_min(&self) -> &[f64] {
        self.inner.tau_min()
    }
    fn tau_max(&self) -> &[f64] {
        self.inner.tau_max()
    }
    fn workspace(&self) -> ModelWorkspace {
        self.inner.workspace()
    }
    fn check_path_kind(&self, path: &Path) -> Result<(), KinematicsError> {
        self.inner.check_path(path)
    }
    fn gen_on_path(&self, p: &PathPoint, s: f64) -> Result<GenPoint, KinematicsError> {
        self.inner.gen_on_path(p, s)
    }

    fn inverse_dynamics(
        &self,
        g: &[f64],
        gd: &[f64],
        gdd: &[f64],
        gravity_scale: f64,
        s: f64,
        out: &mut [f64],
    ) -> Result<(), KinematicsError> {
        self.inner
            .inverse_dynamics(g, gd, gdd, gravity_scale, s, out)?;
        add_torque(&self.drives, self.n(), gd, gdd, out);
        Ok(())
    }

    fn input_matrix(
        &self,
        g: &[f64],
        s: f64,
        b: &mut [[f64; MAX_DOF]; MAX_DOF],
    ) -> Result<(), KinematicsError> {
        self.inner.input_matrix(g, s, b)
    }

    /// The inner kind's coefficients plus the drives' (module docs: no viscous term).
    fn path_coeffs_at(
        &self,
        p: &PathPoint,
        s: f64,
        out: &mut PathCoeffs,
    ) -> Result<GenPoint, KinematicsError> {
        let gp = self.inner.robot().path_coeffs_at(p, s, out)?;
        let d = &self.drives;
        for i in 0..self.n() {
            out.c[i] += d.armature[i] * gp.dg[i];
            out.d[i] += d.armature[i] * gp.ddg[i];
            out.e[i] += d.coulomb[i] * friction_sign(gp.dg[i]);
        }
        Ok(gp)
    }

    /// `(M + diag(arm)) gdd = tau - h - friction`, `M` column by column from the inner
    /// inverse dynamics (unit accelerations, no velocity, no gravity), Cholesky on the stack.
    fn forward_dynamics(
        &self,
        g: &[f64],
        gd: &[f64],
        tau: &[f64],
        _ws: &mut ModelWorkspace,
        gdd: &mut [f64],
    ) -> Result<(), KinematicsError> {
        let n = self.n();
        let zero = [0.0; MAX_DOF];
        let mut h = [0.0; MAX_DOF];
        self.inner
            .inverse_dynamics(g, gd, &zero, 1.0, 0.0, &mut h)?;
        let mut mass = SMatrix::<f64, MAX_DOF, MAX_DOF>::identity();
        let mut col = [0.0; MAX_DOF];
        for j in 0..n {
            let mut e = [0.0; MAX_DOF];
            e[j] = 1.0;
            self.inner
                .inverse_dynamics(g, &zero, &e, 0.0, 0.0, &mut col)?;
            for i in 0..n {
                mass[(i, j)] = col[i];
            }
            mass[(j, j)] += self.drives.armature[j];
        }
        let d = &self.drives;
        let rhs = SVector::<f64, MAX_DOF>::from_fn(|i, _| {
            if i < n {
                tau[i] - h[i] - d.coulomb[i] * friction_sign(gd[i]) - d.viscous[i] * gd[i]
            } else {
                0.0
            }
        });
        let sol = Cholesky::new(mass)
            .map(|c| c.solve(&rhs))
            .filter(|x| x.iter().all(|v| v.is_finite()))
            .ok_or(KinematicsError::NotFinite {
                what: "forward dynamics",
                s: 0.0,
            })?;
        gdd[..n].copy_from_slice(&sol.as_slice()[..n]);
        Ok(())
    }

    fn energy(&self, g: &[f64], gd: &[f64]) -> Result<f64, KinematicsError> {
        let rotors: f64 = (0..self.n())
            .map(|i| 0.5 * self.drives.armature[i] * gd[i] * gd[i])
            .sum();
        Ok(self.inner.energy(g, gd)? + rotors)
    }

    fn joints_from_gen(
        &self,
        g: &[f64],
        gd: &[f64],
        q: &mut [f64],
        qd: &mut [f64],
    ) -> Result<(), KinematicsError> {
        self.inner.joints_from_gen(g, gd, q, qd)
    }

    fn path_coords_from_joints(&self, q: &[f64], qd: &[f64], x: &mut [f64], xd: &mut [f64]) {
        self.inner.path_coords_from_joints(q, qd, x, xd);
    }

    fn singularity_margin(&self, p: &PathPoint, s: f64) -> Option<f64> {
        self.inner.robot().singularity_margin(p, s)
    }

    fn check_sample(
        &self,
        p: &PathPoint,
        s: f64,
        coeffs: &mut PathCoeffs,
    ) -> Result<f64, KinematicsError> {
        let margin = self.inner.robot().check_sample(p, s, coeffs)?;
        self.path_coeffs_at(p, s, coeffs)?;
        Ok(margin)
    }

    fn singular_at(&self, p: &PathPoint, s: f64, margin: f64) -> KinematicsError {
        self.inner.robot().singular_at(p, s, margin)
    }

    fn drawing(&self, q: &[f64]) -> Option<Drawing> {
        self.inner.drawing(q)
    }

    fn tool_point(&self, q: &[f64]) -> Option<[f64; 3]> {
        self.inner.tool_point(q)
    }

    fn joint_names(&self) -> Vec<String> {
        self.inner.joint_names()
    }
}
