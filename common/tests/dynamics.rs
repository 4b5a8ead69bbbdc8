//! Path dynamics and robot models: finite differences, identities between algorithms, energy
//! conservation, and the typed kinematic errors.

use common::model::chain::MAX_LINKS;
use common::model::{DualArm, DualArmParams};
use common::model::{KinematicsError, MAX_DOF, Model, PathCoeffs, check_path_kinematics};
use common::model::{PathSpace, PlanarArm, SerialArm};
use common::path::{Line, Path, PathPoint, Shape, Spline};
use common::sim::integrate::rk4_step;

fn paper_model() -> Model {
    Model::dual_arm(DualArm::paper())
}

fn serial3_task() -> Model {
    let mut arm = SerialArm::uniform(
        &[0.5, 0.4, 0.2],
        &[2.0, 1.5, 0.5],
        &[60.0, 40.0, 15.0],
        9.81,
    )
    .expect("arm");
    arm.elbow = 1.0;
    Model::planar(arm, PathSpace::Task)
}

fn serial_task_path() -> Path {
    Path::new(
        Shape::Line(Line {
            start: vec![0.6, 0.3, 0.4],
            end: vec![0.3, 0.6, 1.2],
        }),
        0.0,
        1.0,
    )
    .expect("path")
}

/// A task-space spline for the dual arm (payload pose waypoints).
fn task_spline() -> Path {
    let wps = vec![
        vec![0.0, 1.0, 0.0],
        vec![0.1, 0.8, 0.2],
        vec![0.05, 0.6, 0.4],
        vec![0.2, 0.45, 0.5],
    ];
    Path::new(Shape::Spline(Spline::new(&wps).expect("spline")), 0.0, 1.0).expect("path")
}

/// The 3-link serial arm with joint-space paths.
fn serial3_joint() -> Model {
    let mut model = serial3_task();
    model.kind_mut::<PlanarArm>().expect("a planar arm").space = PathSpace::Joint;
    model
}

/// A joint-space spline for the serial arm.
fn joint_spline() -> Path {
    let wps = vec![
        vec![0.0, 0.3, -0.2],
        vec![0.5, 0.6, 0.1],
        vec![1.0, 0.2, 0.6],
        vec![1.4, -0.2, 0.9],
    ];
    Path::new(Shape::Spline(Spline::new(&wps).expect("spline")), 0.0, 1.0).expect("path")
}

/// Generalized coordinates along a path, as a function of s (for finite differences).
fn gen_at(model: &Model, path: &Path, s: f64) -> [f64; MAX_DOF] {
    let mut p = PathPoint::zeros(path.dim());
    path.eval(s, &mut p);
    model.gen_on_path(&p, s).expect("on path").g
}

/// Joint angles along a path (both arms for the dual arm).
fn joints_at(model: &Model, path: &Path, s: f64) -> ([f64; 12], [f64; 12]) {
    let mut p = PathPoint::zeros(path.dim());
    path.eval(s, &mut p);
    let gp = model.gen_on_path(&p, s).expect("on path");
    let mut q = [0.0; 12];
    let mut qd = [0.0; 12];
    model
        .joints_from_gen(&gp.g, &gp.dg, &mut q, &mut qd)
        .expect("joints");
    (q, qd) // qd here is q'(s): joint rates per unit sdot
}

#[test]
fn joint_derivatives_through_inverse_kinematics_match_finite_differences() {
    let h = 1e-5;
    for (model, path) in [
        (paper_model(), Path::paper_line()),
        (paper_model(), Path::paper_circle()),
        (serial3_task(), serial_task_path()),
    ] {
        for i in 0..=20 {
            let s = i as f64 / 20.0;
            let (_, dq) = joints_at(&model, &path, s);
            let (qp, _) = joints_at(&model, &path, s + h);
            let (qm, _) = joints_at(&model, &path, s - h);
            for k in 0..model.joints() {
                let fd1 = (qp[k] - qm[k]) / (2.0 * h);
                assert!(
                    (fd1 - dq[k]).abs() < 1e-6 * (1.0 + dq[k].abs()),
                    "q' joint {k} s={s}: fd {fd1} vs {}",
                    dq[k]
                );
            }
            if model.kind::<PlanarArm>().is_some() {
                let mut p = PathPoint::zeros(path.dim());
                path.eval(s, &mut p);
                let gp = model.gen_on_path(&p, s).expect("on path");
                let gpp = gen_at(&model, &path, s + h);
                let gpm = gen_at(&model, &path, s - h);
                for k in 0..model.n() {
                    let fd2 = (gpp[k] - 2.0 * gp.g[k] + gpm[k]) / (h * h);
                    assert!(
                        (fd2 - gp.ddg[k]).abs() < 1e-3 * (1.0 + gp.ddg[k].abs()),
                        "q'' {k} s={s}: fd {fd2} vs {}",
                        gp.ddg[k]
                    );
                }
            }
        }
    }
}

/// Dual-arm joint q''(s): differentiate q'(s) = J^-1 f' numerically and compare with the
/// joint accelerations implied by the model at sdot = 1, sddot = 0.
#[test]
fn dual_arm_joint_second_derivative_matches_finite_differences() {
    let model = paper_model();
    let d = model.kind::<DualArm>().expect("the dual arm");
    let path = Path::paper_circle();
    let h = 1e-5;
    for i in 0..=10 {
        let s = 0.05 + 0.09 * i as f64;
        let (q, dq) = joints_at(&model, &path, s);
        let (_, dqp) = joints_at(&model, &path, s + h);
        let (_, dqm) = joints_at(&model, &path, s - h);
        // Analytic q'' = J^-1 (f'' - Jdot q') per arm, from the chain's acceleration bias.
        let p = path.at(s);
        for a in 0..2 {
            let ch = &d.arms[a];
            let qa = &q[3 * a..3 * a + 3];
            let dqa = &dq[3 * a..3 * a + 3];
            let (_, bias) = ch.tool_rates(qa, dqa);
            let mut jac = [[0.0; MAX_LINKS]; 3];
            ch.tool_jacobian(qa, &mut jac);
            let j = nalgebra::Matrix3::from_fn(|r, c| jac[r][c]);
            let rhs =
                nalgebra::Vector3::new(p.ddx[0] - bias[0], p.ddx[1] - bias[1], p.ddx[2] - bias[2]);
            let ddq = j.try_inverse().expect("regular") * rhs;
            for k in 0..3 {
                let fd = (dqp[3 * a + k] - dqm[3 * a + k]) / (2.0 * h);
                assert!(
                    (fd - ddq[k]).abs() < 1e-5 * (1.0 + ddq[k].abs()),
                    "arm {a} q''{k} s={s}: fd {fd} vs {}",
                    ddq[k]
                );
            }
        }
    }
}

/// c, d, e against the inverse dynamics of a numerically differentiated motion s(t):
/// ID(g, gd, gdd) = c sddot + d sdot^2 + e with gd, gdd from finite differences of g(s(t)).
#[test]
fn path_coefficients_match_finite_difference_motion() {
    for (model, path) in [
        (paper_model(), Path::paper_line()),
        (paper_model(), Path::paper_circle()),
        (paper_model(), task_spline()),
        (serial3_task(), serial_task_path()),
        (serial3_joint(), joint_spline()),
    ] {
        let n = model.n();
        let mut coeffs = PathCoeffs::zeros(n, model.m());
        for i in 0..=10 {
            let s0 = 0.02 + 0.096 * i as f64;
            let (v, acc) = (3.0, -7.0);
            let s_of = |t: f64| s0 + v * t + 0.5 * acc * t * t;
            let h = 1e-5;
            let (gm, g0, gp) = (
                gen_at(&model, &path, s_of(-h)),
                gen_at(&model, &path, s0),
                gen_at(&model, &path, s_of(h)),
            );
            let mut gd = [0.0; MAX_DOF];
            let mut gdd = [0.0; MAX_DOF];
            for k in 0..n {
                gd[k] = (gp[k] - gm[k]) / (2.0 * h);
                gdd[k] = (gp[k] - 2.0 * g0[k] + gm[k]) / (h * h);
            }
            let mut id = [0.0; MAX_DOF];
            model
                .inverse_dynamics(&g0, &gd, &gdd, 1.0, s0, &mut id)
                .expect("id");
            model.path_coeffs(&path, s0, &mut coeffs).expect("coeffs");
            for k in 0..n {
                let lhs = coeffs.c[k] * acc + coeffs.d[k] * v * v + coeffs.e[k];
                assert!(
                    (lhs - id[k]).abs() < 1e-4 * (1.0 + id[k].abs()),
                    "eq {k} s={s0}: c u + d x + e = {lhs} vs ID {}",
                    id[k]
                );
            }
        }
    }
}

/// Power balance: (c sddot + d sdot^2 + e) . g' sdot = dE/dt along s(t), with E from the link
/// velocities (independent of the generalized dynamics).
#[test]
fn path_coefficients_satisfy_power_balance() {
    for (model, path) in [
        (paper_model(), Path::paper_circle()),
        (serial3_task(), serial_task_path()),
    ] {
        let n = model.n();
        let mut coeffs = PathCoeffs::zeros(n, model.m());
        for i in 0..=10 {
            let s0 = 0.03 + 0.094 * i as f64;
            let (v, acc) = (2.0, 5.0);
            let energy_at = |t: f64| {
                let s = s0 + v * t + 0.5 * acc * t * t;
                let sd = v + acc * t;
                let mut p = PathPoint::zeros(path.dim());
                path.eval(s, &mut p);
                let gp = model.gen_on_path(&p, s).expect("on path");
                let mut gd = [0.0; MAX_DOF];
                for k in 0..n {
                    gd[k] = gp.dg[k] * sd;
                }
                model.energy(&gp.g, &gd).expect("energy")
            };
            let h = 1e-6;
            let de = (energy_at(h) - energy_at(-h)) / (2.0 * h);
            model.path_coeffs(&path, s0, &mut coeffs).expect("coeffs");
            let mut p = PathPoint::zeros(path.dim());
            path.eval(s0, &mut p);
            let gp = model.gen_on_path(&p, s0).expect("on path");
            let power: f64 = (0..n)
                .map(|k| (coeffs.c[k] * acc + coeffs.d[k] * v * v + coeffs.e[k]) * gp.dg[k] * v)
                .sum();
            assert!(
                (de - power).abs() < 1e-5 * (1.0 + power.abs()),
                "s={s0}: dE/dt {de} vs power {power}"
            );
        }
    }
}

#[test]
fn inverse_forward_dynamics_round_trip() {
    let model = paper_model();
    let mut ws = model.workspace();
    let x = [0.05, 0.8, 0.2];
    let xd = [0.3, -0.5, 0.8];
    let tau = [10.0, -5.0, 3.0, -20.0, 15.0, -2.0];
    let mut xdd = [0.0; 3];
    model
        .forward_dynamics(&x, &xd, &tau, &mut ws, &mut xdd)
        .expect("fd");
    let mut id = [0.0; MAX_DOF];
    model
        .inverse_dynamics(&x, &xd, &xdd, 1.0, 0.0, &mut id)
        .expect("id");
    let mut b = [[0.0; MAX_DOF]; MAX_DOF];
    model.input_matrix(&x, 0.0, &mut b).expect("B");
    for r in 0..3 {
        let bt: f64 = (0..6).map(|c| b[r][c] * tau[c]).sum();
        assert!(
            (bt - id[r]).abs() < 1e-9 * (1.0 + bt.abs()),
            "row {r}: B tau {bt} vs ID {}",
            id[r]
        );
    }

    let model = serial3_task();
    let mut ws = model.workspace();
    let q = [0.4, 0.9, -0.6];
    let qd = [1.0, -2.0, 0.5];
    let tau = [12.0, -3.0, 1.5];
    let mut qdd = [0.0; 3];
    model
        .forward_dynamics(&q, &qd, &tau, &mut ws, &mut qdd)
        .expect("fd");
    let mut id = [0.0; MAX_DOF];
    model
        .inverse_dynamics(&q, &qd, &qdd, 1.0, 0.0, &mut id)
        .expect("id");
    for k in 0..3 {
        assert!(
            (tau[k] - id[k]).abs() < 1e-10 * (1.0 + tau[k].abs()),
            "joint {k}: {} vs {}",
            tau[k],
            id[k]
        );
    }
}

/// The plant's integrator (`common::sim::integrate::rk4_step`) on the generalized state,
/// torque-free.
fn simulate_energy_drift(
    model: &Model,
    g0: &[f64],
    gd0: &[f64],
    dt: f64,
    duration: f64,
) -> (f64, f64) {
    let n = model.n();
    let mut ws = model.workspace();
    let tau = [0.0; MAX_DOF];
    let mut g = [0.0; MAX_DOF];
    let mut gd = [0.0; MAX_DOF];
    g[..n].copy_from_slice(&g0[..n]);
    gd[..n].copy_from_slice(&gd0[..n]);
    let e0 = model.energy(&g, &gd).expect("energy");
    let mut worst: f64 = 0.0;
    let mut deriv = |g: &[f64; MAX_DOF], gd: &[f64; MAX_DOF]| {
        let mut a = [0.0; MAX_DOF];
        model
            .forward_dynamics(g, gd, &tau, &mut ws, &mut a)
            .map(|()| a)
    };
    let steps = (duration / dt).round() as usize;
    for _ in 0..steps {
        rk4_step(&mut g, &mut gd, n, dt, &mut deriv).expect("regular configuration during the run");
        let e = model.energy(&g, &gd).expect("energy");
        worst = worst.max((e - e0).abs());
    }
    (worst, e0)
}

#[test]
fn torque_free_simulation_conserves_energy() {
    // Serial 3-link arm falling under gravity from rest (a triple pendulum), 1 s at 10 us.
    let arm = serial3_task();
    let (drift, e0) = simulate_energy_drift(&arm, &[0.3, 0.8, -0.4], &[0.0, 0.0, 0.0], 1e-5, 1.0);
    // Relative to the energy exchanged (the potential drop from the top is of order e0).
    let rel = drift / e0.abs().max(1.0);
    println!("serial 3-link: max |dE| = {drift:.3e} J, E0 = {e0:.4} J, relative {rel:.3e}");
    assert!(rel < 1e-6, "serial energy drift {rel:e}");

    // Dual arm without gravity, moving along the line's direction from its start.
    let mut params = DualArmParams::paper();
    params.gravity = 0.0;
    let dual = Model::dual_arm(DualArm::new(params));
    let (drift, e0) = simulate_energy_drift(&dual, &[0.0, 1.02, 0.0], &[0.1, -0.3, 0.2], 1e-4, 1.0);
    let rel = drift / e0.abs();
    println!("dual arm, no gravity: max |dE| = {drift:.3e} J, E0 = {e0:.4e} J, relative {rel:.3e}");
    assert!(rel < 1e-6, "dual-arm energy drift {rel:e}");

    // Dual arm with gravity: torque-free it falls until the arms stretch downwards (a
    // singularity) after about 0.45 s, so the window is the first 0.35 s, thrown sideways.
    let dual = paper_model();
    let (drift, e0) = simulate_energy_drift(&dual, &[0.0, 0.7, 0.0], &[0.4, 0.3, -0.5], 1e-4, 0.35);
    let rel = drift / e0.abs();
    println!(
        "dual arm, gravity, 0.35 s: max |dE| = {drift:.3e} J, E0 = {e0:.4} J, relative {rel:.3e}"
    );
    assert!(rel < 1e-6, "dual-arm energy drift {rel:e}");
}

#[test]
fn unreachable_path_names_the_s_where_it_fails() {
    // Straight up from the line's start: the left wrist (-0.4, y) leaves the reach circle
    // of radius L1 + L2 = 1.1 around (-0.7, 0) at y = sqrt(1.21 - 0.09).
    let path = Path::new(
        Shape::Line(Line {
            start: vec![0.0, 1.02, 0.0],
            end: vec![0.0, 2.0, 0.0],
        }),
        0.0,
        1.0,
    )
    .expect("path");
    let y_cross = (1.21f64 - 0.09).sqrt();
    let s_cross = (y_cross - 1.02) / 0.98;
    let n = 1000;
    match check_path_kinematics(&paper_model(), &path, n) {
        Err(KinematicsError::Unreachable {
            s,
            pose,
            arm,
            distance,
            max_reach,
            ..
        }) => {
            assert!(
                s >= s_cross && s <= s_cross + 1.0 / n as f64 + 1e-12,
                "fails at s={s}, crossing at {s_cross}"
            );
            assert!(distance > max_reach);
            assert!((pose[1] - (1.02 + 0.98 * s)).abs() < 1e-12);
            assert!(arm == "left" || arm == "right");
        }
        other => panic!("expected Unreachable, got {other:?}"),
    }
    // The message names the pose and s.
    let err = check_path_kinematics(&paper_model(), &path, n).expect_err("unreachable");
    let text = err.to_string();
    assert!(
        text.contains("cannot reach") && text.contains("s = 0.04"),
        "{text}"
    );
}

#[test]
fn path_through_singularity_names_the_s_where_it_fails() {
    // Horizontal payload path at y = 0.1, phi = 0: the left wrist (x - 0.4, 0.1) passes at
    // distance |L1 - L2| = 0.1 from its base (-0.7, 0) at x = -0.3, i.e. s = 1/3: the elbow is
    // folded there (q2 = -pi), reachable on both sides. A grid of 1000 does not contain s = 1/3.
    let path = Path::new(
        Shape::Line(Line {
            start: vec![-0.5, 0.1, 0.0],
            end: vec![0.1, 0.1, 0.0],
        }),
        0.0,
        1.0,
    )
    .expect("path");
    match check_path_kinematics(&paper_model(), &path, 1000) {
        Err(KinematicsError::Singular { s, sin_q2, .. }) => {
            assert!((s - 1.0 / 3.0).abs() < 1e-5, "singular at s={s}");
            assert!(sin_q2.abs() < 1e-5);
        }
        other => panic!("expected Singular, got {other:?}"),
    }
    // Evaluating exactly there also fails with the typed error.
    let mut c = PathCoeffs::zeros(3, 6);
    let err = paper_model()
        .path_coeffs(&path, 1.0 / 3.0, &mut c)
        .expect_err("singular");
    assert!(
        matches!(err, KinematicsError::Singular { arm: "left", .. }),
        "{err:?}"
    );
}

#[test]
fn paper_start_configuration_matches_the_design() {
    let model = paper_model();
    let d = model.kind::<DualArm>().expect("the dual arm");
    let mut q = [0.0; 6];
    d.inverse_kinematics(&[0.0, 1.02, 0.0], 0.0, &mut q)
        .expect("reachable");
    let deg: Vec<f64> = q.iter().map(|v| v.to_degrees()).collect();
    // Left arm near (90, -30, -60) degrees, right arm its mirror image.
    for (got, want) in deg[..3].iter().zip([90.0, -30.0, -60.0]) {
        assert!((got - want).abs() < 1.0, "left arm {deg:?}");
    }
    for (got, want) in deg[3..].iter().zip([90.0, 30.0, 60.0]) {
        assert!((got - want).abs() < 1.0, "right arm {deg:?}");
    }
    // Forward kinematics of the left arm returns the pose.
    let (mut x, mut xd) = ([0.0; 3], [0.0; 3]);
    d.pose_from_joints(&q, &[0.0; 6], &mut x, &mut xd);
    assert!((x[0]).abs() < 1e-12 && (x[1] - 1.02).abs() < 1e-12 && x[2].abs() < 1e-12);
}
