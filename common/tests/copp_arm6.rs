//! Agreement of our reachability solver with the `copp` crate's TOPP2-RA (0.2.3) on the
//! shipped 6-DOF arm: the `arm6` scenario of `launch.toml` (the UR5e from
//! `assets/urdf/ur5e.urdf` with its 5 kg payload, along the scenario's joint-space spline),
//! rest to rest, on the same grid; and on `arm6-task`, the same arm with its tool along a
//! straight line in task space.
//!
//! The two problems are the same by construction (as in `copp_agreement.rs`, for the planar
//! arm): copp's inverse-dynamics callback is *our* `Model::inverse_dynamics` of the URDF arm
//! (RNEA, full gravity); copp is given `q(s_i)`, `q'(s_i)`, `q''(s_i)` from *our* path at *our*
//! grid points; both use the interpolation scheme and time a profile by
//! `sum 2 Delta / (sqrt(x_i) + sqrt(x_{i+1}))`. Limits, on both sides:
//! - `arm6` as shipped: the URDF's torque (`effort`) and velocity limits (pi rad/s);
//! - tightened: the same with the velocity limits at 2.2 rad/s and acceleration limits of
//!   (12, 12, 12, 25, 25, 25) rad/s^2, so that both kinds bind (our rows: one velocity row and
//!   two acceleration rows per joint beside the torque rows; copp's `with_axial_velocity` and
//!   `with_axial_acceleration`).

use common::config::{Config, DEFAULT_CONFIG};
use common::constraints::Constraints;
use common::model::{MAX_DOF, Model, SpatialArm};
use common::path::{Path, PathPoint};
use common::reference::{GridRows, Reachability, profile_time};
use copp::diag::{CoppError, RobotDynamicsError};
use copp::robot::{Robot, RobotBasic, RobotTorque};
use copp::solver::topp2_ra::{
    ReachSet2OptionsBuilder, Topp2ProblemBuilder, s_to_t_topp2, topp2_ra,
};
use nalgebra::DMatrix;

/// Tightened limits of the second case.
const TIGHT_VELOCITY: f64 = 2.2;
const TIGHT_ACCELERATION: [f64; 6] = [12.0, 12.0, 12.0, 25.0, 25.0, 25.0];

/// Our model as a copp robot: copp's inverse dynamics is ours.
#[derive(Debug, Clone)]
struct CoppModel(Model);

impl RobotBasic for CoppModel {
    fn dim(&self) -> usize {
        self.0.n()
    }
}

impl RobotTorque for CoppModel {
    fn inverse_dynamics(
        &self,
        q: &[f64],
        dq: &[f64],
        ddq: &[f64],
        tau: &mut [f64],
    ) -> Result<(), RobotDynamicsError> {
        let n = self.0.n();
        let mut out = [0.0; MAX_DOF];
        self.0
            .inverse_dynamics(q, dq, ddq, 1.0, 0.0, &mut out)
            .map_err(|e| RobotDynamicsError::new(e.to_string()))?;
        tau[..n].copy_from_slice(&out[..n]);
        Ok(())
    }
}

/// The arm6 model and path, with the tightened velocity limits (`vel`) and the acceleration
/// limits (`acc`).
fn arm6(vel: bool, acc: bool) -> (Model, Path) {
    scenario("arm6", vel, acc)
}

fn scenario(name: &str, vel: bool, acc: bool) -> (Model, Path) {
    let cfg = Config::from_toml(DEFAULT_CONFIG, "launch.toml").expect("built-in config");
    let mut model = cfg.model(name, false).expect("arm6 model");
    let arm = &mut model
        .kind_mut::<SpatialArm>()
        .expect("arm6 is a URDF arm")
        .arm;
    for k in 0..arm.n() {
        if vel {
            arm.set_velocity_limit(k, Some(TIGHT_VELOCITY));
        }
        if acc {
            arm.set_acceleration_limit(k, Some(TIGHT_ACCELERATION[k]));
        }
    }
    (model, cfg.path(name).expect("scenario path"))
}

/// copp's TOPP2-RA on the stations `s`: `a = sdot^2` there.
fn copp_solve(model: &Model, path: &Path, s: &[f64]) -> Result<Vec<f64>, CoppError> {
    let dim = model.n();
    let cols = s.len();
    let (mut q, mut dq, mut ddq) = (
        DMatrix::<f64>::zeros(dim, cols),
        DMatrix::<f64>::zeros(dim, cols),
        DMatrix::<f64>::zeros(dim, cols),
    );
    let mut p = PathPoint::zeros(path.dim());
    for (j, &sj) in s.iter().enumerate() {
        path.eval(sj, &mut p);
        // The joint path: the path itself (joint space) or our inverse kinematics of it.
        let gp = model.gen_on_path(&p, sj).expect("on path");
        for k in 0..dim {
            q[(k, j)] = gp.g[k];
            dq[(k, j)] = gp.dg[k];
            ddq[(k, j)] = gp.ddg[k];
        }
    }
    let tau_max = model.tau_max().to_vec();
    let tau_min = model.tau_min().to_vec();
    let vel = model.velocity_limits();
    let acc = model.acceleration_limits();
    let mut robot = Robot::with_capacity(CoppModel(model.clone()), cols);
    robot
        .with_s(s)?
        .with_q(&q.as_view(), &dq.as_view(), &ddq.as_view(), None, 0)?
        .with_axial_torque((tau_max.as_slice(), cols), (tau_min.as_slice(), cols), 0)?;
    if vel[..dim].iter().all(Option::is_some) {
        let vmax: Vec<f64> = vel[..dim].iter().flatten().copied().collect();
        let vmin: Vec<f64> = vmax.iter().map(|v| -v).collect();
        robot.with_axial_velocity((vmax.as_slice(), cols), (vmin.as_slice(), cols), 0)?;
    }
    if acc[..dim].iter().all(Option::is_some) {
        let amax: Vec<f64> = acc[..dim].iter().flatten().copied().collect();
        let amin: Vec<f64> = amax.iter().map(|v| -v).collect();
        robot.with_axial_acceleration((amax.as_slice(), cols), (amin.as_slice(), cols), 0)?;
    }
    let options = ReachSet2OptionsBuilder::new()
        .build()
        .expect("default copp options");
    let problem = Topp2ProblemBuilder::new(&robot, (0, cols - 1), (0.0, 0.0)).build()?;
    topp2_ra(&problem, &options)
}

/// Both optimal times on `n` intervals: (ours, copp's, copp's profile by our formula).
fn times(vel: bool, acc: bool, n: usize) -> (f64, f64, f64) {
    times_of(arm6(vel, acc), n)
}

fn times_of((model, path): (Model, Path), n: usize) -> (f64, f64, f64) {
    let mut cons = Constraints::new(model.clone(), path.clone()).expect("constraints");
    let grid = GridRows::new(&mut cons, n).expect("grid rows");
    let s = grid.s.clone();
    let ours = Reachability::new(grid)
        .solve()
        .expect("our reachability")
        .time;
    let a = copp_solve(&model, &path, &s).expect("copp topp2_ra");
    let (copp, _) = s_to_t_topp2(&s, &a, 0.0).expect("copp time");
    (ours, copp, profile_time(&s, &a))
}

#[test]
fn copp_topp2_ra_and_our_reachability_agree_on_the_ur5e_along_arm6() {
    let n = 1000; // the scenario's reference grid
    let mut ours_of = [[0.0; 2]; 2];
    for (vel, acc) in [(false, false), (true, false), (false, true), (true, true)] {
        let (ours, copp, copp_ours) = times(vel, acc, n);
        let rel = (copp - ours).abs() / ours;
        println!(
            "arm6 (UR5e; URDF torque + velocity limits{}{}), N = {n}: ours {ours:.9} s, copp \
             {copp:.9} s, relative difference {rel:.2e}",
            if vel { "; velocity 2.2 rad/s" } else { "" },
            if acc { "; acceleration limits" } else { "" },
        );
        assert!(
            (copp - copp_ours).abs() <= 1e-12 * copp,
            "time formulas differ: {copp} vs {copp_ours}"
        );
        assert!(rel < 1e-3, "ours {ours} s vs copp {copp} s: {rel:e}");
        ours_of[usize::from(vel)][usize::from(acc)] = ours;
    }
    // Each tightened kind binds on its own, and with the other: every added limit makes the
    // optimum slower by more than rounding.
    let t = ours_of;
    for (what, slower, faster) in [
        ("velocity", t[1][0], t[0][0]),
        ("acceleration", t[0][1], t[0][0]),
        ("velocity beside acceleration", t[1][1], t[0][1]),
        ("acceleration beside velocity", t[1][1], t[1][0]),
    ] {
        assert!(
            slower > faster * (1.0 + 1e-3),
            "{what} limits do not bind: {slower} s vs {faster} s without them"
        );
    }
}

/// The same agreement in task space (`arm6-task`: the tool along a straight line): copp gets
/// the joint path of our inverse kinematics, `q(s)`, `q'(s)`, `q''(s)`, at the grid points.
#[test]
fn copp_topp2_ra_and_our_reachability_agree_on_the_ur5e_tool_line() {
    let n = 1000;
    for (vel, acc) in [(false, false), (true, true)] {
        let (ours, copp, copp_ours) = times_of(scenario("arm6-task", vel, acc), n);
        let rel = (copp - ours).abs() / ours;
        println!(
            "arm6-task (tool line{}), N = {n}: ours {ours:.9} s, copp {copp:.9} s, relative \
             difference {rel:.2e}",
            if vel {
                "; tightened velocity and acceleration limits"
            } else {
                ""
            },
        );
        assert!((copp - copp_ours).abs() <= 1e-12 * copp);
        assert!(rel < 1e-3, "ours {ours} s vs copp {copp} s: {rel:e}");
    }
}
