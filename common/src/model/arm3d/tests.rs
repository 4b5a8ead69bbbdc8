//! [`Arm3d`] against the planar chain, against an independent DH model of the UR5e, and
//! against itself (pinocchio's identities: `rnea(q, 0, 0) = g(q) = dV/dq`,
//! `d tau / d qdd = M`, `qd' M qd / 2 = T`, `dE/dt = qd' tau`, forward after inverse dynamics).

use super::*;
use crate::model::chain::MAX_LINKS;
use crate::model::serial::SerialArm;
use crate::sim::integrate::rk4_step;
use nalgebra::{DMatrix, Rotation3, Vector3};
use proptest::prelude::*;

const PLANAR: &str = include_str!("../../../../assets/urdf/planar3.urdf");
const UR5E: &str = include_str!("../../../../assets/urdf/ur5e.urdf");

fn planar() -> Arm3d {
    Arm3d::from_urdf_str(PLANAR, None).expect("planar3.urdf loads")
}

fn ur5e() -> Arm3d {
    Arm3d::from_urdf_str(UR5E, None).expect("ur5e.urdf loads")
}

/// A slider along a tilted z, an arm on it, a payload on a fixed joint (or, for `extra =
/// true`, on a revolute joint to be held at 0), a wrist after it: prismatic joints, rotated
/// origins and inertial frames, and a fixed joint inside the chain.
fn rig(extra: bool) -> Arm3d {
    let kind = if extra {
        r#"type="revolute"><limit lower="-1" upper="1" effort="5" velocity="1"/><axis xyz="0.6 0 0.8"/>"#
    } else {
        r#"type="fixed">"#
    };
    let xml = format!(
        r#"<robot name="rig">
  <link name="base"/>
  <link name="slider"><inertial><origin xyz="0.02 -0.01 0.05" rpy="0.2 0.1 -0.3"/><mass value="3"/>
    <inertia ixx="0.05" ixy="0.002" ixz="-0.001" iyy="0.04" iyz="0.003" izz="0.03"/></inertial></link>
  <link name="arm"><inertial><origin xyz="0.2 0.01 -0.02" rpy="-0.4 0.3 0.9"/><mass value="1.2"/>
    <inertia ixx="0.004" ixy="0.0002" ixz="0" iyy="0.03" iyz="-0.0004" izz="0.031"/></inertial></link>
  <link name="payload"><inertial><origin xyz="0.05 -0.03 0.02" rpy="1.1 -0.2 0.4"/><mass value="0.8"/>
    <inertia ixx="0.002" ixy="0" ixz="0.0001" iyy="0.003" iyz="0" izz="0.0025"/></inertial></link>
  <link name="hand"><inertial><origin xyz="0 0.04 0.01" rpy="0 0 0"/><mass value="0.3"/>
    <inertia ixx="0.0004" ixy="0" ixz="0" iyy="0.0003" iyz="0" izz="0.0005"/></inertial></link>
  <link name="tool"/>
  <joint name="slide" type="prismatic"><parent link="base"/><child link="slider"/>
    <origin xyz="0.1 0 0.2" rpy="0.3 -0.2 0.1"/><axis xyz="0 0 1"/>
    <limit lower="-0.5" upper="0.5" effort="200" velocity="1"/></joint>
  <joint name="shoulder" type="revolute"><parent link="slider"/><child link="arm"/>
    <origin xyz="0 0.05 0.1" rpy="0.3 -0.2 0.5"/><axis xyz="0 1 0"/>
    <limit lower="-3" upper="3" effort="50" velocity="2"/></joint>
  <joint name="extra" {kind}<parent link="arm"/><child link="payload"/>
    <origin xyz="0.4 0.05 -0.1" rpy="0.7 0.1 -0.4"/></joint>
  <joint name="wrist" type="continuous"><parent link="payload"/><child link="hand"/>
    <origin xyz="0.1 0 0.03" rpy="0 0.5 0"/><axis xyz="1 0 0"/>
    <limit effort="5" velocity="3"/></joint>
  <joint name="tool_joint" type="fixed"><parent link="hand"/><child link="tool"/>
    <origin xyz="0 0.08 0" rpy="0.2 0 0"/></joint>
</robot>"#
    );
    Arm3d::from_urdf_str(&xml, None).expect("rig loads")
}

/// A small deterministic generator (xorshift64*), so failures reproduce.
struct Rng(u64);

impl Rng {
    fn uniform(&mut self, lo: f64, hi: f64) -> f64 {
        self.0 ^= self.0 >> 12;
        self.0 ^= self.0 << 25;
        self.0 ^= self.0 >> 27;
        let u = (self.0.wrapping_mul(0x2545_F491_4F6C_DD1D) >> 11) as f64 / (1u64 << 53) as f64;
        lo + (hi - lo) * u
    }

    fn vec(&mut self, scale: f64) -> [f64; MAX_DOF] {
        std::array::from_fn(|_| self.uniform(-scale, scale))
    }
}

fn amax(a: &[f64]) -> f64 {
    a.iter().fold(0.0, |m, x| m.max(x.abs()))
}

fn id(arm: &Arm3d, ws: &mut Arm3dWorkspace, q: &[f64], qd: &[f64], qdd: &[f64]) -> [f64; MAX_DOF] {
    let mut tau = [0.0; MAX_DOF];
    arm.inverse_dynamics(ws, q, qd, qdd, &mut tau);
    tau
}

/// The URDF of launch.toml's `arm3-joint` arm gives the planar chain's torques, energy,
/// tool pose and Jacobian (its `(x, y)` is the URDF's `(x, z)`, its angle is about `-y`).
#[test]
fn planar_urdf_matches_planar_chain() {
    let arm = planar();
    let chain = SerialArm::uniform(
        &[0.5, 0.4, 0.3],
        &[2.0, 1.5, 1.0],
        &[60.0, 40.0, 20.0],
        9.81,
    )
    .expect("arm3")
    .chain;
    assert_eq!(arm.n(), 3);
    assert_eq!(&arm.tau_max()[..3], &[60.0, 40.0, 20.0]);
    assert_eq!(arm.limits(0).velocity, None);
    let mut ws = arm.workspace();
    let mut rng = Rng(7);
    let (mut worst, mut worst_e, mut worst_k) = (0.0f64, 0.0f64, 0.0f64);
    for _ in 0..500 {
        let (q, qd, qdd) = (rng.vec(3.2), rng.vec(3.0), rng.vec(10.0));
        for g in [1.0, 0.0] {
            let mut t3 = [0.0; MAX_DOF];
            arm.rnea(&mut ws, &q, &qd, &qdd, &(arm.gravity() * g), &mut t3);
            let mut t2 = [0.0; MAX_LINKS];
            chain.rnea(&q, &qd, &qdd, g, &mut t2);
            let diff: Vec<f64> = (0..3).map(|k| t3[k] - t2[k]).collect();
            worst = worst.max(amax(&diff) / amax(&t2[..3]));
        }
        let (k3, p3) = arm.energy(&q, &qd);
        let (k2, p2) = chain.energy(&q, &qd);
        worst_e = worst_e.max((k3 - k2).abs().max((p3 - p2).abs()) / (k2.abs() + p2.abs()));
        let mut jac = Jacobian::zeros();
        let tool = arm.jacobian(&q, &mut jac);
        let pose = chain.tool_pose(&q);
        let mut j2 = [[0.0; MAX_LINKS]; 3];
        chain.tool_jacobian(&q, &mut j2);
        let (s, c) = pose.theta.sin_cos();
        let kin = [
            tool.pos.x - pose.p[0],
            tool.pos.y,
            tool.pos.z - pose.p[1],
            tool.rot[(0, 0)] - c,
            tool.rot[(2, 0)] - s,
        ];
        let mut jd = [0.0; 9];
        for k in 0..3 {
            jd[3 * k] = jac[(0, k)] - j2[0][k];
            jd[3 * k + 1] = jac[(2, k)] - j2[1][k];
            jd[3 * k + 2] = jac[(4, k)] + j2[2][k];
        }
        worst_k = worst_k.max(amax(&kin)).max(amax(&jd));
    }
    eprintln!(
        "planar: torque rel {worst:.1e}, energy rel {worst_e:.1e}, kinematics abs {worst_k:.1e}"
    );
    assert!(worst < 1e-12, "torque relative error {worst}");
    assert!(worst_e < 1e-12, "energy relative error {worst_e}");
    assert!(worst_k < 1e-14, "kinematics error {worst_k}");
}

/// Standard DH (`A_i = Rz(q_i) Tz(d_i) Tx(a_i) Rx(alpha_i)`) with UR's published UR5e
/// parameters and centres of mass, written independently of the URDF: the URDF's tool frame
/// and every body's centre of mass agree with it.
#[test]
fn ur5e_matches_published_dh_model() {
    let arm = ur5e();
    let d = [0.1625, 0.0, 0.0, 0.1333, 0.0997, 0.0996];
    let a = [0.0, -0.425, -0.3922, 0.0, 0.0, 0.0];
    let h = std::f64::consts::FRAC_PI_2;
    let alpha = [h, 0.0, 0.0, h, -h, 0.0];
    // UR's centres of mass in DH frame i.
    let com = [
        [0.0, -0.02561, 0.00193],
        [0.2125, 0.0, 0.11336],
        [0.15, 0.0, 0.0265],
        [0.0, -0.0018, 0.01634],
        [0.0, 0.0018, 0.01634],
        [0.0, 0.0, -0.001159],
    ];
    let mut rng = Rng(11);
    let mut worst = 0.0f64;
    for _ in 0..200 {
        let q = rng.vec(3.2);
        let mut frames = [Pose::IDENTITY; MAX_DOF + 1];
        let tool = arm.link_frames(&q, &mut frames);
        let mut t = Pose::IDENTITY;
        for i in 0..6 {
            let rz = Rotation3::from_axis_angle(&Vector3::z_axis(), q[i]).into_inner();
            let rx = Rotation3::from_axis_angle(&Vector3::x_axis(), alpha[i]).into_inner();
            let a_i = Pose {
                rot: rz * rx,
                pos: rz * Vector3::new(a[i], 0.0, d[i]),
            };
            t = t.compose(&a_i);
            let c_dh = t.point(&Vector3::from(com[i]));
            let c_urdf = frames[i + 1].point(&arm.body_inertia(i).com());
            worst = worst.max((c_dh - c_urdf).amax());
        }
        worst = worst
            .max((t.pos - tool.pos).amax())
            .max((t.rot - tool.rot).amax());
    }
    eprintln!("ur5e vs DH: {worst:.1e}");
    assert!(worst < 1e-14, "{worst}");
}

#[test]
fn ur5e_loads_with_published_limits_and_masses() {
    let arm = ur5e();
    let spec = arm.spec();
    assert_eq!(arm.n(), 6);
    assert_eq!(
        spec.joint_names,
        [
            "shoulder_pan_joint",
            "shoulder_lift_joint",
            "elbow_joint",
            "wrist_1_joint",
            "wrist_2_joint",
            "wrist_3_joint"
        ]
    );
    assert_eq!(
        (spec.root.as_str(), spec.tip.as_str()),
        ("base_link", "tool0")
    );
    assert_eq!(
        &arm.tau_max()[..6],
        &[150.0, 150.0, 150.0, 28.0, 28.0, 28.0]
    );
    let masses = [3.761, 8.058, 2.846, 1.37, 1.3, 0.365];
    for k in 0..6 {
        let l = arm.limits(k);
        assert_eq!(arm.joints()[k].kind, JointKind::Revolute);
        assert_eq!(l.velocity, Some(std::f64::consts::PI));
        assert_eq!(l.acceleration, None);
        let range = if k == 2 {
            std::f64::consts::PI
        } else {
            std::f64::consts::TAU
        };
        assert_eq!((l.lower, l.upper), (-range, range));
        assert_eq!(arm.body_inertia(k).mass, masses[k]);
    }
    assert_eq!(spec.base_inertia.mass, 4.0);
    let mut arm = arm;
    arm.set_acceleration_limit(1, Some(4.0));
    arm.set_velocity_limit(1, None);
    assert_eq!(
        (arm.limits(1).acceleration, arm.limits(1).velocity),
        (Some(4.0), None)
    );
    let path = concat!(env!("CARGO_MANIFEST_DIR"), "/../assets/urdf/ur5e.urdf");
    assert_eq!(
        Arm3d::from_urdf_file(path, Some("tool0"))
            .expect("file loads")
            .n(),
        6
    );
    assert!(matches!(
        Arm3d::from_urdf_file("/nonexistent/arm.urdf", None),
        Err(UrdfLoadError::Io { path, .. }) if path == "/nonexistent/arm.urdf"
    ));
}

/// A fixed joint merged into its body gives the torques of the same arm with that joint made
/// revolute and held at rest at 0 (with the other joints' torques unchanged).
#[test]
fn merged_fixed_joint_equals_joint_held_at_zero() {
    let (merged, held) = (rig(false), rig(true));
    assert_eq!((merged.n(), held.n()), (3, 4));
    let (mut w1, mut w2) = (merged.workspace(), held.workspace());
    let mut rng = Rng(3);
    let mut worst = 0.0f64;
    for _ in 0..200 {
        let (q, qd, qdd) = (rng.vec(2.0), rng.vec(2.0), rng.vec(5.0));
        let ext = |v: &[f64; MAX_DOF]| {
            let mut e = [0.0; MAX_DOF];
            (e[0], e[1], e[3]) = (v[0], v[1], v[2]);
            e
        };
        let t1 = id(&merged, &mut w1, &q, &qd, &qdd);
        let t2 = id(&held, &mut w2, &ext(&q), &ext(&qd), &ext(&qdd));
        let diff = [t1[0] - t2[0], t1[1] - t2[1], t1[2] - t2[3]];
        worst = worst.max(amax(&diff) / amax(&t1[..3]));
        let (e1, e2) = (merged.energy(&q, &qd), held.energy(&ext(&q), &ext(&qd)));
        worst = worst.max((e1.0 - e2.0).abs().max((e1.1 - e2.1).abs()) / (e1.0.abs() + e1.1.abs()));
        let (p1, p2) = (
            merged.forward_kinematics(&q),
            held.forward_kinematics(&ext(&q)),
        );
        worst = worst
            .max((p1.pos - p2.pos).amax())
            .max((p1.rot - p2.rot).amax());
    }
    eprintln!("merged vs held: {worst:.1e}");
    assert!(worst < 1e-12, "{worst}");
}

/// Checks every identity at `(q, qd, qdd)`; returns the largest relative error of each:
/// (gravity vs dV/dq, M vs RNEA columns, symmetry, kinetic energy, dE/dt vs power,
/// forward after inverse dynamics).
fn identities(arm: &Arm3d, q: &[f64], qd: &[f64], qdd: &[f64]) -> [f64; 6] {
    let n = arm.n();
    let mut ws = arm.workspace();
    let zero = [0.0; MAX_DOF];
    // rnea(q, 0, 0) = g(q) = dV/dq (central differences, step 1e-6).
    let mut g = [0.0; MAX_DOF];
    arm.gravity_torque(&mut ws, q, &mut g);
    let hstep = 1e-6;
    let mut dv = [0.0; MAX_DOF];
    for j in 0..n {
        let (mut qp, mut qm) = ([0.0; MAX_DOF], [0.0; MAX_DOF]);
        qp[..n].copy_from_slice(&q[..n]);
        qm[..n].copy_from_slice(&q[..n]);
        qp[j] += hstep;
        qm[j] -= hstep;
        dv[j] = (arm.energy(&qp, &zero).1 - arm.energy(&qm, &zero).1) / (2.0 * hstep);
    }
    let e_grav = (0..n).map(|j| (g[j] - dv[j]).abs()).fold(0.0, f64::max) / amax(&g[..n]);
    // d tau / d qdd = M: RNEA with unit qdd minus the bias, at the same (q, qd), with gravity.
    let mut m = MassMatrix::zeros();
    arm.mass_matrix(&mut ws, q, &mut m);
    let bias = id(arm, &mut ws, q, qd, &zero);
    let mut cols = DMatrix::<f64>::zeros(n, n);
    for j in 0..n {
        let mut e = [0.0; MAX_DOF];
        e[j] = 1.0;
        let t = id(arm, &mut ws, q, qd, &e);
        for i in 0..n {
            cols[(i, j)] = t[i] - bias[i];
        }
    }
    let mn = DMatrix::from_fn(n, n, |i, j| m[(i, j)]);
    let scale = mn.amax();
    let e_cols = (&mn - &cols).amax() / scale;
    let e_sym = (&cols - cols.transpose()).amax() / scale;
    // Kinetic energy qd' M qd / 2.
    let v = nalgebra::DVector::from_column_slice(&qd[..n]);
    let quad = 0.5 * v.dot(&(&mn * &v));
    let e_kin = (quad - arm.energy(q, qd).0).abs() / quad.abs().max(1e-300);
    // dE/dt = qd' tau along q(t) = q + qd t + qdd t^2 / 2 (central differences, step 1e-6).
    let tau = id(arm, &mut ws, q, qd, qdd);
    let energy_at = |t: f64| {
        let (mut qq, mut vv) = ([0.0; MAX_DOF], [0.0; MAX_DOF]);
        for k in 0..n {
            qq[k] = q[k] + qd[k] * t + 0.5 * qdd[k] * t * t;
            vv[k] = qd[k] + qdd[k] * t;
        }
        let (k, p) = arm.energy(&qq, &vv);
        k + p
    };
    let de = (energy_at(hstep) - energy_at(-hstep)) / (2.0 * hstep);
    let power: f64 = (0..n).map(|k| tau[k] * qd[k]).sum();
    let power_scale: f64 = (0..n).map(|k| (tau[k] * qd[k]).abs()).sum();
    let e_pow = (de - power).abs() / power_scale;
    // Forward dynamics inverts inverse dynamics.
    let mut back = [0.0; MAX_DOF];
    assert!(
        arm.forward_dynamics(&mut ws, q, qd, &tau, &mut back),
        "M not PD at {q:?}"
    );
    let e_fd = (0..n).map(|k| (back[k] - qdd[k]).abs()).fold(0.0, f64::max) / amax(&qdd[..n]);
    [e_grav, e_cols, e_sym, e_kin, e_pow, e_fd]
}

/// The identities on all three arms at random states, with their measured worst errors.
#[test]
fn dynamics_identities_hold() {
    let bounds = [1e-8, 1e-13, 1e-13, 1e-13, 1e-8, 1e-10];
    for (name, arm) in [("planar3", planar()), ("ur5e", ur5e()), ("rig", rig(false))] {
        let mut rng = Rng(42);
        let mut worst = [0.0f64; 6];
        for _ in 0..200 {
            let (q, qd, qdd) = (rng.vec(3.2), rng.vec(2.0), rng.vec(5.0));
            let e = identities(&arm, &q, &qd, &qdd);
            for i in 0..6 {
                worst[i] = worst[i].max(e[i]);
            }
        }
        eprintln!(
            "{name}: grav {:.1e} M-cols {:.1e} sym {:.1e} kin {:.1e} power {:.1e} fd {:.1e}",
            worst[0], worst[1], worst[2], worst[3], worst[4], worst[5]
        );
        for i in 0..6 {
            assert!(
                worst[i] < bounds[i],
                "{name}: identity {i}: {:e} >= {:e}",
                worst[i],
                bounds[i]
            );
        }
    }
}

/// The Jacobian's columns are the tool's velocity for unit joint rates (central differences
/// of the forward kinematics; the angular part from `R(q + h) R(q - h)^T`).
#[test]
fn jacobian_matches_finite_differences() {
    for arm in [ur5e(), rig(false)] {
        let n = arm.n();
        let mut rng = Rng(5);
        let mut worst = 0.0f64;
        for _ in 0..50 {
            let q = rng.vec(3.0);
            let mut jac = Jacobian::zeros();
            arm.jacobian(&q, &mut jac);
            let h = 1e-6;
            for k in 0..n {
                let (mut qp, mut qm) = (q, q);
                qp[k] += h;
                qm[k] -= h;
                let (pp, pm) = (arm.forward_kinematics(&qp), arm.forward_kinematics(&qm));
                let v = (pp.pos - pm.pos) / (2.0 * h);
                let dr = pp.rot * pm.rot.transpose();
                let w = Vector3::new(
                    dr[(2, 1)] - dr[(1, 2)],
                    dr[(0, 2)] - dr[(2, 0)],
                    dr[(1, 0)] - dr[(0, 1)],
                ) / (4.0 * h);
                for r in 0..3 {
                    worst = worst
                        .max((jac[(r, k)] - v[r]).abs())
                        .max((jac[(r + 3, k)] - w[r]).abs());
                }
            }
            for k in n..MAX_DOF {
                assert_eq!(jac.column(k).amax(), 0.0);
            }
        }
        eprintln!("jacobian vs fd: {worst:.1e}");
        assert!(worst < 1e-8, "{worst}");
    }
}

/// `J'(q, qd) qd` (the tool's acceleration at zero joint acceleration, the bias of a
/// task-space path's `q''`) against `(J(q + h qd) - J(q - h qd)) / 2h * qd`, on the UR5e and on
/// the rig with its prismatic joint.
#[test]
fn jacobian_rate_matches_finite_differences() {
    for arm in [ur5e(), rig(false)] {
        let n = arm.n();
        let mut rng = Rng(17);
        let mut worst = 0.0f64;
        for _ in 0..50 {
            let q = rng.vec(3.0);
            let qd = rng.vec(2.0);
            let bias = crate::model::tool_path::jacobian_dot_times(&arm, &q, &qd);
            let h = 1e-6;
            let (mut qp, mut qm) = (q, q);
            for k in 0..n {
                qp[k] += h * qd[k];
                qm[k] -= h * qd[k];
            }
            let (mut jp, mut jm) = (Jacobian::zeros(), Jacobian::zeros());
            arm.jacobian(&qp, &mut jp);
            arm.jacobian(&qm, &mut jm);
            let qdv =
                nalgebra::SVector::<f64, MAX_DOF>::from_fn(|i, _| if i < n { qd[i] } else { 0.0 });
            let fd = (jp - jm) / (2.0 * h) * qdv;
            for r in 0..6 {
                worst = worst.max((bias[r] - fd[r]).abs() / (1.0 + fd[r].abs()));
            }
        }
        eprintln!("J' qd vs fd: {worst:.1e}");
        assert!(worst < 1e-7, "{worst}");
    }
}

/// With `tau = 0` the motion conserves energy; the plant's RK4 step's drift over 1 s falls by
/// about 2^4 = 16 when the step is halved.
#[test]
fn free_motion_conserves_energy_to_fourth_order() {
    let arm = ur5e();
    let n = arm.n();
    let mut ws = arm.workspace();
    let q0 = [0.3, -1.2, 1.0, -0.5, 0.8, 0.2];
    let v0 = [0.5, 1.0, -1.5, 2.0, -1.0, 3.0];
    let drift = |dt: f64, ws: &mut Arm3dWorkspace| {
        let zero = [0.0; MAX_DOF];
        let (mut q, mut v) = ([0.0; MAX_DOF], [0.0; MAX_DOF]);
        q[..n].copy_from_slice(&q0);
        v[..n].copy_from_slice(&v0);
        let (k, p) = arm.energy(&q0, &v0);
        let e0 = k + p;
        let steps = (1.0 / dt).round() as usize;
        let mut worst = 0.0f64;
        for _ in 0..steps {
            rk4_step(&mut q, &mut v, n, dt, |q, v| {
                let mut qdd = [0.0; MAX_DOF];
                if arm.forward_dynamics(ws, &q[..n], &v[..n], &zero, &mut qdd) {
                    Ok(qdd)
                } else {
                    Err("a singular mass matrix")
                }
            })
            .expect("regular configuration during the run");
            let (k, p) = arm.energy(&q[..n], &v[..n]);
            worst = worst.max((k + p - e0).abs());
        }
        worst / e0.abs()
    };
    let (coarse, fine) = (drift(4e-3, &mut ws), drift(2e-3, &mut ws));
    eprintln!(
        "energy drift over 1 s: dt 4 ms {coarse:.2e}, 2 ms {fine:.2e}, ratio {:.1}",
        coarse / fine
    );
    assert!(fine < 1e-6, "{fine}");
    assert!(
        (12.0..20.0).contains(&(coarse / fine)),
        "ratio {}",
        coarse / fine
    );
}

/// A vertical slider with an arm held still: `tau = (m1 + m2)(qdd + g)` in closed form.
#[test]
fn vertical_slider_closed_form() {
    let xml = r#"<robot name="lift"><link name="base"/>
      <link name="carriage"><inertial><origin xyz="0.1 0.2 0.3"/><mass value="2.5"/>
        <inertia ixx="0.1" ixy="0" ixz="0" iyy="0.1" iyz="0" izz="0.1"/></inertial></link>
      <link name="arm"><inertial><origin xyz="0.3 0 0"/><mass value="1.5"/>
        <inertia ixx="0.01" ixy="0" ixz="0" iyy="0.05" iyz="0" izz="0.05"/></inertial></link>
      <joint name="lift" type="prismatic"><parent link="base"/><child link="carriage"/>
        <axis xyz="0 0 1"/><limit lower="0" upper="1" effort="500" velocity="1"/></joint>
      <joint name="swing" type="revolute"><parent link="carriage"/><child link="arm"/>
        <axis xyz="0 1 0"/><limit lower="-3" upper="3" effort="50" velocity="1"/></joint>
    </robot>"#;
    let arm = Arm3d::from_urdf_str(xml, None).expect("lift loads");
    let mut ws = arm.workspace();
    let tau = id(&arm, &mut ws, &[0.4, 0.7], &[0.3, 0.0], &[1.5, 0.0]);
    let expect = 4.0 * (1.5 + 9.81);
    assert!(
        (tau[0] - expect).abs() < 1e-12 * expect,
        "{} vs {expect}",
        tau[0]
    );
    // The swing joint holds the arm against gravity plus the lift's acceleration: turning by
    // 0.7 about +y puts the centre at 0.3 (cos 0.7, 0, -sin 0.7), where the weight's moment
    // about +y is +0.3 cos(0.7) m2 (g + qdd1); the joint supplies its negative.
    let hold = -1.5 * (1.5 + 9.81) * 0.3 * 0.7f64.cos();
    assert!(
        (tau[1] - hold).abs() < 1e-12 * hold.abs(),
        "{} vs {hold}",
        tau[1]
    );
}

proptest! {
    #![proptest_config(ProptestConfig::with_cases(200))]
    /// The UR5e's mass matrix is symmetric positive definite anywhere, and forward dynamics
    /// inverts inverse dynamics there.
    #[test]
    fn ur5e_mass_matrix_positive_definite(
        q in prop::array::uniform6(-7.0..7.0f64),
        qd in prop::array::uniform6(-3.2..3.2f64),
        qdd in prop::array::uniform6(-10.0..10.0f64),
    ) {
        let arm = ur5e();
        let mut ws = arm.workspace();
        let mut m = MassMatrix::zeros();
        arm.mass_matrix(&mut ws, &q, &mut m);
        let m6 = DMatrix::from_fn(6, 6, |i, j| m[(i, j)]);
        prop_assert!((&m6 - m6.transpose()).amax() == 0.0);
        let min_eig = m6.symmetric_eigenvalues().min();
        prop_assert!(min_eig > 1e-5, "smallest eigenvalue {min_eig}");
        let tau = id(&arm, &mut ws, &q, &qd, &qdd);
        let mut back = [0.0; MAX_DOF];
        prop_assert!(arm.forward_dynamics(&mut ws, &q, &qd, &tau, &mut back));
        for k in 0..6 {
            prop_assert!((back[k] - qdd[k]).abs() < 1e-9 * (1.0 + amax(&qdd)), "{k}: {} vs {}", back[k], qdd[k]);
        }
    }
}

/// Non-finite inputs give `false` from forward dynamics, not a panic or a garbage `qdd`.
#[test]
fn forward_dynamics_reports_non_finite_input() {
    let arm = ur5e();
    let mut ws = arm.workspace();
    let mut qdd = [7.0; MAX_DOF];
    let mut q = [0.1; MAX_DOF];
    q[2] = f64::NAN;
    assert!(!arm.forward_dynamics(&mut ws, &q, &[0.0; MAX_DOF], &[0.0; MAX_DOF], &mut qdd));
    let tau = [f64::INFINITY; MAX_DOF];
    assert!(!arm.forward_dynamics(&mut ws, &[0.1; MAX_DOF], &[0.0; MAX_DOF], &tau, &mut qdd));
    assert_eq!(qdd, [7.0; MAX_DOF]);
}
