//! The data files wmra ships (everything under `urdf/` and `scenes/`: the robot description,
//! `hw.toml`, the scenes, the distribution of generated scenes and its label images), embedded
//! in the binary, so that a copied or `cargo install`ed `wmra` runs without its source tree.
//!
//! Every data file is read through [`read`], which looks for a path in this order:
//!
//! 1. the path as given: relative to the working directory, or absolute;
//! 2. for a relative path, the same path under the folder named by `$WMRA_DATA`
//!    ([`DATA_DIR_ENV`]);
//! 3. for a relative path that names a shipped file (`urdf/wmra.urdf`, `scenes/kitchen.toml`,
//!    `scenes/labels/photo_box.jpg`, ...), the embedded copy.
//!
//! A path is matched against the shipped files after dropping its `.` components and folding
//! each `name/..`, so `urdf/../scenes/kitchen.toml` (hw.toml's emulator scene, joined to the
//! folder hw.toml is in) is the shipped `scenes/kitchen.toml`.

use std::borrow::Cow;
use std::path::{Component, Path, PathBuf};

include!(concat!(env!("OUT_DIR"), "/embedded_data.rs"));

/// The environment variable naming a folder to look for relative data paths in before the
/// embedded copies (a folder laid out like the package: `urdf/`, `scenes/`).
pub const DATA_DIR_ENV: &str = "WMRA_DATA";

/// Where a data path was found.
#[derive(Debug, Clone, PartialEq, Eq)]
pub enum Origin {
    /// A file on disk, at this path (as given, or under `$WMRA_DATA`).
    Disk(PathBuf),
    /// The copy of this shipped file embedded in the binary (its path in the package).
    Embedded(&'static str),
}

impl std::fmt::Display for Origin {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        match self {
            Origin::Disk(p) => write!(f, "{}", p.display()),
            Origin::Embedded(name) => write!(f, "{name} (embedded in the binary)"),
        }
    }
}

impl Origin {
    /// The path to name a file asked for as `given` by in messages: where it was read when that
    /// was on disk (`given` itself, or the file under `$WMRA_DATA`), else `given`.
    pub fn path_for_messages(&self, given: &Path) -> PathBuf {
        match self {
            Origin::Disk(p) => p.clone(),
            Origin::Embedded(_) => given.to_path_buf(),
        }
    }
}

/// The shipped data files' paths in the package (`/`-separated), sorted.
pub fn shipped() -> impl Iterator<Item = &'static str> {
    EMBEDDED.iter().map(|(name, _)| *name)
}

/// The embedded copy of the shipped file `path` names (relative, `.` and `..` folded), if any.
pub fn embedded(path: &Path) -> Option<(&'static str, &'static [u8])> {
    let key = package_key(path)?;
    EMBEDDED
        .binary_search_by(|(name, _)| (*name).cmp(key.as_str()))
        .ok()
        .map(|i| EMBEDDED[i])
}

/// The `/`-separated form of a relative path with `.` dropped and `name/..` folded; `None` for
/// an absolute path, a non-UTF-8 one, or one that climbs above its start.
fn package_key(path: &Path) -> Option<String> {
    let mut parts: Vec<&str> = Vec::new();
    for c in path.components() {
        match c {
            Component::Normal(name) => parts.push(name.to_str()?),
            Component::CurDir => {}
            Component::ParentDir => {
                parts.pop()?;
            }
            Component::RootDir | Component::Prefix(_) => return None,
        }
    }
    Some(parts.join("/"))
}

/// The bytes of the data file `path` and where they came from, looked up in the order of the
/// module's documentation. The error is the one reading `path` as given gave when the file is
/// found nowhere, or any error other than "not found" on the way.
pub fn read(path: &Path) -> std::io::Result<(Cow<'static, [u8]>, Origin)> {
    let not_found = match std::fs::read(path) {
        Ok(bytes) => return Ok((Cow::Owned(bytes), Origin::Disk(path.to_path_buf()))),
        Err(e) if e.kind() == std::io::ErrorKind::NotFound && path.is_relative() => e,
        Err(e) => return Err(e),
    };
    if let Some(dir) = std::env::var_os(DATA_DIR_ENV).filter(|d| !d.is_empty()) {
        let under = Path::new(&dir).join(path);
        match std::fs::read(&under) {
            Ok(bytes) => return Ok((Cow::Owned(bytes), Origin::Disk(under))),
            Err(e) if e.kind() == std::io::ErrorKind::NotFound => {}
            Err(e) => return Err(e),
        }
    }
    embedded(path)
        .map(|(name, bytes)| (Cow::Borrowed(bytes), Origin::Embedded(name)))
        .ok_or(not_found)
}

/// The data file `path` as UTF-8 text and where it came from (see [`read`]).
pub fn read_to_string(path: &Path) -> std::io::Result<(String, Origin)> {
    let (bytes, origin) = read(path)?;
    let text = String::from_utf8(bytes.into_owned())
        .map_err(|e| std::io::Error::new(std::io::ErrorKind::InvalidData, e))?;
    Ok((text, origin))
}

/// Where the data file `path` would be read from (see [`read`]), without reading it; `None`
/// when it is found nowhere.
pub fn locate(path: &Path) -> Option<Origin> {
    if path.exists() {
        return Some(Origin::Disk(path.to_path_buf()));
    }
    if !path.is_relative() {
        return None;
    }
    if let Some(dir) = std::env::var_os(DATA_DIR_ENV).filter(|d| !d.is_empty()) {
        let under = Path::new(&dir).join(path);
        if under.exists() {
            return Some(Origin::Disk(under));
        }
    }
    embedded(path).map(|(name, _)| Origin::Embedded(name))
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn the_shipped_files_are_embedded_byte_for_byte() {
        let root = Path::new(env!("CARGO_MANIFEST_DIR"));
        let names: Vec<&str> = shipped().collect();
        for must in [
            "urdf/wmra.urdf",
            "urdf/sensors.toml",
            "urdf/hw.toml",
            "scenes/kitchen.toml",
            "scenes/distribution.toml",
            "scenes/labels/photo_box.jpg",
        ] {
            assert!(names.contains(&must), "{must} is not embedded");
        }
        for name in names {
            let on_disk = std::fs::read(root.join(name)).unwrap();
            assert_eq!(embedded(Path::new(name)).unwrap().1, on_disk, "{name}");
        }
    }

    #[test]
    fn relative_paths_fold_to_the_shipped_name_and_others_do_not_match() {
        for p in [
            "urdf/../scenes/kitchen.toml",
            "./scenes/kitchen.toml",
            "scenes/./kitchen.toml",
        ] {
            assert_eq!(
                embedded(Path::new(p)).map(|e| e.0),
                Some("scenes/kitchen.toml"),
                "{p}"
            );
        }
        for p in [
            "/scenes/kitchen.toml",
            "../scenes/kitchen.toml",
            "kitchen.toml",
            "scenes/kitchen.tom",
            "scenes",
        ] {
            assert_eq!(embedded(Path::new(p)).map(|e| e.0), None, "{p}");
        }
    }

    #[test]
    fn a_path_found_nowhere_keeps_its_own_not_found_error() {
        let e = read(Path::new("scenes/no-such-scene.toml")).unwrap_err();
        assert_eq!(e.kind(), std::io::ErrorKind::NotFound);
        assert_eq!(locate(Path::new("scenes/no-such-scene.toml")), None);
    }
}
