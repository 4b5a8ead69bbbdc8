//! Joint drives (armature, Coulomb and viscous friction) end to end in our own code: the
//! model's dynamics against its kind's, the path coefficients against the torque of the motion
//! they describe, the config's keys, the reference optimum with viscous friction (its solves,
//! its exact feasibility, the SOCP check on the same rows), and the plant's stick-slip. The
//! independent implementations (pinocchio, toppra) check the same numbers in
//! `tests/tests/dynamics_reference.rs`.

use common::config::{Config, DEFAULT_CONFIG};
use common::constraints::{Constraints, Rows};
use common::model::{Drives, MAX_DOF, MassMatrix, Model, PathSpace, SerialArm};
use common::path::{Line, Path, Shape};
use common::reference::{GridRows, Reachability, check_torques, solve_exact, solve_socp};
use common::sim::{PlantConfig, PlantSim};

/// The built-in config with `extra` (scenario tables) appended.
fn config_with(extra: &str) -> Result<Config, common::config::ConfigError> {
    Config::from_toml(&format!("{DEFAULT_CONFIG}\n{extra}"), "launch.toml")
}

/// The arm6 scenario (launch.toml) as scenario `name`, its robot table with `drives`
/// (`, armature = [..]` etc.) added.
fn arm6_with(name: &str, drives: &str) -> String {
    format!(
        "[scenarios.{name}]\nrobot = {{ kind = \"urdf\", file = \"assets/urdf/ur5e.urdf\", tip = \
         \"tool0\", payload = {{ mass = 5.0, com = [0.0, 0.0, 0.05] }}{drives} }}\npath = {{ kind = \
         \"spline\", waypoints = {ARM6_WAYPOINTS} }}\n"
    )
}

/// The arm6 scenario's waypoints (launch.toml).
const ARM6_WAYPOINTS: &str = "[[0.0, -0.3, 0.6, -1.4, -1.57, 0.0], [0.18, -0.09, 0.7, -1.33, \
    -1.47, 0.14], [0.39, 0.16, 0.85, -1.26, -1.36, 0.32], [0.56, 0.4, 1.02, -1.19, -1.29, 0.49]]";

const ARM: &str = ", armature = [0.1, 0.1, 0.1, 0.1, 0.1, 0.1]";
const COULOMB: &str = ", friction = { coulomb = [1.0, 1.0, 1.0, 1.0, 1.0, 1.0] }";
const VISCOUS: &str = ", friction = { viscous = [0.5, 0.5, 0.5, 0.5, 0.5, 0.5] }";
const BOTH: &str = ", friction = { coulomb = [1.0, 1.0, 1.0, 1.0, 1.0, 1.0], viscous = [0.5, 0.5, 0.5, 0.5, 0.5, 0.5] }";

fn arm6_model(drives: &str) -> (Model, Path) {
    let cfg = config_with(&arm6_with("drv", drives)).expect("config");
    (
        cfg.model("drv", false).expect("model"),
        cfg.path("drv").expect("path"),
    )
}

/// With drives the inverse dynamics, mass matrix and energy are the kind's plus the
/// armature's; the forward dynamics inverts the joint torques (friction included); zero drives
/// give the kind's own numbers bit for bit.
#[test]
fn the_model_adds_armature_and_friction_to_its_kind() {
    let (plain, _) = arm6_model("");
    let (model, _) = arm6_model(&format!("{ARM}{BOTH}"));
    let n = model.n();
    let q = [0.1, -0.4, 0.7, -1.3, -1.5, 0.2, 0.0, 0.0];
    let qd = [0.3, -0.2, 0.5, 0.0, 1.1, -0.7, 0.0, 0.0];
    let qdd = [1.0, -2.0, 0.5, 3.0, -1.5, 2.5, 0.0, 0.0];
    let (mut a, mut b) = ([0.0; MAX_DOF], [0.0; MAX_DOF]);
    plain
        .inverse_dynamics(&q, &qd, &qdd, 1.0, 0.0, &mut a)
        .expect("id");
    model
        .inverse_dynamics(&q, &qd, &qdd, 1.0, 0.0, &mut b)
        .expect("id");
    for i in 0..n {
        assert!((b[i] - a[i] - 0.1 * qdd[i]).abs() < 1e-12, "joint {i}");
    }
    let mut t = [0.0; MAX_DOF];
    model
        .joint_torques(&q, &qd, &qdd, 0.0, &mut t)
        .expect("torques");
    for i in 0..n {
        let dry = if qd[i] > 0.0 {
            1.0
        } else if qd[i] < 0.0 {
            -1.0
        } else {
            0.0
        };
        assert!((t[i] - b[i] - dry - 0.5 * qd[i]).abs() < 1e-12, "joint {i}");
    }
    let (mut ws_p, mut ws) = (plain.workspace(), model.workspace());
    let (mut mp, mut m) = (MassMatrix::zeros(), MassMatrix::zeros());
    plain.mass_matrix(&q, 0.0, &mut ws_p, &mut mp).expect("M");
    model.mass_matrix(&q, 0.0, &mut ws, &mut m).expect("M");
    let added = (m - mp).view((0, 0), (n, n)).into_owned();
    assert!((added - nalgebra::DMatrix::<f64>::from_diagonal_element(n, n, 0.1)).amax() < 1e-14);
    assert_eq!(m[(n, n)], 1.0, "the identity outside the joints");
    let mut back = [0.0; MAX_DOF];
    model
        .forward_dynamics(&q, &qd, &t, &mut ws, &mut back)
        .expect("fd");
    for i in 0..n {
        assert!(
            (back[i] - qdd[i]).abs() < 1e-9,
            "joint {i}: {} vs {}",
            back[i],
            qdd[i]
        );
    }
    let ep = plain.energy(&q, &qd).expect("energy");
    let e = model.energy(&q, &qd).expect("energy");
    let rotor: f64 = (0..n).map(|i| 0.05 * qd[i] * qd[i]).sum();
    assert!((e - ep - rotor).abs() < 1e-12);
    // Zero drives: the kind's own bits.
    let zero = plain.clone().with_drives(Drives::NONE).expect("none");
    let mut z = [0.0; MAX_DOF];
    zero.inverse_dynamics(&q, &qd, &qdd, 1.0, 0.0, &mut z)
        .expect("id");
    assert_eq!(z.map(f64::to_bits), a.map(f64::to_bits));
}

/// Along the path the coefficients give the joint torques of the motion they describe, for
/// `sdot > 0`: `c u + d x + e + v sdot = joint_torques(q, q' sdot, q' u + q'' x)`, friction
/// included.
#[test]
fn the_path_coefficients_give_the_torques_of_the_motion() {
    let (model, path) = arm6_model(&format!("{ARM}{BOTH}"));
    let n = model.n();
    let mut cons = Constraints::new(model.clone(), path.clone()).expect("constraints");
    let mut worst: f64 = 0.0;
    for k in 0..=20 {
        let s = k as f64 / 20.0;
        let (u, sdot) = (0.7 - 0.05 * k as f64, 0.4 + 0.1 * k as f64);
        let x = sdot * sdot;
        cons.eval_coeffs(s).expect("coeffs");
        let w = cons.required_force(u, x);
        let p = path.at(s);
        let mut qd = [0.0; MAX_DOF];
        let mut qdd = [0.0; MAX_DOF];
        for i in 0..n {
            qd[i] = p.dx[i] * sdot;
            qdd[i] = p.dx[i] * u + p.ddx[i] * x;
        }
        let mut t = [0.0; MAX_DOF];
        model
            .joint_torques(&p.x, &qd, &qdd, s, &mut t)
            .expect("torques");
        for i in 0..n {
            worst = worst.max((w[i] - t[i]).abs() / (1.0 + t[i].abs()));
        }
    }
    assert!(
        worst < 1e-12,
        "coefficients and torques differ by {worst:e}"
    );
}

/// A joint that rests along the path (constant in a joint-space line) carries the static
/// friction band: its rows hold for friction either way.
#[test]
fn a_joint_resting_along_the_path_gets_the_static_band() {
    let arm = SerialArm::uniform(&[0.5, 0.4], &[2.0, 1.0], &[30.0, 10.0], 9.81).expect("arm");
    let drives = Drives::from_lists(2, None, Some(&[2.0, 1.5]), None).expect("drives");
    let model = Model::planar(arm.clone(), PathSpace::Joint)
        .with_drives(drives)
        .expect("joint-space arm takes drives");
    let path = Path::new(
        Shape::Line(Line {
            start: vec![0.2, 0.5],
            end: vec![1.0, 0.5],
        }),
        0.0,
        1.0,
    )
    .expect("path");
    let mut cons = Constraints::new(model, path.clone()).expect("constraints");
    let mut plain =
        Constraints::new(Model::planar(arm, PathSpace::Joint), path).expect("constraints");
    let (mut r, mut rp) = (Rows::default(), Rows::default());
    cons.rows(0.5, &mut r).expect("rows");
    plain.rows(0.5, &mut rp).expect("rows");
    let c = cons.coeffs();
    assert_eq!((c.band[0], c.band[1]), (0.0, 1.5));
    // Joint 1 moves forward: its rows shift by +2 N m; joint 2 rests: both rows tighten by 1.5.
    assert!((r.g[0] - (rp.g[0] - 2.0)).abs() < 1e-12 && (r.g[1] - (rp.g[1] + 2.0)).abs() < 1e-12);
    assert!((r.g[2] - (rp.g[2] - 1.5)).abs() < 1e-12 && (r.g[3] - (rp.g[3] - 1.5)).abs() < 1e-12);
}

/// The dual arm refuses drives by name; a serial arm's lists must have one value per link;
/// values must be finite and >= 0; a URDF arm's lists one per moving joint.
#[test]
fn the_config_keys_are_checked_by_name() {
    let dual = "[scenarios.bad]\nrobot = { kind = \"paper-dual-arm\", armature = [0.1, 0.1, 0.1] }\npath = { kind = \"paper-line\" }\n";
    let e = config_with(dual)
        .expect_err("dual arm with armature")
        .to_string();
    assert!(
        e.contains("scenarios.bad.robot.armature") && e.contains("paper-dual-arm"),
        "{e}"
    );
    let serial = |drives: &str| {
        format!(
            "[scenarios.bad]\nrobot = {{ kind = \"serial\", lengths = [0.5, 0.4], masses = [2.0, 1.0], \
             tau_max = [60.0, 40.0], space = \"joint\", gravity = 9.81{drives} }}\npath = {{ kind = \
             \"spline\", waypoints = [[0.0, 0.3], [0.5, 0.6], [1.0, 0.2]] }}\n"
        )
    };
    let ok = config_with(&serial(
        ", armature = [0.05, 0.02], friction = { viscous = [0.1, 0.2] }",
    ))
    .expect("serial arm with drives");
    let d = *ok.model("bad", false).expect("model").drives();
    assert_eq!(
        (d.armature[1], d.viscous[1], d.coulomb[0]),
        (0.02, 0.2, 0.0)
    );
    for (drives, key) in [
        (", armature = [0.05]", "scenarios.bad.robot.armature"),
        (
            ", friction = { coulomb = [1.0, -1.0] }",
            "scenarios.bad.robot.friction.coulomb[1]",
        ),
        (
            ", friction = { viscous = [1.0, inf] }",
            "scenarios.bad.robot.friction.viscous[1]",
        ),
    ] {
        let e = config_with(&serial(drives)).expect_err(drives).to_string();
        assert!(e.contains(key), "{drives}: {e}");
    }
    let e = config_with(&arm6_with("bad", ", armature = [0.1, 0.1]"))
        .expect_err("two values for six joints")
        .to_string();
    assert!(
        e.contains("scenarios.bad.robot.armature") && e.contains("one per joint: 6"),
        "{e}"
    );
    let e = config_with(&arm6_with("bad", ", friction = { dry = [1.0] }"))
        .expect_err("unknown key")
        .to_string();
    assert!(e.contains("dry"), "{e}");
}

/// A URDF's `<dynamics damping friction>` become the joints' viscous and Coulomb friction; a
/// list of the config replaces the URDF's.
#[test]
fn urdf_dynamics_are_read_and_the_config_wins() {
    let dir = std::env::temp_dir().join(format!("tol-drives-{}", std::process::id()));
    std::fs::create_dir_all(&dir).expect("dir");
    let text = common::config::SHIPPED_URDFS[0].1.replace(
        "<joint name=\"elbow_joint\" type=\"revolute\">",
        "<joint name=\"elbow_joint\" type=\"revolute\"><dynamics damping=\"0.7\" friction=\"2.5\"/>",
    );
    assert!(
        text.contains("damping=\"0.7\""),
        "the URDF has an elbow_joint"
    );
    std::fs::write(dir.join("arm.urdf"), &text).expect("urdf");
    let table = |drives: &str| {
        format!(
            "[scenarios.u]\nrobot = {{ kind = \"urdf\", file = \"{}\", tip = \"tool0\"{drives} }}\npath = {{ kind = \"line\", start = [0.0, -0.3, 0.6, -1.4, -1.57, 0.0], end = [0.1, -0.2, 0.7, -1.3, -1.5, 0.1] }}\n",
            dir.join("arm.urdf").display()
        )
    };
    let from_urdf = *config_with(&table(""))
        .expect("config")
        .model("u", false)
        .expect("model")
        .drives();
    assert_eq!((from_urdf.viscous[2], from_urdf.coulomb[2]), (0.7, 2.5));
    assert_eq!((from_urdf.viscous[0], from_urdf.coulomb[1]), (0.0, 0.0));
    let over = *config_with(&table(
        ", friction = { coulomb = [0.1, 0.1, 0.1, 0.1, 0.1, 0.1] }",
    ))
    .expect("config")
    .model("u", false)
    .expect("model")
    .drives();
    assert_eq!((over.viscous[2], over.coulomb[2]), (0.7, 0.1));
    let _ = std::fs::remove_dir_all(&dir);
}

/// With viscous friction the reference solves again until the time stops falling: each solve
/// is at least as fast, the optimum's exact torques (the viscous term from `sdot`, not from a
/// row) stay within the limits, and the SOCP check on the same rows finds the same optimum.
#[test]
fn the_viscous_optimum_is_feasible_under_the_exact_friction() {
    let (model, path) = arm6_model(&format!("{ARM}{BOTH}"));
    let mut cons = Constraints::new(model, path.clone()).expect("constraints");
    let solved = solve_exact(&mut cons, 400).expect("optimum");
    let t = &solved.times;
    eprintln!("arm6 with armature, Coulomb and viscous friction, N = 400: solves {t:?}");
    assert!(t.len() >= 3, "one solve only: {t:?}");
    for w in t.windows(2) {
        assert!(w[1] <= w[0], "a solve got slower: {t:?}");
    }
    let n = t.len();
    assert!(
        (t[n - 2] - t[n - 1]).abs() <= 1e-12 * t[n - 1],
        "not converged: {t:?}"
    );
    assert!(
        t[0] - t[n - 1] > 1e-4 * t[0],
        "the solves changed nothing: {t:?}"
    );
    assert!(cons.model().speed_reference().is_some());
    // At the grid points, where the interpolation scheme imposes the rows.
    let check = check_torques(&mut cons, &solved.profile, 0).expect("check");
    assert!(
        check.max_relative_violation < 1e-9,
        "the exact torques exceed a limit by {:e} of it at s = {}",
        check.max_relative_violation,
        check.worst_s
    );
    // What the learners and the trial controller build from the model: the same rows, so
    // the same optimum, bit for bit.
    let mut fresh = Constraints::new(cons.model().clone(), path).expect("constraints");
    let grid = GridRows::new(&mut fresh, 400).expect("rows");
    let again = Reachability::new(grid.clone()).solve().expect("again");
    assert_eq!(again.time.to_bits(), solved.profile.time.to_bits());
    let (socp, _) = solve_socp(&grid).expect("socp");
    let rel = (socp.time - again.time).abs() / again.time;
    eprintln!(
        "reachability {:.9} s, SOCP {:.9} s on the same rows: {rel:.1e}",
        again.time, socp.time
    );
    // clarabel's tolerances (1e-8 feasibility, relative to the rows' norm) limit the SOCP's
    // agreement, as in `reference.rs`.
    assert!(
        rel < 1e-5,
        "SOCP {} vs reachability {}",
        socp.time,
        again.time
    );
}

/// Armature slows the optimum (more inertia, the same torques); without viscous friction one
/// solve; with Coulomb friction the optimum still meets every limit.
#[test]
fn armature_and_coulomb_friction_change_the_optimum_as_they_should() {
    let time = |drives: &str| {
        let (model, path) = arm6_model(drives);
        let mut cons = Constraints::new(model, path).expect("constraints");
        let solved = solve_exact(&mut cons, 400).expect("optimum");
        assert_eq!(solved.times.len(), 1, "{drives}");
        let check = check_torques(&mut cons, &solved.profile, 0).expect("check");
        assert!(
            check.max_relative_violation < 1e-9,
            "{drives}: {:e} at s = {}",
            check.max_relative_violation,
            check.worst_s
        );
        solved.profile.time
    };
    let (plain, arm, coulomb) = (time(""), time(ARM), time(&format!("{ARM}{COULOMB}")));
    eprintln!("arm6, N = 400: plain {plain:.6} s, armature {arm:.6} s, + Coulomb {coulomb:.6} s");
    assert!(arm > plain * 1.001, "{arm} vs {plain}");
    assert!(
        (coulomb - arm).abs() > 1e-5 * arm,
        "Coulomb friction changed nothing"
    );
    let v = time(&format!("{ARM}{VISCOUS}").replace(
        "viscous = [0.5, 0.5, 0.5, 0.5, 0.5, 0.5]",
        "viscous = [0.0, 0.0, 0.0, 0.0, 0.0, 0.0]",
    ));
    assert_eq!(
        v.to_bits(),
        arm.to_bits(),
        "zero viscous friction changes the bits"
    );
}

/// A plant of one joint (a planar link, no gravity) with Coulomb friction: spun up and left
/// without torque, it slows at `fc / (I + a)` and stops within a sub-step of when it should,
/// then stays exactly at rest; a torque below the friction moves it not at all, one above it
/// accelerates it at `(tau - fc) / (I + a)`.
#[test]
fn the_plant_sticks_and_slips() {
    let arm = SerialArm::uniform(&[1.0], &[3.0], &[10.0], 0.0).expect("arm");
    let inertia = 3.0 / 3.0; // m L^2 / 3 about the joint
    let (arm_a, fc) = (0.5, 2.0);
    let drives = Drives::from_lists(1, Some(&[arm_a]), Some(&[fc]), None).expect("drives");
    let model = Model::planar(arm, PathSpace::Joint)
        .with_drives(drives)
        .expect("drives");
    let path = Path::new(
        Shape::Line(Line {
            start: vec![0.0],
            end: vec![1.0],
        }),
        0.0,
        1.0,
    )
    .expect("path");
    let cfg = PlantConfig {
        rate_hz: 1000.0,
        substeps: 2,
    };
    let mut sim = PlantSim::new(model, path.clone(), cfg);
    sim.reset_on_path(&path, 0.0, 1).expect("reset");
    let decel = fc / (inertia + arm_a);
    sim.set_state(&[0.0], &[1.5]);
    sim.set_torque(&[0.0]);
    let stop_at = 1.5 / decel;
    let mut stopped = None;
    for k in 1..=2000 {
        sim.tick().expect("tick");
        let (_, gd) = sim.state();
        if gd[0] == 0.0 && stopped.is_none() {
            stopped = Some(k as f64 * 1e-3);
        }
        if stopped.is_some() {
            assert_eq!(gd[0], 0.0, "moved again after it stuck, tick {k}");
        }
    }
    let stopped = stopped.expect("it stops");
    // Within the tick the velocity reaches zero in (or the next, where the last sub-step
    // leaves a rounding residue).
    assert!(
        (stopped - stop_at).abs() <= 1.0e-3 + 1e-9,
        "stopped at {stopped} s, expected {stop_at} s"
    );
    let (g, _) = sim.state();
    let travel = 1.5 * 1.5 / (2.0 * decel);
    assert!(
        (g[0] - travel).abs() < 2e-3,
        "travelled {} vs {travel}",
        g[0]
    );
    // At rest: a torque below the friction holds still, exactly.
    let q_rest = g[0];
    sim.set_torque(&[0.9 * fc]);
    for _ in 0..500 {
        sim.tick().expect("tick");
    }
    assert_eq!(sim.state().0[0].to_bits(), q_rest.to_bits());
    assert_eq!(sim.state().1[0], 0.0);
    // Above it: slips, at (tau - fc) / (I + a).
    sim.set_torque(&[fc + 1.0]);
    for _ in 0..100 {
        sim.tick().expect("tick");
    }
    let v = sim.state().1[0];
    let expect = 1.0 / (inertia + arm_a) * 0.1;
    assert!((v - expect).abs() < 1e-9, "{v} vs {expect}");
}

/// The 6-joint arm at rest under a torque within its static friction of the gravity torque
/// stays exactly where it is (no chatter), tick after tick.
#[test]
fn a_loaded_arm_at_rest_does_not_chatter() {
    let (model, path) = arm6_model(&format!("{ARM}{COULOMB}"));
    let mut sim = PlantSim::new(
        model.clone(),
        path.clone(),
        PlantConfig {
            rate_hz: 1000.0,
            substeps: 2,
        },
    );
    sim.reset_on_path(&path, 0.3, 1).expect("reset");
    let g0: Vec<f64> = sim.state().0.to_vec();
    let mut grav = [0.0; MAX_DOF];
    model
        .inverse_dynamics(&g0, &[0.0; MAX_DOF], &[0.0; MAX_DOF], 1.0, 0.3, &mut grav)
        .expect("gravity");
    let tau: Vec<f64> = (0..6)
        .map(|i| grav[i] + if i % 2 == 0 { 0.8 } else { -0.8 })
        .collect();
    sim.set_torque(&tau);
    for _ in 0..1000 {
        sim.tick().expect("tick");
        let (g, gd) = sim.state();
        assert!(gd.iter().all(|&v| v == 0.0), "moving: {gd:?}");
        assert_eq!(g, &g0[..]);
    }
}
