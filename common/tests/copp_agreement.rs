//! Agreement of our reachability solver with an independent TOPP2-RA implementation, the
//! `copp` crate (0.2.3), on a problem both can express: a planar 3-link serial arm (uniform
//! rods, gravity, box torque limits) along a joint-space spline, rest to rest, on the same grid.
//!
//! The two problems are the same by construction:
//! - dynamics: copp's inverse-dynamics callback is *our* `SerialArm::inverse_dynamics`
//!   (recursive Newton-Euler, full gravity); copp builds its torque rows from it by its own
//!   four calls per station, we build ours from three (`c`, `d`, `e` of equation (7));
//! - path: copp is given `q(s_i)`, `q'(s_i)`, `q''(s_i)` evaluated from *our* `Path` at *our*
//!   grid points (`GridRows::s`), not its own spline;
//! - limits: the same `tau_min`, `tau_max`; no velocity or acceleration limits on either side;
//! - discretization: both use the "interpolation" scheme. copp's `fill_acc_topp2` imposes the
//!   rows of station `k` on `(a_k, b_k)` and those of station `k + 1` on `(a_{k+1}, b_k)`, with
//!   `a = sdot^2` and `b_k = (a_{k+1} - a_k) / (2 Delta_k)` constant on the interval; that is
//!   exactly our `GridRows::stage` (copp's `a`, `b` are our `x`, `u`);
//! - time: both `sum 2 Delta_k / (sqrt(a_k) + sqrt(a_{k+1}))` (copp's `s_to_t_topp2`, our
//!   `profile_time`).
//!
//! The problem setup is shared with `benches/reference.rs`, which includes this file as a module.

use common::constraints::Constraints;
use common::model::Model;
use common::model::{PathSpace, SerialArm};
use common::path::{Path, PathPoint, Shape, Spline};
use common::reference::{GridRows, Reachability, profile_time};
use copp::diag::{CoppError, RobotDynamicsError};
use copp::robot::{Robot, RobotBasic, RobotTorque};
use copp::solver::topp2_ra::{
    ReachSet2Options, ReachSet2OptionsBuilder, Topp2ProblemBuilder, s_to_t_topp2, topp2_ra,
};
use nalgebra::DMatrix;

/// Grid intervals of the shared problem.
pub const SHARED_N: usize = 1000;

/// The shared arm: 3 uniform rods (lengths m, masses kg), `|tau| <= (45, 22, 8)` N m, g = 9.81
/// m/s^2 along `-y`. At rest the worst-case gravity torques (arm horizontal) are about 31, 9
/// and 1.5 N m, so the path is feasible everywhere and the limits are active.
pub fn shared_arm() -> SerialArm {
    SerialArm::uniform(&[0.5, 0.4, 0.3], &[3.0, 2.0, 1.0], &[45.0, 22.0, 8.0], 9.81)
        .expect("valid 3-link arm")
}

/// The shared joint-space path: a natural cubic spline through 5 waypoints (rad), `s in [0, 1]`, curved
/// enough that the optimum touches the MVC (velocity-dependent torques bind) and switches often.
pub fn shared_path() -> Path {
    let waypoints = vec![
        vec![-1.2, 0.4, 0.0],
        vec![0.3, 1.6, -1.2],
        vec![-0.4, -0.3, 1.4],
        vec![0.8, 1.0, -0.8],
        vec![1.1, -0.2, 0.9],
    ];
    Path::new(
        Shape::Spline(Spline::new(&waypoints).expect("spline")),
        0.0,
        1.0,
    )
    .expect("path")
}

/// Our constraint rows of the shared problem on `n` intervals.
pub fn our_grid(n: usize) -> GridRows {
    let model = Model::planar(shared_arm(), PathSpace::Joint);
    let mut cons = Constraints::new(model, shared_path()).expect("constraints");
    GridRows::new(&mut cons, n).expect("grid rows")
}

/// Our arm as a copp robot model: copp's inverse-dynamics callback is ours.
#[derive(Debug, Clone)]
pub struct CoppArm(pub SerialArm);

impl RobotBasic for CoppArm {
    fn dim(&self) -> usize {
        self.0.n()
    }
}

impl RobotTorque for CoppArm {
    fn inverse_dynamics(
        &self,
        q: &[f64],
        dq: &[f64],
        ddq: &[f64],
        tau: &mut [f64],
    ) -> Result<(), RobotDynamicsError> {
        self.0.inverse_dynamics(q, dq, ddq, 1.0, tau);
        Ok(())
    }
}

/// The shared problem as a copp robot on the stations `s` (ours): path samples from our path,
/// torque rows from our inverse dynamics and limits.
pub fn copp_robot(s: &[f64]) -> Result<Robot<CoppArm>, CoppError> {
    let arm = shared_arm();
    let path = shared_path();
    let dim = arm.n();
    let cols = s.len();
    let mut q = DMatrix::<f64>::zeros(dim, cols);
    let mut dq = DMatrix::<f64>::zeros(dim, cols);
    let mut ddq = DMatrix::<f64>::zeros(dim, cols);
    let mut p = PathPoint::zeros(dim);
    for (j, &sj) in s.iter().enumerate() {
        path.eval(sj, &mut p);
        for k in 0..dim {
            q[(k, j)] = p.x[k];
            dq[(k, j)] = p.dx[k];
            ddq[(k, j)] = p.ddx[k];
        }
    }
    let tau_max = arm.tau_max[..dim].to_vec();
    let tau_min = arm.tau_min[..dim].to_vec();
    let mut robot = Robot::with_capacity(CoppArm(arm), cols);
    robot
        .with_s(s)?
        .with_q(&q.as_view(), &dq.as_view(), &ddq.as_view(), None, 0)?
        .with_axial_torque((tau_max.as_slice(), cols), (tau_min.as_slice(), cols), 0)?;
    Ok(robot)
}

/// copp's default TOPP2-RA options (silent; feasibility and comparison tolerances 1e-8).
pub fn copp_options() -> ReachSet2Options {
    ReachSet2OptionsBuilder::new()
        .build()
        .expect("default copp options")
}

/// Solve the shared problem with copp's TOPP2-RA, rest to rest over all stations: returns
/// `a = sdot^2` at the stations.
pub fn copp_solve(
    robot: &Robot<CoppArm>,
    options: &ReachSet2Options,
) -> Result<Vec<f64>, CoppError> {
    let last = robot.constraints.len() - 1;
    let problem = Topp2ProblemBuilder::new(robot, (0, last), (0.0, 0.0)).build()?;
    topp2_ra(&problem, options)
}

/// Both optimal times of the shared problem on `n` intervals and the largest difference of the
/// profiles `sdot^2`, relative to the largest `sdot^2`.
#[derive(Debug, Clone, Copy)]
pub struct Agreement {
    /// Our optimal time, s.
    pub ours: f64,
    /// copp's optimal time (its `s_to_t_topp2`), s.
    pub copp: f64,
    /// copp's profile timed by our `profile_time` (must equal `copp`).
    pub copp_by_our_formula: f64,
    /// `max |x_ours - a_copp| / max x_ours`.
    pub profile_rel_diff: f64,
    /// Our switch points (where `sddot` changes between its bounds and the MVC).
    pub switch_points: usize,
    /// Our MVC contacts.
    pub mvc_contacts: usize,
}

/// Solve the shared problem with both solvers.
pub fn agreement(n: usize) -> Agreement {
    let grid = our_grid(n);
    let s = grid.s.clone();
    let profile = Reachability::new(grid).solve().expect("our reachability");
    let x: Vec<f64> = profile.sdot.iter().map(|v| v * v).collect();
    let ours = profile.time;
    let robot = copp_robot(&s).expect("copp robot");
    let a = copp_solve(&robot, &copp_options()).expect("copp topp2_ra");
    let (copp, _) = s_to_t_topp2(&s, &a, 0.0).expect("copp time");
    let x_max = x.iter().copied().fold(0.0, f64::max);
    let diff = x
        .iter()
        .zip(&a)
        .map(|(p, q)| (p - q).abs())
        .fold(0.0, f64::max);
    Agreement {
        ours,
        copp,
        copp_by_our_formula: profile_time(&s, &a),
        profile_rel_diff: diff / x_max,
        switch_points: profile.switch_points.len(),
        mvc_contacts: profile.mvc_contacts.len(),
    }
}

#[test]
fn copp_topp2_ra_and_our_reachability_agree_on_a_serial_arm() {
    for n in [250, SHARED_N, 4000] {
        let r = agreement(n);
        let rel = (r.copp - r.ours).abs() / r.ours;
        println!(
            "3-link arm, joint spline, N = {n}: ours {:.9} s, copp {:.9} s (by our formula {:.9} s), \
             relative difference {rel:.2e}, largest profile difference {:.2e} of max sdot^2 \
             ({} switch points, {} MVC contacts)",
            r.ours,
            r.copp,
            r.copp_by_our_formula,
            r.profile_rel_diff,
            r.switch_points,
            r.mvc_contacts
        );
        assert!(
            (r.copp - r.copp_by_our_formula).abs() <= 1e-12 * r.copp,
            "N = {n}: time formulas differ"
        );
        assert!(
            rel < 1e-3,
            "N = {n}: ours {} s vs copp {} s: relative difference {rel:e}",
            r.ours,
            r.copp
        );
        // Not a trivial problem: the optimum switches and rides the MVC somewhere.
        assert!(r.switch_points >= 1, "N = {n}: no switch point");
    }
}
