//! [`ToolPath`] on the shipped UR5e: the roll-pitch-yaw algebra against finite differences,
//! the inverse kinematics against forward kinematics, `q'` and `q''` against finite
//! differences of `q(s)`, the branch kept along the path, and the errors a user can meet.

use super::*;
use crate::path::{Line, Shape};

const UR5E: &str = include_str!("../../../../assets/urdf/ur5e.urdf");

fn ur5e() -> Arm3d {
    Arm3d::from_urdf_str(UR5E, Some("tool0")).expect("ur5e.urdf loads")
}

/// The `arm6` scenario's first and last joint waypoints.
const Q_START: [f64; 6] = [0.0, -0.3, 0.6, -1.4, -1.57, 0.0];
const Q_END: [f64; 6] = [0.56, 0.4, 1.02, -1.19, -1.29, 0.49];

fn tool_coords(arm: &Arm3d, q: &[f64]) -> Vec<f64> {
    let pose = arm.forward_kinematics(q);
    let rpy = rpy_of(&pose.rot);
    vec![pose.pos.x, pose.pos.y, pose.pos.z, rpy[0], rpy[1], rpy[2]]
}

/// A straight tool line between the poses of two joint vectors.
fn line(arm: &Arm3d, qa: &[f64], qb: &[f64]) -> Path {
    let shape = Shape::Line(Line {
        start: tool_coords(arm, qa),
        end: tool_coords(arm, qb),
    });
    Path::new(shape, 0.0, 1.0).expect("line")
}

fn amax(a: &[f64]) -> f64 {
    a.iter().fold(0.0, |m, v| m.max(v.abs()))
}

#[test]
fn rpy_round_trips_and_its_rates_match_finite_differences() {
    for &rpy in &[
        [0.3, -0.4, 1.2],
        [3.0, 0.2, -2.9],
        [-1.0, 1.3, 0.1],
        [0.0, 0.0, 0.0],
    ] {
        let back = rpy_of(&rpy_matrix(rpy));
        assert!(amax(&[back[0] - rpy[0], back[1] - rpy[1], back[2] - rpy[2]]) < 1e-14);
    }
    // theta(s) = a + b s + c s^2: w = E theta' against the rotation's derivative, and
    // w' = E theta'' + E' theta' against w's.
    let (a, b, c) = ([0.4, -0.3, 2.0], [0.7, 0.5, -1.1], [0.2, -0.6, 0.3]);
    let theta = |s: f64| [0, 1, 2].map(|k| a[k] + b[k] * s + c[k] * s * s);
    let dtheta = |s: f64| [0, 1, 2].map(|k| b[k] + 2.0 * c[k] * s);
    let omega = |s: f64| rpy_rate_matrix(theta(s), dtheta(s)).0 * Vec3::from(dtheta(s));
    let s = 0.37;
    let h = 1e-6;
    let dr = (rpy_matrix(theta(s + h)) - rpy_matrix(theta(s - h))) / (2.0 * h);
    let wx = dr * rpy_matrix(theta(s)).transpose();
    let w = omega(s);
    let fd = Vec3::new(wx[(2, 1)], wx[(0, 2)], wx[(1, 0)]);
    assert!((w - fd).amax() < 1e-8, "w {w:?} vs {fd:?}");
    let (e, de) = rpy_rate_matrix(theta(s), dtheta(s));
    let dw = e * Vec3::from([2.0 * c[0], 2.0 * c[1], 2.0 * c[2]]) + de;
    let dw_fd = (omega(s + h) - omega(s - h)) / (2.0 * h);
    assert!((dw - dw_fd).amax() < 1e-7, "w' {dw:?} vs {dw_fd:?}");
    // The rates back from w.
    let back = rpy_rates(theta(s), &w);
    let d = dtheta(s);
    assert!(amax(&[back[0] - d[0], back[1] - d[1], back[2] - d[2]]) < 1e-13);
}

#[test]
fn tool_line_is_followed_with_exact_derivatives() {
    let arm = ur5e();
    let path = line(&arm, &Q_START, &Q_END);
    let tool = ToolPath::new(&arm, &path, &Q_START).expect("the arm follows the line");
    assert_eq!(tool.dim(), 6);
    let (lo, hi) = tool.range();
    assert!(
        lo < 0.0 && hi > 1.0,
        "table covers the overshoot margin: {lo} .. {hi}"
    );
    let q_of = |s: f64| tool.joint_point(&arm, &path.at(s), s).expect("on path");
    // The start is the seed's own pose, so the branch is the seed's.
    let start = q_of(0.0);
    assert!(amax(&(0..6).map(|k| start.g[k] - Q_START[k]).collect::<Vec<_>>()) < 1e-9);
    for i in 0..=20 {
        // The path and a little beyond its ends, where a trial may overshoot.
        let s = -0.05 + 1.1 * i as f64 / 20.0;
        let p = path.at(s);
        let gp = q_of(s);
        // Forward kinematics of q(s) is the target.
        let x = tool_coords(&arm, &gp.g[..6]);
        let err: Vec<f64> = (0..6).map(|k| x[k] - p.x[k]).collect();
        assert!(amax(&err) < 1e-11, "pose error {err:?} at s = {s}");
        // q' and q'' against central differences of q(s) and q'(s).
        let h = 1e-5;
        let (a, b) = (q_of(s - h), q_of(s + h));
        for k in 0..6 {
            let dq = (b.g[k] - a.g[k]) / (2.0 * h);
            let ddq = (b.dg[k] - a.dg[k]) / (2.0 * h);
            assert!(
                (dq - gp.dg[k]).abs() < 1e-7 * (1.0 + gp.dg[k].abs()),
                "q'[{k}] {} vs {dq} at s = {s}",
                gp.dg[k]
            );
            assert!(
                (ddq - gp.ddg[k]).abs() < 1e-5 * (1.0 + gp.ddg[k].abs()),
                "q''[{k}] {} vs {ddq} at s = {s}",
                gp.ddg[k]
            );
        }
    }
    // A function of s alone: the same bits whatever was asked before.
    let first = q_of(0.4321);
    let _ = q_of(0.9);
    assert_eq!(first, q_of(0.4321));
}

#[test]
fn model_reads_the_tool_pose_and_rates_back() {
    let arm = ur5e();
    let path = line(&arm, &Q_START, &Q_END);
    let tool = ToolPath::new(&arm, &path, &Q_START).expect("tool path");
    let model =
        crate::model::Model::spatial(arm.clone(), crate::model::Arm3dSpace::Tool(Box::new(tool)));
    assert_eq!(model.path_dim(), 6);
    assert!(!model.path_is_gen());
    let s = 0.6;
    let sdot = 1.7;
    let p = path.at(s);
    let gp = model.gen_on_path(&p, s).expect("on path");
    let qd: Vec<f64> = gp.dg[..6].iter().map(|v| v * sdot).collect();
    let (mut x, mut xd) = ([0.0; MAX_DOF], [0.0; MAX_DOF]);
    model.path_coords_from_joints(&gp.g[..6], &qd, &mut x, &mut xd);
    for k in 0..6 {
        assert!((x[k] - p.x[k]).abs() < 1e-11, "x[{k}]");
        assert!((xd[k] - p.dx[k] * sdot).abs() < 1e-10, "xd[{k}]");
    }
}

#[test]
fn yaw_through_pi_projects_without_a_jump() {
    // A line whose yaw runs from 2.9 to 3.5 rad: read back from the rotation it wraps to
    // -2.78 past pi, and the projection must still find s.
    let arm = ur5e();
    let mut start = tool_coords(&arm, &Q_START);
    start[5] = 2.9;
    let mut end = start.clone();
    end[5] = 3.5;
    end[2] += 0.05;
    let path = Path::new(Shape::Line(Line { start, end }), 0.0, 1.0).expect("line");
    let mut seed = Q_START;
    // Turn the base so the tool's yaw is near 2.9 at the start.
    let yaw0 = tool_coords(&arm, &Q_START)[5];
    seed[0] += 2.9 - yaw0;
    let tool = ToolPath::new(&arm, &path, &seed).expect("tool path");
    let model =
        crate::model::Model::spatial(arm.clone(), crate::model::Arm3dSpace::Tool(Box::new(tool)));
    let s = 0.8;
    let gp = model.gen_on_path(&path.at(s), s).expect("on path");
    let (mut x, mut xd) = ([0.0; MAX_DOF], [0.0; MAX_DOF]);
    model.path_coords_from_joints(&gp.g[..6], &[0.0; 6], &mut x, &mut xd);
    assert!(x[5] < 0.0, "yaw read back wrapped: {}", x[5]);
    let mut proj =
        crate::sim::PathProjector::new(path.clone(), 0.5).with_wrapped(model.wrapped_path_coords());
    let (s_found, _, dev) = proj.project(&x[..6], &xd[..6], 0.75);
    assert!(
        (s_found - s).abs() < 1e-9 && dev < 1e-9,
        "s {s_found}, deviation {dev}"
    );
}

#[test]
fn errors_name_what_is_wrong() {
    let arm = ur5e();
    // Out of reach: a line 3 m long.
    let start = tool_coords(&arm, &Q_START);
    let mut end = start.clone();
    end[0] += 3.0;
    let far = Path::new(Shape::Line(Line { start, end }), 0.0, 1.0).expect("line");
    match ToolPath::new(&arm, &far, &Q_START) {
        Err(KinematicsError::ToolUnreachable { s, .. }) => assert!(s > 0.0 && s < 1.0),
        Err(KinematicsError::IkBranchJump { s, .. } | KinematicsError::ToolSingular { s, .. }) => {
            assert!(s > 0.0 && s < 1.0)
        }
        other => panic!("expected a reach failure, got {other:?}"),
    }
    // Wrong seed length.
    let path = line(&arm, &Q_START, &Q_END);
    assert!(matches!(
        ToolPath::new(&arm, &path, &Q_START[..5]),
        Err(KinematicsError::IkSeed {
            expected: 6,
            got: 5
        })
    ));
    // A 3-coordinate path for a 6-joint arm.
    let p3 = Path::new(
        Shape::Line(Line {
            start: vec![0.3, 0.1, 0.4],
            end: vec![0.3, 0.2, 0.4],
        }),
        0.0,
        1.0,
    )
    .expect("line");
    let e = ToolPath::new(&arm, &p3, &Q_START).expect_err("6 joints need 6 coordinates");
    assert!(e.to_string().contains("6 joints"), "{e}");
    // Pitch through +-pi/2.
    let mut end = tool_coords(&arm, &Q_START);
    let mut start = end.clone();
    start[4] = std::f64::consts::FRAC_PI_2 - 0.005;
    end[4] = 0.0;
    let gimbal = Path::new(Shape::Line(Line { start, end }), 0.0, 1.0).expect("line");
    match ToolPath::new(&arm, &gimbal, &Q_START) {
        Err(e @ KinematicsError::ToolGimbal { s, .. }) => {
            assert_eq!(s, 0.0);
            assert!(e.to_string().contains("gimbal lock"), "{e}");
        }
        other => panic!("expected the gimbal lock, got {other:?}"),
    }
}
