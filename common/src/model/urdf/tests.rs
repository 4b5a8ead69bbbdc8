//! The loader's accepted input and each of its errors, from small URDF strings.

use super::*;
use proptest::prelude::*;

const INERTIAL: &str = r#"<inertial><origin xyz="0.1 0 0" rpy="0 0 0"/><mass value="1"/>
    <inertia ixx="0.01" ixy="0" ixz="0" iyy="0.02" iyz="0" izz="0.02"/></inertial>"#;

fn link(name: &str) -> String {
    format!(r#"<link name="{name}">{INERTIAL}</link>"#)
}

fn joint(name: &str, kind: &str, parent: &str, child: &str) -> String {
    format!(
        r#"<joint name="{name}" type="{kind}"><parent link="{parent}"/><child link="{child}"/>
        <origin xyz="0.2 0 0" rpy="0 0 0"/><axis xyz="0 0 1"/>
        <limit lower="-3" upper="3" effort="10" velocity="2"/></joint>"#
    )
}

fn robot(parts: &[String]) -> String {
    format!(r#"<robot name="r">{}</robot>"#, parts.concat())
}

/// A valid two-joint arm: base -> a -> b.
fn good() -> String {
    robot(&[
        r#"<link name="base"/>"#.to_owned(),
        link("a"),
        link("b"),
        joint("j1", "revolute", "base", "a"),
        joint("j2", "continuous", "a", "b"),
    ])
}

fn err(xml: &str, tip: Option<&str>) -> UrdfLoadError {
    match parse_chain_str(xml, tip) {
        Ok(c) => panic!("expected an error, loaded {:?}", c.joint_names),
        Err(e) => e,
    }
}

#[test]
fn good_chain_loads_with_its_limits() {
    let c = parse_chain_str(&good(), None).expect("valid");
    assert_eq!(c.joint_names, ["j1", "j2"]);
    assert_eq!((c.root.as_str(), c.tip.as_str()), ("base", "b"));
    assert_eq!(c.joints[0].kind, JointKind::Revolute);
    assert_eq!(c.joints[1].kind, JointKind::Continuous);
    let l = c.joints[0].limits;
    assert_eq!((l.lower, l.upper, l.effort), (-3.0, 3.0, 10.0));
    assert_eq!((l.velocity, l.acceleration), (Some(2.0), None));
    assert_eq!(c.joints[1].limits.lower, f64::NEG_INFINITY);
    assert_eq!(c.base_inertia.mass, 0.0);
}

/// Fixed children are merged: the mass adds up and the centre of mass is the weighted mean,
/// with the fixed joint's rotation applied to the child's offset.
#[test]
fn fixed_child_is_merged_into_its_body() {
    let xml = robot(&[
        r#"<link name="base"/>"#.to_owned(),
        link("a"),
        link("c"),
        r#"<joint name="f" type="fixed"><parent link="a"/><child link="c"/>
           <origin xyz="0 0.5 0" rpy="0 0 1.5707963267948966"/></joint>"#
            .to_owned(),
        joint("j1", "revolute", "base", "a"),
    ]);
    let c = parse_chain_str(&xml, Some("c")).expect("valid");
    assert_eq!(c.joints.len(), 1);
    let i = c.inertias[0];
    assert_eq!(i.mass, 2.0);
    // a's centre (0.1, 0, 0); c's (0.1, 0, 0) rotated by 90 deg about z, at (0, 0.5, 0).
    let com = i.com();
    assert!((com - Vec3::new(0.05, 0.3, 0.0)).amax() < 1e-15, "{com:?}");
    // Inertia about the merged centre: each tensor rotated, plus m d^2 (parallel axes); c's
    // centre is at (0, 0.6, 0), 0.05 and 0.3 off the merged centre in x and y, as a's is.
    // About z: 0.02 + 0.02 + 2 * (0.05^2 + 0.3^2) = 0.225.
    let sc = super::super::spatial::skew(&com);
    let ic = i.ibar - sc * sc.transpose() * 2.0;
    assert!((ic[(2, 2)] - 0.225).abs() < 1e-15, "{}", ic[(2, 2)]);
    // About x: a's ixx 0.01, c's iyy 0.02 (turned onto x), + 2 * 0.3^2 = 0.21.
    assert!((ic[(0, 0)] - 0.21).abs() < 1e-15, "{}", ic[(0, 0)]);
    // Product xy (the tensors stay diagonal): -sum m dx dy = -(0.05 * -0.3 - 0.05 * 0.3) = 0.03.
    assert!((ic[(0, 1)] - 0.03).abs() < 1e-15, "{}", ic[(0, 1)]);
    assert!((c.tip_pose.pos - Vec3::new(0.0, 0.5, 0.0)).amax() < 1e-15);
}

#[test]
fn unparsable_xml_is_a_parse_error() {
    assert!(matches!(
        err("<robot name=", None),
        UrdfLoadError::Parse { .. }
    ));
    assert!(matches!(err("", None), UrdfLoadError::Parse { .. }));
    let bad_number = good().replace(r#"value="1""#, r#"value="one""#);
    assert!(matches!(
        err(&bad_number, None),
        UrdfLoadError::Parse { .. }
    ));
}

#[test]
fn structural_errors_are_named() {
    assert_eq!(err(r#"<robot name="r"/>"#, None), UrdfLoadError::Empty);
    let dup = robot(&[link("a"), link("a")]);
    assert_eq!(
        err(&dup, None),
        UrdfLoadError::DuplicateLink { link: "a".into() }
    );
    let dupj = robot(&[
        link("a"),
        link("b"),
        link("c"),
        joint("j", "revolute", "a", "b"),
        joint("j", "revolute", "b", "c"),
    ]);
    assert_eq!(
        err(&dupj, None),
        UrdfLoadError::DuplicateJoint { joint: "j".into() }
    );
    let unknown = robot(&[link("a"), joint("j", "revolute", "a", "zz")]);
    assert_eq!(
        err(&unknown, None),
        UrdfLoadError::UnknownLink {
            joint: "j".into(),
            role: "child",
            link: "zz".into()
        }
    );
    let two_parents = robot(&[
        link("a"),
        link("b"),
        link("c"),
        joint("j1", "revolute", "a", "c"),
        joint("j2", "revolute", "b", "c"),
    ]);
    assert_eq!(
        err(&two_parents, None),
        UrdfLoadError::MultipleParents {
            link: "c".into(),
            first: "j1".into(),
            second: "j2".into()
        }
    );
    let no_root = robot(&[
        link("a"),
        link("b"),
        joint("j1", "revolute", "a", "b"),
        joint("j2", "revolute", "b", "a"),
    ]);
    assert_eq!(err(&no_root, None), UrdfLoadError::NoRoot);
    let cycle = robot(&[
        link("a"),
        link("b"),
        link("c"),
        joint("j1", "revolute", "b", "c"),
        joint("j2", "revolute", "c", "b"),
    ]);
    assert!(matches!(err(&cycle, None), UrdfLoadError::Loop { root, .. } if root == "a"));
    let two_trees = robot(&[link("a"), link("b")]);
    assert_eq!(
        err(&two_trees, None),
        UrdfLoadError::MultipleRoots {
            links: vec!["a".into(), "b".into()]
        }
    );
}

#[test]
fn tip_and_branch_errors_are_named() {
    assert_eq!(
        err(&good(), Some("hand")),
        UrdfLoadError::UnknownTip {
            link: "hand".into()
        }
    );
    let forked = robot(&[
        r#"<link name="base"/>"#.to_owned(),
        link("a"),
        link("b"),
        link("c"),
        joint("j1", "revolute", "base", "a"),
        joint("j2", "revolute", "a", "b"),
        joint("j3", "revolute", "a", "c"),
    ]);
    assert_eq!(
        err(&forked, None),
        UrdfLoadError::AmbiguousTip {
            leaves: vec!["b".into(), "c".into()]
        }
    );
    assert_eq!(
        err(&forked, Some("b")),
        UrdfLoadError::Branch {
            joint: "j3".into(),
            link: "a".into(),
            root: "base".into(),
            tip: "b".into()
        }
    );
    // The same fork with j3 fixed is a rigid part of link a.
    let rigid = forked.replace(r#"name="j3" type="revolute""#, r#"name="j3" type="fixed""#);
    assert_eq!(
        parse_chain_str(&rigid, Some("b"))
            .expect("valid")
            .joints
            .len(),
        2
    );
    let only_fixed = robot(&[link("a"), link("b"), joint("f", "fixed", "a", "b")]);
    assert_eq!(
        err(&only_fixed, None),
        UrdfLoadError::NoMovingJoint {
            root: "a".into(),
            tip: "b".into()
        }
    );
    let mut parts = vec![link("l0")];
    for k in 1..=MAX_DOF + 1 {
        parts.push(link(&format!("l{k}")));
        parts.push(joint(
            &format!("j{k}"),
            "revolute",
            &format!("l{}", k - 1),
            &format!("l{k}"),
        ));
    }
    assert_eq!(
        err(&robot(&parts), None),
        UrdfLoadError::TooManyJoints {
            count: MAX_DOF + 1,
            max: MAX_DOF
        }
    );
}

#[test]
fn joint_type_errors_are_named() {
    for kind in ["floating", "planar"] {
        let xml = good().replace(r#"type="continuous""#, &format!(r#"type="{kind}""#));
        assert!(
            matches!(err(&xml, None), UrdfLoadError::UnsupportedJoint { joint, kind: k } if joint == "j2" && k == kind),
            "{kind}"
        );
    }
    let mimic = good().replace(
        r#"</joint><joint name="j2""#,
        r#"<mimic joint="j2"/></joint><joint name="j2""#,
    );
    assert_eq!(
        err(&mimic, None),
        UrdfLoadError::Mimic { joint: "j1".into() }
    );
    let zero_axis = good().replacen(r#"<axis xyz="0 0 1"/>"#, r#"<axis xyz="0 0 0"/>"#, 1);
    assert_eq!(
        err(&zero_axis, None),
        UrdfLoadError::ZeroAxis { joint: "j1".into() }
    );
    let nan_origin = good().replacen(r#"xyz="0.2 0 0""#, r#"xyz="NaN 0 0""#, 1);
    assert_eq!(
        err(&nan_origin, None),
        UrdfLoadError::NonFinite {
            owner: "joint",
            name: "j1".into(),
            what: "origin"
        }
    );
}

#[test]
fn inertia_errors_are_named() {
    let neg = good().replacen(r#"<mass value="1"/>"#, r#"<mass value="-1"/>"#, 1);
    assert_eq!(
        err(&neg, None),
        UrdfLoadError::BadMass {
            link: "a".into(),
            mass: -1.0
        }
    );
    let zero = good().replacen(r#"<mass value="1"/>"#, r#"<mass value="0"/>"#, 1);
    assert_eq!(
        err(&zero, None),
        UrdfLoadError::BadMass {
            link: "a".into(),
            mass: 0.0
        }
    );
    let not_pd = good().replacen(r#"iyy="0.02""#, r#"iyy="-0.02""#, 1);
    assert!(matches!(
        err(&not_pd, None),
        UrdfLoadError::InertiaNotPositiveDefinite { link, min_eigenvalue } if link == "a" && min_eigenvalue < 0.0
    ));
    let semi = good().replacen(r#"ixx="0.01""#, r#"ixx="0""#, 1);
    assert!(matches!(
        err(&semi, None),
        UrdfLoadError::InertiaNotPositiveDefinite { link, .. } if link == "a"
    ));
    let massless = good().replacen(&link("b"), r#"<link name="b"/>"#, 1);
    assert_eq!(
        err(&massless, None),
        UrdfLoadError::MasslessBody {
            joint: "j2".into(),
            link: "b".into()
        }
    );
}

#[test]
fn limit_errors_are_named() {
    let lim = r#"<limit lower="-3" upper="3" effort="10" velocity="2"/>"#;
    let missing = good().replacen(lim, "", 1);
    assert_eq!(
        err(&missing, None),
        UrdfLoadError::MissingLimit {
            joint: "j1".into(),
            kind: "revolute"
        }
    );
    let cases = [
        (r#"effort="0""#, "effort", 0.0),
        (r#"effort="-5""#, "effort", -5.0),
        (r#"effort="inf""#, "effort", f64::INFINITY),
        (r#"velocity="-2""#, "velocity", -2.0),
    ];
    for (attr, what, value) in cases {
        let field = attr.split('=').next().unwrap_or_default();
        let orig = if field == "effort" {
            r#"effort="10""#
        } else {
            r#"velocity="2""#
        };
        let xml = good().replacen(orig, attr, 1);
        assert!(
            matches!(err(&xml, None), UrdfLoadError::BadLimit { joint, what: w, value: v, .. }
                if joint == "j1" && w == what && v == value),
            "{attr}"
        );
    }
    let inverted = good().replacen(r#"lower="-3" upper="3""#, r#"lower="3" upper="-3""#, 1);
    assert!(matches!(
        err(&inverted, None),
        UrdfLoadError::BadLimit { what: "lower position", value, .. } if value == 3.0
    ));
}

/// URDF 1.2: an omitted velocity is unlimited (`None`), an acceleration is read.
#[test]
fn urdf_1_2_velocity_and_acceleration() {
    let xml = good()
        .replace(r#"<robot name="r">"#, r#"<robot name="r" version="1.2">"#)
        .replacen(r#"velocity="2""#, r#"acceleration="7""#, 1);
    let c = parse_chain_str(&xml, None).expect("valid");
    assert_eq!(c.joints[0].limits.velocity, None);
    assert_eq!(c.joints[0].limits.acceleration, Some(7.0));
    assert_eq!(c.joints[1].limits.velocity, Some(2.0));
}

proptest! {
    #![proptest_config(ProptestConfig::with_cases(256))]
    /// Any corruption of a valid URDF gives `Ok` or a named error, never a panic.
    #[test]
    fn corrupted_urdf_never_panics(
        edits in prop::collection::vec((0.0..1.0f64, prop::sample::select(
            vec!["", "<", ">", "\"", "/", "0", "-1", "nan", "inf", "fixed", "a", " ", "1e308"])), 1..4)
    ) {
        let mut xml = good();
        for (at, with) in edits {
            let mut i = ((xml.len() as f64) * at) as usize;
            while !xml.is_char_boundary(i) { i -= 1; }
            let j = (i + 1).min(xml.len());
            xml.replace_range(i..j, with);
        }
        let _ = parse_chain_str(&xml, None);
    }
}

/// Principal moments that violate the triangle inequality are refused by link name (as
/// MuJoCo's compiler does), also for a rotated tensor; a thin plate's `A + B = C` passes.
#[test]
fn inertia_triangle_inequality_is_enforced() {
    let bad = good().replacen(r#"izz="0.02""#, r#"izz="0.031""#, 1);
    assert!(matches!(
        err(&bad, None),
        UrdfLoadError::InertiaTriangle { link, moments } if link == "a" && (moments.iter().sum::<f64>() - 0.061).abs() < 1e-12
    ));
    // The same moments about rotated axes: positive definite, still no rigid body.
    let rotated = good().replacen(
        r#"<inertia ixx="0.01" ixy="0" ixz="0" iyy="0.02" iyz="0" izz="0.02"/>"#,
        r#"<inertia ixx="0.0155" ixy="0.0055" ixz="0" iyy="0.0155" iyz="0" izz="0.032"/>"#,
        1,
    );
    assert!(matches!(
        err(&rotated, None),
        UrdfLoadError::InertiaTriangle { link, .. } if link == "a"
    ));
    let plate = good().replacen(r#"izz="0.02""#, r#"izz="0.03""#, 1);
    parse_chain_str(&plate, None).expect("a thin plate's moments are a rigid body's");
    let msg = err(&bad, None).to_string();
    assert!(
        msg.contains("link `a`") && msg.contains("triangle"),
        "{msg}"
    );
}

/// A joint's `<dynamics>` is read as its damping and friction; negative or non-finite values
/// are refused by joint name.
#[test]
fn joint_dynamics_are_read_and_checked() {
    let with = |d: &str| {
        good().replacen(
            r#"<axis xyz="0 0 1"/>"#,
            &format!(r#"<axis xyz="0 0 1"/><dynamics {d}/>"#),
            1,
        )
    };
    let c = parse_chain_str(&with(r#"damping="0.3" friction="1.2""#), None).expect("valid");
    assert_eq!((c.joints[0].damping, c.joints[0].friction), (0.3, 1.2));
    assert_eq!((c.joints[1].damping, c.joints[1].friction), (0.0, 0.0));
    let c = parse_chain_str(&with(r#"friction="0.5""#), None).expect("valid");
    assert_eq!((c.joints[0].damping, c.joints[0].friction), (0.0, 0.5));
    assert_eq!(
        err(&with(r#"damping="-0.1""#), None),
        UrdfLoadError::BadDynamics {
            joint: "j1".into(),
            what: "damping",
            value: -0.1
        }
    );
    assert!(matches!(
        err(&with(r#"friction="inf""#), None),
        UrdfLoadError::BadDynamics { joint, what: "friction", .. } if joint == "j1"
    ));
}

/// The URDFs shipped in the repository pass every check (the triangle inequality too).
#[test]
fn shipped_urdfs_load() {
    for (name, text) in crate::config::SHIPPED_URDFS {
        let c = parse_chain_str(text, None)
            .or_else(|_| parse_chain_str(text, Some("tool0")))
            .unwrap_or_else(|e| panic!("{name}: {e}"));
        assert!(!c.joints.is_empty(), "{name}");
    }
}
