//! The reference optimum: reachability vs SOCP, a closed form, grid convergence, and the
//! profile's feasibility (MVC and torque limits inside the intervals).

use common::constraints::Constraints;
use common::model::DualArm;
use common::model::Model;
use common::model::{PathSpace, SerialArm};
use common::path::{Line, Path, Shape};
use common::reference::solve_socp;
use common::reference::{GridRows, Reachability, check_torques};

fn paper(path: Path) -> Constraints {
    Constraints::new(Model::dual_arm(DualArm::paper()), path).expect("constraints")
}

#[test]
fn reachability_and_socp_agree_on_the_paper_paths() {
    for (name, path) in [
        ("line", Path::paper_line()),
        ("circle", Path::paper_circle()),
    ] {
        let mut cons = paper(path);
        let grid = GridRows::new(&mut cons, 1000).expect("grid");
        let ra = Reachability::new(grid.clone())
            .solve()
            .expect("reachability");
        let (socp, objective) = solve_socp(&grid).expect("socp");
        let rel = (ra.time - socp.time).abs() / ra.time;
        println!(
            "{name}: N=1000 reachability {:.6} s, SOCP {:.6} s (objective {:.6}), relative difference {rel:.2e}",
            ra.time, socp.time, objective
        );
        assert!(rel < 1e-3, "{name}: {} vs {}", ra.time, socp.time);
        // The reachability profile is pointwise the largest feasible one: the SOCP can exceed it
        // only by its feasibility tolerance (clarabel's tol_feas = 1e-8 is relative to the norm
        // of the right-hand side, here ~1e4 N m summed over all rows, so ~1e-4 in sdot^2).
        let xmax = ra.sdot.iter().fold(0.0f64, |m, v| m.max(v * v));
        let mut excess: f64 = 0.0;
        for i in 0..ra.sdot.len() {
            let (xs, xr) = (socp.sdot[i] * socp.sdot[i], ra.sdot[i] * ra.sdot[i]);
            excess = excess.max(xs - xr);
        }
        println!(
            "{name}: largest excess of the SOCP's sdot^2 over reachability: {excess:.2e} (max sdot^2 {xmax:.2})"
        );
        assert!(
            excess < 1e-5 * xmax,
            "{name}: SOCP above reachability by {excess}"
        );
    }
}

#[test]
fn optimal_time_converges_with_the_grid() {
    for (name, path) in [
        ("line", Path::paper_line()),
        ("circle", Path::paper_circle()),
    ] {
        let mut cons = paper(path);
        let mut times = Vec::new();
        for n in [250, 1000, 4000] {
            let grid = GridRows::new(&mut cons, n).expect("grid");
            let p = Reachability::new(grid).solve().expect("solve");
            println!(
                "{name}: N={n:5} T={:.6} s switches {:?} contacts {:?}",
                p.time,
                p.switch_points
                    .iter()
                    .map(|s| format!("{s:.4}"))
                    .collect::<Vec<_>>(),
                p.mvc_contacts
                    .iter()
                    .map(|s| format!("{s:.4}"))
                    .collect::<Vec<_>>()
            );
            times.push(p.time);
        }
        // Refining the grid changes the time less each time (first-order scheme: roughly /4).
        let d1 = (times[0] - times[1]).abs();
        let d2 = (times[1] - times[2]).abs();
        println!("{name}: |T250 - T1000| = {d1:.2e}, |T1000 - T4000| = {d2:.2e}");
        assert!(d2 < d1, "{name}: not converging: {times:?}");
        assert!(
            d2 / times[2] < 1e-3,
            "{name}: N=1000 and N=4000 differ by {d2}"
        );
    }
}

#[test]
fn double_integrator_rest_to_rest_closed_form() {
    // A 1-link arm without gravity is a double integrator in q: qdd = tau / I, a = tau_max / I.
    let (l, m, tau, big_l) = (0.5, 3.0, 4.0, 2.0);
    let arm = SerialArm::uniform(&[l], &[m], &[tau], 0.0).expect("arm");
    let path = Path::new(
        Shape::Line(Line {
            start: vec![0.0],
            end: vec![big_l],
        }),
        0.0,
        1.0,
    )
    .expect("path");
    let mut cons =
        Constraints::new(Model::planar(arm, PathSpace::Joint), path).expect("constraints");
    let a = tau / (m * l * l / 3.0);
    let exact = 2.0 * (big_l / a).sqrt();
    for n in [250, 1000] {
        let grid = GridRows::new(&mut cons, n).expect("grid");
        let ra = Reachability::new(grid.clone()).solve().expect("solve");
        let (socp, _) = solve_socp(&grid).expect("socp");
        println!(
            "double integrator N={n}: reachability {:.9}, SOCP {:.9}, exact {exact:.9}",
            ra.time, socp.time
        );
        assert!(
            (ra.time - exact).abs() < 1e-4 * exact,
            "reachability {} vs {exact}",
            ra.time
        );
        assert!(
            (socp.time - exact).abs() < 1e-4 * exact,
            "SOCP {} vs {exact}",
            socp.time
        );
        assert_eq!(
            ra.switch_points.len(),
            1,
            "one switch: {:?}",
            ra.switch_points
        );
        assert!((ra.switch_points[0] - 0.5).abs() <= 1.0 / n as f64 + 1e-12);
    }
}

#[test]
fn profile_stays_below_the_mvc_and_within_the_torque_limits() {
    for (name, path) in [
        ("line", Path::paper_line()),
        ("circle", Path::paper_circle()),
    ] {
        let mut cons = paper(path);
        let grid = GridRows::new(&mut cons, 1000).expect("grid");
        let p = Reachability::new(grid).solve().expect("solve");
        for i in 0..p.s.len() {
            assert!(
                p.sdot[i] <= p.mvc[i] * (1.0 + 1e-9),
                "{name}: above the MVC at s={}",
                p.s[i]
            );
        }
        let check = check_torques(&mut cons, &p, 10).expect("torques");
        println!(
            "{name}: largest torque-limit violation over grid + 10 points per interval: {:.3e} ({:.3e} of the limit) at s={:.4}",
            check.max_violation, check.max_relative_violation, check.worst_s
        );
        // At the grid points the rows hold exactly (to rounding) ...
        let at_grid = check_torques(&mut cons, &p, 0).expect("grid torques");
        assert!(
            at_grid.max_relative_violation < 1e-9,
            "{name}: grid violation {}",
            at_grid.max_relative_violation
        );
        // ... and inside the intervals the violation is second order in the grid step.
        assert!(
            check.max_relative_violation < 1e-4,
            "{name}: interval violation {}",
            check.max_relative_violation
        );
    }
}

/// The forward pass's upper bound without the stage built is the built stage's, bit for bit,
/// at every stage of both paper paths, at speeds inside and beyond the controllable sets.
#[test]
fn stage_upper_accel_is_the_stage_bound() {
    for path in [Path::paper_line(), Path::paper_circle()] {
        let mut cons = paper(path);
        let grid = GridRows::new(&mut cons, 400).expect("grid");
        let mut ra = Reachability::new(grid.clone());
        ra.solve().expect("solve");
        let sets = ra.controllable_sets().to_vec();
        let mut stage = common::constraints::Rows::default();
        let mut compared = 0;
        for i in 0..grid.n() {
            grid.stage(i, sets[i + 1], &mut stage);
            for f in [0.0, 0.3, 0.9, 1.0, 1.5] {
                let x = f * sets[i].1;
                let b = stage.accel_bounds(x);
                match grid.stage_upper_accel(i, sets[i + 1], x) {
                    Some(hi) => {
                        assert_eq!(hi.to_bits(), b.hi.to_bits(), "stage {i}, x {x}");
                        compared += 1;
                    }
                    None => assert!(!b.hi.is_finite() || !b.feasible(), "stage {i}, x {x}"),
                }
            }
        }
        assert!(compared > 4 * grid.n(), "compared only {compared}");
    }
}
