//! The `wmra` binary: see `wmra --help`.

use clap::Parser;

/// Mesa's window-system probe prints "XDG_RUNTIME_DIR is invalid or not set in the
/// environment" on stderr where the variable is missing (CI, containers, ssh), which reads like
/// a failure of the headless renderer, which does not need it. Before any thread or renderer
/// starts, a missing one is pointed at a private directory (0700) in the temp directory; if
/// that cannot be made, the variable is left alone.
fn ensure_runtime_dir() {
    use std::os::unix::fs::PermissionsExt;
    if std::env::var_os("XDG_RUNTIME_DIR").is_some() {
        return;
    }
    let user = std::env::var("USER").unwrap_or_else(|_| "user".into());
    let dir = std::env::temp_dir().join(format!("wmra-runtime-{user}"));
    let made = std::fs::create_dir_all(&dir)
        .and_then(|()| std::fs::set_permissions(&dir, std::fs::Permissions::from_mode(0o700)));
    if made.is_ok() {
        std::env::set_var("XDG_RUNTIME_DIR", &dir);
    }
}

fn main() {
    ensure_runtime_dir();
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
