//! An MJPEG-over-HTTP client: the `multipart/x-mixed-replace` stream IP cameras, mjpg-streamer
//! and `wmra emulate` serve. The stream is parsed incrementally from what has arrived, so a read
//! timeout in the middle of a frame loses nothing: the next read carries on from there.

use std::io::{ErrorKind, Read, Write};
use std::net::{TcpStream, ToSocketAddrs};
use std::time::{Duration, Instant};

use super::multipart::{find, stream_boundary, PartParser};

/// Bytes of an HTTP response head beyond which the server counts as not an MJPEG stream.
const MAX_HEAD_BYTES: usize = 64 * 1024;
/// Bytes one socket read asks for.
const READ_CHUNK_BYTES: usize = 64 * 1024;

/// Host, port and path of an `http://` URL.
#[derive(Debug, Clone, PartialEq)]
struct HttpUrl {
    host: String,
    port: u16,
    path: String,
}

fn parse_url(url: &str) -> Result<HttpUrl, String> {
    let rest = url
        .strip_prefix("http://")
        .ok_or_else(|| format!("only http:// stream URLs are supported, got {url:?}"))?;
    let (authority, path) = rest.split_at(rest.find('/').unwrap_or(rest.len()));
    let (host, port) = match authority.rsplit_once(':') {
        Some((h, p)) => (
            h,
            p.parse::<u16>()
                .map_err(|_| format!("port {p:?} of {url:?} is not a number in 0..65535"))?,
        ),
        None => (authority, 80),
    };
    if host.is_empty() {
        return Err(format!("no host in {url:?}"));
    }
    Ok(HttpUrl {
        host: host.to_string(),
        port,
        path: if path.is_empty() { "/" } else { path }.to_string(),
    })
}

/// Whether a socket error is a read timeout (nothing arrived in time).
fn is_timeout(e: &std::io::Error) -> bool {
    matches!(e.kind(), ErrorKind::WouldBlock | ErrorKind::TimedOut)
}

/// An open MJPEG stream.
#[derive(Debug)]
pub struct MjpegClient {
    socket: TcpStream,
    parts: PartParser,
    /// Buffer of one socket read.
    chunk: Vec<u8>,
}

impl MjpegClient {
    /// Connects to `url` and reads the response head within `open_timeout`; later reads wait
    /// at most `read_timeout` each.
    pub fn open(
        url: &str,
        open_timeout: Duration,
        read_timeout: Duration,
    ) -> Result<MjpegClient, String> {
        let u = parse_url(url)?;
        let addr = (u.host.as_str(), u.port)
            .to_socket_addrs()
            .map_err(|e| format!("cannot resolve {}: {e}", u.host))?
            .next()
            .ok_or_else(|| format!("{} resolves to no address", u.host))?;
        let mut socket =
            TcpStream::connect_timeout(&addr, open_timeout).map_err(|e| format!("{addr}: {e}"))?;
        let io = |e: std::io::Error| format!("{addr}: {e}");
        socket.set_nodelay(true).map_err(io)?;
        socket.set_write_timeout(Some(open_timeout)).map_err(io)?;
        write!(
            socket,
            "GET {} HTTP/1.0\r\nHost: {}\r\nUser-Agent: wmra\r\nAccept: multipart/x-mixed-replace\r\n\r\n",
            u.path, u.host
        )
        .map_err(io)?;
        let deadline = Instant::now() + open_timeout;
        let mut pending = Vec::new();
        let head_len = loop {
            if let Some(i) = find(&pending, b"\r\n\r\n") {
                break i;
            }
            if pending.len() > MAX_HEAD_BYTES {
                return Err(format!(
                    "no end of the HTTP response head in {} bytes",
                    pending.len()
                ));
            }
            let left = deadline.saturating_duration_since(Instant::now());
            if left.is_zero() {
                return Err(format!("no HTTP response head within {open_timeout:?}"));
            }
            socket.set_read_timeout(Some(left)).map_err(io)?;
            let mut chunk = [0u8; 4096];
            match socket.read(&mut chunk) {
                Ok(0) => return Err("the server closed the connection before answering".into()),
                Ok(n) => pending.extend_from_slice(&chunk[..n]),
                Err(e) if is_timeout(&e) => {}
                Err(e) => return Err(io(e)),
            }
        };
        let boundary = stream_boundary(&String::from_utf8_lossy(&pending[..head_len]))?;
        let mut parts = PartParser::new(&boundary);
        parts.push(&pending[head_len + 4..]);
        socket.set_read_timeout(Some(read_timeout)).map_err(io)?;
        Ok(MjpegClient {
            socket,
            parts,
            chunk: vec![0; READ_CHUNK_BYTES],
        })
    }

    /// The next frame's JPEG bytes; `Ok(None)` when nothing complete arrived within the read
    /// timeout; an error when the stream ended or is malformed.
    pub fn next_jpeg(&mut self) -> Result<Option<Vec<u8>>, String> {
        loop {
            if let Some(part) = self.parts.next_part()? {
                return Ok(Some(part));
            }
            match self.socket.read(&mut self.chunk) {
                Ok(0) => return Err("the server closed the stream".into()),
                Ok(n) => self.parts.push(&self.chunk[..n]),
                Err(e) if is_timeout(&e) => return Ok(None),
                Err(e) if e.kind() == ErrorKind::Interrupted => {}
                Err(e) => return Err(e.to_string()),
            }
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn urls_give_host_port_and_path() {
        let u = parse_url("http://10.0.0.5:8080/?action=stream").unwrap();
        assert_eq!((u.host.as_str(), u.port), ("10.0.0.5", 8080));
        assert_eq!(u.path, "/?action=stream");
        let u = parse_url("http://cam.local").unwrap();
        assert_eq!(
            (u.host.as_str(), u.port, u.path.as_str()),
            ("cam.local", 80, "/")
        );
        assert!(parse_url("rtsp://cam/x").unwrap_err().contains("http://"));
        assert!(parse_url("http://cam:99999/")
            .unwrap_err()
            .contains("99999"));
    }
}
