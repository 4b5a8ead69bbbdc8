//! 3D rigid-body algebra on nalgebra fixed-size types, in Featherstone's spatial-vector
//! notation (*Rigid Body Dynamics Algorithms*, 2008, chapter 2), for [`crate::model::arm3d`].
//!
//! Conventions:
//! - A spatial [`Motion`] `(w, v)` is an angular velocity `w` (rad/s) and the linear velocity
//!   `v` (m/s) of the body point that is momentarily at the frame's origin, both in that
//!   frame's coordinates (Featherstone's `[w; v]` order). A spatial [`Force`] `(n, f)` is a
//!   moment `n` (N m) about the frame's origin and a force `f` (N).
//! - A [`Transform`] `X = B_X_A` takes motion vectors from frame `A` (the parent) to frame `B`
//!   (the child). It is stored as Featherstone's pair `(E, r)`: `E` rotates `A`-coordinates
//!   into `B`-coordinates (`E = (A_R_B)^T`) and `r` is `B`'s origin in `A`-coordinates (m).
//!   Forces go back from child to parent with `X^T` ([`Transform::force_to_parent`]).
//! - A [`SpatialInertia`] is stored about the frame's origin as `(m, h = m c, Ibar)`, with `c`
//!   the centre of mass (m) and `Ibar = Ic + m S(c) S(c)^T` the rotational inertia about the
//!   origin (kg m^2); `S(x)` is the cross-product matrix ([`skew`]).
//! - A [`Pose`] `(R, p)` is a frame's orientation and origin in another frame, `x_A = R x_B + p`.
//!
//! Everything is `Copy` and lives on the stack; nothing allocates.

use nalgebra::{Isometry3, Matrix3, Rotation3, Translation3, UnitQuaternion, Vector3};
use std::ops::{Add, AddAssign, Sub};

/// A 3-vector of `f64`.
pub type Vec3 = Vector3<f64>;
/// A 3x3 matrix of `f64`.
pub type Mat3 = Matrix3<f64>;

/// The cross-product matrix: `skew(a) b = a x b`.
#[inline]
pub fn skew(a: &Vec3) -> Mat3 {
    Mat3::new(0.0, -a.z, a.y, a.z, 0.0, -a.x, -a.y, a.x, 0.0)
}

/// URDF's `rpy`: fixed-axis roll about `x`, then pitch about `y`, then yaw about `z`,
/// `R = Rz(yaw) Ry(pitch) Rx(roll)`.
pub fn rpy_matrix(rpy: [f64; 3]) -> Mat3 {
    Rotation3::from_euler_angles(rpy[0], rpy[1], rpy[2]).into_inner()
}

/// A spatial motion vector (velocity or acceleration).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Motion {
    /// Angular part, rad/s (or rad/s^2).
    pub w: Vec3,
    /// Linear part at the frame's origin, m/s (or m/s^2).
    pub v: Vec3,
}

/// A spatial force vector.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Force {
    /// Moment about the frame's origin, N m.
    pub n: Vec3,
    /// Force, N.
    pub f: Vec3,
}

impl Motion {
    /// The zero motion.
    pub const ZERO: Self = Self {
        w: Vec3::new(0.0, 0.0, 0.0),
        v: Vec3::new(0.0, 0.0, 0.0),
    };

    /// `self` scaled by `s`.
    #[inline]
    pub fn scale(&self, s: f64) -> Self {
        Self {
            w: self.w * s,
            v: self.v * s,
        }
    }

    /// The motion cross product `self x m` (Featherstone's `crm(self) m`).
    #[inline]
    pub fn cross_motion(&self, m: &Motion) -> Motion {
        Motion {
            w: self.w.cross(&m.w),
            v: self.w.cross(&m.v) + self.v.cross(&m.w),
        }
    }

    /// The force cross product `self x* f` (Featherstone's `crf(self) f = -crm(self)^T f`).
    #[inline]
    pub fn cross_force(&self, f: &Force) -> Force {
        Force {
            n: self.w.cross(&f.n) + self.v.cross(&f.f),
            f: self.w.cross(&f.f),
        }
    }

    /// The scalar product with a force: power, W (or a joint's generalized force).
    #[inline]
    pub fn dot(&self, f: &Force) -> f64 {
        self.w.dot(&f.n) + self.v.dot(&f.f)
    }
}

impl Add for Motion {
    type Output = Motion;
    #[inline]
    fn add(self, o: Motion) -> Motion {
        Motion {
            w: self.w + o.w,
            v: self.v + o.v,
        }
    }
}

impl Sub for Motion {
    type Output = Motion;
    #[inline]
    fn sub(self, o: Motion) -> Motion {
        Motion {
            w: self.w - o.w,
            v: self.v - o.v,
        }
    }
}

impl Force {
    /// The zero force.
    pub const ZERO: Self = Self {
        n: Vec3::new(0.0, 0.0, 0.0),
        f: Vec3::new(0.0, 0.0, 0.0),
    };
}

impl Add for Force {
    type Output = Force;
    #[inline]
    fn add(self, o: Force) -> Force {
        Force {
            n: self.n + o.n,
            f: self.f + o.f,
        }
    }
}

impl AddAssign for Force {
    #[inline]
    fn add_assign(&mut self, o: Force) {
        self.n += o.n;
        self.f += o.f;
    }
}

/// A Plücker transform `B_X_A` from a parent frame `A` to a child frame `B`.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Transform {
    /// `E`: rotates `A`-coordinates into `B`-coordinates.
    pub rot: Mat3,
    /// `r`: `B`'s origin in `A`-coordinates, m.
    pub pos: Vec3,
}

impl Transform {
    /// The transform to a child frame whose pose in the parent is `pose`.
    #[inline]
    pub fn from_pose(pose: &Pose) -> Self {
        Self {
            rot: pose.rot.transpose(),
            pos: pose.pos,
        }
    }

    /// `X m`: a parent motion in child coordinates.
    #[inline]
    pub fn motion_to_child(&self, m: &Motion) -> Motion {
        Motion {
            w: self.rot * m.w,
            v: self.rot * (m.v - self.pos.cross(&m.w)),
        }
    }

    /// `X^T f`: a child force in parent coordinates.
    #[inline]
    pub fn force_to_parent(&self, f: &Force) -> Force {
        let fp = self.rot.tr_mul(&f.f);
        Force {
            n: self.rot.tr_mul(&f.n) + self.pos.cross(&fp),
            f: fp,
        }
    }

    /// `X^T I X`: a child inertia in parent coordinates (about the parent's origin).
    pub fn inertia_to_parent(&self, i: &SpatialInertia) -> SpatialInertia {
        // With y = E^T h: h_A = y + m r, Ibar_A = E^T Ibar E - S(y)S(r) - S(r)S(y) - m S(r)S(r)
        // (sum over the body's mass points of -m S(p)^2 with p = E^T p_B + r).
        let y = self.rot.tr_mul(&i.h);
        let sr = skew(&self.pos);
        let sy = skew(&y);
        let ibar = self.rot.tr_mul(&i.ibar) * self.rot - sy * sr - sr * sy - sr * sr * i.mass;
        SpatialInertia {
            mass: i.mass,
            h: y + self.pos * i.mass,
            ibar: 0.5 * (ibar + ibar.transpose()),
        }
    }
}

/// What makes `ic` no rigid body's rotational inertia about its centre of mass, in words:
/// not finite, not symmetric, a negative principal moment, or principal moments that break
/// the triangle inequality (`A + B >= C` for every order: no mass distribution has them).
/// `None` for a physical one (zero included: a point mass).
pub fn inertia_problem(ic: &Mat3) -> Option<String> {
    if !ic.iter().all(|x| x.is_finite()) {
        return Some("not finite".into());
    }
    let scale = ic.abs().max().max(f64::MIN_POSITIVE);
    let tol = 1e-9 * scale;
    if (ic - ic.transpose()).abs().max() > tol {
        return Some("not symmetric".into());
    }
    let e = ic.symmetric_eigenvalues();
    let (a, b, c) = (e[0], e[1], e[2]);
    if e.min() < -tol {
        return Some(format!(
            "principal moments {a:.6e}, {b:.6e}, {c:.6e} kg m^2: one is negative"
        ));
    }
    for (x, y, z) in [(a, b, c), (b, c, a), (c, a, b)] {
        if x + y < z - tol {
            return Some(format!(
                "principal moments {a:.6e}, {b:.6e}, {c:.6e} kg m^2 break the triangle \
                 inequality ({x:.6e} + {y:.6e} < {z:.6e}): no rigid body has them"
            ));
        }
    }
    None
}

/// A rigid body's spatial inertia about a frame's origin.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct SpatialInertia {
    /// Mass, kg.
    pub mass: f64,
    /// First moment `m c`, kg m.
    pub h: Vec3,
    /// Rotational inertia about the frame's origin, kg m^2.
    pub ibar: Mat3,
}

impl SpatialInertia {
    /// No mass.
    pub const ZERO: Self = Self {
        mass: 0.0,
        h: Vec3::new(0.0, 0.0, 0.0),
        ibar: Mat3::new(0.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0),
    };

    /// A body of mass `mass` (kg) with its centre of mass at `com` (m) and rotational inertia
    /// `ic` about the centre of mass (kg m^2), all in this frame's coordinates.
    pub fn from_com(mass: f64, com: &Vec3, ic: &Mat3) -> Self {
        let sc = skew(com);
        Self {
            mass,
            h: com * mass,
            ibar: ic + sc * sc.transpose() * mass,
        }
    }

    /// The centre of mass, m (the origin for a massless body).
    pub fn com(&self) -> Vec3 {
        if self.mass > 0.0 {
            self.h / self.mass
        } else {
            Vec3::zeros()
        }
    }

    /// `I v`: the momentum of the body moving with `v` (or the force for an acceleration).
    #[inline]
    pub fn apply(&self, v: &Motion) -> Force {
        Force {
            n: self.ibar * v.w + self.h.cross(&v.v),
            f: v.v * self.mass - self.h.cross(&v.w),
        }
    }

    /// Kinetic energy `v^T I v / 2`, J.
    #[inline]
    pub fn kinetic_energy(&self, v: &Motion) -> f64 {
        0.5 * v.dot(&self.apply(v))
    }
}

impl Add for SpatialInertia {
    type Output = SpatialInertia;
    #[inline]
    fn add(self, o: SpatialInertia) -> SpatialInertia {
        SpatialInertia {
            mass: self.mass + o.mass,
            h: self.h + o.h,
            ibar: self.ibar + o.ibar,
        }
    }
}

impl AddAssign for SpatialInertia {
    #[inline]
    fn add_assign(&mut self, o: SpatialInertia) {
        *self = *self + o;
    }
}

/// A frame's pose in another frame: `x_A = rot x_B + pos`.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Pose {
    /// Orientation `A_R_B`.
    pub rot: Mat3,
    /// Origin of `B` in `A`, m.
    pub pos: Vec3,
}

impl Pose {
    /// The identity pose.
    pub const IDENTITY: Self = Self {
        rot: Mat3::new(1.0, 0.0, 0.0, 0.0, 1.0, 0.0, 0.0, 0.0, 1.0),
        pos: Vec3::new(0.0, 0.0, 0.0),
    };

    /// URDF's `<origin xyz rpy>`.
    pub fn from_xyz_rpy(xyz: [f64; 3], rpy: [f64; 3]) -> Self {
        Self {
            rot: rpy_matrix(rpy),
            pos: Vec3::from(xyz),
        }
    }

    /// `self * other`: the pose of `C` in `A` from `B` in `A` (self) and `C` in `B` (other).
    #[inline]
    pub fn compose(&self, other: &Pose) -> Pose {
        Pose {
            rot: self.rot * other.rot,
            pos: self.rot * other.pos + self.pos,
        }
    }

    /// A point given in `B` in `A`-coordinates.
    #[inline]
    pub fn point(&self, p: &Vec3) -> Vec3 {
        self.rot * p + self.pos
    }

    /// As an nalgebra isometry (for drawing).
    pub fn to_isometry(&self) -> Isometry3<f64> {
        let rot = UnitQuaternion::from_rotation_matrix(&Rotation3::from_matrix_unchecked(self.rot));
        Isometry3::from_parts(Translation3::from(self.pos), rot)
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use nalgebra::{Matrix6, Vector6};

    fn m6(m: &Motion) -> Vector6<f64> {
        Vector6::new(m.w.x, m.w.y, m.w.z, m.v.x, m.v.y, m.v.z)
    }

    fn f6(f: &Force) -> Vector6<f64> {
        Vector6::new(f.n.x, f.n.y, f.n.z, f.f.x, f.f.y, f.f.z)
    }

    /// Featherstone's 6x6 matrices, built from the blocks of eq. (2.24) and (2.63).
    fn x6(x: &Transform) -> Matrix6<f64> {
        let mut m = Matrix6::zeros();
        let e = x.rot;
        let erx = -e * skew(&x.pos);
        m.fixed_view_mut::<3, 3>(0, 0).copy_from(&e);
        m.fixed_view_mut::<3, 3>(3, 3).copy_from(&e);
        m.fixed_view_mut::<3, 3>(3, 0).copy_from(&erx);
        m
    }

    fn i6(i: &SpatialInertia) -> Matrix6<f64> {
        let mut m = Matrix6::zeros();
        m.fixed_view_mut::<3, 3>(0, 0).copy_from(&i.ibar);
        m.fixed_view_mut::<3, 3>(0, 3).copy_from(&skew(&i.h));
        m.fixed_view_mut::<3, 3>(3, 0)
            .copy_from(&skew(&i.h).transpose());
        m.fixed_view_mut::<3, 3>(3, 3)
            .copy_from(&(Mat3::identity() * i.mass));
        m
    }

    fn sample() -> (Transform, SpatialInertia, Motion, Force) {
        let pose = Pose::from_xyz_rpy([0.3, -0.2, 0.7], [0.4, -1.1, 2.3]);
        let ic = Mat3::new(0.3, 0.01, -0.02, 0.01, 0.2, 0.03, -0.02, 0.03, 0.25);
        let i = SpatialInertia::from_com(2.5, &Vec3::new(0.1, -0.05, 0.2), &ic);
        let m = Motion {
            w: Vec3::new(0.5, -1.2, 0.8),
            v: Vec3::new(-0.3, 0.9, 1.4),
        };
        let f = Force {
            n: Vec3::new(1.5, 0.2, -0.7),
            f: Vec3::new(-2.0, 3.1, 0.4),
        };
        (Transform::from_pose(&pose), i, m, f)
    }

    /// The 3-vector forms equal the 6x6 matrix products they stand for.
    #[test]
    fn operations_match_six_by_six_matrices() {
        let (x, i, m, f) = sample();
        let (xm, im) = (x6(&x), i6(&i));
        let close = |a: Vector6<f64>, b: Vector6<f64>| (a - b).amax() < 1e-14 * (1.0 + b.amax());
        assert!(close(m6(&x.motion_to_child(&m)), xm * m6(&m)));
        assert!(close(f6(&x.force_to_parent(&f)), xm.transpose() * f6(&f)));
        assert!(close(f6(&i.apply(&m)), im * m6(&m)));
        let ip = i6(&x.inertia_to_parent(&i));
        assert!((ip - xm.transpose() * im * xm).amax() < 1e-14 * im.amax());
        // crf(v) = -crm(v)^T: the power of f in a frame moving with v is conserved.
        let v2 = Motion {
            w: Vec3::new(-0.2, 0.4, 0.1),
            v: Vec3::new(0.6, -0.1, 0.3),
        };
        let lhs = m.cross_motion(&v2).dot(&f);
        let rhs = -v2.dot(&m.cross_force(&f));
        assert!((lhs - rhs).abs() < 1e-14);
    }

    /// Kinetic energy does not depend on the frame it is computed in.
    #[test]
    fn kinetic_energy_is_frame_invariant() {
        let (x, i, m, _) = sample();
        // The child sees the parent's motion `m` as `X m`; the child's inertia seen from the
        // parent is `X^T I X`.
        let child = i.kinetic_energy(&x.motion_to_child(&m));
        let parent = x.inertia_to_parent(&i).kinetic_energy(&m);
        assert!((child - parent).abs() < 1e-14 * child.abs());
        let c = i.com();
        assert!((c - Vec3::new(0.1, -0.05, 0.2)).amax() < 1e-15);
    }

    /// URDF's rpy is `Rz(yaw) Ry(pitch) Rx(roll)`; poses compose as frames do.
    #[test]
    fn rpy_and_pose_composition() {
        let (r, p, y) = (0.3, -0.7, 1.9);
        let rx = Rotation3::from_axis_angle(&Vector3::x_axis(), r);
        let ry = Rotation3::from_axis_angle(&Vector3::y_axis(), p);
        let rz = Rotation3::from_axis_angle(&Vector3::z_axis(), y);
        let expect = (rz * ry * rx).into_inner();
        assert!((rpy_matrix([r, p, y]) - expect).amax() < 1e-15);
        let a = Pose::from_xyz_rpy([1.0, 2.0, 3.0], [0.1, 0.2, 0.3]);
        let b = Pose::from_xyz_rpy([-0.5, 0.4, 0.2], [1.0, -0.4, 0.6]);
        let pt = Vec3::new(0.3, -0.8, 0.5);
        let ab = a.compose(&b);
        assert!((ab.point(&pt) - a.point(&b.point(&pt))).amax() < 1e-14);
        let iso = ab.to_isometry();
        assert!((iso.transform_point(&pt.into()).coords - ab.point(&pt)).amax() < 1e-14);
    }
}
