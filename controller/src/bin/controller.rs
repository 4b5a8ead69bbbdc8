//! `controller`: the controller process on its own (e.g. in its own terminal, against a
//! `plant` started separately on the same instance). `controller --help` lists the options;
//! `launch` runs the same code as `launch controller`.

#[global_allocator]
static ALLOC: common::runtime::CountingAlloc = common::runtime::CountingAlloc;

fn main() -> std::process::ExitCode {
    controller::process::main_with(std::env::args_os())
}
