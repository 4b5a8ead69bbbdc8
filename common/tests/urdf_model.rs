//! The URDF arm behind `Model` (`Model::Arm3d`), its joint velocity and acceleration rows,
//! and the `urdf` robot kind of `launch.toml`: equation (7) against the inverse dynamics it
//! comes from, the rows against their definitions, the config's errors naming what was wrong.

use common::config::{Checked, Config, ConfigError, DEFAULT_CONFIG};
use common::constraints::{Constraints, Rows};
use common::model::{MAX_DOF, PathCoeffs, SpatialArm};
use common::path::PathPoint;

fn config() -> Config {
    Config::from_toml(DEFAULT_CONFIG, "launch.toml").expect("built-in config")
}

/// `launch.toml` with the arm6 robot table replaced by `robot`.
fn with_arm6_robot(robot: &str) -> String {
    let text = DEFAULT_CONFIG;
    let start = text.find("[scenarios.arm6]").expect("arm6 scenario");
    let line = text[start..].find("robot = ").expect("robot line") + start;
    let end = text[line..].find('\n').expect("line end") + line;
    format!("{}{robot}{}", &text[..line], &text[end..])
}

#[test]
fn arm6_coefficients_are_the_inverse_dynamics_along_the_path() {
    let cfg = config();
    let model = cfg.model("arm6", false).expect("model");
    assert!(model.kind::<SpatialArm>().is_some());
    assert_eq!((model.n(), model.m(), model.path_dim()), (6, 6, 6));
    let path = cfg.path("arm6").expect("path");
    let mut p = PathPoint::zeros(6);
    let mut c = PathCoeffs::zeros(6, 6);
    for (s, sdot, sddot) in [(0.0, 0.0, 3.0), (0.3, 2.5, -1.0), (0.8, 4.0, -7.0)] {
        path.eval(s, &mut p);
        model.path_coeffs_at(&p, s, &mut c).expect("coefficients");
        // c sddot + d sdot^2 + e = ID(q, q' sdot, q' sddot + q'' sdot^2) with gravity.
        let mut qd = [0.0; MAX_DOF];
        let mut qdd = [0.0; MAX_DOF];
        for k in 0..6 {
            qd[k] = p.dx[k] * sdot;
            qdd[k] = p.dx[k] * sddot + p.ddx[k] * sdot * sdot;
        }
        let mut tau = [0.0; MAX_DOF];
        model
            .inverse_dynamics(&p.x, &qd, &qdd, 1.0, s, &mut tau)
            .expect("inverse dynamics");
        for k in 0..6 {
            let lhs = c.c[k] * sddot + c.d[k] * sdot * sdot + c.e[k];
            assert!(
                (lhs - tau[k]).abs() <= 1e-10 * (1.0 + tau[k].abs()),
                "s = {s}, joint {k}: {lhs} vs {}",
                tau[k]
            );
            assert_eq!(c.b[k][k], 1.0);
        }
    }
}

#[test]
fn forward_dynamics_inverts_the_inverse_dynamics() {
    let cfg = config();
    let model = cfg.model("arm6", true).expect("model");
    let mut ws = model.workspace();
    let q = [0.3, -0.4, 0.9, -1.2, -1.5, 0.2];
    let qd = [0.5, -1.0, 0.7, 0.2, -0.3, 1.1];
    let tau = [20.0, -60.0, 15.0, 3.0, -2.0, 1.0];
    let mut qdd = [0.0; MAX_DOF];
    model
        .forward_dynamics(&q, &qd, &tau, &mut ws, &mut qdd)
        .expect("forward dynamics");
    let mut back = [0.0; MAX_DOF];
    model
        .inverse_dynamics(&q, &qd, &qdd, 1.0, 0.0, &mut back)
        .expect("inverse dynamics");
    for k in 0..6 {
        assert!(
            (back[k] - tau[k]).abs() < 1e-9,
            "joint {k}: {} vs {}",
            back[k],
            tau[k]
        );
    }
    assert!(model.energy(&q, &qd).expect("energy").is_finite());
}

#[test]
fn velocity_and_acceleration_rows_follow_their_definitions() {
    let cfg = config();
    let mut model = cfg.model("arm6", false).expect("model");
    let arm = &mut model.kind_mut::<SpatialArm>().expect("a URDF arm").arm;
    for k in 0..6 {
        arm.set_acceleration_limit(k, Some(10.0 + k as f64));
    }
    let path = cfg.path("arm6").expect("path");
    let mut cons = Constraints::new(model, path.clone()).expect("constraints");
    assert!(cons.has_joint_limits());
    let mut rows = Rows::default();
    let mut p = PathPoint::zeros(6);
    for s in [0.05, 0.5, 0.95] {
        cons.rows(s, &mut rows).expect("rows");
        path.eval(s, &mut p);
        // 12 torque rows, then per joint one velocity row and two acceleration rows.
        assert_eq!(rows.count, 12 + 6 * 3, "s = {s}");
        for k in 0..6 {
            let r = 12 + 3 * k;
            let v = std::f64::consts::PI; // the URDF's velocity limit
            assert_eq!((rows.a[r], rows.b[r]), (0.0, 1.0));
            let cap = v * v / (p.dx[k] * p.dx[k]);
            assert!((rows.g[r] - cap).abs() <= 1e-12 * cap, "s = {s}, joint {k}");
            let a = 10.0 + k as f64;
            assert_eq!(
                (rows.a[r + 1], rows.b[r + 1], rows.g[r + 1]),
                (p.dx[k], p.ddx[k], a)
            );
            assert_eq!(
                (rows.a[r + 2], rows.b[r + 2], rows.g[r + 2]),
                (-p.dx[k], -p.ddx[k], a)
            );
        }
        // At rest the admissible sddot is where every joint's acceleration is in its bound.
        let b = rows.accel_bounds(0.0);
        let mut hi = f64::INFINITY;
        for k in 0..6 {
            if p.dx[k] != 0.0 {
                hi = hi.min((10.0 + k as f64) / p.dx[k].abs());
            }
        }
        assert!(b.hi <= hi * (1.0 + 1e-12), "s = {s}: {} > {hi}", b.hi);
    }
    // The MVC is at most the velocity limit's: max_k |q_k'| MVC <= v.
    for s in [0.1, 0.4, 0.9] {
        path.eval(s, &mut p);
        let mvc = cons.mvc(s).expect("mvc");
        let fastest = (0..6).map(|k| p.dx[k].abs()).fold(0.0, f64::max);
        assert!(
            mvc * fastest <= std::f64::consts::PI * (1.0 + 1e-12),
            "s = {s}"
        );
    }
    // Above the velocity MVC, the interval is empty and brakes as hard as the torque and
    // acceleration rows allow (finite: never an infinite sddot).
    cons.rows(0.5, &mut rows).expect("rows");
    let x_hi = rows.velocity_range().x_hi;
    let b = rows.accel_bounds(1.01 * x_hi);
    assert!(!b.feasible());
    assert!(b.lo.is_finite() && b.hi.is_finite());
    assert!(b.lo.min(b.hi) < 0.0);
}

#[test]
fn config_limits_tighten_the_urdf_ones_and_are_checked() {
    let robot = r#"robot = { kind = "urdf", file = "assets/urdf/ur5e.urdf", tip = "tool0", velocity_limits = [1.0, 5.0, 1.0, 1.0, 1.0, 1.0], acceleration_limits = [8.0, 8.0, 8.0, 9.0, 9.0, 9.0] }"#;
    let cfg = Config::from_toml(&with_arm6_robot(robot), "x.toml").expect("valid");
    let model = cfg.model("arm6", false).expect("model");
    let v = model.velocity_limits();
    // The tighter of URDF (pi) and config.
    assert_eq!(v[0], Some(1.0));
    assert_eq!(v[1], Some(std::f64::consts::PI));
    assert_eq!(model.acceleration_limits()[3], Some(9.0));

    let short = r#"robot = { kind = "urdf", file = "assets/urdf/ur5e.urdf", velocity_limits = [1.0, 1.0] }"#;
    let err = Config::from_toml(&with_arm6_robot(short), "x.toml").expect_err("length");
    let msg = err.to_string();
    assert!(
        msg.contains("scenarios.arm6.robot.velocity_limits"),
        "{msg}"
    );
    assert!(msg.contains("6"), "{msg}");

    let bad = r#"robot = { kind = "urdf", file = "assets/urdf/ur5e.urdf", acceleration_limits = [8.0, 8.0, -1.0, 9.0, 9.0, 9.0] }"#;
    let msg = Config::from_toml(&with_arm6_robot(bad), "x.toml")
        .expect_err("negative")
        .to_string();
    assert!(msg.contains("acceleration_limits[2]"), "{msg}");
    assert!(msg.contains("elbow_joint"), "{msg}");
}

#[test]
fn config_errors_name_the_file_and_the_joint() {
    let missing = r#"robot = { kind = "urdf", file = "no/such/arm.urdf" }"#;
    let err = Config::from_toml(&with_arm6_robot(missing), "x.toml").expect_err("missing");
    assert!(matches!(err, ConfigError::Urdf { .. }), "{err:?}");
    let msg = err.to_string();
    assert!(
        msg.contains("no/such/arm.urdf") && msg.contains("robot.file"),
        "{msg}"
    );

    // A URDF whose joint has no effort limit: the error names the file and the joint.
    let dir = std::env::temp_dir().join(format!("tol-urdf-test-{}", std::process::id()));
    std::fs::create_dir_all(&dir).expect("dir");
    let text = std::fs::read_to_string(concat!(
        env!("CARGO_MANIFEST_DIR"),
        "/../assets/urdf/ur5e.urdf"
    ))
    .expect("shipped urdf");
    let broken = text.replacen("effort=\"28\"", "effort=\"-28\"", 1);
    std::fs::write(dir.join("broken.urdf"), broken).expect("write");
    let cfg_text = with_arm6_robot(r#"robot = { kind = "urdf", file = "broken.urdf" }"#);
    std::fs::write(dir.join("launch.toml"), &cfg_text).expect("write");
    // Relative to the config file's directory.
    let err = Config::load(&dir.join("launch.toml")).expect_err("broken");
    let msg = err.to_string();
    assert!(msg.contains("broken.urdf"), "{msg}");
    assert!(msg.contains("wrist_1_joint"), "{msg}");
    // And a correct copy beside the config loads from there, not from the compiled-in one.
    std::fs::write(dir.join("ok.urdf"), &text).expect("write");
    let ok = with_arm6_robot(r#"robot = { kind = "urdf", file = "ok.urdf", tip = "tool0" }"#);
    std::fs::write(dir.join("launch.toml"), ok).expect("write");
    let cfg = Config::load(&dir.join("launch.toml")).expect("loads beside the config");
    assert_eq!(cfg.model("arm6", false).expect("model").n(), 6);
    let _ = std::fs::remove_dir_all(&dir);

    // A path outside a joint's position limits names the URDF joint.
    let text = DEFAULT_CONFIG.replace(
        "[[0.0, -0.3, 0.6, -1.4, -1.57, 0.0],",
        "[[0.0, -0.3, 3.5, -1.4, -1.57, 0.0],",
    );
    assert_ne!(text, DEFAULT_CONFIG, "the arm6 path's first waypoint moved");
    let msg = Config::from_toml(&text, "x.toml")
        .expect_err("outside the elbow's limits")
        .to_string();
    assert!(
        msg.contains("elbow_joint") && msg.contains("scenarios.arm6.path"),
        "{msg}"
    );
}

/// The plant and the controller check only the scenario they run in depth (the launcher,
/// `Config::load`, every one): a file whose arm6 path leaves the elbow's limits loads for
/// `paper-line` and is refused for `arm6`, naming the joint; the values of every scenario are
/// range-checked either way, and an unknown scenario is named.
#[test]
fn a_process_checks_in_depth_only_the_scenario_it_runs() {
    let urdf = concat!(env!("CARGO_MANIFEST_DIR"), "/../assets/urdf/ur5e.urdf");
    let broken = DEFAULT_CONFIG
        .replace("assets/urdf/ur5e.urdf", urdf)
        .replace(
            "[[0.0, -0.3, 0.6, -1.4, -1.57, 0.0],",
            "[[0.0, -0.3, 3.5, -1.4, -1.57, 0.0],",
        );
    assert!(
        broken.contains("[[0.0, -0.3, 3.5,"),
        "the arm6 path's first waypoint moved"
    );
    let dir = std::env::temp_dir().join(format!("tol-checked-{}", std::process::id()));
    std::fs::create_dir_all(&dir).expect("dir");
    let file = dir.join("launch.toml");
    std::fs::write(&file, &broken).expect("write");
    let load = |checked| Config::load_or_builtin_checked(Some(&file), checked);

    let every = load(Checked::Every).expect_err("the whole file is checked");
    assert!(every.to_string().contains("elbow_joint"), "{every}");
    assert!(
        Config::load(&file).is_err(),
        "Config::load checks every scenario"
    );
    let cfg = load(Checked::Only(Some("paper-line"))).expect("paper-line is fine");
    assert!(
        cfg.scenarios.contains_key("arm6"),
        "loaded with the broken scenario in it"
    );
    load(Checked::Only(None)).expect("the default scenario, paper-line, is fine");
    let own = load(Checked::Only(Some("arm6"))).expect_err("arm6 is the broken one");
    let msg = own.to_string();
    assert!(
        msg.contains("elbow_joint") && msg.contains("scenarios.arm6.path"),
        "{msg}"
    );
    let unknown = load(Checked::Only(Some("no-such"))).expect_err("unknown");
    assert!(unknown.to_string().contains("no-such"), "{unknown}");

    // A value out of range in another scenario is refused all the same.
    let out_of_range = DEFAULT_CONFIG.replace(
        "[scenarios.arm6]\n",
        "[scenarios.arm6]\ncommand_delay_ticks = 100000\n",
    );
    assert_ne!(out_of_range, DEFAULT_CONFIG);
    std::fs::write(&file, &out_of_range).expect("write");
    let err = load(Checked::Only(Some("paper-line"))).expect_err("range");
    assert!(
        err.to_string()
            .contains("scenarios.arm6.command_delay_ticks"),
        "{err}"
    );
    let _ = std::fs::remove_dir_all(&dir);
}
