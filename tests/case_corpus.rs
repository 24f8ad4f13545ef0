//! Every file in tests/bad_cases/ starts with one or more `# expect:
//! <substring>` lines; reading it, or else setting up the solver from it
//! (problems found only then, such as a fill region inside the solids),
//! must fail with an error whose Display contains every substring and
//! names the file, the line and the key. Every file in cases/ must parse.

mod common;

use std::fs;
use std::path::{Path, PathBuf};

use common::cli::expected_messages;

fn toml_files(dir: &Path) -> Vec<PathBuf> {
    let mut v: Vec<PathBuf> = fs::read_dir(dir)
        .unwrap_or_else(|e| panic!("{}: {e}", dir.display()))
        .map(|e| e.unwrap().path())
        .filter(|p| p.extension().is_some_and(|x| x == "toml"))
        .collect();
    v.sort();
    v
}

#[test]
fn bad_cases_fail_with_the_expected_message() {
    let dir = Path::new(env!("CARGO_MANIFEST_DIR")).join("tests/bad_cases");
    let files = toml_files(&dir);
    assert!(files.len() >= 15, "only {} bad cases", files.len());
    let mut failures = Vec::new();
    for f in &files {
        let text = fs::read_to_string(f).unwrap();
        let expect = expected_messages(&text)
            .unwrap_or_else(|| panic!("{}: first line must be `# expect: ...`", f.display()));
        let e = match cpfd::case::load_case(f) {
            Err(e) => e,
            Ok((scene, text)) => match cpfd::solver::Simulation::new(&scene) {
                Ok(_) => {
                    failures.push(format!(
                        "{}: parsed and set up, but expected an error containing {expect:?}",
                        f.display()
                    ));
                    continue;
                }
                Err(e) => {
                    let (key, message) = e.key().unwrap_or_else(|| {
                        panic!("{}: setup error names no key: {e}", f.display())
                    });
                    cpfd::case::locate(&text, &f.display().to_string(), key, message)
                }
            },
        };
        let msg = e.to_string();
        for x in &expect {
            if !msg.contains(x.as_str()) {
                failures.push(format!("{}: expected {x:?} in:\n{msg}", f.display()));
            }
        }
        // Every error names the file and, except I/O errors, a line.
        assert!(msg.starts_with(&f.display().to_string()), "{msg}");
        assert!(e.line.is_some(), "{}: no line in {msg}", f.display());
    }
    assert!(failures.is_empty(), "\n{}", failures.join("\n\n"));
}

#[test]
fn every_case_in_cases_parses() {
    let dir = Path::new(env!("CARGO_MANIFEST_DIR")).join("cases");
    let files = toml_files(&dir);
    assert!(!files.is_empty());
    for f in files {
        let (scene, text) = cpfd::case::load_case(&f).unwrap_or_else(|e| panic!("{e}"));
        assert!(!text.is_empty());
        assert!(!scene.name.is_empty());
    }
}

#[test]
fn missing_file_is_a_case_error() {
    let e = cpfd::case::load_case(Path::new("/nonexistent/dir/case.toml")).unwrap_err();
    assert_eq!(e.kind, cpfd::case::CaseErrorKind::Io);
    let m = e.to_string();
    assert!(
        m.contains("/nonexistent/dir/case.toml") && m.contains("cannot read"),
        "{m}"
    );
}

/// The example blocks of docs/case-format.md: every ```toml block parses
/// (blocks marked ```toml fragment are skipped).
#[test]
fn docs_examples_parse() {
    let path = Path::new(env!("CARGO_MANIFEST_DIR")).join("docs/case-format.md");
    let doc = fs::read_to_string(&path).unwrap();
    let mut blocks = Vec::new();
    let mut cur: Option<(usize, String)> = None;
    for (n, line) in doc.lines().enumerate() {
        let t = line.trim();
        match &mut cur {
            None if t == "```toml" => cur = Some((n + 1, String::new())),
            Some((start, body)) if t == "```" => {
                blocks.push((*start, std::mem::take(body)));
                cur = None;
            }
            Some((_, body)) => {
                body.push_str(line);
                body.push('\n');
            }
            None => {}
        }
    }
    assert!(cur.is_none(), "unterminated ```toml block");
    assert!(
        blocks.len() >= 3,
        "only {} complete toml blocks",
        blocks.len()
    );
    let mut scenes = Vec::new();
    for (line, text) in blocks {
        let src = format!("docs/case-format.md (block at line {line})");
        scenes.push(cpfd::case::parse_case(&text, &src).unwrap_or_else(|e| panic!("{e}")));
    }
    // The complete example is the default case, without its comments.
    let (default, _) = cpfd::case::load_case(
        &Path::new(env!("CARGO_MANIFEST_DIR")).join("cases/settling_mono.toml"),
    )
    .unwrap();
    assert_eq!(
        scenes[0], default,
        "docs' complete example differs from cases/settling_mono.toml"
    );
}
