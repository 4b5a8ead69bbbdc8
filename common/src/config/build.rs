//! Scenario builders: the robot model, the path and the learning parameters of a named
//! scenario, from the schema.

use super::error::ConfigError;
use super::schema::{Config, Mismatch, PathConfig, RobotConfig, Scenario, SpaceConfig};
use crate::learning::PaperParams;
use crate::model::{DualArm, DualArmParams, Model, PathSpace, SerialArm};
use crate::path::{Path, Shape, Spline};

impl Config {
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
        let mm = if plant {
            sc.plant_mismatch.clone()
        } else {
            Mismatch::default()
        };
        Ok(match &sc.robot {
            RobotConfig::PaperDualArm => {
                let mut p = DualArmParams::paper();
                p.payload_mass *= mm.payload_mass_scale;
                p.inertia_scale *= mm.inertia_scale;
                for m in &mut p.masses {
                    *m *= mm.link_mass_scale;
                }
                Model::DualArm(DualArm::new(p))
            }
            RobotConfig::Serial {
                lengths,
                masses,
                tau_max,
                space,
                gravity,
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
                let space = match space {
                    SpaceConfig::Joint => PathSpace::Joint,
                    SpaceConfig::Task => PathSpace::Task,
                };
                Model::Serial { arm, space }
            }
        })
    }

    /// The path of a scenario.
    pub fn path(&self, name: &str) -> Result<Path, ConfigError> {
        let sc = self.scenario(name)?;
        let wrap = |source| ConfigError::Path {
            scenario: name.to_string(),
            source,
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

    /// Number of trials for a scenario.
    pub fn trials(&self, scenario: &str) -> u32 {
        self.scenarios
            .get(scenario)
            .and_then(|s| s.learning.trials)
            .unwrap_or(self.learning.trials)
    }
}
