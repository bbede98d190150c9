//! `--foxglove [ADDR]` on `wmra trial`, `wmra run` and `wmra console`: the run's topics served
//! live to the Foxglove app (docs/recording.md).

use std::net::{IpAddr, Ipv4Addr, SocketAddr};

use super::CliError;
use crate::record::live::DEFAULT_PORT;
use crate::record::LiveServer;

/// What a bare `--foxglove` serves on: loopback, at the Foxglove app's default port.
pub const DEFAULT_ADDR: &str = "127.0.0.1:8765";

/// The arguments of the live view.
#[derive(Debug, Clone, clap::Args)]
pub struct LiveArgs {
    /// Serve the run's topics live to the Foxglove app (Open connection, Foxglove WebSocket) on
    /// ADDR: `IP:PORT`, or a port on loopback; `--foxglove` alone serves 127.0.0.1:8765. Port 0
    /// picks a free one (the URL is printed). Anyone who can reach ADDR can watch.
    #[arg(
        long,
        value_name = "ADDR",
        num_args = 0..=1,
        default_missing_value = DEFAULT_ADDR,
        value_parser = parse_addr,
    )]
    pub foxglove: Option<SocketAddr>,
}

/// `IP:PORT`, or a bare port on loopback.
pub fn parse_addr(text: &str) -> Result<SocketAddr, String> {
    if let Ok(addr) = text.parse::<SocketAddr>() {
        return Ok(addr);
    }
    text.parse::<u16>()
        .map(|port| SocketAddr::new(IpAddr::V4(Ipv4Addr::LOCALHOST), port))
        .map_err(|_| {
            format!("{text:?} is neither IP:PORT nor a port (e.g. 127.0.0.1:{DEFAULT_PORT})")
        })
}

impl LiveArgs {
    /// The live view's server when asked for, started, its URL printed (on stderr).
    pub fn start(&self) -> Result<Option<LiveServer>, CliError> {
        let Some(addr) = self.foxglove else {
            return Ok(None);
        };
        let live = LiveServer::start(addr).map_err(|e| CliError::Usage {
            flag: "--foxglove".into(),
            problem: e.to_string(),
        })?;
        eprintln!(
            "foxglove: live view at {} (Foxglove: Open connection, Foxglove WebSocket)",
            live.url()
        );
        if !addr.ip().is_loopback() {
            eprintln!("foxglove: {addr} is not loopback: anyone who can reach it can watch");
        }
        Ok(Some(live))
    }
}
