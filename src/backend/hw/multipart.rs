//! The `multipart/x-mixed-replace` body of an MJPEG stream: the boundary from the HTTP response
//! head, and the parts cut from the bytes received so far (with or without a Content-Length).
//! Pure functions of the bytes, shared by the client ([`super::mjpeg_client`]) and the fuzz
//! targets.

/// Bytes buffered without a complete part before the stream counts as malformed.
pub const MAX_PENDING_BYTES: usize = 16 * 1024 * 1024;

/// Where `needle` first occurs in `haystack`.
pub fn find(haystack: &[u8], needle: &[u8]) -> Option<usize> {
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
pub fn stream_boundary(head: &str) -> Result<String, String> {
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
pub struct PartParser {
    /// `--boundary`: the delimiter that opens each part.
    delimiter: Vec<u8>,
    /// Received bytes not yet returned as a part.
    pending: Vec<u8>,
}

impl PartParser {
    /// A parser for the parts delimited by `--boundary`, nothing received yet.
    pub fn new(boundary: &str) -> PartParser {
        PartParser {
            delimiter: format!("--{boundary}").into_bytes(),
            pending: Vec::new(),
        }
    }

    /// The next complete part's body, `Ok(None)` until one has fully arrived; an error when the
    /// stream closes with its final delimiter or holds no part in `MAX_PENDING_BYTES`.
    pub fn next_part(&mut self) -> Result<Option<Vec<u8>>, String> {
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
                if n > MAX_PENDING_BYTES {
                    return Err(format!(
                        "part Content-Length {n} is over the {MAX_PENDING_BYTES} bytes buffered"
                    ));
                }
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

    /// Appends bytes received from the stream.
    pub fn push(&mut self, bytes: &[u8]) {
        self.pending.extend_from_slice(bytes);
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

#[cfg(test)]
mod tests {
    use super::*;

    fn parts_of(stream: &[u8], boundary: &str, split: usize) -> Result<Vec<Vec<u8>>, String> {
        let mut p = PartParser::new(boundary);
        let mut out = Vec::new();
        for chunk in stream.chunks(split) {
            p.push(chunk);
            while let Some(part) = p.next_part()? {
                out.push(part);
            }
        }
        Ok(out)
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
    fn a_part_length_past_the_buffer_is_refused_not_added_up() {
        let stream = format!("--b\r\nContent-Length: {}\r\n\r\nA", usize::MAX);
        let err = parts_of(stream.as_bytes(), "b", 100).unwrap_err();
        assert!(err.contains("over"), "{err}");
    }

    #[test]
    fn a_bad_part_length_is_named() {
        let err = parts_of(b"--b\r\nContent-Length: lots\r\n\r\nA", "b", 100).unwrap_err();
        assert!(err.contains("lots"), "{err}");
    }
}
