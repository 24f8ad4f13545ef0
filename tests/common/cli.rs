//! For the tests that run the `cpfd` binary and its output folders.

use std::path::PathBuf;
use std::process::Command;
use std::sync::{Mutex, MutexGuard};

/// One test of a test binary at a time: those that run the solver in child
/// processes (some timing their kills) would only slow each other on a
/// small machine, and HDF5 opens files without `O_CLOEXEC`, so a file one
/// test has open would leak, with its lock, into another test's children.
pub fn serial() -> MutexGuard<'static, ()> {
    static LOCK: Mutex<()> = Mutex::new(());
    LOCK.lock().unwrap_or_else(|e| e.into_inner())
}

pub fn root() -> PathBuf {
    PathBuf::from(env!("CARGO_MANIFEST_DIR"))
}

/// The `cpfd` binary, with HDF5 file locking off.
pub fn cpfd() -> Command {
    let mut c = Command::new(env!("CARGO_BIN_EXE_cpfd"));
    c.env("HDF5_USE_FILE_LOCKING", "FALSE");
    c
}

/// `cases/ci_settling_short.toml` with its `[output]` line
/// `interval = "0.25 s"` replaced by `output` (one or more lines).
pub fn settling_case(output: &str) -> String {
    let text = std::fs::read_to_string(root().join("cases/ci_settling_short.toml")).unwrap();
    let t = text.replace("interval = \"0.25 s\"", output);
    assert_ne!(t, text, "ci_settling_short.toml changed: adapt the test");
    t
}

/// The substrings a bad case's error must contain: its leading
/// `# expect: …` lines (`None` if the first line is not one).
pub fn expected_messages(text: &str) -> Option<Vec<String>> {
    let v: Vec<String> = text
        .lines()
        .map_while(|l| l.strip_prefix("# expect:"))
        .map(|l| l.trim().to_string())
        .collect();
    (!v.is_empty()).then_some(v)
}
