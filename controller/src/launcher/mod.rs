//! The launcher: starts the plant and the controller as two OS processes (re-executing its
//! own binary as `launch plant ...` / `launch controller ...`, or any binaries given), forwards
//! their output, stops both cleanly, and merges their reports into the summary.
//!
//! Life cycle:
//! 1. The configuration and the overrides are checked here first, so a typo fails before
//!    anything starts. Beside the checks, a thread of the launcher creates the iceoryx2
//!    services both children open and holds them until the children have ended (`hold`),
//!    so that the children only open them (two processes creating the same service at once
//!    cost one of them a 25 ms sleep in iceoryx2).
//! 2. Plant, then controller, are spawned with the same `--config`, `--scenario`, `--mode`
//!    and `--instance` (the controller also gets `--learner`, `--trials`, `--rerun`,
//!    `--resume`, `--all-trials`), each with `--report FILE` in `output.dir`. They exchange
//!    data only over iceoryx2 (services `{instance}/tol/...`); the report files are read after
//!    both have exited. Each child gets `PR_SET_PDEATHSIG = SIGTERM`: if the launcher dies, its
//!    children stop too.
//! 3. Their stdout and stderr are forwarded line by line: the controller's stdout (the
//!    table) as is, everything else prefixed with `[plant]` / `[controller]`.
//! 4. The controller of a local launch gets `--shutdown-plant`: it sends the plant
//!    `REQ_SHUTDOWN` (over iceoryx2) as soon as its learning is over, so the two processes
//!    end side by side (each control thread gives its CPU pin back when its loop is over: the
//!    ends of the two, a few ms each of ports torn down and reports written, run on both
//!    CPUs). A plant that exits so, with its report saying it was shut down, before the
//!    controller has exited, is the normal end: the controller gets `ipc.shutdown_timeout_s`
//!    to follow. When the controller has exited and the plant has not (a bridged launch, or
//!    a controller that ended without shutting it down), the plant gets `REQ_SHUTDOWN` from
//!    the launcher and the same time to exit, then it is killed. If the plant exits first
//!    for another reason, or the launcher gets SIGINT / SIGTERM, the children get SIGTERM,
//!    the same time, then SIGKILL.
//! 5. The summary (printed, and written with `--summary PATH`) holds the controller's trials
//!    and times and the plant's loop figures. Exit status 0 only if both processes exited 0
//!    and both reports were read; 130 when interrupted (both processes still stop cleanly and
//!    report: the controller keeps the trials done, its learning state is on disk).
//!
//! With the plant on another host (feature `bridge`):
//! - `launch --bridge connect=tcp/HOST:PORT` (the controller's host) starts `launch bridge
//!   --side controller` in the plant's place: the same life cycle, with the bridge watched as
//!   the plant is (it exiting first, e.g. because the link was lost, fails the launch with a
//!   message naming the link); `REQ_SHUTDOWN` goes to the remote plant through the bridges,
//!   and the bridge then fetches the plant's report over the link and exits, so the summary
//!   is complete.
//! - `launch --plant-host [--bridge listen=tcp/HOST:PORT]` (the plant's host, [`run_plant_host`])
//!   starts the plant and `launch bridge --side plant`, restarts a bridge that exits, and ends
//!   with the plant.
//!
//! With a user's plant: `launch --plant external` (`external`) runs the controller side only
//! against a plant already serving the instance (`launch check-plant`,
//! [`crate::check_plant`], checks such a plant against the protocol, rule by rule).

mod args;
mod child;
mod external;
mod figures;
mod hold;
mod launch;
mod plant_host;
mod run;

pub use args::{LaunchArgs, PlantChoice, Programs, Status};
pub use figures::summary_text;
pub use launch::dispatch_role;
pub use plant_host::run_plant_host;
pub use run::run;
