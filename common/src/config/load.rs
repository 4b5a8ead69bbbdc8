//! Loading `launch.toml`: from a file, from text, or the copy built into the binaries.

use super::error::ConfigError;
use super::schema::Config;

/// The default `launch.toml` shipped with the project, compiled in so that the binaries work
/// from any directory (`common/launch.toml` is a link to the workspace's `launch.toml`).
pub const DEFAULT_CONFIG: &str = include_str!("../../launch.toml");

impl Config {
    /// The experiment configuration the binaries use: `path` if given, else `./launch.toml`
    /// if it exists, else the copy built into them ([`DEFAULT_CONFIG`]).
    pub fn load_or_builtin(path: Option<&std::path::Path>) -> Result<Self, ConfigError> {
        match path {
            Some(p) => Self::load(p),
            None => {
                let local = std::path::Path::new("launch.toml");
                if local.exists() {
                    Self::load(local)
                } else {
                    Self::from_toml(DEFAULT_CONFIG, "built-in launch.toml")
                }
            }
        }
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
        let mut cfg: Config = toml::from_str(text).map_err(|e| ConfigError::Parse {
            path: origin.to_string(),
            message: e.to_string(),
        })?;
        cfg.base_dir = base_dir.map(std::path::Path::to_path_buf);
        cfg.validate()?;
        Ok(cfg)
    }

    /// Reads and validates a file.
    pub fn load(path: &std::path::Path) -> Result<Self, ConfigError> {
        let text = std::fs::read_to_string(path).map_err(|source| ConfigError::Read {
            path: path.display().to_string(),
            source,
        })?;
        // Relative file names in it (a URDF robot's `file`) are read from its directory.
        let dir = path.parent().filter(|d| !d.as_os_str().is_empty());
        Self::from_toml_in(&text, &path.display().to_string(), dir)
    }
}
