//! Every relative markdown link in README.md and docs/*.md resolves: the target file exists and a
//! `#anchor` into a markdown file names one of its headings (GitHub's heading slugs). Links with a
//! scheme (https:, mailto:, ...) are not checked; links in fenced code blocks and inline code spans
//! are ignored. `scripts/check-doc-links.sh` runs the same check from the shell.

use std::collections::HashMap;
use std::fs;
use std::path::{Path, PathBuf};

/// README.md and docs/*.md under `root`, docs sorted by name.
fn markdown_files(root: &Path) -> Vec<PathBuf> {
    let mut files = vec![root.join("README.md")];
    if let Ok(entries) = fs::read_dir(root.join("docs")) {
        let mut docs: Vec<PathBuf> = entries
            .filter_map(|e| e.ok().map(|e| e.path()))
            .filter(|p| p.extension().is_some_and(|x| x == "md"))
            .collect();
        docs.sort();
        files.extend(docs);
    }
    files
}

/// The lines outside fenced code blocks, with their 1-based numbers.
fn prose_lines(text: &str) -> Vec<(usize, &str)> {
    let mut in_fence = false;
    let mut out = Vec::new();
    for (i, line) in text.lines().enumerate() {
        let indent = line.len() - line.trim_start_matches(' ').len();
        let rest = line.trim_start_matches(' ');
        if indent <= 3 && (rest.starts_with("```") || rest.starts_with("~~~")) {
            in_fence = !in_fence;
            continue;
        }
        if !in_fence {
            out.push((i + 1, line));
        }
    }
    out
}

/// `line` without its inline code spans (text between a pair of backticks).
fn without_code_spans(line: &str) -> String {
    let mut out = String::new();
    let mut rest = line;
    while let Some(open) = rest.find('`') {
        match rest[open + 1..].find('`') {
            Some(close) => {
                out.push_str(&rest[..open]);
                rest = &rest[open + 1 + close + 1..];
            }
            None => break,
        }
    }
    out.push_str(rest);
    out
}

/// GitHub's slug of a heading's text: lower case, letters, digits, `-` and `_` kept, spaces to
/// `-`, everything else dropped.
fn slug(heading: &str) -> String {
    heading
        .trim()
        .to_lowercase()
        .chars()
        .filter_map(|c| match c {
            ' ' => Some('-'),
            '-' | '_' => Some(c),
            c if c.is_alphanumeric() => Some(c),
            _ => None,
        })
        .collect()
}

/// The anchors of a markdown text's ATX headings (a repeated slug gets `-1`, `-2`, ...).
fn anchors(text: &str) -> Vec<String> {
    let mut seen: HashMap<String, usize> = HashMap::new();
    let mut out = Vec::new();
    for (_, line) in prose_lines(text) {
        let hashes = line.len() - line.trim_start_matches('#').len();
        if !(1..=6).contains(&hashes) || !line[hashes..].starts_with(' ') {
            continue;
        }
        let title = line[hashes..].trim().trim_end_matches('#').trim_end();
        let s = slug(title);
        let n = seen.entry(s.clone()).or_insert(0);
        out.push(if *n == 0 {
            s.clone()
        } else {
            format!("{s}-{n}")
        });
        *n += 1;
    }
    out
}

/// The link targets of one line (inline links and images, and reference definitions).
fn line_targets(line: &str) -> Vec<String> {
    let line = without_code_spans(line);
    let trimmed = line.trim_start_matches(' ');
    if line.len() - trimmed.len() <= 3 && trimmed.starts_with('[') {
        if let Some(end) = trimmed.find("]:") {
            if let Some(t) = trimmed[end + 2..].split_whitespace().next() {
                return vec![t.trim_start_matches('<').trim_end_matches('>').to_string()];
            }
        }
    }
    let mut out = Vec::new();
    let mut rest = line.as_str();
    while let Some(start) = rest.find("](") {
        let after = &rest[start + 2..];
        let Some(close) = after.find(')') else { break };
        let inside = after[..close].trim_start();
        let target = match inside.strip_prefix('<') {
            Some(t) => t.split('>').next().unwrap_or(""),
            None => inside.split_whitespace().next().unwrap_or(""),
        };
        out.push(target.to_string());
        rest = &after[close + 1..];
    }
    out
}

/// `%XX` escapes decoded.
fn percent_decode(s: &str) -> String {
    let bytes = s.as_bytes();
    let mut out = Vec::with_capacity(bytes.len());
    let mut i = 0;
    while i < bytes.len() {
        let hex = match bytes.get(i..i + 3) {
            Some([b'%', hi, lo]) if hi.is_ascii_hexdigit() && lo.is_ascii_hexdigit() => {
                u8::from_str_radix(&s[i + 1..i + 3], 16).ok()
            }
            _ => None,
        };
        match hex {
            Some(b) => {
                out.push(b);
                i += 3;
            }
            None => {
                out.push(bytes[i]);
                i += 1;
            }
        }
    }
    String::from_utf8_lossy(&out).into_owned()
}

/// Each broken relative link of `files` (paths under `root`) as `FILE:LINE: TARGET (why)`.
fn broken_links(root: &Path, files: &[PathBuf]) -> Vec<String> {
    let mut broken = Vec::new();
    for file in files {
        let name = file
            .strip_prefix(root)
            .unwrap_or(file)
            .display()
            .to_string();
        let text = match fs::read_to_string(file) {
            Ok(t) => t,
            Err(e) => {
                broken.push(format!("{name}: unreadable: {e}"));
                continue;
            }
        };
        let dir = file.parent().unwrap_or(root);
        for (n, line) in prose_lines(&text) {
            for target in line_targets(line) {
                if target.is_empty()
                    || target.contains("://")
                    || ["mailto:", "tel:", "data:"]
                        .iter()
                        .any(|s| target.starts_with(s))
                {
                    continue;
                }
                let (path, anchor) = match target.split_once('#') {
                    Some((p, a)) => (percent_decode(p), Some(percent_decode(a))),
                    None => (percent_decode(&target), None),
                };
                let resolved = if path.is_empty() {
                    file.clone()
                } else if let Some(from_root) = path.strip_prefix('/') {
                    root.join(from_root)
                } else {
                    dir.join(&path)
                };
                if !resolved.exists() {
                    broken.push(format!(
                        "{name}:{n}: {target} (no such file: {})",
                        resolved.display()
                    ));
                    continue;
                }
                let Some(anchor) = anchor else { continue };
                if resolved.extension().is_none_or(|x| x != "md") || !resolved.is_file() {
                    continue;
                }
                let heads = anchors(&fs::read_to_string(&resolved).unwrap_or_default());
                if !heads.contains(&anchor.to_lowercase()) {
                    broken.push(format!(
                        "{name}:{n}: {target} (no heading #{anchor} in {})",
                        resolved.display()
                    ));
                }
            }
        }
    }
    broken
}

#[test]
fn every_relative_link_in_the_docs_resolves() {
    let root = Path::new(env!("CARGO_MANIFEST_DIR"));
    let files = markdown_files(root);
    assert!(
        files.len() > 1,
        "no docs/*.md found under {}",
        root.display()
    );
    let broken = broken_links(root, &files);
    assert!(
        broken.is_empty(),
        "{} broken link(s):\n{}",
        broken.len(),
        broken.join("\n")
    );
}

#[test]
fn the_check_finds_broken_files_and_anchors_and_ignores_code() {
    let root = std::env::temp_dir().join(format!("wmra-docs-links-{}", std::process::id()));
    let docs = root.join("docs");
    fs::create_dir_all(&docs).unwrap();
    fs::write(
        root.join("README.md"),
        "# Top\n\n## Quick start (`x`)\n\nSee [a](docs/a.md#the-part), [b](docs/a.md#nope), \
         [c](missing.md), [d](#quick-start-x), [e](#top-1), [web](https://example.com/x.md), \
         `[code](gone.md)`.\n\n```\n[fence](gone.md)\n```\n\n[ref]: docs/gone.png\n",
    )
    .unwrap();
    fs::write(
        docs.join("a.md"),
        "# A\n\n## The part\n\n[up](../README.md#top)\n",
    )
    .unwrap();
    let broken = broken_links(&root, &markdown_files(&root));
    fs::remove_dir_all(&root).unwrap();
    let targets: Vec<&str> = broken
        .iter()
        .map(|b| {
            b.split(": ")
                .nth(1)
                .unwrap_or("")
                .split(' ')
                .next()
                .unwrap_or("")
        })
        .collect();
    assert_eq!(
        targets,
        ["docs/a.md#nope", "missing.md", "#top-1", "docs/gone.png"],
        "{broken:#?}"
    );
}
