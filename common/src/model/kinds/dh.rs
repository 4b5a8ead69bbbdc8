//! A serial arm given by its Denavit-Hartenberg table ([`DhTable`]), as UR and most vendors
//! publish one: `robot = { kind = "dh", a, alpha, d, offsets?, masses, coms?, inertias?,
//! tau_max, velocity_limits?, gravity? }` in `launch.toml`.
//!
//! Standard (distal) convention: frame `i` is carried by link `i`, joint `i` turns about
//! `z_{i-1}`, and `T_{i-1,i} = Rz(q_i + offset_i) Tz(d_i) Tx(a_i) Rx(alpha_i)`. The table
//! becomes the same chain a URDF gives ([`ChainSpec`]): body `i`'s frame is frame `i - 1`
//! turned by the joint, so joint `i`'s origin is `Tz(d) Tx(a) Rx(alpha)` of row `i - 1`
//! followed by `Rz(offset_i)`, its axis `z`, and the tool is frame `n`. The dynamics are then
//! those of the spatial arm ([`super::spatial::SpatialArm`], joint-space paths): a DH arm is a serial arm in
//! 3D, told another way.
//!
//! Link `i`'s mass properties are given in DH frame `i` (the convention of UR's published
//! parameters): `coms[i]` its centre of mass (default: the middle of the segment from frame
//! `i - 1`'s origin to frame `i`'s), `inertias[i] = [ixx, iyy, izz, ixy, ixz, iyz]` about the
//! centre of mass (default: a thin uniform rod along that segment). Joints are revolute and
//! unlimited in position; torque limits `+-tau_max`, optional speed limits.

use crate::model::arm3d::Arm3d;
use crate::model::coeffs::MAX_DOF;
use crate::model::spatial::{Mat3, Pose, SpatialInertia, Vec3, inertia_problem};
use crate::model::urdf::{ChainSpec, JointKind, JointLimits, JointModel};
use serde::{Deserialize, Serialize};

/// A DH table with the links' masses and the joints' limits (the `kind = "dh"` robot table).
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct DhTable {
    /// Link lengths along `x_i` (the common normals), m.
    pub a: Vec<f64>,
    /// Link twists about `x_i`, rad.
    pub alpha: Vec<f64>,
    /// Link offsets along `z_{i-1}`, m.
    pub d: Vec<f64>,
    /// Joint angle offsets (`theta_i = q_i + offset_i`), rad; zeros by default.
    #[serde(default)]
    pub offsets: Option<Vec<f64>>,
    /// Link masses, kg (`> 0`).
    pub masses: Vec<f64>,
    /// Centres of mass in DH frame `i`, m.
    #[serde(default)]
    pub coms: Option<Vec<[f64; 3]>>,
    /// Inertias about the centres of mass in DH frame `i`'s axes, `[ixx, iyy, izz, ixy, ixz,
    /// iyz]`, kg m^2.
    #[serde(default)]
    pub inertias: Option<Vec<[f64; 6]>>,
    /// Torque limits `+-tau_max`, N m (`> 0`).
    pub tau_max: Vec<f64>,
    /// Joint speed limits `|qd_i| <= v_i`, rad/s (`> 0`).
    #[serde(default)]
    pub velocity_limits: Option<Vec<f64>>,
    /// Gravity in the base frame (frame 0), m/s^2; `[0, 0, -9.81]` by default.
    #[serde(default)]
    pub gravity: Option<[f64; 3]>,
}

/// What is wrong with a DH table: the key, and what was expected of it.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
#[error("`{key}`: {detail}")]
pub struct DhError {
    /// The table's key (`a`, `masses`, `inertias[2]`, ...).
    pub key: String,
    /// What was wrong.
    pub detail: String,
}

fn problem(key: impl Into<String>, detail: impl Into<String>) -> DhError {
    DhError {
        key: key.into(),
        detail: detail.into(),
    }
}

/// `Tz(d) Tx(a) Rx(alpha)`: DH frame `i` in body `i`'s frame (frame `i - 1` turned by joint `i`).
fn link_transform(a: f64, alpha: f64, d: f64) -> Pose {
    let (s, c) = alpha.sin_cos();
    Pose {
        rot: Mat3::new(1.0, 0.0, 0.0, 0.0, c, -s, 0.0, s, c),
        pos: Vec3::new(a, 0.0, d),
    }
}

fn rz(theta: f64) -> Mat3 {
    let (s, c) = theta.sin_cos();
    Mat3::new(c, -s, 0.0, s, c, 0.0, 0.0, 0.0, 1.0)
}

impl DhTable {
    /// The number of joints, once every list has it.
    fn joint_count(&self) -> Result<usize, DhError> {
        let n = self.a.len();
        if n == 0 || n > MAX_DOF {
            return Err(problem("a", format!("{n} rows; expected 1 to {MAX_DOF}")));
        }
        let lists = [
            ("alpha", Some(self.alpha.len())),
            ("d", Some(self.d.len())),
            ("offsets", self.offsets.as_ref().map(Vec::len)),
            ("masses", Some(self.masses.len())),
            ("coms", self.coms.as_ref().map(Vec::len)),
            ("inertias", self.inertias.as_ref().map(Vec::len)),
            ("tau_max", Some(self.tau_max.len())),
            (
                "velocity_limits",
                self.velocity_limits.as_ref().map(Vec::len),
            ),
        ];
        for (key, len) in lists {
            if let Some(len) = len
                && len != n
            {
                return Err(problem(
                    key,
                    format!("{len} entries; expected {n}, one per row of `a`"),
                ));
            }
        }
        let finite = |key: &str, v: &[f64]| match v.iter().position(|x| !x.is_finite()) {
            Some(k) => Err(problem(
                format!("{key}[{k}]"),
                format!("{}: not finite", v[k]),
            )),
            None => Ok(()),
        };
        finite("a", &self.a)?;
        finite("alpha", &self.alpha)?;
        finite("d", &self.d)?;
        finite("offsets", self.offsets.as_deref().unwrap_or(&[]))?;
        let positive =
            |key: &str, v: &[f64]| match v.iter().position(|x| !(x.is_finite() && *x > 0.0)) {
                Some(k) => Err(problem(
                    format!("{key}[{k}]"),
                    format!("{}: expected a finite value > 0", v[k]),
                )),
                None => Ok(()),
            };
        positive("masses", &self.masses)?;
        positive("tau_max", &self.tau_max)?;
        positive(
            "velocity_limits",
            self.velocity_limits.as_deref().unwrap_or(&[]),
        )?;
        if let Some(g) = self.gravity
            && !g.iter().all(|x| x.is_finite())
        {
            return Err(problem("gravity", format!("{g:?}: not finite")));
        }
        Ok(n)
    }

    /// Link `k`'s inertia about body `k`'s origin, in body `k`'s frame.
    fn body_inertia(&self, k: usize, frame: &Pose) -> Result<SpatialInertia, DhError> {
        let m = self.masses[k];
        // The segment from frame k-1's origin (body k's origin) to frame k's.
        let seg = frame.pos;
        let com = match &self.coms {
            Some(c) => {
                let c = Vec3::from(c[k]);
                if !c.iter().all(|x| x.is_finite()) {
                    return Err(problem(
                        format!("coms[{k}]"),
                        format!("{:?}: not finite", c.as_slice()),
                    ));
                }
                frame.point(&c)
            }
            None => seg * 0.5,
        };
        let ic = match &self.inertias {
            Some(i) => {
                let [xx, yy, zz, xy, xz, yz] = i[k];
                let local = Mat3::new(xx, xy, xz, xy, yy, yz, xz, yz, zz);
                if let Some(why) = inertia_problem(&local) {
                    return Err(problem(format!("inertias[{k}]"), why));
                }
                frame.rot * local * frame.rot.transpose()
            }
            None => {
                let len = seg.norm();
                if len > 0.0 {
                    let u = seg / len;
                    (Mat3::identity() - u * u.transpose()) * (m * len * len / 12.0)
                } else {
                    Mat3::zeros()
                }
            }
        };
        Ok(SpatialInertia::from_com(m, &com, &ic))
    }

    /// The table as the chain a URDF would give.
    pub fn chain(&self) -> Result<ChainSpec, DhError> {
        let n = self.joint_count()?;
        let offset = |k: usize| self.offsets.as_ref().map_or(0.0, |o| o[k]);
        let frames: Vec<Pose> = (0..n)
            .map(|k| link_transform(self.a[k], self.alpha[k], self.d[k]))
            .collect();
        let mut joints = Vec::with_capacity(n);
        let mut inertias = Vec::with_capacity(n);
        for k in 0..n {
            let before = if k == 0 {
                Pose::IDENTITY
            } else {
                frames[k - 1]
            };
            let turn = Pose {
                rot: rz(offset(k)),
                pos: Vec3::zeros(),
            };
            joints.push(JointModel {
                kind: JointKind::Continuous,
                axis: Vec3::new(0.0, 0.0, 1.0),
                origin: before.compose(&turn),
                limits: JointLimits {
                    lower: f64::NEG_INFINITY,
                    upper: f64::INFINITY,
                    effort: self.tau_max[k],
                    velocity: self.velocity_limits.as_ref().map(|v| v[k]),
                    acceleration: None,
                },
                damping: 0.0,
                friction: 0.0,
            });
            inertias.push(self.body_inertia(k, &frames[k])?);
        }
        Ok(ChainSpec {
            name: "dh".into(),
            root: "base".into(),
            tip: "tool".into(),
            joint_names: (1..=n).map(|k| format!("joint{k}")).collect(),
            body_links: (1..=n).map(|k| format!("link{k}")).collect(),
            joints,
            inertias,
            base_inertia: SpatialInertia::ZERO,
            tip_pose: frames[n - 1],
        })
    }

    /// The arm the table describes.
    pub fn arm(&self) -> Result<Arm3d, DhError> {
        let arm = Arm3d::from_spec(self.chain()?);
        Ok(match self.gravity {
            Some(g) => arm.with_gravity(Vec3::from(g)),
            None => arm,
        })
    }
}
