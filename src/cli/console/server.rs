//! The console's web server (axum on tokio): the page, embedded in the binary, and the
//! WebSocket each page talks to the session through. With a token, every request must carry
//! it (`?token=` on the page's address, which the page passes on to its WebSocket); without it
//! the answer is 401.

use std::sync::Arc;
use std::time::Instant;

use axum::extract::ws::{Message, WebSocket, WebSocketUpgrade};
use axum::extract::{Query, State};
use axum::http::{header, StatusCode};
use axum::response::{Html, IntoResponse, Response};
use axum::routing::get;
use axum::Router;
use futures_util::{SinkExt, StreamExt};
use tokio::sync::broadcast::error::RecvError;
use tokio::sync::mpsc;

use super::control::ClientId;
use super::hub::{text, Hub};
use super::protocol::{checked_jog, parse, ClientMessage, ServerMessage};

/// The page: its HTML with the style sheet and the script in line.
fn page() -> String {
    include_str!("page/index.html")
        .replace("/*STYLE*/", include_str!("page/console.css"))
        .replace("/*SCRIPT*/", include_str!("page/console.js"))
}

/// What every request handler shares.
#[derive(Clone)]
struct App {
    hub: Arc<Hub>,
    token: Option<Arc<str>>,
    page: Arc<str>,
}

/// The query a request may carry.
#[derive(Debug, serde::Deserialize)]
struct Auth {
    token: Option<String>,
}

impl App {
    /// Whether a request with `auth` may go on; the 401 when not.
    fn check(&self, auth: &Auth) -> Result<(), Response> {
        match &self.token {
            Some(t) if auth.token.as_deref() != Some(&**t) => Err((
                StatusCode::UNAUTHORIZED,
                "401: this console needs its token: open the address it printed at start \
                 (http://HOST:PORT/?token=...)\n",
            )
                .into_response()),
            _ => Ok(()),
        }
    }
}

/// The router of the console on `hub`, requiring `token` when given.
pub fn router(hub: Arc<Hub>, token: Option<String>) -> Router {
    let app = App {
        hub,
        token: token.map(Arc::from),
        page: Arc::from(page()),
    };
    Router::new()
        .route("/", get(index))
        .route("/ws", get(socket))
        .with_state(app)
}

async fn index(State(app): State<App>, Query(auth): Query<Auth>) -> Response {
    if let Err(r) = app.check(&auth) {
        return r;
    }
    (
        [(header::CACHE_CONTROL, "no-store")],
        Html(app.page.to_string()),
    )
        .into_response()
}

async fn socket(
    State(app): State<App>,
    Query(auth): Query<Auth>,
    ws: WebSocketUpgrade,
) -> Response {
    if let Err(r) = app.check(&auth) {
        return r;
    }
    ws.on_upgrade(move |socket| client(socket, app.hub))
}

/// One page's WebSocket: the broadcast out, its messages in; when it closes, the dead-man.
/// Reading and writing are separate tasks, so that a page slow to take what it is sent (its
/// messages then skip ahead) is still heard at once.
async fn client(socket: WebSocket, hub: Arc<Hub>) {
    let id = hub.control().connect();
    tracing::info!(id, "console: a page connected");
    let (mut sink, mut stream) = socket.split();
    let (reply_tx, mut replies) = mpsc::unbounded_channel::<Message>();
    let (first, mut rx) = hub.subscribe();
    let welcome = ServerMessage::Welcome {
        id,
        run: hub.run.clone(),
        speed: hub.speed,
    };
    let writer = tokio::spawn(async move {
        let mut ok = sink.send(text(&welcome)).await.is_ok();
        for m in first {
            ok = ok && sink.send(m).await.is_ok();
        }
        while ok {
            let m = tokio::select! {
                reply = replies.recv() => match reply {
                    Some(m) => m,
                    None => break,
                },
                out = rx.recv() => match out {
                    Ok(m) => m,
                    Err(RecvError::Lagged(_)) => continue,
                    Err(RecvError::Closed) => break,
                },
            };
            ok = sink.send(m).await.is_ok();
        }
    });
    while let Some(Ok(incoming)) = stream.next().await {
        let reply = match incoming {
            Message::Text(t) => handle(&hub, id, t.as_str()),
            Message::Binary(_) => {
                hub.control().heard(id, Instant::now());
                Some(ServerMessage::Refused {
                    reason: "binary messages are not console messages".into(),
                })
            }
            Message::Ping(_) | Message::Pong(_) => None,
            Message::Close(_) => break,
        };
        if let Some(reply) = reply {
            if let ServerMessage::Refused { reason } = &reply {
                hub.note_refused(id, reason);
            }
            if reply_tx.send(text(&reply)).is_err() {
                break;
            }
        }
    }
    hub.control().disconnected(id);
    writer.abort();
    tracing::info!(id, "console: a page disconnected");
}

/// Carries out one message of page `id`: the reply, when there is one (a refusal says why,
/// and nothing moved).
fn handle(hub: &Hub, id: ClientId, text: &str) -> Option<ServerMessage> {
    let now = Instant::now();
    let mut c = hub.control();
    c.heard(id, now);
    let msg = match parse(text) {
        Ok(m) => m,
        Err(reason) => return Some(ServerMessage::Refused { reason }),
    };
    let done = match msg {
        ClientMessage::Heartbeat {} => Ok(()),
        ClientMessage::TakeControl {} => c.take(id, now),
        ClientMessage::LetGo {} => {
            c.let_go(id);
            Ok(())
        }
        ClientMessage::Click { u_px, v_px } => c.click(id, u_px, v_px),
        ClientMessage::Stop {} => {
            c.stop(id);
            Ok(())
        }
        ClientMessage::Release {} => c.release(id),
        ClientMessage::Jog {
            tool_twist,
            chair_v_m_s,
            chair_omega_rad_s,
        } => checked_jog(tool_twist, chair_v_m_s, chair_omega_rad_s)
            .and_then(|jog| c.jog(id, jog, now)),
        ClientMessage::JogEnd {} => c.jog_end(id),
        ClientMessage::Restart {} => c.ask_restart(id),
    };
    done.err().map(|reason| ServerMessage::Refused { reason })
}
