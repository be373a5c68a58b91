//! The live view (`run --live`): run.mcap's channels served over the
//! Foxglove WebSocket protocol (`foxglove.websocket.v1`) while the run
//! goes, from the same logging context the MCAP writer records (Foxglove
//! → Open connection → `ws://localhost:PORT`).

use std::sync::Arc;

use foxglove::{Context, WebSocketServer, WebSocketServerHandle};

use crate::error::{Error, Result};

/// A running server and the context whose channels it serves.
pub struct LiveServer {
    handle: Option<WebSocketServerHandle>,
    context: Arc<Context>,
    port: u16,
}

impl LiveServer {
    /// Serves a new context on `port` of every interface's localhost
    /// (127.0.0.1). A port that cannot be bound (in use, privileged) is
    /// bad input naming it.
    pub fn start(port: u16) -> Result<Self> {
        let context = Context::new();
        let handle = WebSocketServer::new()
            .name("stereoservo")
            .bind("127.0.0.1", port)
            .context(&context)
            .start_blocking()
            .map_err(|e| Error::Unsupported(format!("--live-port {port}: cannot serve the live view there ({e})")))?;
        let port = handle.port();
        Ok(Self {
            handle: Some(handle),
            context,
            port,
        })
    }

    /// The context to log into (the MCAP writer's too).
    pub fn context(&self) -> Arc<Context> {
        self.context.clone()
    }

    /// The port it listens on.
    pub fn port(&self) -> u16 {
        self.port
    }

    /// Stops serving; clients see the connection close.
    pub fn stop(mut self) {
        if let Some(h) = self.handle.take() {
            h.stop().wait_blocking();
        }
    }
}

impl Drop for LiveServer {
    fn drop(&mut self) {
        if let Some(h) = self.handle.take() {
            h.stop().wait_blocking();
        }
    }
}
