//! Scenario builders: the robot model, the path and the learning parameters of a named
//! scenario, from the schema.

use super::error::ConfigError;
use super::schema::{Config, Mismatch, PathConfig, RobotConfig, Scenario, SpaceConfig};
use crate::learning::PaperParams;
use crate::model::{
    Arm3d, Arm3dSpace, Drives, DualArm, DualArmParams, MAX_DOF, Model, PathSpace, SerialArm,
    ToolPath,
};
use crate::path::{Path, Shape, Spline};

/// The URDFs shipped in the repository, compiled in: a config naming one of them by its
/// repository path works from any working directory (the built-in config, the system
/// tests' scratch directories).
pub const SHIPPED_URDFS: [(&str, &str); 2] = [
    (
        "assets/urdf/ur5e.urdf",
        include_str!("../../../assets/urdf/ur5e.urdf"),
    ),
    (
        "assets/urdf/planar3.urdf",
        include_str!("../../../assets/urdf/planar3.urdf"),
    ),
];

/// The smaller of an optional limit from the URDF and one from the config.
fn tighter(urdf: Option<f64>, config: Option<f64>) -> Option<f64> {
    match (urdf, config) {
        (Some(a), Some(b)) => Some(a.min(b)),
        (a, b) => a.or(b),
    }
}

impl Config {
    /// A URDF robot's file: `file` if absolute, else under [`Config::base_dir`] (the working
    /// directory without one).
    pub fn urdf_path(&self, file: &str) -> std::path::PathBuf {
        self.path_in_config_dir(file)
    }

    /// A file the config names (a URDF, the bridge's credentials): `file` if absolute, else
    /// under [`Config::base_dir`] (the working directory without one).
    pub fn path_in_config_dir(&self, file: &str) -> std::path::PathBuf {
        let p = std::path::Path::new(file);
        match &self.base_dir {
            Some(dir) if p.is_relative() => dir.join(p),
            _ => p.to_path_buf(),
        }
    }

    /// The text of a URDF robot's file as [`Config::urdf_arm`] reads it (the file, else the
    /// compiled-in copy of a shipped one); `None` if neither is there.
    pub fn urdf_text(&self, file: &str) -> Option<String> {
        let path = self.urdf_path(file);
        if let Ok(text) = std::fs::read_to_string(&path) {
            return Some(text);
        }
        SHIPPED_URDFS
            .iter()
            .find(|(name, _)| std::path::Path::new(name) == std::path::Path::new(file))
            .map(|(_, text)| (*text).to_string())
    }

    /// The arm of a URDF robot table (`key` names it in errors): read from
    /// [`Config::urdf_path`], or the compiled-in copy of a shipped URDF when that file does not
    /// exist; velocity and acceleration limits combined with the config's (the tighter).
    fn urdf_arm(
        &self,
        key: &str,
        file: &str,
        tip: Option<&str>,
        gravity: Option<[f64; 3]>,
        velocity: Option<&[f64]>,
        acceleration: Option<&[f64]>,
    ) -> Result<Arm3d, ConfigError> {
        let path = self.urdf_path(file);
        let wrap = |source| ConfigError::Urdf {
            key: format!("{key}.file"),
            file: path.display().to_string(),
            error: Box::new(source),
        };
        let shipped = SHIPPED_URDFS
            .iter()
            .find(|(name, _)| std::path::Path::new(name) == std::path::Path::new(file));
        let mut arm = match shipped {
            Some((_, text)) if !path.exists() => Arm3d::from_urdf_str(text, tip).map_err(wrap)?,
            _ => Arm3d::from_urdf_file(&path, tip).map_err(wrap)?,
        };
        let n = arm.n();
        for (what, limits) in [
            ("velocity_limits", velocity),
            ("acceleration_limits", acceleration),
        ] {
            let Some(limits) = limits else { continue };
            if limits.len() != n {
                return Err(ConfigError::Range {
                    key: format!("{key}.{what}"),
                    value: format!("{} values", limits.len()),
                    expected: format!("one per moving joint of the URDF chain: {n}"),
                });
            }
            for (k, &v) in limits.iter().enumerate() {
                if !(v.is_finite() && v > 0.0) {
                    return Err(ConfigError::Range {
                        key: format!("{key}.{what}[{k}]"),
                        value: v.to_string(),
                        expected: format!("finite and > 0 (joint `{}`)", arm.spec().joint_names[k]),
                    });
                }
                if what == "velocity_limits" {
                    let l = tighter(arm.limits(k).velocity, Some(v));
                    arm.set_velocity_limit(k, l);
                } else {
                    let l = tighter(arm.limits(k).acceleration, Some(v));
                    arm.set_acceleration_limit(k, l);
                }
            }
        }
        if let Some(g) = gravity {
            if !g.iter().all(|x| x.is_finite()) {
                return Err(ConfigError::Range {
                    key: format!("{key}.gravity"),
                    value: format!("{g:?}"),
                    expected: "three finite numbers, m/s^2".into(),
                });
            }
            arm = arm.with_gravity(g.into());
        }
        Ok(arm)
    }

    pub(super) fn unknown(&self, name: &str) -> ConfigError {
        ConfigError::UnknownScenario {
            name: name.to_string(),
            known: self
                .scenarios
                .keys()
                .cloned()
                .collect::<Vec<_>>()
                .join(", "),
        }
    }

    /// A scenario by name.
    pub fn scenario(&self, name: &str) -> Result<&Scenario, ConfigError> {
        self.scenarios.get(name).ok_or_else(|| self.unknown(name))
    }

    /// The robot model of a scenario: the controller's (`plant = false`) or the plant's
    /// (with the mismatch applied).
    pub fn model(&self, name: &str, plant: bool) -> Result<Model, ConfigError> {
        let sc = self.scenario(name)?;
        self.validate_drives(name)?;
        let mm = if plant {
            sc.plant_mismatch.clone()
        } else {
            Mismatch::default()
        };
        Ok(match &sc.robot {
            RobotConfig::PaperDualArm { .. } => {
                let mut p = DualArmParams::paper();
                p.payload_mass *= mm.payload_mass_scale;
                p.inertia_scale *= mm.inertia_scale;
                for m in &mut p.masses {
                    *m *= mm.link_mass_scale;
                }
                Model::dual_arm(DualArm::new(p))
            }
            RobotConfig::Serial {
                lengths,
                masses,
                tau_max,
                space,
                gravity,
                velocity_limits,
                acceleration_limits,
                ..
            } => {
                let masses: Vec<f64> = masses.iter().map(|m| m * mm.link_mass_scale).collect();
                let mut arm =
                    SerialArm::uniform(lengths, &masses, tau_max, *gravity).ok_or_else(|| {
                        ConfigError::Range {
                            key: format!("scenarios.{name}.robot"),
                            value: format!("{} links", lengths.len()),
                            expected: "1..=8 links with one mass and limit each".into(),
                        }
                    })?;
                for k in 0..arm.chain.n {
                    arm.chain.links[k].inertia *= mm.inertia_scale;
                }
                // Ranges and lengths are checked by `validate`.
                for (src, dst) in [
                    (velocity_limits, &mut arm.velocity),
                    (acceleration_limits, &mut arm.acceleration),
                ] {
                    if let Some(v) = src {
                        for (d, x) in dst.iter_mut().zip(v.iter().take(MAX_DOF)) {
                            *d = Some(*x);
                        }
                    }
                }
                let space = match space {
                    SpaceConfig::Joint => PathSpace::Joint,
                    SpaceConfig::Task => PathSpace::Task,
                };
                let n = arm.n();
                let drives = self.drives(name, &sc.robot, n, None)?;
                self.with_drives(name, Model::planar(arm, space), drives)?
            }
            RobotConfig::Urdf {
                file,
                tip,
                gravity,
                payload,
                velocity_limits,
                acceleration_limits,
                space,
                ik_seed,
                ..
            } => {
                let mut arm = self
                    .urdf_arm(
                        &format!("scenarios.{name}.robot"),
                        file,
                        tip.as_deref(),
                        *gravity,
                        velocity_limits.as_deref(),
                        acceleration_limits.as_deref(),
                    )?
                    .with_body_scales(mm.link_mass_scale, mm.inertia_scale);
                if let Some(p) = payload {
                    let mass = p.mass * mm.payload_mass_scale;
                    arm = arm
                        .with_payload(mass, p.com)
                        .ok_or_else(|| ConfigError::Range {
                            key: format!("scenarios.{name}.robot.payload"),
                            value: format!("mass {mass} kg, com {:?} m", p.com),
                            expected: "a finite mass >= 0 and a finite centre of mass".into(),
                        })?;
                }
                let space = match space {
                    SpaceConfig::Joint => Arm3dSpace::Joint,
                    SpaceConfig::Task => {
                        let seed = ik_seed.as_deref().ok_or_else(|| ConfigError::Range {
                            key: format!("scenarios.{name}.robot.ik_seed"),
                            value: "missing".into(),
                            expected: format!(
                                "{} joint values near the path's start pose (a task-space path \
                                 starts its inverse kinematics there)",
                                arm.n()
                            ),
                        })?;
                        if seed.len() != arm.n() || !seed.iter().all(|v| v.is_finite()) {
                            return Err(ConfigError::Range {
                                key: format!("scenarios.{name}.robot.ik_seed"),
                                value: format!("{seed:?}"),
                                expected: format!("{} finite joint values", arm.n()),
                            });
                        }
                        let path = self.path(name)?;
                        let tool = ToolPath::new(&arm, &path, seed).map_err(|e| {
                            ConfigError::Unfollowable {
                                key: format!("scenarios.{name}.path"),
                                detail: e.to_string(),
                            }
                        })?;
                        Arm3dSpace::Tool(Box::new(tool))
                    }
                };
                let urdf: Vec<(f64, f64)> = arm
                    .joints()
                    .iter()
                    .map(|j| (j.friction, j.damping))
                    .collect();
                let drives = self.drives(name, &sc.robot, arm.n(), Some(&urdf))?;
                self.with_drives(name, Model::spatial(arm, space), drives)?
            }
        })
    }

    /// The joint drives of scenario `name`'s robot table `robot` with `n` joints: the
    /// config's lists (ranges checked by `validate`; their lengths here), each list not given
    /// from the URDF's `(friction, damping)` per joint where there is a URDF.
    fn drives(
        &self,
        name: &str,
        robot: &RobotConfig,
        n: usize,
        urdf: Option<&[(f64, f64)]>,
    ) -> Result<Drives, ConfigError> {
        let [(_, armature), (_, coulomb), (_, viscous)] = robot.drive_lists();
        for (key, list) in robot.drive_lists() {
            if let Some(v) = list
                && v.len() != n
            {
                return Err(ConfigError::Range {
                    key: format!("scenarios.{name}.robot.{key}"),
                    value: format!("{} values", v.len()),
                    expected: format!("one per joint: {n}"),
                });
            }
        }
        let from_urdf = |pick: fn(&(f64, f64)) -> f64| -> Option<Vec<f64>> {
            let values: Vec<f64> = urdf?.iter().map(pick).collect();
            values.iter().any(|&v| v != 0.0).then_some(values)
        };
        let urdf_coulomb = from_urdf(|d| d.0);
        let urdf_viscous = from_urdf(|d| d.1);
        Drives::from_lists(
            n,
            armature,
            coulomb.or(urdf_coulomb.as_deref()),
            viscous.or(urdf_viscous.as_deref()),
        )
        .map_err(|e| ConfigError::Range {
            key: format!("scenarios.{name}.robot"),
            value: "armature and friction".into(),
            expected: e.to_string(),
        })
    }

    /// `model` with `drives`, the refusal named under scenario `name`'s robot table.
    fn with_drives(&self, name: &str, model: Model, drives: Drives) -> Result<Model, ConfigError> {
        model.with_drives(drives).map_err(|e| ConfigError::Range {
            key: format!("scenarios.{name}.robot"),
            value: "armature and friction".into(),
            expected: e.to_string(),
        })
    }

    /// The path of a scenario.
    pub fn path(&self, name: &str) -> Result<Path, ConfigError> {
        let sc = self.scenario(name)?;
        let wrap = |error| ConfigError::Path {
            scenario: name.to_string(),
            error,
        };
        match &sc.path {
            PathConfig::PaperLine => Ok(Path::paper_line()),
            PathConfig::PaperCircle => Ok(Path::paper_circle()),
            PathConfig::Line(line) => Path::new(Shape::Line(line.clone()), 0.0, 1.0).map_err(wrap),
            PathConfig::Arc(arc) => Path::new(Shape::Arc(arc.clone()), 0.0, 1.0).map_err(wrap),
            PathConfig::Spline { waypoints } => Path::new(
                Shape::Spline(Spline::new(waypoints).map_err(wrap)?),
                0.0,
                1.0,
            )
            .map_err(wrap),
        }
    }

    /// The paper's law parameters, with a scenario's overrides.
    pub fn paper_params(&self, scenario: Option<&str>) -> PaperParams {
        let g = &self.learning;
        let o = scenario
            .and_then(|n| self.scenarios.get(n))
            .map(|s| s.learning.clone())
            .unwrap_or_default();
        PaperParams {
            alpha: o.alpha.unwrap_or(g.alpha),
            gamma: o.gamma.unwrap_or(g.gamma),
            beta: o.beta.unwrap_or(g.beta),
            cruise_tol: g.cruise_tol,
            alpha_near: g.alpha_near,
        }
    }

    /// The path tolerance of a scenario's trials (its override, else `learning`'s).
    pub fn path_tolerance(&self, scenario: &str) -> f64 {
        self.scenarios
            .get(scenario)
            .and_then(|s| s.learning.path_tolerance)
            .unwrap_or(self.learning.path_tolerance)
    }

    /// Number of trials for a scenario.
    pub fn trials(&self, scenario: &str) -> u32 {
        self.scenarios
            .get(scenario)
            .and_then(|s| s.learning.trials)
            .unwrap_or(self.learning.trials)
    }
}
