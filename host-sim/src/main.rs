//! The `dynamocap` binary: argument parsing, output formatting and plots over the
//! [`dynamocap_host`] library. See `dynamocap --help`.
// Index loops mirror the per-axis / per-joint algebra they implement.
#![allow(clippy::needless_range_loop)]

mod cli;
mod plot;

fn main() -> std::process::ExitCode {
    cli::main()
}
