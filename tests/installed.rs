//! A `wmra` copied away from its checkout (as `cargo install` leaves it) runs from an empty
//! folder: its defaults are the shipped files embedded in the binary, `$WMRA_DATA` and then the
//! working directory take precedence over them, and `--help` names no build folder.

use std::path::{Path, PathBuf};
use std::process::{Command, Output};

/// The checkout this test is built from; the copied binary must not need it.
const CHECKOUT: &str = env!("CARGO_MANIFEST_DIR");

/// A fresh folder for one test: `bin/wmra`, a copy of the built binary, and `work/`, empty.
struct Installed {
    root: PathBuf,
}

impl Installed {
    fn new(name: &str) -> Installed {
        let root =
            std::env::temp_dir().join(format!("wmra-installed-{name}-{}", std::process::id()));
        let _ = std::fs::remove_dir_all(&root);
        std::fs::create_dir_all(root.join("bin")).unwrap();
        std::fs::create_dir_all(root.join("work")).unwrap();
        std::fs::copy(env!("CARGO_BIN_EXE_wmra"), root.join("bin/wmra")).unwrap();
        Installed { root }
    }

    fn work(&self) -> PathBuf {
        self.root.join("work")
    }

    /// Runs the copied binary in `work/` with `$WMRA_DATA` set to `data`, or unset.
    fn run(&self, args: &[&str], data: Option<&Path>) -> Output {
        let mut cmd = Command::new(self.root.join("bin/wmra"));
        cmd.args(args)
            .current_dir(self.work())
            .env_remove("WMRA_DATA");
        if let Some(d) = data {
            cmd.env("WMRA_DATA", d);
        }
        cmd.output().unwrap()
    }
}

impl Drop for Installed {
    fn drop(&mut self) {
        let _ = std::fs::remove_dir_all(&self.root);
    }
}

fn text(out: &Output) -> (String, String) {
    (
        String::from_utf8_lossy(&out.stdout).into_owned(),
        String::from_utf8_lossy(&out.stderr).into_owned(),
    )
}

/// Copies the checkout's `urdf/wmra.urdf` and `urdf/sensors.toml` into `dir/urdf/`.
fn copy_model(dir: &Path) {
    std::fs::create_dir_all(dir.join("urdf")).unwrap();
    for f in ["wmra.urdf", "sensors.toml"] {
        std::fs::copy(
            Path::new(CHECKOUT).join("urdf").join(f),
            dir.join("urdf").join(f),
        )
        .unwrap();
    }
}

#[test]
fn the_binary_holds_no_path_into_its_checkout_and_help_names_the_shipped_files() {
    let i = Installed::new("help");
    // A debug build's debug info names the folder it was built in; the release build (the one
    // CI tests and `cargo install` makes) must hold no path into the checkout at all.
    if !cfg!(debug_assertions) {
        let bytes = std::fs::read(i.root.join("bin/wmra")).unwrap();
        let needle = CHECKOUT.as_bytes();
        assert!(
            !bytes.windows(needle.len()).any(|w| w == needle),
            "the binary holds the checkout's path {CHECKOUT}"
        );
    }
    for (args, shows) in [
        (&["trial", "--help"][..], "[default: scenes/kitchen.toml]"),
        (&["trial", "--help"][..], "urdf/wmra.urdf"),
        (&["hw", "check", "--help"][..], "[default: urdf/hw.toml]"),
        (
            &["scenes", "generate", "--help"][..],
            "[default: scenes/distribution.toml]",
        ),
        (&["--help"][..], "$WMRA_DATA"),
    ] {
        let out = i.run(args, None);
        let (stdout, stderr) = text(&out);
        assert!(out.status.success(), "{args:?}: {stderr}");
        assert!(stdout.contains(shows), "{args:?} lacks {shows}:\n{stdout}");
        assert!(
            !stdout.contains(CHECKOUT),
            "{args:?} names {CHECKOUT}:\n{stdout}"
        );
    }
}

#[test]
fn the_model_is_read_from_the_working_directory_then_wmra_data_then_the_embedded_copy() {
    let i = Installed::new("order");
    let check = |data: Option<&Path>| {
        let out = i.run(&["check"], data);
        let (stdout, stderr) = text(&out);
        (out.status.code(), stdout, stderr)
    };

    // Nothing on disk: the embedded copies.
    let (code, out, err) = check(None);
    assert_eq!(code, Some(0), "{err}");
    assert!(
        out.contains("urdf read from: urdf/wmra.urdf (embedded in the binary)")
            && out.contains("sensors read from: urdf/sensors.toml (embedded in the binary)"),
        "{out}"
    );

    // $WMRA_DATA holds the model: it is read from there, and a broken file there is named.
    let data = i.root.join("data");
    copy_model(&data);
    let (code, out, err) = check(Some(&data));
    assert_eq!(code, Some(0), "{err}");
    let from_data = format!("urdf read from: {}", data.join("urdf/wmra.urdf").display());
    assert!(out.contains(&from_data), "{from_data} missing from:\n{out}");
    std::fs::write(data.join("urdf/sensors.toml"), "[[ir]]\nlink = 7\n").unwrap();
    let (code, _, err) = check(Some(&data));
    assert_eq!(code, Some(1));
    assert!(
        err.contains(&data.join("urdf/sensors.toml").display().to_string()),
        "the error does not name the $WMRA_DATA file: {err}"
    );

    // The working directory wins over $WMRA_DATA (still broken).
    copy_model(&i.work());
    let (code, out, err) = check(Some(&data));
    assert_eq!(code, Some(0), "{err}");
    assert!(
        out.contains("urdf read from: urdf/wmra.urdf\n")
            && out.contains("sensors read from: urdf/sensors.toml\n"),
        "{out}"
    );

    // A path that is nowhere is an error naming it, as before.
    let out = i.run(&["check", "--urdf", "urdf/none.urdf"], None);
    assert_eq!(out.status.code(), Some(1));
    assert!(text(&out).1.contains("urdf/none.urdf"), "{}", text(&out).1);
}

#[test]
fn a_copied_binary_runs_the_default_trial_and_generates_scenes_from_an_empty_folder() {
    let i = Installed::new("trial");
    let out = i.run(&["trial", "--no-record"], None);
    let (stdout, stderr) = text(&out);
    assert!(out.status.success(), "{stdout}\n{stderr}");
    assert!(stdout.contains("kitchen: seed 1 SUCCESS"), "{stdout}");
    let report = std::fs::read_to_string(i.work().join("trial-out/report.json")).unwrap();
    assert!(report.contains("\"kitchen\""), "{report}");

    // The generated scenes' label images come out of the binary byte for byte.
    let out = i.run(&["scenes", "generate", "--n", "4", "--out", "gen"], None);
    assert!(out.status.success(), "{}", text(&out).1);
    let labels: Vec<PathBuf> = std::fs::read_dir(i.work().join("gen/labels"))
        .unwrap()
        .map(|e| e.unwrap().path())
        .collect();
    assert!(!labels.is_empty(), "no label copied");
    for l in labels {
        let shipped = Path::new(CHECKOUT)
            .join("scenes/labels")
            .join(l.file_name().unwrap());
        assert_eq!(
            std::fs::read(&l).unwrap(),
            std::fs::read(&shipped).unwrap(),
            "{}",
            l.display()
        );
    }
}
