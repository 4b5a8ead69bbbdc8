//! Kinematic checks of a whole path: reachability and distance from singular poses, with the
//! `s` where a path fails, each kind measuring its own margin and checking its own limits
//! ([`super::robot::Robot::check_sample`]: for a 3D arm, the joints' position limits at every
//! sample (the samples' spacing is the check's resolution) and, for its task-space path, the
//! tool Jacobian's inverse condition number).

use super::coeffs::PathCoeffs;
use super::kinematics::{KinematicsError, SINGULAR_SIN_Q2};
use super::robot::Model;
use crate::path::{Path, PathPoint};

/// How far the pose at path parameter `s` is from a singular one, in the kind's measure
/// (two-link arms: the smallest `|sin q2|`, how far from a stretched or folded elbow; a 3D
/// arm's tool path: the Jacobian's `sigma_min / sigma_max`, 0 where the inverse kinematics
/// fails); `None` for joint-space paths, which have no inverse kinematics.
pub fn singularity_margin(model: &Model, path: &Path, s: f64) -> Option<f64> {
    let mut p = PathPoint::zeros(path.dim());
    path.eval(s, &mut p);
    model.robot().singularity_margin(&p, s)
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
    let robot = model.robot();
    let mut p = PathPoint::zeros(path.dim());
    let mut coeffs = PathCoeffs::zeros(model.n(), model.m());
    let samples = samples.max(2);
    let grid = |i: usize| path.s0() + (path.sf() - path.s0()) * i as f64 / samples as f64;
    let mut margins = [f64::INFINITY; 3];
    for i in 0..=samples {
        let s = grid(i);
        path.eval(s, &mut p);
        let margin = robot.check_sample(&p, s, &mut coeffs)?;
        margins = [margins[1], margins[2], margin];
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
                // Refinement got close but the exact point is between floats: report it anyway.
                return Err(robot.singular_at(&p, sm, f(sm)));
            }
        }
    }
    Ok(())
}
