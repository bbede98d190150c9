//! The `wmra` binary: see `wmra --help`.

use clap::Parser;

fn main() {
    tracing_subscriber::fmt()
        .with_env_filter(tracing_subscriber::EnvFilter::from_default_env())
        .with_writer(std::io::stderr)
        // Log lines carry simulated time in their fields; no wall-clock stamps.
        .without_time()
        .init();
    if let Err(e) = wmra::cli::run(wmra::cli::Cli::parse()) {
        eprintln!("error: {e}");
        std::process::exit(1);
    }
}
