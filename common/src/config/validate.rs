//! Range checks of a loaded configuration: every key against its allowed range, with a message
//! that names the key. The ranges the command line shares (`--trials`, `--grid`) are defined
//! once here and used by both.
//!
//! Every scenario's values are range-checked always. The costly checks, a scenario's robot
//! model built (a URDF parsed) and its path followed (reach, singular poses, joint limits,
//! a task-space path's inverse kinematics), run for every scenario in [`Config::validate`]
//! (the launcher, `Config::from_toml`: a file with a broken scenario is refused whichever
//! one is run), and for the selected one only in [`Config::validate_for`]: the plant and
//! the controller, which the launcher starts after it has checked the whole file, and which
//! run one scenario each (the whole file's checks take about 7 ms, 5 of them the task-space
//! arm's path).

use super::error::ConfigError;
use super::schema::{Config, RobotConfig};
use crate::learning::LawError;
use crate::messages::MAX_JOINTS;
use crate::model::{KinematicsError, MAX_DOF, Model, check_path_kinematics};
use crate::path::Path;
use std::fmt::Display;
use std::ops::RangeInclusive;

/// Trials of one run: `learning.trials`, a scenario's `learning.trials`, `--trials`.
pub const TRIALS: RangeInclusive<u32> = 1..=1000;
/// Intervals of the reference grid: `reference.grid`, `launch plan --grid`.
pub const GRID: RangeInclusive<usize> = 2..=100_000;
/// Links of a serial arm.
pub const LINKS: RangeInclusive<usize> = 1..=8;
/// Samples of a scenario's path checked for reach and singularities (every local minimum
/// of the distance from a singular pose is refined between them).
const PATH_CHECK_SAMPLES: usize = 400;
/// How far a `plant_robot`'s joint pose at the path's start may be from `robot`'s, rad
/// (the plant's reset takes a pose within 1e-6 rad of its own start).
const START_POSE_TOL: f64 = 1e-7;

/// The joint positions of `model` at the start of `path`, at rest.
fn start_pose(model: &Model, path: &Path) -> Result<Vec<f64>, KinematicsError> {
    let s0 = path.s0();
    let gp = model.gen_on_path(&path.at(s0), s0)?;
    let mut q = [0.0; MAX_JOINTS];
    let mut qd = [0.0; MAX_JOINTS];
    model.joints_from_gen(&gp.g, &[0.0; MAX_DOF], &mut q, &mut qd)?;
    Ok(q[..model.joints()].to_vec())
}

/// `Ok` when `ok`, else the range error naming `key`, the value and what is expected.
pub fn check(key: &str, value: impl Display, ok: bool, expected: &str) -> Result<(), ConfigError> {
    if ok {
        Ok(())
    } else {
        Err(ConfigError::Range {
            key: key.to_string(),
            value: value.to_string(),
            expected: expected.to_string(),
        })
    }
}

/// `value` within the inclusive `range`.
pub fn check_in<T: PartialOrd + Display>(
    key: &str,
    value: T,
    range: &RangeInclusive<T>,
) -> Result<(), ConfigError> {
    let expected = format!("{}..={}", range.start(), range.end());
    let ok = range.contains(&value);
    check(key, value, ok, &expected)
}

/// A number from the command line within `range` (for clap's `value_parser`).
fn parse_in<T>(text: &str, range: &RangeInclusive<T>) -> Result<T, String>
where
    T: std::str::FromStr + PartialOrd + Display,
    T::Err: Display,
{
    let value: T = text.trim().parse().map_err(|e| format!("{e}"))?;
    if range.contains(&value) {
        Ok(value)
    } else {
        Err(format!(
            "{value} is out of range {}..={}",
            range.start(),
            range.end()
        ))
    }
}

/// `--trials N`, within [`TRIALS`].
pub fn parse_trials(text: &str) -> Result<u32, String> {
    parse_in(text, &TRIALS)
}

/// `--grid N`, within [`GRID`].
pub fn parse_grid(text: &str) -> Result<usize, String> {
    parse_in(text, &GRID)
}

/// Whether `name` can prefix the iceoryx2 service names: 1..=64 characters from
/// `A-Z a-z 0-9 - _ .` (what `--instance` and `ipc.instance` accept).
pub fn valid_instance(name: &str) -> bool {
    (1..=64).contains(&name.len())
        && name
            .bytes()
            .all(|b| b.is_ascii_alphanumeric() || matches!(b, b'-' | b'_' | b'.'))
}

/// Checks an instance name for `--instance` (see [`valid_instance`]).
pub fn parse_instance(text: &str) -> Result<String, String> {
    if valid_instance(text) {
        Ok(text.to_string())
    } else {
        Err(format!(
            "instance `{text}`: expected 1..=64 characters from A-Z a-z 0-9 - _ ."
        ))
    }
}

/// A learning parameter's range error under the config key `prefix.name`.
fn law_error(prefix: &str, e: LawError) -> ConfigError {
    match e {
        LawError::Param { name, value, range } => ConfigError::Range {
            key: format!("{prefix}.{name}"),
            value: value.to_string(),
            expected: range.to_string(),
        },
        other => ConfigError::Range {
            key: prefix.to_string(),
            value: "the learning parameters".to_string(),
            expected: other.to_string(),
        },
    }
}

/// Why `endpoint` is not a `tcp/HOST:PORT` endpoint (`None`: it is one).
pub fn endpoint_problem(endpoint: &str) -> Option<String> {
    let Some(addr) = endpoint.strip_prefix("tcp/") else {
        return Some("not `tcp/HOST:PORT` (TCP is the one transport this build has)".to_string());
    };
    let Some((host, port)) = addr.rsplit_once(':') else {
        return Some("no `:PORT` after the host".to_string());
    };
    let host = host.trim_start_matches('[').trim_end_matches(']');
    if host.is_empty() || host.contains(|c: char| c.is_whitespace() || c == '/' || c == '#') {
        return Some(format!("`{host}` is not a host name or address"));
    }
    match port.parse::<u16>() {
        Ok(p) if p > 0 => None,
        _ => Some(format!("port `{port}` is not in 1..=65535")),
    }
}

impl super::schema::BridgeConfig {
    /// Checks the `[bridge]` keys (`watchdog_ticks` bounds `max_late_ticks`).
    pub fn validate(&self, watchdog_ticks: u64) -> Result<(), ConfigError> {
        check(
            "bridge.endpoints",
            format!("{:?}", self.endpoints),
            (1..=8).contains(&self.endpoints.len()),
            "1..=8 endpoints",
        )?;
        for (i, e) in self.endpoints.iter().enumerate() {
            if let Some(why) = endpoint_problem(e) {
                return Err(ConfigError::Range {
                    key: format!("bridge.endpoints[{i}]"),
                    value: format!("{e:?}"),
                    expected: format!("tcp/HOST:PORT, e.g. tcp/0.0.0.0:7447 ({why})"),
                });
            }
        }
        check(
            "bridge.max_late_ticks",
            self.max_late_ticks,
            self.max_late_ticks <= watchdog_ticks,
            &format!("0..={watchdog_ticks} (at most loop.watchdog_ticks)"),
        )?;
        check(
            "bridge.link_timeout_s",
            self.link_timeout_s,
            self.link_timeout_s > 0.0 && self.link_timeout_s <= 600.0,
            "(0, 600] s",
        )
    }
}

impl Config {
    /// Checks every range (called by every loader), and builds and follows every scenario.
    /// The scenarios are checked on up to [`std::thread::available_parallelism`] threads
    /// (each takes the next unchecked one), since a task-space path's inverse kinematics
    /// alone takes several milliseconds; the error is the first scenario's in the file's
    /// (sorted) order, as one thread would find it.
    pub fn validate(&self) -> Result<(), ConfigError> {
        self.validate_values()?;
        let names: Vec<&String> = self.scenarios.keys().collect();
        let workers = std::thread::available_parallelism()
            .map_or(1, |n| n.get())
            .min(names.len());
        if workers <= 1 {
            return names.iter().try_for_each(|name| self.follow_scenario(name));
        }
        let next = std::sync::atomic::AtomicUsize::new(0);
        let work = || {
            let mut done = Vec::new();
            loop {
                let i = next.fetch_add(1, std::sync::atomic::Ordering::Relaxed);
                let Some(name) = names.get(i) else {
                    return done;
                };
                done.push((i, self.follow_scenario(name)));
            }
        };
        let mut results: Vec<(usize, Result<(), ConfigError>)> = std::thread::scope(|s| {
            // This thread works too; a helper that cannot be started leaves it all to this one.
            let helpers: Vec<_> = (1..workers)
                .filter_map(|_| std::thread::Builder::new().spawn_scoped(s, work).ok())
                .collect();
            let mut all = work();
            for h in helpers {
                match h.join() {
                    Ok(done) => all.extend(done),
                    Err(panic) => std::panic::resume_unwind(panic),
                }
            }
            all
        });
        results.sort_by_key(|(i, _)| *i);
        results.into_iter().try_for_each(|(_, r)| r)
    }

    /// [`Config::validate`] with the costly checks (the model built, the path followed) only
    /// for `scenario` (`None`: the file's `default_scenario`), which must exist.
    pub fn validate_for(&self, scenario: Option<&str>) -> Result<(), ConfigError> {
        self.validate_values()?;
        let name = scenario.unwrap_or(&self.default_scenario);
        if !self.scenarios.contains_key(name) {
            return Err(self.unknown(name));
        }
        self.follow_scenario(name)
    }

    /// Every value against its range, every scenario's included.
    fn validate_values(&self) -> Result<(), ConfigError> {
        let l = &self.loop_;
        check(
            "loop.rate_hz",
            l.rate_hz,
            l.rate_hz.is_finite() && (10.0..=100_000.0).contains(&l.rate_hz),
            "10..=100000 Hz",
        )?;
        check_in("loop.substeps", l.substeps, &(1..=1000))?;
        // The safe stop must come within a second of the last command: a watchdog of more
        // ticks than one second holds would in effect disable it.
        let max_watchdog = l.rate_hz.floor().max(1.0);
        if !(l.watchdog_ticks >= 1 && (l.watchdog_ticks as f64) <= max_watchdog) {
            return Err(ConfigError::Range {
                key: "loop.watchdog_ticks".to_string(),
                value: l.watchdog_ticks.to_string(),
                expected: format!(
                    "1..={max_watchdog} (at most one second at loop.rate_hz = {})",
                    l.rate_hz
                ),
            });
        }
        check_in("loop.hold_ticks", l.hold_ticks, &(0..=l.watchdog_ticks))?;
        check(
            "loop.max_trial_s",
            l.max_trial_s,
            l.max_trial_s > 0.0 && l.max_trial_s <= 600.0,
            "(0, 600] s",
        )?;
        check(
            "loop.spin_us",
            l.spin_us,
            l.spin_us.is_finite() && l.spin_us >= 0.0 && l.spin_us <= 0.9e6 / l.rate_hz,
            "0 ..= 0.9 / rate_hz, in us",
        )?;
        check(
            "loop.rt_priority",
            l.rt_priority,
            l.rt_priority <= 99,
            "0 (normal scheduling) or 1..=99 (SCHED_FIFO)",
        )?;
        let ipc = &self.ipc;
        check(
            "ipc.instance",
            &ipc.instance,
            valid_instance(&ipc.instance),
            "1..=64 characters from A-Z a-z 0-9 - _ .",
        )?;
        check(
            "ipc.controller_spin_ahead_us",
            ipc.controller_spin_ahead_us,
            ipc.controller_spin_ahead_us.is_finite()
                && ipc.controller_spin_ahead_us >= 0.0
                && ipc.controller_spin_ahead_us <= 0.45e6 / l.rate_hz,
            "0 ..= 0.45 / loop.rate_hz, in us",
        )?;
        for (key, v) in [
            ("ipc.peer_timeout_s", ipc.peer_timeout_s),
            ("ipc.shutdown_timeout_s", ipc.shutdown_timeout_s),
        ] {
            check(key, v, v > 0.0 && v <= 600.0, "(0, 600] s")?;
        }
        self.bridge.validate(l.watchdog_ticks)?;
        check(
            "output.dir",
            &self.output.dir,
            !self.output.dir.trim().is_empty(),
            "a directory path",
        )?;
        let g = &self.learning;
        check_in("learning.trials", g.trials, &TRIALS)?;
        check(
            "learning.path_tolerance",
            g.path_tolerance,
            g.path_tolerance > 0.0 && g.path_tolerance <= 1.0,
            "(0, 1] path units",
        )?;
        self.paper_params(None)
            .validate()
            .map_err(|e| law_error("learning", e))?;
        check(
            "learning.contact_backoff",
            g.contact_backoff,
            g.contact_backoff > 0.0 && g.contact_backoff < 0.5,
            "(0, 0.5)",
        )?;
        check_in("reference.grid", self.reference.grid, &GRID)?;
        if !self.scenarios.contains_key(&self.default_scenario) {
            return Err(self.unknown(&self.default_scenario));
        }
        for name in self.scenarios.keys() {
            self.validate_scenario(name)?;
        }
        Ok(())
    }

    /// The costly checks of scenario `name`: its model built and its path followed (and
    /// the same for its `plant_robot`, which must also drive the same joints and actuators
    /// from the same start pose).
    fn follow_scenario(&self, name: &str) -> Result<(), ConfigError> {
        self.follow_model(name, false)?;
        if self.scenario(name)?.plant_robot.is_some() {
            self.check_plant_robot(name)?;
        }
        Ok(())
    }

    /// `plant_robot` against `robot`: the same joints and actuators, its path followed, and
    /// the same joint pose at the path's start (the controller resets the plant to its own
    /// start pose, and the plant must be there).
    fn check_plant_robot(&self, name: &str) -> Result<(), ConfigError> {
        let key = format!("scenarios.{name}.plant_robot");
        let (ours, theirs) = (self.model(name, false)?, self.model(name, true)?);
        for (what, a, b) in [
            ("joints", ours.joints(), theirs.joints()),
            ("actuators", ours.m(), theirs.m()),
        ] {
            check(
                &key,
                format!("{b} {what}"),
                a == b,
                &format!("the {a} {what} of scenarios.{name}.robot"),
            )?;
        }
        self.follow_model(name, true)?;
        let path = self.path(name)?;
        let (q_ours, q_theirs) = (start_pose(&ours, &path), start_pose(&theirs, &path));
        let (q_ours, q_theirs) = match (q_ours, q_theirs) {
            (Ok(a), Ok(b)) => (a, b),
            (Err(e), _) | (_, Err(e)) => {
                return Err(ConfigError::Unfollowable {
                    key: format!("scenarios.{name}.path"),
                    detail: e.to_string(),
                });
            }
        };
        let worst = q_ours
            .iter()
            .zip(&q_theirs)
            .map(|(a, b)| (a - b).abs())
            .fold(0.0, f64::max);
        check(
            &key,
            format!("a start pose {worst:.3e} rad from robot's"),
            worst <= START_POSE_TOL,
            &format!(
                "the start pose of scenarios.{name}.robot on the path (within {START_POSE_TOL:e} \
                 rad: the controller resets the plant there; a plant_robot of other kinematics \
                 needs a joint-space path)"
            ),
        )
    }

    /// The model of scenario `name` (`plant`: its plant's) built and its path followed.
    fn follow_model(&self, name: &str, plant: bool) -> Result<(), ConfigError> {
        let model = self.model(name, plant)?;
        let path = self.path(name)?;
        model.check_path(&path).map_err(|e| ConfigError::Range {
            key: format!("scenarios.{name}.path"),
            value: format!("{} coordinates", path.dim()),
            expected: if plant {
                format!("{e} (for plant_robot)")
            } else {
                e.to_string()
            },
        })?;
        // Reachable and away from singular poses everywhere on [s0, sf], also between the
        // samples (the check refines every local minimum of the distance from a singularity).
        check_path_kinematics(&model, &path, PATH_CHECK_SAMPLES).map_err(|e| {
            let mut detail = e.to_string();
            if let KinematicsError::JointLimit { joint, .. } = &e
                && let Some(j) = model.joint_names().get(*joint)
            {
                detail.push_str(&format!(" (URDF joint `{j}`)"));
            }
            if plant {
                detail.push_str(" (for plant_robot)");
            }
            ConfigError::Unfollowable {
                key: format!("scenarios.{name}.path"),
                detail,
            }
        })
    }

    /// A scenario's joint drives (`armature`, `friction.coulomb`, `friction.viscous` of its
    /// robot table): refused for the dual arm, finite and `>= 0`, one per link of a serial
    /// arm (a URDF arm's joint count is checked where its file is read).
    pub(super) fn validate_drives(&self, name: &str) -> Result<(), ConfigError> {
        let sc = self.scenario(name)?;
        for (key, list) in sc.robot.drive_lists() {
            let Some(values) = list else { continue };
            let key = format!("scenarios.{name}.robot.{key}");
            match &sc.robot {
                RobotConfig::PaperDualArm { .. } => {
                    return Err(ConfigError::Range {
                        key,
                        value: format!("{values:?}"),
                        expected: "no joint drives for robot kind `paper-dual-arm`: its                                    generalized coordinates are the payload's pose, not joints                                    (armature and friction are for kinds `serial` and `urdf`)"
                            .into(),
                    });
                }
                RobotConfig::Serial { lengths, .. } => check(
                    &key,
                    format!("{} values", values.len()),
                    values.len() == lengths.len(),
                    "one per link",
                )?,
                RobotConfig::Urdf { .. } | RobotConfig::Dh(_) => {}
            }
            for (k, v) in values.iter().enumerate() {
                check(
                    &format!("{key}[{k}]"),
                    v,
                    v.is_finite() && *v >= 0.0,
                    "finite and >= 0",
                )?;
            }
        }
        Ok(())
    }

    fn validate_scenario(&self, name: &str) -> Result<(), ConfigError> {
        let sc = self.scenario(name)?;
        let m = &sc.plant_mismatch;
        for (k, v) in [
            ("payload_mass_scale", m.payload_mass_scale),
            ("inertia_scale", m.inertia_scale),
            ("link_mass_scale", m.link_mass_scale),
        ] {
            check(
                &format!("scenarios.{name}.plant_mismatch.{k}"),
                v,
                v.is_finite() && v > 0.0 && v < 10.0,
                "(0, 10)",
            )?;
        }
        let pn = &sc.plant_noise;
        for (k, v, hi) in [
            ("q_std", pn.q_std, 0.1),
            ("qd_std", pn.qd_std, 10.0),
            ("ripple", pn.ripple, 0.5),
            ("ripple_periods", pn.ripple_periods, 1000.0),
        ] {
            check(
                &format!("scenarios.{name}.plant_noise.{k}"),
                v,
                v.is_finite() && (0.0..=hi).contains(&v),
                &format!("0..={hi}"),
            )?;
        }
        check_in(
            &format!("scenarios.{name}.plant_noise.delay_ticks"),
            pn.delay_ticks,
            &(0..=super::schema::MAX_DELAY_TICKS),
        )?;
        check_in(
            &format!("scenarios.{name}.command_delay_ticks"),
            sc.command_delay_ticks,
            &(0..=super::schema::MAX_DELAY_TICKS),
        )?;
        // The scenario's learning parameters as they will run, each error under the key that
        // set the offending value (the scenario's override, else the global one).
        let o = &sc.learning;
        if let Err(LawError::Param {
            name: param,
            value,
            range,
        }) = self.paper_params(Some(name)).validate()
        {
            let overridden = match param {
                "alpha" => o.alpha.is_some(),
                "gamma" => o.gamma.is_some(),
                "beta" => o.beta.is_some(),
                _ => false,
            };
            let key = if overridden {
                format!("scenarios.{name}.learning.{param}")
            } else {
                format!("learning.{param}")
            };
            return Err(ConfigError::Range {
                key,
                value: value.to_string(),
                expected: range.to_string(),
            });
        }
        if let Some(t) = o.trials {
            check_in(&format!("scenarios.{name}.learning.trials"), t, &TRIALS)?;
        }
        if let Some(t) = o.path_tolerance {
            check(
                &format!("scenarios.{name}.learning.path_tolerance"),
                t,
                t > 0.0 && t <= 1.0,
                "(0, 1] path units",
            )?;
        }
        self.validate_drives(name)?;
        check_serial(name, "robot", &sc.robot)?;
        if let Some(robot) = &sc.plant_robot {
            check_serial(name, "plant_robot", robot)?;
        }
        Ok(())
    }
}

/// The values of a serial arm's table `scenarios.NAME.TABLE` (nothing for other robots).
fn check_serial(name: &str, table: &str, robot: &RobotConfig) -> Result<(), ConfigError> {
    if let RobotConfig::Serial {
        lengths,
        masses,
        tau_max,
        gravity,
        velocity_limits,
        acceleration_limits,
        ..
    } = robot
    {
        for (key, values) in [
            ("velocity_limits", velocity_limits),
            ("acceleration_limits", acceleration_limits),
        ] {
            let Some(values) = values else { continue };
            check(
                &format!("scenarios.{name}.{table}.{key}"),
                format!("{} values", values.len()),
                values.len() == lengths.len(),
                "one per link",
            )?;
            for (k, v) in values.iter().enumerate() {
                check(
                    &format!("scenarios.{name}.{table}.{key}[{k}]"),
                    v,
                    v.is_finite() && *v > 0.0,
                    "finite and > 0",
                )?;
            }
        }
        let n = lengths.len();
        check(
            &format!("scenarios.{name}.{table}.lengths"),
            n,
            LINKS.contains(&n),
            "1..=8 links",
        )?;
        for (key, len) in [("masses", masses.len()), ("tau_max", tau_max.len())] {
            check(
                &format!("scenarios.{name}.{table}.{key}"),
                len,
                len == n,
                "one per link",
            )?;
        }
        for (key, values) in [
            ("lengths", lengths),
            ("masses", masses),
            ("tau_max", tau_max),
        ] {
            for (k, v) in values.iter().enumerate() {
                check(
                    &format!("scenarios.{name}.{table}.{key}[{k}]"),
                    v,
                    v.is_finite() && *v > 0.0,
                    "> 0",
                )?;
            }
        }
        check(
            &format!("scenarios.{name}.{table}.gravity"),
            gravity,
            gravity.is_finite() && *gravity >= 0.0,
            ">= 0",
        )?;
    }
    Ok(())
}
