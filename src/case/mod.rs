//! The case-file reader: TOML text → validated [`Scene`](crate::scene::Scene).
//!
//! This is the only module that knows the file format; the format itself is
//! documented in `docs/case-format.md`. Every dimensional key takes a bare
//! number in SI units or a string with a unit (`"150 um"`, see [`units`]).
//!
//! ```
//! let text = r#"
//! version = 1
//! gravity = [0, 0, -9.81]
//! [domain]
//! size = ["1 cm", "1 cm", "1 cm"]
//! cells = [2, 2, 2]
//! [time]
//! end = "1 s"
//! max_dt = "1 ms"
//! "#;
//! let scene = cpfd::case::parse_case(text, "mini.toml").unwrap();
//! assert_eq!(scene.grid.size, [0.01; 3]);
//! assert_eq!(scene.name, "mini");
//! ```

// CaseError is large (it carries location, key, value and snippet) but only
// on the cold error path; boxing it would not pay.
#![allow(clippy::result_large_err)]

mod error;
mod raw;
pub mod units;
mod validate;

use std::path::Path;

pub use error::{CaseError, CaseErrorKind};

use crate::scene::Scene;
use error::{Seg, Source};

/// Schema versions this reader understands.
pub const SUPPORTED_VERSIONS: &[i64] = &[1];

fn supported() -> String {
    SUPPORTED_VERSIONS
        .iter()
        .map(|v| v.to_string())
        .collect::<Vec<_>>()
        .join(", ")
}

/// Parse and validate case text. `source` names the text in error messages
/// (normally the file path) and gives the default case name (its file stem).
pub fn parse_case(text: &str, source: &str) -> Result<Scene, CaseError> {
    // 1. Syntax, with a document that keeps spans for locating keys later.
    let doc = match toml_edit::ImDocument::parse(text) {
        Ok(d) => d,
        Err(e) => {
            let src = Source {
                file: source,
                text,
                doc: None,
            };
            return Err(src.at_span(
                CaseErrorKind::Syntax,
                e.span(),
                format!(
                    "TOML syntax error: {}",
                    e.message().trim().replace('\n', "; ")
                ),
            ));
        }
    };
    let src = Source {
        file: source,
        text,
        doc: Some(doc),
    };

    // 2. Version, before anything else: other versions may have other keys.
    let version_path = [Seg::Key("version".into())];
    let version = src.doc.as_ref().and_then(|d| d.get("version").cloned());
    match version {
        None => {
            return Err(src.at_path(
                CaseErrorKind::Version,
                &version_path,
                format!(
                    "missing schema version: add `version = 1` at the top; supported versions: {}",
                    supported()
                ),
            ))
        }
        Some(item) => match item.as_integer() {
            Some(v) if SUPPORTED_VERSIONS.contains(&v) => {}
            _ => {
                return Err(src.at_path(
                    CaseErrorKind::Version,
                    &version_path,
                    format!(
                        "unsupported schema version; supported versions: {}",
                        supported()
                    ),
                ))
            }
        },
    }

    // 3. Types, unknown keys, enum choices.
    let raw: raw::RawCase = toml::from_str(text).map_err(|e| src.de_error(&e))?;

    // 4. Units and physics.
    validate::build_scene(&src, raw)
}

/// A [`CaseError`] about the key at `key` (a path such as `fill[0].region`
/// or `solid`) of the case `text`, located in it like the reader's own
/// errors: for problems found after reading, when the solver is set up
/// (e.g. a fill region that lies inside the solids).
pub fn locate(text: &str, source: &str, key: &str, message: &str) -> CaseError {
    let doc = toml_edit::ImDocument::parse(text).ok();
    let src = Source {
        file: source,
        text,
        doc,
    };
    let mut path = Vec::new();
    for part in key.split('.') {
        let mut it = part.split('[');
        if let Some(k) = it.next().filter(|k| !k.is_empty()) {
            path.push(Seg::Key(k.to_string()));
        }
        for ix in it {
            match ix.trim_end_matches(']').parse() {
                Ok(i) => path.push(Seg::Index(i)),
                Err(_) => path.push(Seg::Key(ix.to_string())),
            }
        }
    }
    src.at_path(CaseErrorKind::Invalid, &path, message.to_string())
}

/// Read and parse a case file; returns the scene and the raw text (for
/// archiving next to the results).
pub fn load_case(path: &Path) -> Result<(Scene, String), CaseError> {
    let text = std::fs::read_to_string(path).map_err(|e| CaseError::io(path.to_path_buf(), e))?;
    let scene = parse_case(&text, &path.display().to_string())?;
    Ok((scene, text))
}

#[cfg(test)]
mod tests;
