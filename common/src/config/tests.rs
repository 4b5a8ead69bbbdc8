//! Unit tests of the module config.

use super::*;

#[test]
fn default_config_is_valid_and_has_the_paper_scenarios() {
    let cfg = Config::from_toml(DEFAULT_CONFIG, "launch.toml").expect("valid");
    assert!(cfg.scenarios.contains_key("paper-line"));
    assert!(cfg.scenarios.contains_key("paper-circle"));
    assert_eq!(cfg.default_scenario, "paper-line");
}

/// The scenarios are checked on several threads; the error is still the first failing
/// scenario's in the file's sorted order, whichever thread finds which first.
#[test]
fn the_first_unfollowable_scenario_is_named_whatever_the_threads() {
    // Straight up from the line's start: the left wrist leaves its reach at s ~ 0.04.
    let bad = |name: &str| {
        format!(
            "\n[scenarios.{name}]\nrobot = {{ kind = \"paper-dual-arm\" }}\npath = {{ kind = \
             \"line\", start = [0.0, 1.02, 0.0], end = [0.0, 2.0, 0.0] }}\n"
        )
    };
    let text = format!("{DEFAULT_CONFIG}{}{}", bad("zz-late"), bad("b-early"));
    for _ in 0..5 {
        let err = Config::from_toml(&text, "x.toml").expect_err("unfollowable");
        let msg = err.to_string();
        assert!(msg.contains("scenarios.b-early.path"), "{msg}");
        assert!(msg.contains("cannot reach"), "{msg}");
    }
    let one = format!("{DEFAULT_CONFIG}{}", bad("zz-late"));
    let err = Config::from_toml(&one, "x.toml").expect_err("unfollowable");
    assert!(err.to_string().contains("scenarios.zz-late.path"), "{err}");
}

#[test]
fn unknown_key_is_named() {
    let bad = DEFAULT_CONFIG.replace("rate_hz", "rate_hzz");
    let err = Config::from_toml(&bad, "x.toml").expect_err("typo");
    assert!(err.to_string().contains("rate_hzz"), "{err}");
}

#[test]
fn out_of_range_value_is_named() {
    // Whatever the default, the `substeps = N` line becomes `substeps = 0`.
    let bad: String = DEFAULT_CONFIG
        .lines()
        .map(|l| {
            if l.starts_with("substeps") {
                "substeps = 0\n".to_string()
            } else {
                format!("{l}\n")
            }
        })
        .collect();
    assert_ne!(
        bad, DEFAULT_CONFIG,
        "no `substeps` line in the default config"
    );
    let err = Config::from_toml(&bad, "x.toml").expect_err("range");
    assert!(err.to_string().contains("loop.substeps"), "{err}");
}

#[test]
fn cpus_take_auto_none_or_a_pair_and_name_a_bad_value() {
    let with = |value: &str| {
        let text = DEFAULT_CONFIG.replace("cpus = \"auto\"", &format!("cpus = {value}"));
        assert_ne!(
            text, DEFAULT_CONFIG,
            "no `cpus = \"auto\"` line in the default config"
        );
        Config::from_toml(&text, "x.toml")
    };
    let cfg = Config::from_toml(DEFAULT_CONFIG, "launch.toml").expect("valid");
    assert_eq!(cfg.loop_.cpus, CpuPlacement::Auto);
    assert_eq!(
        with("\"none\"").expect("none").loop_.cpus,
        CpuPlacement::None
    );
    assert_eq!(
        with("[3, 1]").expect("pair").loop_.cpus,
        CpuPlacement::Fixed {
            plant: 3,
            controller: 1
        }
    );
    for bad in ["\"all\"", "[1]", "[0, -1]", "[0, 1, 2]", "2"] {
        let err = with(bad).expect_err(bad).to_string();
        assert!(err.contains("cpus"), "{bad}: {err}");
    }
    // The key is optional: without it, `auto`.
    let bare: String = DEFAULT_CONFIG
        .lines()
        .filter(|l| !l.starts_with("cpus"))
        .map(|l| format!("{l}\n"))
        .collect();
    assert_eq!(
        Config::from_toml(&bare, "x.toml")
            .expect("optional")
            .loop_
            .cpus,
        CpuPlacement::Auto
    );
}

#[test]
fn auto_cpus_share_one_cpu_unless_a_side_spins() {
    let event = IpcConfig::default();
    let spin = IpcConfig {
        plant_wake: WakeMode::Spin,
        ..IpcConfig::default()
    };
    let controller_spins = IpcConfig {
        controller_wake: WakeMode::Spin,
        ..IpcConfig::default()
    };
    let auto = CpuPlacement::Auto;
    for role in [ControlRole::Plant, ControlRole::Controller] {
        assert_eq!(auto.cpu_of(role, Mode::Lockstep, &event, Some(5)), Some(5));
        assert_eq!(auto.cpu_of(role, Mode::Lockstep, &event, None), None);
        assert_eq!(auto.cpu_of(role, Mode::Lockstep, &spin, Some(5)), None);
        assert_eq!(
            auto.cpu_of(role, Mode::Lockstep, &controller_spins, Some(5)),
            None
        );
        // Realtime: the plant's wake-up is lockstep's only; a spinning controller is not.
        assert_eq!(auto.cpu_of(role, Mode::Realtime, &event, Some(5)), Some(5));
        assert_eq!(auto.cpu_of(role, Mode::Realtime, &spin, Some(5)), Some(5));
        assert_eq!(auto.cpu_of(role, Mode::Realtime, &event, None), None);
        assert_eq!(
            auto.cpu_of(role, Mode::Realtime, &controller_spins, Some(5)),
            None
        );
        assert_eq!(
            CpuPlacement::None.cpu_of(role, Mode::Lockstep, &event, Some(5)),
            None
        );
    }
    let fixed = CpuPlacement::Fixed {
        plant: 2,
        controller: 0,
    };
    assert_eq!(
        fixed.cpu_of(ControlRole::Plant, Mode::Realtime, &spin, Some(5)),
        Some(2)
    );
    assert_eq!(
        fixed.cpu_of(ControlRole::Controller, Mode::Lockstep, &event, None),
        Some(0)
    );
}

#[test]
fn ipc_and_output_sections_are_optional_and_checked() {
    let cfg = Config::from_toml(DEFAULT_CONFIG, "launch.toml").expect("valid");
    let mut text = String::new();
    let mut skip = false;
    for line in DEFAULT_CONFIG.lines() {
        if line.starts_with('[') {
            skip = line.starts_with("[ipc]") || line.starts_with("[output]");
        }
        if !skip {
            text += line;
            text.push('\n');
        }
    }
    let bare = Config::from_toml(&text, "x.toml").expect("sections are optional");
    assert_eq!(bare.ipc, IpcConfig::default());
    assert_eq!(bare.output, OutputConfig::default());
    assert_eq!(cfg.ipc.instance, "tol");
    let bad = DEFAULT_CONFIG.replace("instance = \"tol\"", "instance = \"a/b\"");
    let err = Config::from_toml(&bad, "x.toml").expect_err("bad instance");
    assert!(err.to_string().contains("ipc.instance"), "{err}");
    assert!(valid_instance("tol-test_1.x") && !valid_instance("") && !valid_instance("a b"));
    assert_eq!(cfg.ipc.controller_spin_ahead_us, 100.0);
    for v in ["-1.0", "451.0", "nan"] {
        let bad = DEFAULT_CONFIG.replace(
            "controller_spin_ahead_us = 100.0",
            &format!("controller_spin_ahead_us = {v}"),
        );
        assert_ne!(bad, DEFAULT_CONFIG);
        let err = Config::from_toml(&bad, "x.toml").expect_err(v);
        assert!(
            err.to_string().contains("ipc.controller_spin_ahead_us"),
            "{v}: {err}"
        );
    }
    let off = DEFAULT_CONFIG.replace(
        "controller_spin_ahead_us = 100.0",
        "controller_spin_ahead_us = 0.0",
    );
    assert_eq!(
        Config::from_toml(&off, "x.toml")
            .expect("0 turns it off")
            .ipc
            .controller_spin_ahead_us,
        0.0
    );
}

#[test]
fn bridge_section_is_optional_and_checked() {
    let cfg = Config::from_toml(DEFAULT_CONFIG, "launch.toml").expect("valid");
    assert_eq!(cfg.bridge.mode, BridgeMode::Listen);
    let mut bare = String::new();
    let mut skip = false;
    for line in DEFAULT_CONFIG.lines() {
        if line.starts_with('[') {
            skip = line.starts_with("[bridge]");
        }
        if !skip {
            bare += line;
            bare.push('\n');
        }
    }
    assert_eq!(
        Config::from_toml(&bare, "x.toml").ok().map(|c| c.bridge),
        Some(BridgeConfig::default())
    );
    let with = |section: &str| format!("{bare}\n[bridge]\n{section}\n");
    let ok = Config::from_toml(
        &with("mode = \"connect\"\nendpoints = [\"tcp/plant-host:7447\", \"tcp/[::1]:7000\"]\nmax_late_ticks = 3"),
        "x.toml",
    )
    .expect("valid bridge section");
    assert_eq!(ok.bridge.mode, BridgeMode::Connect);
    assert_eq!(ok.bridge.max_late_ticks, 3);
    for (section, key, hint) in [
        (
            "endpoints = [\"udp/h:1\"]",
            "bridge.endpoints[0]",
            "tcp/HOST:PORT",
        ),
        ("endpoints = [\"tcp/host\"]", "bridge.endpoints[0]", ":PORT"),
        (
            "endpoints = [\"tcp/host:0\"]",
            "bridge.endpoints[0]",
            "1..=65535",
        ),
        ("endpoints = []", "bridge.endpoints", "1..=8"),
        ("max_late_ticks = 21", "bridge.max_late_ticks", "0..=20"),
        ("link_timeout_s = 0.0", "bridge.link_timeout_s", "(0, 600]"),
        ("mode = \"dial\"", "dial", "listen"),
        ("endpoint = []", "endpoint", ""),
    ] {
        let err = Config::from_toml(&with(section), "x.toml").expect_err(section);
        let text = err.to_string();
        assert!(
            text.contains(key) && text.contains(hint),
            "{section}: {text}"
        );
    }
}

#[test]
fn unknown_scenario_lists_the_known_ones() {
    let cfg = Config::from_toml(DEFAULT_CONFIG, "launch.toml").expect("valid");
    let err = cfg.scenario("paper-lin").expect_err("unknown");
    assert!(err.to_string().contains("paper-line"), "{err}");
}

/// A scenario's `plant_robot`: the plant's own model (the same keys as `robot`), built for
/// the plant only, checked like `robot` (its values named under `plant_robot`), and refused
/// where the controller could not drive it from its own start pose.
#[test]
fn a_plant_robot_is_the_plants_model_and_is_checked_against_robot() {
    let arm = |masses: &str, lengths: &str, space: &str| {
        format!(
            "{{ kind = \"serial\", lengths = {lengths}, masses = {masses}, tau_max = [60.0, \
             40.0, 20.0], space = \"{space}\", gravity = 9.81 }}"
        )
    };
    let scenario = |plant: &str, space: &str, path: &str| {
        format!(
            "{DEFAULT_CONFIG}\n[scenarios.own]\nrobot = {}\nplant_robot = {plant}\npath = \
             {path}\n",
            arm("[2.0, 1.5, 1.0]", "[0.5, 0.4, 0.3]", space)
        )
    };
    let joint_path = "{ kind = \"spline\", waypoints = [[0.0, 0.3, -0.2], [0.5, 0.6, 0.1], \
                      [1.0, 0.2, 0.6]] }";
    let heavier = arm("[2.4, 1.5, 1.0]", "[0.5, 0.4, 0.3]", "joint");
    let cfg = Config::from_toml(&scenario(&heavier, "joint", joint_path), "x.toml")
        .expect("a heavier plant_robot");
    let (ours, plant) = (
        cfg.model("own", false).expect("robot"),
        cfg.model("own", true).expect("plant_robot"),
    );
    // Held at the start, the heavier first link needs more torque than the model says.
    let g = [0.0, 0.3, -0.2];
    let mut w_ours = [0.0; crate::model::MAX_DOF];
    let mut w_plant = [0.0; crate::model::MAX_DOF];
    let zero = [0.0; 3];
    ours.inverse_dynamics(&g, &zero, &zero, 1.0, f64::NAN, &mut w_ours)
        .expect("robot's dynamics");
    plant
        .inverse_dynamics(&g, &zero, &zero, 1.0, f64::NAN, &mut w_plant)
        .expect("plant_robot's dynamics");
    assert!(
        w_plant[0].abs() > w_ours[0].abs() * 1.01,
        "{w_ours:?} {w_plant:?}"
    );

    // A value out of range is named under plant_robot.
    let bad = arm("[-1.0, 1.5, 1.0]", "[0.5, 0.4, 0.3]", "joint");
    let err = Config::from_toml(&scenario(&bad, "joint", joint_path), "x.toml")
        .expect_err("a negative mass");
    assert!(
        err.to_string()
            .contains("scenarios.own.plant_robot.masses[0]"),
        "{err}"
    );
    // Another number of joints cannot be driven by the controller's commands.
    let two = "{ kind = \"serial\", lengths = [0.5, 0.4], masses = [2.0, 1.5], tau_max = \
               [60.0, 40.0], space = \"joint\", gravity = 9.81 }";
    let err =
        Config::from_toml(&scenario(two, "joint", joint_path), "x.toml").expect_err("two joints");
    let msg = err.to_string();
    assert!(msg.contains("scenarios.own.plant_robot"), "{msg}");
    assert!(msg.contains("3 joints"), "{msg}");
    // Other link lengths along a task-space path start at another joint pose: refused,
    // naming the start pose.
    let task_path = "{ kind = \"line\", start = [0.6, 0.5, 0.3], end = [0.3, 0.7, 0.6] }";
    let longer = arm("[2.0, 1.5, 1.0]", "[0.55, 0.4, 0.3]", "task");
    let err = Config::from_toml(&scenario(&longer, "task", task_path), "x.toml")
        .expect_err("another start pose");
    let msg = err.to_string();
    assert!(
        msg.contains("scenarios.own.plant_robot") && msg.contains("start pose"),
        "{msg}"
    );
    // The same lengths in task space are accepted.
    let same = arm("[2.4, 1.5, 1.0]", "[0.5, 0.4, 0.3]", "task");
    Config::from_toml(&scenario(&same, "task", task_path), "x.toml")
        .expect("a heavier plant_robot in task space");
}
