//! The `pherl` binary: the command line of [`pherl::run`].

fn main() -> std::process::ExitCode {
    std::process::ExitCode::from(pherl::run(std::env::args_os()))
}
