//! The `dynamocap` binary: see `dynamocap --help` and [`dynamocap_host_sim::cli`].

fn main() -> std::process::ExitCode {
    dynamocap_host_sim::cli::main()
}
