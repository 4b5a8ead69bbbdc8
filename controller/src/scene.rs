//! What the viewer draws of an experiment besides the ticks: the joint names and torque limits,
//! the MVC and the reference optimum, the robot (its links and payload) at a pose, and a 3D
//! arm's path as its tool traces it.

use crate::experiment::Experiment;
use crate::telemetry::{self, Event, Pose, Pose3d, Telemetry};
use anyhow::Result;
use common::model::{Drawing, MAX_DOF, Model};
use common::path::Path;

/// The joints' names, for the torque limits' legend.
pub fn joint_names(model: &Model) -> Vec<String> {
    model.joint_names()
}

/// The robot's drawing event at a pose: a [`Pose`] (planar robots) or a [`Pose3d`] (3D arms);
/// `None` where the kind draws nothing or `q` is too short. No allocation.
pub fn robot_event(model: &Model, q: &[f64], trial: u32, time: f64) -> Option<Event> {
    match model.drawing(q)? {
        Drawing::Planar {
            segments,
            n_segments,
            payload,
        } => {
            let n = n_segments.min(telemetry::MAX_POSE_SEGMENTS);
            let mut pose = Pose {
                trial,
                time,
                segments: [[[0.0; 2]; 2]; telemetry::MAX_POSE_SEGMENTS],
                n_segments: n as u8,
                payload,
            };
            pose.segments[..n].copy_from_slice(&segments[..n]);
            Some(Event::Pose(pose))
        }
        Drawing::Spatial {
            points,
            n_points,
            tool_axes,
        } => {
            let n = n_points.min(telemetry::MAX_POSE_POINTS3);
            let f32v = |v: [f64; 3]| [v[0] as f32, v[1] as f32, v[2] as f32];
            let mut pose = Pose3d {
                trial,
                time,
                points: [[0.0; 3]; telemetry::MAX_POSE_POINTS3],
                n_points: n as u8,
                tool_axes: tool_axes.map(f32v),
            };
            for (dst, p) in pose.points.iter_mut().zip(&points[..n]) {
                *dst = f32v(*p);
            }
            Some(Event::Pose3d(pose))
        }
    }
}

/// Points along a 3D arm's path as its tool traces it: the tool at `q(s)` for 200 evenly
/// spaced `s` (`None` for the planar robots, or where the path cannot be followed).
pub fn tool_trace(model: &Model, path: &Path) -> Option<Vec<[f32; 3]>> {
    const POINTS: usize = 200;
    (0..=POINTS)
        .map(|i| {
            let s = path.s0() + (path.sf() - path.s0()) * i as f64 / POINTS as f64;
            let gp = model.gen_on_path(&path.at(s), s).ok()?;
            let n = model.joints();
            let (mut q, mut qd) = ([0.0; MAX_DOF], [0.0; MAX_DOF]);
            let gd = [0.0; MAX_DOF];
            let g = &gp.g[..model.m()];
            model
                .joints_from_gen(g, &gd[..g.len()], &mut q[..n], &mut qd[..n])
                .ok()?;
            let p = model.tool_point(&q[..n])?;
            Some([p[0] as f32, p[1] as f32, p[2] as f32])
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
    match robot_event(&exp.model, &q[..n], 0, 0.0) {
        Some(Event::Pose(pose)) => telemetry.push(Event::Robot {
            segments: pose.segments[..usize::from(pose.n_segments)].to_vec(),
            payload: pose.payload,
            points3: Vec::new(),
            tool_axes: [[0.0; 3]; 3],
        }),
        Some(Event::Pose3d(pose)) => {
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
        _ => {}
    }
    Ok(())
}
