//! `plant`: the plant process on its own (e.g. in its own terminal, or replaced by a real
//! robot driver). `plant --help` lists the options; `launch` runs the same code as
//! `launch plant`.

#[global_allocator]
static ALLOC: common::runtime::CountingAlloc = common::runtime::CountingAlloc;

fn main() -> std::process::ExitCode {
    plant::process::main_with(std::env::args_os())
}
