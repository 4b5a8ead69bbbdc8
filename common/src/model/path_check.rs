//! Kinematic checks of a whole path: reachability and distance from singular poses, with the
//! `s` where a path fails; for a 3D arm, the joints' position limits at every sample (the
//! samples' spacing is the check's resolution) and, for its task-space path, the tool
//! Jacobian's inverse condition number.

use super::coeffs::PathCoeffs;
use super::kinematics::{KinematicsError, SINGULAR_SIN_Q2, two_link_sin_q2};
use super::robot::{Arm3dSpace, Model};
use super::serial::PathSpace;
use super::tool_path::inverse_condition;
use crate::path::{Path, PathPoint};

/// Smallest `|sin q2|` over the arms at path parameter `s` (how far from a stretched or
/// folded elbow), or a 3D arm's tool Jacobian's `sigma_min / sigma_max` (0 where the inverse
/// kinematics fails); `None` for joint-space paths, which have no inverse kinematics.
pub fn singularity_margin(model: &Model, path: &Path, s: f64) -> Option<f64> {
    let mut p = PathPoint::zeros(path.dim());
    path.eval(s, &mut p);
    match model {
        Model::Serial {
            space: PathSpace::Joint,
            ..
        }
        | Model::Arm3d {
            space: Arm3dSpace::Joint,
            ..
        } => None,
        Model::Arm3d {
            arm,
            space: Arm3dSpace::Tool(tool),
        } => Some(match model.gen_on_path(&p, s) {
            Ok(gp) => inverse_condition(arm, &gp.g, tool.dim()),
            Err(_) => 0.0,
        }),
        Model::Serial {
            arm,
            space: PathSpace::Task,
        } => {
            let ch = &arm.chain;
            let target = if arm.n() == 3 {
                let (st, ct) = p.x[2].sin_cos();
                [p.x[0] - ch.tool * ct, p.x[1] - ch.tool * st]
            } else {
                [p.x[0], p.x[1]]
            };
            two_link_sin_q2(ch.base, target, ch.links[0].length, ch.links[1].length)
        }
        Model::DualArm(d) => {
            let mut worst = f64::INFINITY;
            for a in 0..2 {
                let ch = &d.arms[a];
                let m = two_link_sin_q2(
                    ch.base,
                    d.wrist(a, &p.x[..3]),
                    ch.links[0].length,
                    ch.links[1].length,
                )?;
                worst = worst.min(m);
            }
            Some(worst)
        }
    }
}

/// Scan a path on `samples + 1` evenly spaced points for kinematic errors, and refine every
/// local minimum of the singularity margin between samples (a path can pass a stretched or
/// folded elbow between two grid points); returns the first failure, which names the `s`.
pub fn check_path_kinematics(
    model: &Model,
    path: &Path,
    samples: usize,
) -> Result<(), KinematicsError> {
    model.check_path(path)?;
    let mut p = PathPoint::zeros(path.dim());
    let mut coeffs = PathCoeffs::zeros(model.n(), model.m());
    let samples = samples.max(2);
    let grid = |i: usize| path.s0() + (path.sf() - path.s0()) * i as f64 / samples as f64;
    let mut margins = [f64::INFINITY; 3];
    for i in 0..=samples {
        let s = grid(i);
        path.eval(s, &mut p);
        // A 3D arm: one inverse kinematics for the coefficients, the joint limits and the
        // margin (a pure function of the point: the same bits as three).
        let arm3d = if let Model::Arm3d { arm, space } = model {
            let gp = model.gen_on_path(&p, s)?;
            model.arm3d_coeffs_of(&gp, s, &mut coeffs)?;
            Some((arm, space, gp))
        } else {
            model.path_coeffs_at(&p, s, &mut coeffs)?;
            None
        };
        if let Some((arm, _, gp)) = &arm3d {
            for (k, j) in arm.joints().iter().enumerate() {
                let q = gp.g[k];
                if !(j.limits.lower..=j.limits.upper).contains(&q) {
                    return Err(KinematicsError::JointLimit {
                        joint: k,
                        q,
                        lower: j.limits.lower,
                        upper: j.limits.upper,
                        s,
                    });
                }
            }
        }
        let margin = match &arm3d {
            Some((arm, Arm3dSpace::Tool(tool), gp)) => inverse_condition(arm, &gp.g, tool.dim()),
            Some((_, Arm3dSpace::Joint, _)) => f64::INFINITY,
            None => singularity_margin(model, path, s).unwrap_or(f64::INFINITY),
        };
        margins = [margins[1], margins[2], margin];
        if matches!(model, Model::Arm3d { .. }) && margins[2] < SINGULAR_SIN_Q2 {
            return Err(KinematicsError::ToolSingular {
                s,
                inverse_condition: margins[2],
            });
        }
        if i >= 2 && margins[1] <= margins[0] && margins[1] <= margins[2] && margins[1].is_finite()
        {
            // Golden-section search for the smallest margin in [s_{i-2}, s_i].
            let (mut lo, mut hi) = (grid(i - 2), s);
            let phi = 0.5 * (5f64.sqrt() - 1.0);
            let f = |s: f64| singularity_margin(model, path, s).unwrap_or(f64::INFINITY);
            for _ in 0..80 {
                let a = hi - phi * (hi - lo);
                let b = lo + phi * (hi - lo);
                if f(a) < f(b) { hi = b } else { lo = a }
            }
            let sm = 0.5 * (lo + hi);
            if f(sm) < SINGULAR_SIN_Q2 {
                path.eval(sm, &mut p);
                model.path_coeffs_at(&p, sm, &mut coeffs)?;
                if let Model::Arm3d { .. } = model {
                    return Err(KinematicsError::ToolSingular {
                        s: sm,
                        inverse_condition: f(sm),
                    });
                }
                // Refinement got close but the exact point is between floats: report it anyway.
                let pose = [p.x[0], p.x[1], if p.dim > 2 { p.x[2] } else { 0.0 }];
                let arm = if matches!(model, Model::DualArm(_)) {
                    "dual"
                } else {
                    "arm"
                };
                return Err(KinematicsError::Singular {
                    arm,
                    pose,
                    s: sm,
                    sin_q2: f(sm),
                });
            }
        }
    }
    Ok(())
}
