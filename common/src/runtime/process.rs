//! What every process of the project does the same way: the `main` of a role (arguments, run,
//! exit status) and writing a JSON file so that no reader sees half of it.

use anyhow::{Context, Result};
use serde::Serialize;
use std::ffi::OsString;

/// The `main` of a process role (plant, controller): parses `args` (help and version exit
/// 0, bad arguments 1 with clap's message), runs `run` and maps its result to the exit
/// status: 0 for a clean end (`Ok(true)`), 130 for an interrupted one (`Ok(false)`), 1 for an
/// error (printed as `NAME: error: ...` with its causes).
pub fn role_main<A: clap::Parser>(
    args: impl IntoIterator<Item = OsString>,
    name: &str,
    run: impl FnOnce(&A) -> Result<bool>,
) -> std::process::ExitCode {
    let args = match A::try_parse_from(args) {
        Ok(args) => args,
        Err(e) => {
            let _ = e.print();
            return if e.use_stderr() {
                std::process::ExitCode::FAILURE
            } else {
                std::process::ExitCode::SUCCESS
            };
        }
    };
    match run(&args) {
        Ok(true) => std::process::ExitCode::SUCCESS,
        Ok(false) => std::process::ExitCode::from(130),
        Err(e) => {
            eprintln!("{name}: error: {e:#}");
            std::process::ExitCode::FAILURE
        }
    }
}

/// Writes `value` as pretty JSON to `path` (through a temporary file and a rename, so a
/// reader never sees half a file).
pub fn write_json<T: Serialize>(path: &std::path::Path, value: &T) -> Result<()> {
    if let Some(dir) = path.parent().filter(|d| !d.as_os_str().is_empty()) {
        std::fs::create_dir_all(dir).with_context(|| format!("creating {}", dir.display()))?;
    }
    let text = serde_json::to_string_pretty(value)?;
    let tmp = path.with_extension("json.tmp");
    std::fs::write(&tmp, text + "\n").with_context(|| format!("writing {}", tmp.display()))?;
    std::fs::rename(&tmp, path).with_context(|| format!("renaming to {}", path.display()))?;
    Ok(())
}
