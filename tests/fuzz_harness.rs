//! The fuzz targets on stable Rust, for CI: the same bodies as `cargo fuzz` runs
//! (fuzz/harness.rs) over every file of the committed corpora (fuzz/corpus/, the seeds and
//! what the fuzzers kept), then proptest over mutations of those files and over arbitrary
//! bytes, about 5 s per target. Each body asserts what must hold of its input; here any panic
//! fails the test, naming the input.

#[allow(dead_code)] // `cargo fuzz` builds one body per target; all are used here
#[path = "../fuzz/harness.rs"]
mod harness;

use std::path::Path;
use std::time::{Duration, Instant};

use proptest::prelude::*;
use proptest::test_runner::{Config, TestCaseError, TestRunner};

/// Seconds of proptest per target.
const BUDGET: Duration = Duration::from_secs(5);

/// The committed corpus of `target`.
fn corpus(target: &str) -> Vec<(String, Vec<u8>)> {
    let dir = Path::new(env!("CARGO_MANIFEST_DIR"))
        .join("fuzz/corpus")
        .join(target);
    let mut files: Vec<_> = std::fs::read_dir(&dir)
        .unwrap_or_else(|e| panic!("{}: {e}", dir.display()))
        .map(|e| e.unwrap().path())
        .collect();
    files.sort();
    files
        .into_iter()
        .map(|p| (p.display().to_string(), std::fs::read(&p).unwrap()))
        .collect()
}

/// A mutation of `seed`: bytes overwritten, inserted or removed at random places.
fn mutated(seeds: Vec<Vec<u8>>) -> impl Strategy<Value = Vec<u8>> {
    let n = seeds.len();
    (
        0..n,
        proptest::collection::vec((any::<u16>(), any::<u8>(), 0..3u8), 1..16),
    )
        .prop_map(move |(i, edits)| {
            let mut bytes = seeds[i].clone();
            for (at, byte, kind) in edits {
                let at = usize::from(at) % (bytes.len() + 1);
                match kind {
                    0 if at < bytes.len() => bytes[at] = byte,
                    1 => bytes.insert(at, byte),
                    _ if at < bytes.len() => {
                        bytes.remove(at);
                    }
                    _ => bytes.push(byte),
                }
            }
            bytes
        })
}

/// Replays the corpus of `target` through `body`, then runs proptest for [`BUDGET`]; returns
/// the cases run.
fn exercise(target: &str, body: fn(&[u8])) -> usize {
    let files = corpus(target);
    assert!(!files.is_empty(), "no corpus for {target}");
    for (name, bytes) in &files {
        if std::panic::catch_unwind(|| body(bytes)).is_err() {
            panic!("{target}: corpus file {name} fails");
        }
    }
    let seeds: Vec<Vec<u8>> = files.into_iter().map(|(_, b)| b).collect();
    let inputs = prop_oneof![
        3 => mutated(seeds),
        1 => proptest::collection::vec(any::<u8>(), 0..512),
    ];
    let start = Instant::now();
    let mut runner = TestRunner::new(Config {
        cases: 1_000_000,
        failure_persistence: None,
        ..Config::default()
    });
    let cases = std::cell::Cell::new(0_usize);
    let result = runner.run(&inputs, |bytes| {
        if start.elapsed() > BUDGET {
            return Err(TestCaseError::reject("time budget spent"));
        }
        cases.set(cases.get() + 1);
        body(&bytes);
        Ok(())
    });
    match result {
        Ok(()) => {}
        // The budget ends the run by rejecting every later case.
        Err(proptest::test_runner::TestError::Abort(_)) => {}
        Err(e) => panic!("{target}: {e}"),
    }
    println!(
        "{target}: {} cases in {:.1} s",
        cases.get(),
        start.elapsed().as_secs_f64()
    );
    cases.get()
}

#[test]
fn scenario_toml() {
    assert!(exercise("scenario", harness::scenario) > 0);
}

#[test]
fn urdf_and_sensors_toml() {
    assert!(exercise("urdf_sensors", harness::urdf_sensors) > 0);
}

#[test]
fn hw_toml() {
    assert!(exercise("hw_toml", harness::hw_toml) > 0);
}

#[test]
fn modbus_replies() {
    assert!(exercise("modbus", harness::modbus) > 0);
}

#[test]
fn galil_replies() {
    assert!(exercise("galil", harness::galil) > 0);
}

#[test]
fn mjpeg_multipart() {
    assert!(exercise("mjpeg", harness::mjpeg) > 0);
}
