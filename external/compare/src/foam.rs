//! Writing and reading the OpenFOAM ASCII file format: dictionary headers,
//! and the list forms OpenFOAM writes for lagrangian fields (`N(...)` with
//! one entry a line, `N{value}` for a uniform list, `(x y z) celli` for the
//! legacy `positions` file).

use crate::error::{Error, Result};
use std::fmt::Write as _;
use std::path::Path;

/// The `FoamFile` header of a file.
pub fn header(class: &str, location: &str, object: &str) -> String {
    format!(
        "/*--------------------------------*- C++ -*----------------------------------*\\\n\
         | Written by cpfd-compare from a cpfd case file; edit the case, not this.   |\n\
         \\*---------------------------------------------------------------------------*/\n\
         FoamFile\n{{\n    version     2.0;\n    format      ascii;\n    class       {class};\n    \
         location    \"{location}\";\n    object      {object};\n}}\n\
         // * * * * * * * * * * * * * * * * * * * * * * * * * * * * * * * * * * * * * //\n\n"
    )
}

/// Formats a number the way OpenFOAM reads it back exactly (shortest
/// round-trip representation).
pub fn num(x: f64) -> String {
    let a = x.abs();
    if x == 0.0 || (1e-4..1e15).contains(&a) {
        format!("{x}")
    } else {
        format!("{x:e}")
    }
}

/// `(x y z)`.
pub fn vec3(v: [f64; 3]) -> String {
    format!("({} {} {})", num(v[0]), num(v[1]), num(v[2]))
}

/// `constant/g`: the uniform gravity vector [m/s²].
pub fn gravity_file(g: [f64; 3]) -> String {
    format!(
        "{}dimensions      [0 1 -2 0 0 0 0];\nvalue           {};\n",
        header("uniformDimensionedVectorField", "constant", "g"),
        vec3(g)
    )
}

/// A list file body: `N\n(\nitem\n...\n)\n`.
pub fn list_body<I: IntoIterator<Item = String>>(items: I) -> String {
    let items: Vec<String> = items.into_iter().collect();
    let mut s = String::with_capacity(items.len() * 24 + 16);
    let _ = write!(s, "{}\n(\n", items.len());
    for it in items {
        s.push_str(&it);
        s.push('\n');
    }
    s.push_str(")\n");
    s
}

#[derive(Debug, Clone, PartialEq)]
enum Tok {
    Open,
    Close,
    BraceOpen,
    BraceClose,
    Word(String),
}

/// Removes `// ...` and `/* ... */` comments.
fn strip_comments(text: &str) -> String {
    let b = text.as_bytes();
    let mut out = String::with_capacity(text.len());
    let mut i = 0;
    while i < b.len() {
        if b[i] == b'/' && i + 1 < b.len() && b[i + 1] == b'/' {
            while i < b.len() && b[i] != b'\n' {
                i += 1;
            }
        } else if b[i] == b'/' && i + 1 < b.len() && b[i + 1] == b'*' {
            i += 2;
            while i + 1 < b.len() && !(b[i] == b'*' && b[i + 1] == b'/') {
                i += 1;
            }
            i += 2;
        } else {
            // Copy one UTF-8 character.
            let ch = text[i..].chars().next().unwrap();
            out.push(ch);
            i += ch.len_utf8();
        }
    }
    out
}

fn tokenize(text: &str) -> Vec<Tok> {
    let mut toks = Vec::new();
    let mut word = String::new();
    let flush = |w: &mut String, toks: &mut Vec<Tok>| {
        if !w.is_empty() {
            toks.push(Tok::Word(std::mem::take(w)));
        }
    };
    for c in text.chars() {
        match c {
            '(' | ')' | '{' | '}' => {
                flush(&mut word, &mut toks);
                toks.push(match c {
                    '(' => Tok::Open,
                    ')' => Tok::Close,
                    '{' => Tok::BraceOpen,
                    _ => Tok::BraceClose,
                });
            }
            c if c.is_whitespace() || c == ';' => flush(&mut word, &mut toks),
            c => word.push(c),
        }
    }
    flush(&mut word, &mut toks);
    toks
}

/// Skips a leading `FoamFile { ... }` block; returns the index after it.
fn skip_header(toks: &[Tok]) -> usize {
    if let Some(Tok::Word(w)) = toks.first() {
        if w == "FoamFile" {
            let mut depth = 0;
            for (i, t) in toks.iter().enumerate().skip(1) {
                match t {
                    Tok::BraceOpen => depth += 1,
                    Tok::BraceClose => {
                        depth -= 1;
                        if depth == 0 {
                            return i + 1;
                        }
                    }
                    _ => {}
                }
            }
        }
    }
    0
}

struct Parser<'a> {
    toks: &'a [Tok],
    pos: usize,
}

impl Parser<'_> {
    fn next(&mut self) -> Option<&Tok> {
        let t = self.toks.get(self.pos);
        self.pos += 1;
        t
    }
    fn number(&mut self) -> std::result::Result<f64, String> {
        match self.next() {
            Some(Tok::Word(w)) => w
                .parse::<f64>()
                .map_err(|_| format!("expected a number, found `{w}`")),
            t => Err(format!("expected a number, found {t:?}")),
        }
    }
    /// One atom: a number or a parenthesised group of numbers; appended to `out`.
    fn atom(&mut self, out: &mut Vec<f64>) -> std::result::Result<(), String> {
        match self.toks.get(self.pos) {
            Some(Tok::Open) => {
                self.pos += 1;
                loop {
                    match self.toks.get(self.pos) {
                        Some(Tok::Close) => {
                            self.pos += 1;
                            return Ok(());
                        }
                        Some(_) => out.push(self.number()?),
                        None => return Err("unterminated `(`".into()),
                    }
                }
            }
            _ => {
                out.push(self.number()?);
                Ok(())
            }
        }
    }
}

/// Parses the body of an OpenFOAM list file. Each entry is `atoms_per_entry`
/// atoms (a number or a parenthesised group of numbers), flattened: a scalar
/// field has 1 atom of 1 number, a vector field 1 atom of 3 numbers, the
/// legacy `positions` file 2 atoms `(x y z) celli` of 4 numbers.
pub fn parse_list(
    text: &str,
    atoms_per_entry: usize,
) -> std::result::Result<Vec<Vec<f64>>, String> {
    let toks = tokenize(&strip_comments(text));
    let mut p = Parser {
        toks: &toks,
        pos: skip_header(&toks),
    };
    let n = p.number()?;
    if n < 0.0 || n != n.trunc() {
        return Err(format!("bad list size {n}"));
    }
    let n = n as usize;
    match p.next() {
        Some(Tok::BraceOpen) => {
            let mut v = Vec::new();
            for _ in 0..atoms_per_entry {
                p.atom(&mut v)?;
            }
            if p.next() != Some(&Tok::BraceClose) {
                return Err("expected `}` after the uniform value".into());
            }
            Ok(vec![v; n])
        }
        Some(Tok::Open) => {
            let mut out = Vec::with_capacity(n);
            for _ in 0..n {
                let mut v = Vec::new();
                for _ in 0..atoms_per_entry {
                    p.atom(&mut v)?;
                }
                out.push(v);
            }
            if p.next() != Some(&Tok::Close) {
                return Err(format!("expected `)` after {n} entries"));
            }
            Ok(out)
        }
        t => Err(format!(
            "expected `(` or `{{` after the list size, found {t:?}"
        )),
    }
}

/// Reads a list file, checking each entry has `width` numbers.
pub fn read_list(path: &Path, atoms_per_entry: usize, width: usize) -> Result<Vec<Vec<f64>>> {
    let text = crate::error::read_file(path)?;
    let v = parse_list(&text, atoms_per_entry).map_err(|m| Error::parse(path, m))?;
    if let Some(bad) = v.iter().position(|e| e.len() != width) {
        return Err(Error::parse(
            path,
            format!("entry {bad} has {} numbers, expected {width}", v[bad].len()),
        ));
    }
    Ok(v)
}

/// Reads a scalar or label list file.
pub fn read_scalars(path: &Path) -> Result<Vec<f64>> {
    Ok(read_list(path, 1, 1)?.into_iter().map(|e| e[0]).collect())
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn uniform_and_explicit_lists() {
        let h = header("scalarField", "0", "d");
        assert_eq!(
            parse_list(&format!("{h}3{{0.0003}}\n"), 1).unwrap(),
            vec![vec![3e-4]; 3]
        );
        assert_eq!(
            parse_list(&format!("{h}\n2\n(\n1.5\n-2e-3\n)\n// end\n"), 1).unwrap(),
            vec![vec![1.5], vec![-2e-3]]
        );
        assert_eq!(parse_list("0()", 1).unwrap(), Vec::<Vec<f64>>::new());
    }

    #[test]
    fn vectors_and_positions() {
        let t = "FoamFile { class vectorField; }\n2\n(\n(1 2 3)\n(4 5 6)\n)\n";
        assert_eq!(
            parse_list(t, 1).unwrap(),
            vec![vec![1., 2., 3.], vec![4., 5., 6.]]
        );
        let t = "/* c */ FoamFile { class Cloud<x>; }\n2\n(\n(0.1 0.2 0.3) 7\n(1e-3 0 -1) 0\n)\n";
        assert_eq!(
            parse_list(t, 2).unwrap(),
            vec![vec![0.1, 0.2, 0.3, 7.], vec![1e-3, 0., -1., 0.]]
        );
        assert!(parse_list("2(1)", 1).is_err());
    }

    #[test]
    fn numbers_round_trip() {
        for x in [0.0, 1.0, -3.0, 1e-7, 0.1, 2.0 / 3.0, 1.2345e22] {
            assert_eq!(num(x).parse::<f64>().unwrap(), x);
        }
    }
}
