//! Build script: records the git revision the binary is built from as `WMRA_GIT_REVISION`
//! (shard manifests carry it) and as `WMRA_GIT_DESCRIBE` (`git describe --always --dirty`,
//! recordings carry it). `WMRA_GIT_REVISION` in the build's environment wins for both (a
//! container build without `.git`); outside a checkout they are `unknown`. It also writes
//! `$OUT_DIR/embedded_data.rs`, the table of the shipped data files (`urdf/`, `scenes/`) that
//! `model::data` embeds in the binary.

use std::path::{Path, PathBuf};
use std::process::Command;

/// The folders whose files are embedded, relative to the package root.
const DATA_DIRS: [&str; 2] = ["urdf", "scenes"];

/// The files under `dir`, recursively, in `out`.
fn walk(dir: &Path, out: &mut Vec<PathBuf>) {
    let entries = std::fs::read_dir(dir).unwrap_or_else(|e| panic!("{}: {e}", dir.display()));
    for entry in entries {
        let path = entry
            .unwrap_or_else(|e| panic!("{}: {e}", dir.display()))
            .path();
        if path.is_dir() {
            walk(&path, out);
        } else {
            out.push(path);
        }
    }
}

/// Writes `embedded_data.rs` into `OUT_DIR`: `EMBEDDED`, each data file's package-relative
/// path (`/`-separated) and its bytes by `include_bytes!`, sorted by that path.
fn embed_data() {
    let root = PathBuf::from(std::env::var("CARGO_MANIFEST_DIR").expect("CARGO_MANIFEST_DIR"));
    let mut files = Vec::new();
    for dir in DATA_DIRS {
        println!("cargo:rerun-if-changed={dir}");
        walk(&root.join(dir), &mut files);
    }
    // Sorted by the `/`-joined path, which `model::data` binary-searches.
    let mut entries: Vec<(String, String)> = files
        .iter()
        .map(|file| {
            let rel = file.strip_prefix(&root).expect("under the package root");
            let rel: Vec<String> = rel
                .components()
                .map(|c| c.as_os_str().to_string_lossy().into_owned())
                .collect();
            let abs = file.to_str().expect("data file paths are UTF-8");
            (rel.join("/"), abs.to_string())
        })
        .collect();
    entries.sort();
    let mut table = String::from(
        "/// Each shipped data file: its path in the package (`/`-separated) and its bytes, sorted\n\
         /// by path.\n\
         static EMBEDDED: &[(&str, &[u8])] = &[\n",
    );
    for (rel, abs) in &entries {
        table.push_str(&format!("    ({rel:?}, include_bytes!({abs:?})),\n"));
    }
    table.push_str("];\n");
    let out = PathBuf::from(std::env::var("OUT_DIR").expect("OUT_DIR")).join("embedded_data.rs");
    std::fs::write(&out, table).unwrap_or_else(|e| panic!("{}: {e}", out.display()));
}

/// `git <args>` in the package folder, its trimmed stdout when it succeeds.
fn git(args: &[&str]) -> Option<String> {
    let out = Command::new("git").args(args).output().ok()?;
    out.status
        .success()
        .then(|| String::from_utf8_lossy(&out.stdout).trim().to_string())
        .filter(|s| !s.is_empty())
}

fn main() {
    println!("cargo:rerun-if-env-changed=WMRA_GIT_REVISION");
    println!("cargo:rerun-if-changed=build.rs");
    embed_data();
    // The binary's other inputs: a change there may change `--dirty`.
    for input in ["src", "shaders", "Cargo.toml", "Cargo.lock"] {
        println!("cargo:rerun-if-changed={input}");
    }
    let (revision, describe) = match std::env::var("WMRA_GIT_REVISION") {
        Ok(r) if !r.is_empty() => (r.clone(), r),
        _ => {
            // Rebuild when HEAD moves: HEAD itself, the branch it points at, packed refs.
            let mut watched = vec!["HEAD".to_string(), "packed-refs".to_string()];
            if let Some(branch) = git(&["symbolic-ref", "-q", "HEAD"]) {
                watched.push(branch);
            }
            for w in &watched {
                if let Some(p) = git(&["rev-parse", "--git-path", w]) {
                    if std::path::Path::new(&p).exists() {
                        println!("cargo:rerun-if-changed={p}");
                    }
                }
            }
            let unknown = || "unknown".to_string();
            (
                git(&["rev-parse", "HEAD"]).unwrap_or_else(unknown),
                git(&["describe", "--always", "--dirty", "--abbrev=12"]).unwrap_or_else(unknown),
            )
        }
    };
    println!("cargo:rustc-env=WMRA_GIT_REVISION={revision}");
    println!("cargo:rustc-env=WMRA_GIT_DESCRIBE={describe}");
}
