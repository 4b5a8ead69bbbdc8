//! The fingerprint of what a scenario's plant simulates: the robot (its table and, for a
//! URDF robot, the file's text), the path, the plant model (its noise and mismatch, and its
//! `plant_robot` with that URDF's text when the scenario gives one), and the tick rate with
//! the integrator's sub-steps. The controller sends it with every reset; a plant that
//! knows its own refuses a reset whose fingerprint differs and answers with its own, so both
//! sides can say which part differs (two hosts with two different `launch.toml` scenarios
//! would otherwise run, and learn nonsense, as long as the start poses agree).
//!
//! Each part is the 64-bit FNV-1a hash of the part's canonical JSON (the typed config
//! serialized field by field: the same values give the same bytes on every host).

use super::error::ConfigError;
use super::schema::{Config, RobotConfig};
use crate::messages::FINGERPRINT_PARTS;

/// What each part of a [`Fingerprint`] covers, in order.
pub const FINGERPRINT_NAMES: [&str; FINGERPRINT_PARTS] = [
    "the robot",
    "the path",
    "the plant model (its mismatch and noise)",
    "the clock (tick rate and integrator steps)",
];

/// The fingerprint of a scenario's plant (module docs).
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct Fingerprint(pub [u64; FINGERPRINT_PARTS]);

impl Fingerprint {
    /// The names of the parts in which `other` differs from this one.
    pub fn differing(&self, other: &[u64; FINGERPRINT_PARTS]) -> Vec<&'static str> {
        (0..FINGERPRINT_PARTS)
            .filter(|&k| self.0[k] != other[k])
            .map(|k| FINGERPRINT_NAMES[k])
            .collect()
    }

    /// The parts in which `other` differs, in a sentence: "the robot and the path differ",
    /// "the path differs" ("the experiment differs" where no part does: another fingerprint
    /// scheme).
    pub fn difference(&self, other: &[u64; FINGERPRINT_PARTS]) -> String {
        let parts = self.differing(other);
        match parts.as_slice() {
            [] => "the experiment differs".to_string(),
            [one] => format!("{one} differs"),
            [init @ .., last] => format!("{} and {last} differ", init.join(", ")),
        }
    }
}

/// 64-bit FNV-1a.
fn fnv1a(bytes: &[u8]) -> u64 {
    let mut h: u64 = 0xcbf2_9ce4_8422_2325;
    for b in bytes {
        h ^= u64::from(*b);
        h = h.wrapping_mul(0x0000_0100_0000_01b3);
    }
    h
}

/// The hash of `value`'s JSON and `extra` (the config's types serialize without fail: plain
/// structs, enums and numbers).
fn part<T: serde::Serialize>(value: &T, extra: &[u8]) -> u64 {
    let mut bytes = serde_json::to_vec(value).unwrap_or_default();
    bytes.extend_from_slice(extra);
    fnv1a(&bytes)
}

impl Config {
    /// The fingerprint of scenario `name`'s plant (module docs).
    pub fn fingerprint(&self, name: &str) -> Result<Fingerprint, ConfigError> {
        let sc = self.scenario(name)?;
        let urdf = |robot: &RobotConfig| match robot {
            RobotConfig::Urdf { file, .. } => self.urdf_text(file).unwrap_or_default(),
            _ => String::new(),
        };
        // The plant's own model, when it has one, with its URDF's text: a scenario without
        // `plant_robot` hashes the same bytes as before the key existed.
        let plant_robot = sc.plant_robot.as_ref().map_or_else(Vec::new, |r| {
            let mut bytes = serde_json::to_vec(r).unwrap_or_default();
            bytes.extend_from_slice(urdf(r).as_bytes());
            bytes
        });
        Ok(Fingerprint([
            part(&sc.robot, urdf(&sc.robot).as_bytes()),
            part(&sc.path, &[]),
            part(&(&sc.plant_noise, &sc.plant_mismatch), &plant_robot),
            part(&(self.loop_.rate_hz, self.loop_.substeps), &[]),
        ]))
    }
}

#[cfg(test)]
mod tests {
    use crate::config::{Config, DEFAULT_CONFIG};

    #[test]
    fn the_fingerprint_names_what_differs() {
        let cfg = Config::from_toml(DEFAULT_CONFIG, "launch.toml").expect("config");
        let line = cfg.fingerprint("paper-line").expect("line");
        assert_eq!(line, cfg.fingerprint("paper-line").expect("again"));
        let noisy = cfg.fingerprint("paper-line-noisy").expect("noisy");
        assert_eq!(
            line.differing(&noisy.0),
            vec!["the plant model (its mismatch and noise)"]
        );
        let circle = cfg.fingerprint("paper-circle").expect("circle");
        assert_eq!(line.differing(&circle.0), vec!["the path"]);
        let arm6 = cfg.fingerprint("arm6").expect("arm6");
        assert_eq!(line.differing(&arm6.0), vec!["the robot", "the path"]);
        assert_eq!(line.difference(&arm6.0), "the robot and the path differ");
        assert_eq!(line.difference(&circle.0), "the path differs");
        assert_eq!(line.difference(&line.0), "the experiment differs");
        let mut faster = cfg.clone();
        faster.loop_.rate_hz = 2000.0;
        let f = faster.fingerprint("paper-line").expect("2 kHz");
        assert_eq!(
            line.differing(&f.0),
            vec!["the clock (tick rate and integrator steps)"]
        );
        // A plant_robot is the plant model's part, and only when given.
        let mut heavier = cfg.clone();
        let sc = heavier.scenarios.get_mut("arm3-joint").expect("arm3-joint");
        let mut robot = sc.robot.clone();
        if let crate::config::RobotConfig::Serial { masses, .. } = &mut robot {
            masses[0] *= 1.1;
        }
        sc.plant_robot = Some(robot);
        let (a, b) = (
            cfg.fingerprint("arm3-joint").expect("arm3"),
            heavier.fingerprint("arm3-joint").expect("heavier"),
        );
        assert_eq!(
            a.differing(&b.0),
            vec!["the plant model (its mismatch and noise)"]
        );
    }
}
