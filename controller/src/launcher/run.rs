//! Which launch runs: a plant host's (`--plant-host`), the controller side against a plant
//! already running (`--plant external`), or both processes here (the default).

use super::args::{LaunchArgs, PlantChoice, Programs, Status};
use super::external::run_external;
use super::launch::{OPEN_FILES, run_local};
use super::plant_host::run_plant_host;
use anyhow::Result;

/// Runs the launch `args` asks for.
pub fn run(args: &LaunchArgs, programs: &Programs) -> Result<Status> {
    // Checked (and raised where the hard limit allows) before anything starts: the children
    // inherit the limit, and each needs as many.
    common::runtime::ensure_open_files(OPEN_FILES, "launch")?;
    if args.plant_host {
        return run_plant_host(args, programs);
    }
    if args.plant == PlantChoice::External {
        return run_external(args, programs);
    }
    run_local(args, programs)
}
