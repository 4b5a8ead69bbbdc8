//! Unit tests of the module ipc.

use super::*;
use crate::config::WakeMode;

#[test]
fn service_names_carry_the_instance() {
    let name = service_name("inst-1", ServiceKind::State).map(|n| n.to_string());
    assert_eq!(name.ok().as_deref(), Some("inst-1/tol/state"));
    assert!(matches!(
        service_name("", ServiceKind::Command),
        Err(IpcError::InvalidName { .. })
    ));
    let long = "x".repeat(300);
    assert!(matches!(
        service_name(&long, ServiceKind::Trial),
        Err(IpcError::InvalidName { .. })
    ));
}

#[test]
fn wake_mode_parses_from_config_text() {
    #[derive(serde::Deserialize)]
    struct Cfg {
        mode: WakeMode,
    }
    let cfg: Result<Cfg, _> = toml::from_str("mode = \"spin\"");
    assert_eq!(cfg.map(|c| c.mode).ok(), Some(WakeMode::Spin));
}
