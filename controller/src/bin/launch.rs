//! `launch`: the experiment's entry point (the workspace's default run target).
//!
//! - `launch [--config PATH] [--scenario NAME] [--learner paper|seeded]
//!   [--mode realtime|lockstep] [--trials N] [--summary PATH] [--rerun SINK]
//!   [--instance NAME] [--resume] [--all-trials]`: the learning experiment: the plant and the
//!   controller as two OS processes over iceoryx2 ([`controller::launcher`]).
//! - `launch plan [--grid N] [--json]`: the reference optimum of the configured scenario.
//! - `launch plant ...` / `launch controller ...` (hidden): the two processes themselves,
//!   the same code as the standalone `plant` and `controller` binaries; `launch` re-executes
//!   itself in these roles, so `cargo run --release` builds everything it needs. This is the
//!   one place that links the plant's code into the controller crate.

#[global_allocator]
static ALLOC: common::runtime::CountingAlloc = common::runtime::CountingAlloc;

fn main() -> std::process::ExitCode {
    controller::cli::main_with(std::env::args_os().collect())
}
