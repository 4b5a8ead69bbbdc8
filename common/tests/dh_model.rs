//! The `dh` robot kind: a serial arm given by its Denavit-Hartenberg table. With every twist
//! and offset zero the table is a planar arm, so its dynamics and its optimum must be the
//! planar serial arm's (uniform rods: the table's default mass properties), which is built by
//! another model (`model::chain`'s planar recursion, not the spatial RNEA).

use common::config::{Config, ConfigError, DEFAULT_CONFIG};
use common::constraints::Constraints;
use common::model::{Arm3dSpace, DhTable, MAX_DOF, Model, PathSpace, SerialArm, SpatialArm};
use common::reference::{GridRows, Reachability};

const LENGTHS: [f64; 3] = [0.5, 0.4, 0.3];
const MASSES: [f64; 3] = [2.0, 1.5, 1.0];
const TAU_MAX: [f64; 3] = [60.0, 40.0, 20.0];

fn planar_table() -> DhTable {
    DhTable {
        a: LENGTHS.to_vec(),
        alpha: vec![0.0; 3],
        d: vec![0.0; 3],
        offsets: None,
        masses: MASSES.to_vec(),
        coms: None,
        inertias: None,
        tau_max: TAU_MAX.to_vec(),
        velocity_limits: None,
        gravity: Some([0.0, -9.81, 0.0]),
    }
}

fn close(a: &[f64], b: &[f64], what: &str) {
    for (k, (x, y)) in a.iter().zip(b).enumerate() {
        let tol = 1e-12 * x.abs().max(y.abs()).max(1.0);
        assert!(
            (x - y).abs() <= tol,
            "{what}[{k}]: dh {x} against planar {y}"
        );
    }
}

#[test]
fn a_planar_dh_table_has_the_planar_arms_inverse_dynamics() {
    let dh = Model::spatial(planar_table().arm().expect("table"), Arm3dSpace::Joint);
    let planar = Model::planar(
        SerialArm::uniform(&LENGTHS, &MASSES, &TAU_MAX, 9.81).expect("arm"),
        PathSpace::Joint,
    );
    assert_eq!(dh.tau_max(), planar.tau_max());
    let states = [
        ([0.0, 0.0, 0.0], [0.0, 0.0, 0.0], [0.0, 0.0, 0.0]),
        ([0.3, -0.7, 1.1], [1.5, -2.0, 0.5], [3.0, 1.0, -4.0]),
        ([-1.2, 0.4, 2.5], [-0.3, 2.2, -1.7], [-6.0, 2.5, 0.8]),
    ];
    for (q, qd, qdd) in states {
        let (mut a, mut b) = ([0.0; MAX_DOF], [0.0; MAX_DOF]);
        for gs in [0.0, 1.0] {
            dh.inverse_dynamics(&q, &qd, &qdd, gs, 0.0, &mut a[..3])
                .expect("dh");
            planar
                .inverse_dynamics(&q, &qd, &qdd, gs, 0.0, &mut b[..3])
                .expect("planar");
            close(&a[..3], &b[..3], &format!("tau at q {q:?}, gravity x{gs}"));
        }
    }
}

/// `launch.toml` with `arm3-joint`'s robot table replaced by `robot`.
fn arm3_with(robot: &str) -> String {
    let start = DEFAULT_CONFIG
        .find("[scenarios.arm3-joint]")
        .expect("arm3-joint");
    let line = DEFAULT_CONFIG[start..]
        .find("robot = ")
        .expect("robot line")
        + start;
    let end = DEFAULT_CONFIG[line..].find('\n').expect("line end") + line;
    format!(
        "{}{robot}{}",
        &DEFAULT_CONFIG[..line],
        &DEFAULT_CONFIG[end..]
    )
}

fn optimum(cfg: &Config) -> f64 {
    let model = cfg.model("arm3-joint", false).expect("model");
    let path = cfg.path("arm3-joint").expect("path");
    let mut cons = Constraints::new(model, path).expect("constraints");
    let rows = GridRows::new(&mut cons, 1000).expect("rows");
    Reachability::new(rows).solve().expect("optimum").time
}

#[test]
fn the_dh_kind_in_launch_toml_gives_the_planar_arms_optimum() {
    let planar = Config::from_toml(DEFAULT_CONFIG, "launch.toml").expect("config");
    let dh = Config::from_toml(
        &arm3_with(
            "robot = { kind = \"dh\", a = [0.5, 0.4, 0.3], alpha = [0.0, 0.0, 0.0], \
             d = [0.0, 0.0, 0.0], masses = [2.0, 1.5, 1.0], tau_max = [60.0, 40.0, 20.0], \
             gravity = [0.0, -9.81, 0.0] }",
        ),
        "launch.toml",
    )
    .expect("dh config");
    assert!(
        dh.model("arm3-joint", false)
            .expect("model")
            .kind::<SpatialArm>()
            .is_some()
    );
    let (t_planar, t_dh) = (optimum(&planar), optimum(&dh));
    assert!(
        (t_dh - t_planar).abs() <= 1e-12 * t_planar,
        "optimum: dh {t_dh} s against planar {t_planar} s"
    );
}

#[test]
fn a_bad_dh_table_is_refused_by_its_key() {
    let cases = [
        ("alpha = [0.0, 0.0], masses = [2.0, 1.5, 1.0]", "alpha"),
        (
            "alpha = [0.0, 0.0, 0.0], masses = [2.0, -1.5, 1.0]",
            "masses[1]",
        ),
        // Principal moments 1, 1, 3: 1 + 1 < 3, no rigid body.
        (
            "alpha = [0.0, 0.0, 0.0], masses = [2.0, 1.5, 1.0], inertias = [[1.0, 1.0, 3.0, 0.0, 0.0, 0.0], \
             [0.01, 0.01, 0.01, 0.0, 0.0, 0.0], [0.01, 0.01, 0.01, 0.0, 0.0, 0.0]]",
            "inertias[0]",
        ),
    ];
    for (keys, bad) in cases {
        let text = arm3_with(&format!(
            "robot = {{ kind = \"dh\", a = [0.5, 0.4, 0.3], d = [0.0, 0.0, 0.0], {keys}, \
             tau_max = [60.0, 40.0, 20.0] }}"
        ));
        let err = Config::from_toml(&text, "launch.toml")
            .and_then(|cfg| cfg.model("arm3-joint", false).map(|_| ()))
            .expect_err(bad);
        let key = format!("scenarios.arm3-joint.robot.{bad}");
        assert!(
            matches!(&err, ConfigError::Robot { key: k, .. } if *k == key),
            "{bad}: {err}"
        );
    }
}
