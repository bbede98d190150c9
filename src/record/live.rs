//! The live view: the `foxglove` crate's WebSocket server on the recorder's context, so the
//! Foxglove app shows a run's topics while it runs (docs/recording.md). The [`Recorder`]
//! logs each topic once; the context hands every message to the MCAP file and to the server
//! alike.
//!
//! [`Recorder`]: super::Recorder

use std::net::SocketAddr;
use std::sync::Arc;

use foxglove::{Context, WebSocketServer, WebSocketServerHandle};

use super::error::RecordError;

/// The port the Foxglove app connects to by default.
pub const DEFAULT_PORT: u16 = 8765;

/// A running live server and the context whose channels it serves.
pub struct LiveServer {
    context: Arc<Context>,
    server: Option<WebSocketServerHandle>,
    addr: SocketAddr,
}

impl LiveServer {
    /// Serves a new context on `addr` (port 0 picks a free one; see [`LiveServer::addr`]).
    /// Messages queue per connected client and the oldest are dropped when a client falls
    /// behind, so a slow viewer never holds the control loop up.
    pub fn start(addr: SocketAddr) -> Result<LiveServer, RecordError> {
        let context = Context::new();
        let server = WebSocketServer::new()
            .name("wmra")
            .bind(addr.ip().to_string(), addr.port())
            .context(&context)
            .start_blocking()
            .map_err(|e| RecordError::Live {
                addr,
                message: e.to_string(),
            })?;
        let bound = SocketAddr::new(addr.ip(), server.port());
        Ok(LiveServer {
            context,
            server: Some(server),
            addr: bound,
        })
    }

    /// The address it listens on (with the port it was given when asked for port 0).
    pub fn addr(&self) -> SocketAddr {
        self.addr
    }

    /// The URL the Foxglove app opens (`Open connection`, `Foxglove WebSocket`).
    pub fn url(&self) -> String {
        format!("ws://{}", self.addr)
    }

    /// The context the recorders of its runs log on.
    pub fn context(&self) -> &Arc<Context> {
        &self.context
    }
}

impl Drop for LiveServer {
    fn drop(&mut self) {
        if let Some(s) = self.server.take() {
            s.stop().wait_blocking();
        }
    }
}
