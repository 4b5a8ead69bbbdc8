//! Joint drives ([`Drives`]): the reflected rotor inertia of a geared motor ("armature", as
//! MuJoCo and pinocchio call it) and joint friction, per joint, for a robot whose generalized
//! coordinates are its joints and whose actuators drive them one each (`B = I`: the planar
//! serial arm, a URDF arm). The dual arm's coordinates are the payload's pose: it takes none.
//!
//! With `qd_i`, `qdd_i` the joint's velocity and acceleration, the drive adds to the joint's
//! torque
//!
//! `tau_i += a_i qdd_i + fc_i sign(qd_i) + fv_i qd_i`
//!
//! - armature `a_i` (kg m^2; kg for a prismatic joint): on the mass matrix's diagonal, as
//!   MuJoCo's `armature` and pinocchio's `model.armature` are (the rotor's inertia seen
//!   through the gear, `I_rotor * ratio^2`); its kinetic energy `a_i qd_i^2 / 2` adds to the
//!   robot's;
//! - Coulomb friction `fc_i` (N m, N), against the motion: at `qd_i = 0` the friction is any
//!   torque in `[-fc_i, fc_i]` (static friction, as large as the kinetic here);
//! - viscous friction `fv_i` (N m s/rad, N s/m).
//!
//! Along a path `q(s)` (`qd = q' sdot`, `qdd = q' sddot + q'' sdot^2`, `sdot >= 0`) the
//! coefficients of equation (7) become ([`Drives::add_path_terms`]): `c_i += a_i q_i'`,
//! `d_i += a_i q_i''`, `e_i += fc_i sign(q_i')` (exact for `sdot > 0`, and at rest the friction
//! that starting along the path meets), and the viscous term `v_i sdot` with `v_i = fv_i
//! q_i'`, linear in `sdot`, not in `sdot^2` (the constraint rows bound it: see
//! `crate::constraints::viscous`). Where `q_i' = 0` the joint rests along the path and the
//! static friction may act either way: the coefficients carry `band_i = fc_i`, and the torque
//! rows hold for every friction torque in `[-fc_i, fc_i]` (conservative).
//!
//! [`SpeedReference`] is the speed profile `sdot^2(s)` the viscous term's rows are made exact
//! at (the reference optimum, which the reference solver iterates to).

use super::coeffs::{GenPoint, MAX_DOF, PathCoeffs};
use thiserror::Error;

/// Why joint drives cannot be given to a model.
#[derive(Debug, Clone, PartialEq, Error)]
pub enum DrivesError {
    /// The robot's generalized coordinates are not its joints (or `B != I`).
    #[error(
        "armature and joint friction need a robot whose generalized coordinates are its joints, \
         each driven by one actuator"
    )]
    NotJoints,
    /// A list of the wrong length.
    #[error("{what}: {got} values, expected one per joint ({expected})")]
    Count {
        /// Which list.
        what: &'static str,
        /// Its length.
        got: usize,
        /// The number of joints.
        expected: usize,
    },
    /// A value that is not finite and `>= 0`.
    #[error("{what}[{joint}] = {value}: must be finite and >= 0")]
    Value {
        /// Which list.
        what: &'static str,
        /// The joint.
        joint: usize,
        /// The value.
        value: f64,
    },
}

/// Armature and friction of each joint (module docs); entries from the joint count on are zero.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Drives {
    /// Reflected rotor inertia, kg m^2 (kg).
    pub armature: [f64; MAX_DOF],
    /// Coulomb friction, N m (N).
    pub coulomb: [f64; MAX_DOF],
    /// Viscous friction, N m s/rad (N s/m).
    pub viscous: [f64; MAX_DOF],
}

impl Default for Drives {
    fn default() -> Self {
        Self::NONE
    }
}

impl Drives {
    /// No armature, no friction.
    pub const NONE: Drives = Drives {
        armature: [0.0; MAX_DOF],
        coulomb: [0.0; MAX_DOF],
        viscous: [0.0; MAX_DOF],
    };

    /// Drives of `n` joints from optional lists (one value per joint each, finite and `>= 0`;
    /// a missing list is zero).
    pub fn from_lists(
        n: usize,
        armature: Option<&[f64]>,
        coulomb: Option<&[f64]>,
        viscous: Option<&[f64]>,
    ) -> Result<Self, DrivesError> {
        let mut d = Self::NONE;
        for (what, src, dst) in [
            ("armature", armature, &mut d.armature),
            ("coulomb", coulomb, &mut d.coulomb),
            ("viscous", viscous, &mut d.viscous),
        ] {
            let Some(v) = src else { continue };
            if v.len() != n || n > MAX_DOF {
                return Err(DrivesError::Count {
                    what,
                    got: v.len(),
                    expected: n,
                });
            }
            for (k, &x) in v.iter().enumerate() {
                if !(x.is_finite() && x >= 0.0) {
                    return Err(DrivesError::Value {
                        what,
                        joint: k,
                        value: x,
                    });
                }
                dst[k] = x;
            }
        }
        Ok(d)
    }

    /// Whether every value is zero (then the model's numbers are the robot kind's own, bit for
    /// bit).
    pub fn is_none(&self) -> bool {
        !(self.has_armature() || self.has_coulomb() || self.has_viscous())
    }

    /// Whether any joint has armature.
    pub fn has_armature(&self) -> bool {
        self.armature.iter().any(|&a| a != 0.0)
    }

    /// Whether any joint has Coulomb friction.
    pub fn has_coulomb(&self) -> bool {
        self.coulomb.iter().any(|&f| f != 0.0)
    }

    /// Whether any joint has viscous friction.
    pub fn has_viscous(&self) -> bool {
        self.viscous.iter().any(|&f| f != 0.0)
    }

    /// Whether any joint has friction.
    pub fn has_friction(&self) -> bool {
        self.has_coulomb() || self.has_viscous()
    }

    /// The friction torque of the first `n` joints at velocities `gd` (kinetic: `fc_i
    /// sign(qd_i) + fv_i qd_i`, zero Coulomb friction at `qd_i = 0`) into `out`.
    pub fn friction(&self, n: usize, gd: &[f64], out: &mut [f64]) {
        for i in 0..n.min(MAX_DOF) {
            let v = gd[i];
            let dry = if v > 0.0 {
                self.coulomb[i]
            } else if v < 0.0 {
                -self.coulomb[i]
            } else {
                0.0
            };
            out[i] = dry + self.viscous[i] * v;
        }
    }

    /// Adds the drives' terms along the path to equation (7)'s coefficients at a point whose
    /// joint path is `gp` (module docs): armature into `c` and `d`, Coulomb friction into `e`
    /// (or `band` where the joint rests along the path), viscous friction into `v`. Only the
    /// non-zero terms are added, so that zero drives leave every number as it was.
    pub fn add_path_terms(&self, gp: &GenPoint, out: &mut PathCoeffs) {
        for i in 0..gp.n.min(MAX_DOF) {
            let (a, fc, fv) = (self.armature[i], self.coulomb[i], self.viscous[i]);
            let dq = gp.dg[i];
            if a != 0.0 {
                out.c[i] += a * dq;
                out.d[i] += a * gp.ddg[i];
            }
            if fc != 0.0 {
                if dq > 0.0 {
                    out.e[i] += fc;
                } else if dq < 0.0 {
                    out.e[i] -= fc;
                } else {
                    out.band[i] = fc;
                }
            }
            if fv != 0.0 {
                out.v[i] = fv * dq;
            }
        }
    }
}

/// The floor of a [`SpeedReference`], as a fraction of its largest `sdot^2`.
pub const SPEED_FLOOR: f64 = 1e-6;

/// A speed profile along the path, `x0(s) = sdot^2`, on a grid (linear between its points):
/// where the rows of the viscous friction are exact (`crate::constraints::viscous`). Never
/// below a floor, a thousandth of its largest `sdot` (squared: [`SPEED_FLOOR`]): the rows'
/// slope in `x` grows as `1 / sdot` and their bound at rest is off by `v sdot_floor / 2`, so
/// the floor trades the rows' scaling (which a conic solver notices) against a margin at rest
/// of a thousandth of the largest viscous torque (the profile's ends, at rest, sit on it).
#[derive(Debug, Clone, PartialEq)]
pub struct SpeedReference {
    s: Vec<f64>,
    x: Vec<f64>,
    floor: f64,
}

impl SpeedReference {
    /// The profile `x` (`sdot^2`) at the grid points `s` (strictly increasing, the same
    /// length, at least two); `None` when they are not.
    pub fn new(s: &[f64], x: &[f64]) -> Option<Self> {
        let ok = s.len() >= 2
            && s.len() == x.len()
            && s.iter().all(|v| v.is_finite())
            && s.windows(2).all(|w| w[1] > w[0])
            && x.iter().all(|v| v.is_finite());
        if !ok {
            return None;
        }
        let x: Vec<f64> = x.iter().map(|v| v.max(0.0)).collect();
        let top = x.iter().copied().fold(0.0, f64::max);
        let floor = if top > 0.0 {
            SPEED_FLOOR * top
        } else {
            SPEED_FLOOR
        };
        Some(Self {
            s: s.to_vec(),
            x,
            floor,
        })
    }

    /// `x0(s)`: the profile at `s` (its ends' values outside its grid), at least the floor. At
    /// a grid point, that point's value exactly.
    pub fn at(&self, s: f64) -> f64 {
        let n = self.s.len();
        let k = self.s.partition_point(|&p| p <= s);
        let v = if k == 0 {
            self.x[0]
        } else if k >= n {
            self.x[n - 1]
        } else {
            let (s0, s1) = (self.s[k - 1], self.s[k]);
            let (x0, x1) = (self.x[k - 1], self.x[k]);
            x0 + (x1 - x0) * ((s - s0) / (s1 - s0))
        };
        if v.is_finite() {
            v.max(self.floor)
        } else {
            self.floor
        }
    }

    /// The grid points.
    pub fn s(&self) -> &[f64] {
        &self.s
    }

    /// The profile `sdot^2` at the grid points.
    pub fn x(&self) -> &[f64] {
        &self.x
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn lists_are_checked_and_zero_drives_are_none() {
        assert!(Drives::NONE.is_none());
        let d = Drives::from_lists(2, Some(&[0.1, 0.0]), None, Some(&[0.0, 0.5])).expect("ok");
        assert!(d.has_armature() && !d.has_coulomb() && d.has_viscous());
        assert_eq!(
            Drives::from_lists(2, Some(&[0.1]), None, None),
            Err(DrivesError::Count {
                what: "armature",
                got: 1,
                expected: 2
            })
        );
        assert!(matches!(
            Drives::from_lists(1, None, Some(&[-1.0]), None),
            Err(DrivesError::Value {
                what: "coulomb",
                ..
            })
        ));
        assert!(Drives::from_lists(1, None, None, Some(&[f64::NAN])).is_err());
    }

    #[test]
    fn path_terms_and_friction_follow_the_signs() {
        let d = Drives::from_lists(
            3,
            Some(&[0.1, 0.2, 0.3]),
            Some(&[1.0, 2.0, 3.0]),
            Some(&[0.5; 3]),
        )
        .expect("ok");
        let gp = GenPoint {
            n: 3,
            g: [0.0; MAX_DOF],
            dg: [0.5, -2.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0],
            ddg: [1.0, 1.0, 4.0, 0.0, 0.0, 0.0, 0.0, 0.0],
        };
        let mut c = PathCoeffs::zeros(3, 3);
        d.add_path_terms(&gp, &mut c);
        assert_eq!(&c.c[..3], &[0.05, -0.4, 0.0]);
        assert_eq!(&c.d[..3], &[0.1 * 1.0, 0.2 * 1.0, 0.3 * 4.0]);
        assert_eq!(&c.e[..3], &[1.0, -2.0, 0.0]);
        assert_eq!(&c.band[..3], &[0.0, 0.0, 3.0]);
        assert_eq!(&c.v[..3], &[0.25, -1.0, 0.0]);
        let mut f = [0.0; 3];
        d.friction(3, &[0.2, -0.2, 0.0], &mut f);
        assert_eq!(f, [1.1, -2.1, 0.0]);
    }

    #[test]
    fn a_speed_reference_interpolates_and_keeps_its_floor() {
        let r = SpeedReference::new(&[0.0, 0.5, 1.0], &[0.0, 4.0, 0.0]).expect("valid");
        assert_eq!(r.at(0.5), 4.0);
        assert_eq!(r.at(0.25), 2.0);
        assert_eq!(r.at(0.0), 4e-6);
        assert_eq!(r.at(-1.0), 4e-6);
        assert_eq!(r.at(2.0), 4e-6);
        assert!(SpeedReference::new(&[0.0, 0.0], &[1.0, 1.0]).is_none());
        assert!(SpeedReference::new(&[0.0, 1.0], &[1.0]).is_none());
    }
}
