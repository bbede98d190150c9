//! An MJPEG-over-HTTP client: the `multipart/x-mixed-replace` stream IP cameras, mjpg-streamer
//! and `wmra emulate` serve. The stream is parsed incrementally from what has arrived, so a read
//! timeout in the middle of a frame loses nothing: the next read carries on from there.

use std::io::{ErrorKind, Read, Write};
use std::net::{TcpStream, ToSocketAddrs};
use std::time::{Duration, Instant};

/// Bytes buffered without a complete part before the stream counts as malformed.
const MAX_PENDING_BYTES: usize = 16 * 1024 * 1024;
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

fn find(haystack: &[u8], needle: &[u8]) -> Option<usize> {
    haystack.windows(needle.len()).position(|w| w == needle)
}

/// The value of header `name` (case-insensitive) in an HTTP or part header block.
fn header<'a>(head: &'a str, name: &str) -> Option<&'a str> {
    head.lines().find_map(|line| {
        let (key, value) = line.split_once(':')?;
        key.trim().eq_ignore_ascii_case(name).then(|| value.trim())
    })
}

/// The multipart boundary of an HTTP response head, after checking its status is 200.
fn stream_boundary(head: &str) -> Result<String, String> {
    let status = head.lines().next().unwrap_or_default();
    let code = status.split_whitespace().nth(1);
    if !status.starts_with("HTTP/") || code != Some("200") {
        return Err(format!("server answered {status:?}, not 200"));
    }
    let content_type = header(head, "content-type").unwrap_or_default();
    if !content_type
        .to_ascii_lowercase()
        .starts_with("multipart/x-mixed-replace")
    {
        return Err(format!(
            "content type {content_type:?} is not multipart/x-mixed-replace"
        ));
    }
    let boundary = content_type
        .split(';')
        .find_map(|p| {
            let (k, v) = p.split_once('=')?;
            k.trim().eq_ignore_ascii_case("boundary").then(|| v.trim())
        })
        .ok_or_else(|| format!("content type {content_type:?} names no boundary"))?;
    let boundary = boundary.trim_matches('"');
    // Some servers write the delimiter's leading "--" into the parameter too.
    Ok(boundary.strip_prefix("--").unwrap_or(boundary).to_string())
}

/// The parts of a multipart body, cut from the bytes received so far.
#[derive(Debug)]
struct PartParser {
    /// `--boundary`: the delimiter that opens each part.
    delimiter: Vec<u8>,
    /// Received bytes not yet returned as a part.
    pending: Vec<u8>,
}

impl PartParser {
    fn new(boundary: &str) -> PartParser {
        PartParser {
            delimiter: format!("--{boundary}").into_bytes(),
            pending: Vec::new(),
        }
    }

    /// The next complete part's body, `Ok(None)` until one has fully arrived; an error when the
    /// stream closes with its final delimiter or holds no part in `MAX_PENDING_BYTES`.
    fn next_part(&mut self) -> Result<Option<Vec<u8>>, String> {
        let Some(start) = find(&self.pending, &self.delimiter) else {
            return self.check_size();
        };
        let after = start + self.delimiter.len();
        if self.pending.len() < after + 2 {
            return Ok(None);
        }
        if &self.pending[after..after + 2] == b"--" {
            return Err("the stream ended (closing boundary)".into());
        }
        let Some(head_len) = find(&self.pending[after..], b"\r\n\r\n") else {
            return self.check_size();
        };
        let body_start = after + head_len + 4;
        let head = String::from_utf8_lossy(&self.pending[after..after + head_len]);
        let (body_end, next) = match header(&head, "content-length") {
            Some(n) => {
                let n: usize = n
                    .parse()
                    .map_err(|_| format!("part Content-Length {n:?} is not a byte count"))?;
                (body_start + n, body_start + n)
            }
            None => {
                // No length: the body runs to the CRLF before the next delimiter.
                let mut close = b"\r\n".to_vec();
                close.extend_from_slice(&self.delimiter);
                match find(&self.pending[body_start..], &close) {
                    Some(i) => (body_start + i, body_start + i + 2),
                    None => return self.check_size(),
                }
            }
        };
        if self.pending.len() < body_end {
            return self.check_size();
        }
        let body = self.pending[body_start..body_end].to_vec();
        self.pending.drain(..next);
        Ok(Some(body))
    }

    fn check_size(&self) -> Result<Option<Vec<u8>>, String> {
        if self.pending.len() > MAX_PENDING_BYTES {
            Err(format!(
                "no complete part in {} bytes: not an MJPEG stream with boundary {:?}",
                self.pending.len(),
                String::from_utf8_lossy(&self.delimiter[2..])
            ))
        } else {
            Ok(None)
        }
    }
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
        parts.pending = pending.split_off(head_len + 4);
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
                Ok(n) => self.parts.pending.extend_from_slice(&self.chunk[..n]),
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

    fn parts_of(stream: &[u8], boundary: &str, split: usize) -> Result<Vec<Vec<u8>>, String> {
        let mut p = PartParser::new(boundary);
        let mut out = Vec::new();
        for chunk in stream.chunks(split) {
            p.pending.extend_from_slice(chunk);
            while let Some(part) = p.next_part()? {
                out.push(part);
            }
        }
        Ok(out)
    }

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

    #[test]
    fn the_boundary_comes_from_the_content_type() {
        let head = "HTTP/1.0 200 OK\r\nContent-Type: multipart/x-mixed-replace;boundary=\"--myb\"";
        assert_eq!(stream_boundary(head).unwrap(), "myb");
        let err = stream_boundary("HTTP/1.1 404 Not Found\r\nContent-Type: text/html").unwrap_err();
        assert!(err.contains("404"), "{err}");
        let err = stream_boundary("HTTP/1.1 200 OK\r\nContent-Type: image/jpeg").unwrap_err();
        assert!(err.contains("image/jpeg"), "{err}");
    }

    #[test]
    fn parts_with_a_length_are_cut_at_it_whatever_the_read_sizes() {
        let stream = b"--b\r\nContent-Type: image/jpeg\r\nContent-Length: 5\r\n\r\nAB--b\r\n\
                       --b\r\ncontent-length: 3\r\n\r\nxyz\r\n--b";
        for split in [1, 2, 7, 1000] {
            let parts = parts_of(stream, "b", split).unwrap();
            assert_eq!(
                parts,
                vec![b"AB--b".to_vec(), b"xyz".to_vec()],
                "split {split}"
            );
        }
    }

    #[test]
    fn parts_without_a_length_run_to_the_next_delimiter() {
        let stream =
            b"preamble\r\n--b\r\nContent-Type: image/jpeg\r\n\r\n12\r\n3\r\n--b\r\n\r\n45\r\n--b";
        for split in [1, 3, 1000] {
            let parts = parts_of(stream, "b", split).unwrap();
            assert_eq!(
                parts,
                vec![b"12\r\n3".to_vec(), b"45".to_vec()],
                "split {split}"
            );
        }
    }

    #[test]
    fn the_closing_delimiter_ends_the_stream() {
        let err = parts_of(b"--b\r\nContent-Length: 1\r\n\r\nA\r\n--b--\r\n", "b", 4).unwrap_err();
        assert!(err.contains("ended"), "{err}");
    }

    #[test]
    fn a_stream_without_its_boundary_is_malformed() {
        let junk = vec![b'x'; MAX_PENDING_BYTES + 1];
        let err = parts_of(&junk, "frame", MAX_PENDING_BYTES + 1).unwrap_err();
        assert!(err.contains("frame"), "{err}");
    }

    #[test]
    fn a_bad_part_length_is_named() {
        let err = parts_of(b"--b\r\nContent-Length: lots\r\n\r\nA", "b", 100).unwrap_err();
        assert!(err.contains("lots"), "{err}");
    }
}
