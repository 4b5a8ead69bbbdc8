//! What the viewer draws of an experiment besides the ticks: the joint names and torque limits,
//! the MVC and the reference optimum, the robot (its links and payload) at a pose, and a 3D
//! arm's path as its tool traces it.

use crate::experiment::Experiment;
use crate::telemetry::{self, Event, Pose, Pose3d, Telemetry};
use anyhow::Result;
use common::model::{MAX_DOF, Model, Pose as Frame};
use common::path::Path;

pub fn joint_names(model: &Model) -> Vec<String> {
    match model {
        Model::DualArm(_) => [
            "left_q1", "left_q2", "left_q3", "right_q1", "right_q2", "right_q3",
        ]
        .iter()
        .map(|s| (*s).to_string())
        .collect(),
        Model::Serial { .. } => (1..=model.m()).map(|k| format!("q{k}")).collect(),
        Model::Arm3d { arm, .. } => arm.spec().joint_names.clone(),
    }
}

/// The robot's links and payload for drawing (no allocation).
pub fn robot_pose(model: &Model, q: &[f64], trial: u32, time: f64) -> Option<Pose> {
    let mut pose = Pose {
        trial,
        time,
        segments: [[[0.0; 2]; 2]; telemetry::MAX_POSE_SEGMENTS],
        n_segments: 0,
        payload: [[0.0; 2]; 2],
    };
    match model {
        Model::DualArm(d) => {
            if q.len() < 6 {
                return None;
            }
            let pts = d.arm_points(q);
            let mut k = 0;
            for arm in &pts {
                for w in arm.windows(2) {
                    if let Some(seg) = pose.segments.get_mut(k) {
                        *seg = [w[0], w[1]];
                        k += 1;
                    }
                }
            }
            pose.n_segments = k as u8;
            pose.payload = [pts[0][3], pts[1][3]];
        }
        Model::Serial { arm, .. } => {
            let n = arm.chain.n;
            if q.len() < n {
                return None;
            }
            let (pts, _) = arm.chain.joint_points(q);
            let n = n.min(telemetry::MAX_POSE_SEGMENTS);
            for k in 0..n {
                pose.segments[k] = [pts[k], pts[k + 1]];
            }
            pose.n_segments = n as u8;
            pose.payload = [pts[n], pts[n]];
        }
        Model::Arm3d { .. } => return None, // robot_pose3d
    }
    Some(pose)
}

/// A 3D arm's skeleton (base, joint frame origins, tool) and tool frame for drawing (no
/// allocation); `None` for the planar robots ([`robot_pose`]).
pub fn robot_pose3d(model: &Model, q: &[f64], trial: u32, time: f64) -> Option<Pose3d> {
    let Model::Arm3d { arm, .. } = model else {
        return None;
    };
    let n = arm.n();
    if q.len() < n || n + 2 > telemetry::MAX_POSE_POINTS3 {
        return None;
    }
    let mut frames = [Frame::IDENTITY; MAX_DOF + 1];
    let tool = arm.link_frames(q, &mut frames);
    let f32v = |v: [f64; 3]| [v[0] as f32, v[1] as f32, v[2] as f32];
    let mut pose = Pose3d {
        trial,
        time,
        points: [[0.0; 3]; telemetry::MAX_POSE_POINTS3],
        n_points: (n + 2) as u8,
        tool_axes: [[0.0; 3]; 3],
    };
    for (dst, f) in pose.points.iter_mut().zip(&frames[..=n]) {
        *dst = f32v([f.pos[0], f.pos[1], f.pos[2]]);
    }
    pose.points[n + 1] = f32v([tool.pos[0], tool.pos[1], tool.pos[2]]);
    for (k, axis) in pose.tool_axes.iter_mut().enumerate() {
        *axis = f32v([tool.rot[(0, k)], tool.rot[(1, k)], tool.rot[(2, k)]]);
    }
    Some(pose)
}

/// The robot's drawing event at a pose: a [`Pose`] (planar robots) or a [`Pose3d`] (3D arms).
pub fn robot_event(model: &Model, q: &[f64], trial: u32, time: f64) -> Option<Event> {
    robot_pose(model, q, trial, time)
        .map(Event::Pose)
        .or_else(|| robot_pose3d(model, q, trial, time).map(Event::Pose3d))
}

/// Points along a 3D arm's path as its tool traces it: forward kinematics of `q(s)` at 200
/// evenly spaced `s` (`None` for the planar robots, or where the path cannot be followed).
pub fn tool_trace(model: &Model, path: &Path) -> Option<Vec<[f32; 3]>> {
    let Model::Arm3d { arm, .. } = model else {
        return None;
    };
    const POINTS: usize = 200;
    (0..=POINTS)
        .map(|i| {
            let s = path.s0() + (path.sf() - path.s0()) * i as f64 / POINTS as f64;
            let gp = model.gen_on_path(&path.at(s), s).ok()?;
            let p = arm.forward_kinematics(&gp.g[..arm.n()]).pos;
            Some([p.x as f32, p.y as f32, p.z as f32])
        })
        .collect()
}

/// The experiment's static telemetry: torque limits and joint names, the MVC, the optimum, the
/// robot at the path start.
pub fn push_static_telemetry(telemetry: &mut Telemetry, exp: &Experiment) -> Result<()> {
    if !telemetry.is_active() {
        return Ok(());
    }
    let p = &exp.profile;
    telemetry.push(Event::TorqueLimits {
        names: joint_names(&exp.model),
        min: exp.model.tau_min().to_vec(),
        max: exp.model.tau_max().to_vec(),
    });
    telemetry.push(Event::Mvc(
        p.s.iter().zip(&p.mvc).map(|(s, v)| [*s, *v]).collect(),
    ));
    telemetry.push(Event::Optimal(
        p.s.iter().zip(&p.sdot).map(|(s, v)| [*s, *v]).collect(),
    ));
    let (q, n) = exp.start_joints()?;
    if let Some(pose) = robot_pose(&exp.model, &q[..n], 0, 0.0) {
        telemetry.push(Event::Robot {
            segments: pose.segments[..usize::from(pose.n_segments)].to_vec(),
            payload: pose.payload,
            points3: Vec::new(),
            tool_axes: [[0.0; 3]; 3],
        });
    } else if let Some(pose) = robot_pose3d(&exp.model, &q[..n], 0, 0.0) {
        if let Some(trace) = tool_trace(&exp.model, &exp.path) {
            telemetry.push(Event::ToolPath3d(trace));
        }
        telemetry.push(Event::Robot {
            segments: Vec::new(),
            payload: [[0.0; 2]; 2],
            points3: pose.points[..usize::from(pose.n_points)].to_vec(),
            tool_axes: pose.tool_axes,
        });
    }
    Ok(())
}
