//! Loading `launch.toml`: from a file, from text, or the copy built into the binaries.

use super::error::ConfigError;
use super::schema::Config;

/// The default `launch.toml` shipped with the project, compiled in so that the binaries work
/// from any directory (`common/launch.toml` is a link to the workspace's `launch.toml`).
pub const DEFAULT_CONFIG: &str = include_str!("../../launch.toml");

/// Which scenarios a load checks in depth (see [`crate::config::validate`]).
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Checked<'a> {
    /// Every scenario of the file ([`Config::validate`]).
    Every,
    /// Only this one (`None`: the file's default), which must exist ([`Config::validate_for`]).
    Only(Option<&'a str>),
}

impl Config {
    /// The experiment configuration the binaries use: `path` if given, else `./launch.toml`
    /// if it exists, else the copy built into them ([`DEFAULT_CONFIG`]).
    pub fn load_or_builtin(path: Option<&std::path::Path>) -> Result<Self, ConfigError> {
        Self::load_or_builtin_checked(path, Checked::Every)
    }

    /// [`Config::load_or_builtin`], checking the scenarios `checked` says in depth.
    pub fn load_or_builtin_checked(
        path: Option<&std::path::Path>,
        checked: Checked<'_>,
    ) -> Result<Self, ConfigError> {
        let local = std::path::Path::new("launch.toml");
        let (text, origin, dir) = match path {
            Some(p) => (read(p)?, p.display().to_string(), p.parent()),
            None if local.exists() => (read(local)?, local.display().to_string(), local.parent()),
            None => (
                DEFAULT_CONFIG.to_string(),
                "built-in launch.toml".to_string(),
                None,
            ),
        };
        // Relative file names in it (a URDF robot's `file`) are read from its directory.
        let dir = dir.filter(|d| !d.as_os_str().is_empty());
        let cfg = Self::parse_in(&text, &origin, dir)?;
        match checked {
            Checked::Every => cfg.validate()?,
            Checked::Only(scenario) => cfg.validate_for(scenario)?,
        }
        Ok(cfg)
    }

    /// Parses TOML text, unchecked.
    fn parse_in(
        text: &str,
        origin: &str,
        base_dir: Option<&std::path::Path>,
    ) -> Result<Self, ConfigError> {
        let mut cfg: Config = toml::from_str(text).map_err(|e| ConfigError::Parse {
            path: origin.to_string(),
            message: e.to_string(),
        })?;
        cfg.base_dir = base_dir.map(std::path::Path::to_path_buf);
        Ok(cfg)
    }

    /// Parses and validates TOML text (`origin` names the source in errors).
    pub fn from_toml(text: &str, origin: &str) -> Result<Self, ConfigError> {
        let cfg: Config = toml::from_str(text).map_err(|e| ConfigError::Parse {
            path: origin.to_string(),
            message: e.to_string(),
        })?;
        cfg.validate()?;
        Ok(cfg)
    }

    /// [`Config::from_toml`] with relative file names read from `base_dir`.
    pub fn from_toml_in(
        text: &str,
        origin: &str,
        base_dir: Option<&std::path::Path>,
    ) -> Result<Self, ConfigError> {
        let cfg = Self::parse_in(text, origin, base_dir)?;
        cfg.validate()?;
        Ok(cfg)
    }

    /// Reads and validates a file.
    pub fn load(path: &std::path::Path) -> Result<Self, ConfigError> {
        Self::load_or_builtin_checked(Some(path), Checked::Every)
    }
}

fn read(path: &std::path::Path) -> Result<String, ConfigError> {
    std::fs::read_to_string(path).map_err(|source| ConfigError::Read {
        path: path.display().to_string(),
        source,
    })
}
