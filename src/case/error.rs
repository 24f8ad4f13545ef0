//! `CaseError` and the mapping between byte spans, line:column and key paths.

use std::fmt;
use std::ops::Range;
use std::path::PathBuf;

use toml_edit::{ImDocument, Item, Table, Value};

/// What kind of problem a [`CaseError`] reports.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum CaseErrorKind {
    /// The file could not be read.
    Io,
    /// The text is not valid TOML.
    Syntax,
    /// Missing or unsupported `version`.
    Version,
    /// Unknown key, missing key, wrong type or unknown choice.
    Schema,
    /// Well-formed but physically or logically invalid value.
    Invalid,
}

/// An error in a case file. Its `Display` names the file, line and column,
/// the full key path (e.g. `species[1].density`), the offending value and
/// what is allowed, followed by the offending source line.
#[derive(Debug, thiserror::Error)]
pub struct CaseError {
    pub kind: CaseErrorKind,
    /// The file (or source name) the text came from.
    pub file: String,
    /// 1-based line and column of the offending text, where known.
    pub line: Option<usize>,
    pub column: Option<usize>,
    /// Full key path, e.g. `species[1].density`.
    pub key: Option<String>,
    /// Source text of the offending value.
    pub value: Option<String>,
    /// What is wrong and what is allowed.
    pub message: String,
    /// The source line with a caret under the offending text.
    pub snippet: Option<String>,
    #[source]
    pub io: Option<std::io::Error>,
}

impl fmt::Display for CaseError {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        write!(f, "{}", self.file)?;
        if let Some(l) = self.line {
            write!(f, ":{l}")?;
            if let Some(c) = self.column {
                write!(f, ":{c}")?;
            }
        }
        write!(f, ": ")?;
        if let Some(k) = &self.key {
            write!(f, "`{k}`")?;
            if let Some(v) = &self.value {
                write!(f, " = {v}")?;
            }
            write!(f, ": ")?;
        } else if let Some(v) = &self.value {
            write!(f, "at {v}: ")?;
        }
        write!(f, "{}", self.message)?;
        if let Some(s) = &self.snippet {
            write!(f, "\n{s}")?;
        }
        Ok(())
    }
}

impl CaseError {
    pub(crate) fn io(path: PathBuf, err: std::io::Error) -> Self {
        CaseError {
            kind: CaseErrorKind::Io,
            file: path.display().to_string(),
            line: None,
            column: None,
            key: None,
            value: None,
            message: format!("cannot read case file: {err}"),
            snippet: None,
            io: Some(err),
        }
    }
}

/// One step of a key path.
#[derive(Debug, Clone, PartialEq, Eq)]
pub enum Seg {
    Key(String),
    Index(usize),
}

/// Render a path as `species[1].size.min`.
pub fn path_string(path: &[Seg]) -> String {
    let mut s = String::new();
    for seg in path {
        match seg {
            Seg::Key(k) => {
                if !s.is_empty() {
                    s.push('.');
                }
                s.push_str(k);
            }
            Seg::Index(i) => s.push_str(&format!("[{i}]")),
        }
    }
    s
}

/// The text being read, for turning spans and paths into locations.
pub struct Source<'a> {
    pub file: &'a str,
    pub text: &'a str,
    pub doc: Option<ImDocument<&'a str>>,
}

fn contains(span: &Option<Range<usize>>, offset: usize) -> bool {
    match span {
        Some(r) => r.start <= offset && offset < r.end.max(r.start + 1),
        None => false,
    }
}

/// Deepest path whose key or value span contains `offset`.
fn path_in_table(t: &Table, offset: usize, out: &mut Vec<Seg>) -> bool {
    for (k, item) in t.iter() {
        let key_span = t.key(k).and_then(|k| k.span());
        out.push(Seg::Key(k.to_string()));
        if path_in_item(item, offset, out) || contains(&key_span, offset) {
            return true;
        }
        out.pop();
    }
    false
}

fn path_in_item(item: &Item, offset: usize, out: &mut Vec<Seg>) -> bool {
    match item {
        Item::None => false,
        Item::Table(t) => path_in_table(t, offset, out) || contains(&t.span(), offset),
        Item::ArrayOfTables(a) => {
            for (i, t) in a.iter().enumerate() {
                out.push(Seg::Index(i));
                if path_in_table(t, offset, out) || contains(&t.span(), offset) {
                    return true;
                }
                out.pop();
            }
            false
        }
        Item::Value(v) => path_in_value(v, offset, out),
    }
}

fn path_in_value(v: &Value, offset: usize, out: &mut Vec<Seg>) -> bool {
    match v {
        Value::Array(a) => {
            for (i, x) in a.iter().enumerate() {
                out.push(Seg::Index(i));
                if path_in_value(x, offset, out) {
                    return true;
                }
                out.pop();
            }
            contains(&a.span(), offset)
        }
        Value::InlineTable(t) => {
            for (k, x) in t.iter() {
                let key_span = t.key(k).and_then(|k| k.span());
                out.push(Seg::Key(k.to_string()));
                if path_in_value(x, offset, out) || contains(&key_span, offset) {
                    return true;
                }
                out.pop();
            }
            contains(&t.span(), offset)
        }
        other => contains(&other.span(), offset),
    }
}

/// The item at a path, or the deepest existing ancestor; with a flag telling
/// whether the whole path was found.
fn item_span(doc: &ImDocument<&str>, path: &[Seg]) -> (Option<Range<usize>>, bool) {
    #[derive(Clone, Copy)]
    enum Node<'b> {
        Item(&'b Item),
        Value(&'b Value),
        Table(&'b Table),
    }
    fn span_of(n: Node) -> Option<Range<usize>> {
        match n {
            Node::Item(Item::Table(t)) | Node::Table(t) => t.span(),
            Node::Item(Item::ArrayOfTables(a)) => a.span(),
            Node::Item(Item::Value(v)) | Node::Value(v) => v.span(),
            Node::Item(Item::None) => None,
        }
    }
    let mut node = Node::Table(doc.as_table());
    let mut best = span_of(node);
    for seg in path {
        let next = match (node, seg) {
            (Node::Table(t), Seg::Key(k)) | (Node::Item(Item::Table(t)), Seg::Key(k)) => {
                t.get(k).map(Node::Item)
            }
            (Node::Item(Item::ArrayOfTables(a)), Seg::Index(i)) => a.get(*i).map(Node::Table),
            (Node::Item(Item::Value(v)), s) | (Node::Value(v), s) => match (v, s) {
                (Value::Array(a), Seg::Index(i)) => a.get(*i).map(Node::Value),
                (Value::InlineTable(t), Seg::Key(k)) => t.get(k).map(Node::Value),
                _ => None,
            },
            _ => None,
        };
        match next {
            Some(n) => {
                node = n;
                if let Some(s) = span_of(node) {
                    best = Some(s);
                }
            }
            None => return (best, false),
        }
    }
    (best, true)
}

impl<'a> Source<'a> {
    /// 1-based line and column (in characters) of a byte offset.
    pub fn line_col(&self, offset: usize) -> (usize, usize) {
        let offset = offset.min(self.text.len());
        // Step back to a char boundary.
        let mut o = offset;
        while o > 0 && !self.text.is_char_boundary(o) {
            o -= 1;
        }
        let before = &self.text[..o];
        let line = before.matches('\n').count() + 1;
        let line_start = before.rfind('\n').map(|i| i + 1).unwrap_or(0);
        let col = self.text[line_start..o].chars().count() + 1;
        (line, col)
    }

    fn snippet(&self, span: &Range<usize>) -> String {
        let (line, col) = self.line_col(span.start);
        let text_line = self.text.lines().nth(line - 1).unwrap_or("");
        let width = {
            let start = span.start.min(self.text.len());
            let end = span.end.min(self.text.len()).max(start);
            let s = self.text.get(start..end).unwrap_or("");
            s.lines().next().unwrap_or("").chars().count().max(1)
        };
        let num = line.to_string();
        format!(
            "{pad} |\n{num} | {text_line}\n{pad} | {sp}{carets}",
            pad = " ".repeat(num.len()),
            sp = " ".repeat(col - 1),
            carets = "^".repeat(width)
        )
    }

    /// Short source text at a span (for the "bad value").
    fn text_at(&self, span: &Range<usize>) -> Option<String> {
        let s = self
            .text
            .get(span.start..span.end.min(self.text.len()))?
            .trim();
        if s.is_empty() || s.contains('\n') || s.starts_with('[') && s.len() > 60 {
            return None;
        }
        let mut out: String = s.chars().take(60).collect();
        if s.chars().count() > 60 {
            out.push('…');
        }
        Some(out)
    }

    fn base(&self, kind: CaseErrorKind, message: String) -> CaseError {
        CaseError {
            kind,
            file: self.file.to_string(),
            line: None,
            column: None,
            key: None,
            value: None,
            message,
            snippet: None,
            io: None,
        }
    }

    fn with_span(&self, mut e: CaseError, span: Option<Range<usize>>, value: bool) -> CaseError {
        if let Some(span) = span {
            let (l, c) = self.line_col(span.start);
            e.line = Some(l);
            e.column = Some(c);
            if value && e.value.is_none() {
                e.value = self.text_at(&span);
            }
            e.snippet = Some(self.snippet(&span));
        }
        e
    }

    /// An error at a byte span, with no key known.
    pub fn at_span(
        &self,
        kind: CaseErrorKind,
        span: Option<Range<usize>>,
        message: String,
    ) -> CaseError {
        let e = self.base(kind, message);
        self.with_span(e, span, false)
    }

    /// An error about the key at `path` (located via the document). If the
    /// key is absent, the location is its nearest existing parent.
    pub fn at_path(&self, kind: CaseErrorKind, path: &[Seg], message: String) -> CaseError {
        let mut e = self.base(kind, message);
        e.key = Some(path_string(path));
        let (span, found) = match &self.doc {
            Some(doc) => item_span(doc, path),
            None => (None, false),
        };
        self.with_span(e, span, found)
    }

    /// Convert a deserialisation error (which carries a byte span) into a
    /// `CaseError` naming the key path found at that span.
    pub fn de_error(&self, err: &toml::de::Error) -> CaseError {
        let message = err.message().trim().to_string();
        let span = err.span();
        let mut path = Vec::new();
        if let (Some(doc), Some(s)) = (&self.doc, &span) {
            path_in_table(doc.as_table(), s.start, &mut path);
        }
        // Refine: name the unknown or missing key itself.
        let quoted = message.split('`').nth(1).map(str::to_string);
        let mut refined_span = span.clone();
        // Errors inside arrays of tables (`[[solid]]`, `[[monitor]]`) may
        // carry the span of the whole array, which locates the first
        // element: the searches below also look through the whole top-level
        // key when the deepest path has no match.
        let top: Vec<Seg> = path.iter().take(1).cloned().collect();
        if let Some(q) = quoted {
            if message.starts_with("unknown field") {
                let mut p = path.clone();
                if !matches!(p.last(), Some(Seg::Key(k)) if *k == q) {
                    p.push(Seg::Key(q.clone()));
                    if let Some(doc) = &self.doc {
                        let (s, found) = item_span(doc, &p);
                        if found {
                            path = p;
                            refined_span = s;
                        } else if let Some(node) = lookup(doc, &top) {
                            // A key of a nested table (e.g. a shape inside a solid).
                            let mut hits = Vec::new();
                            collect_keys(node, &q, &mut top.clone(), &mut hits);
                            if hits.len() == 1 {
                                if let Some((hp, hs)) = hits.pop() {
                                    path = hp;
                                    refined_span = hs;
                                }
                            }
                        }
                    }
                }
            } else if message.starts_with("missing field") {
                path.push(Seg::Key(q));
            } else if message.starts_with("unknown variant") {
                if let Some(doc) = &self.doc {
                    for base in [path.clone(), top.clone()] {
                        let mut hits = Vec::new();
                        if let Some(node) = lookup(doc, &base) {
                            collect_matches(
                                node,
                                &Unexpected::Str(q.clone()),
                                &mut base.clone(),
                                &mut hits,
                            );
                        }
                        if hits.len() == 1 {
                            if let Some((hp, hs)) = hits.pop() {
                                path = hp;
                                refined_span = hs;
                            }
                            break;
                        }
                    }
                }
            }
        }
        // Inside internally tagged tables (boundaries, sizes, regions,
        // monitors) serde reports type errors at the enclosing table: find
        // the one leaf under it that holds the offending value.
        if message.starts_with("invalid type:") || message.starts_with("invalid value:") {
            if let (Some(doc), Some(unexpected)) = (&self.doc, unexpected_value(&message)) {
                for base in [path.clone(), top.clone()] {
                    let mut hits = Vec::new();
                    if let Some(node) = lookup(doc, &base) {
                        collect_matches(node, &unexpected, &mut base.clone(), &mut hits);
                    }
                    if hits.len() == 1 {
                        if let Some((p, s)) = hits.pop() {
                            path = p;
                            refined_span = s;
                        }
                        break;
                    }
                }
            }
        }
        let mut e = self.base(CaseErrorKind::Schema, message);
        if !path.is_empty() {
            e.key = Some(path_string(&path));
        }
        let is_value =
            !e.message.starts_with("missing field") && !e.message.starts_with("unknown field");
        self.with_span(e, refined_span, is_value)
    }
}

/// The value a serde "invalid type/value" message complains about.
#[derive(Debug, PartialEq)]
enum Unexpected {
    Str(String),
    Int(i64),
    Float(f64),
    Bool(bool),
}

fn unexpected_value(message: &str) -> Option<Unexpected> {
    let rest = message.split_once(": ")?.1;
    let rest = rest.rsplit_once(", expected").map(|x| x.0).unwrap_or(rest);
    if let Some(s) = rest.strip_prefix("string \"") {
        return Some(Unexpected::Str(s.strip_suffix('"')?.to_string()));
    }
    let tick = |p: &str| {
        rest.strip_prefix(p)
            .and_then(|x| x.strip_prefix('`'))
            .and_then(|x| x.strip_suffix('`'))
    };
    if let Some(v) = tick("integer ") {
        return v.parse().ok().map(Unexpected::Int);
    }
    if let Some(v) = tick("floating point ") {
        return v.parse().ok().map(Unexpected::Float);
    }
    if let Some(v) = tick("boolean ") {
        return v.parse().ok().map(Unexpected::Bool);
    }
    None
}

#[derive(Clone, Copy)]
enum NodeRef<'b> {
    Item(&'b Item),
    Table(&'b Table),
    Value(&'b Value),
}

fn lookup<'b>(doc: &'b ImDocument<&str>, path: &[Seg]) -> Option<NodeRef<'b>> {
    let mut node = NodeRef::Table(doc.as_table());
    for seg in path {
        node = match (node, seg) {
            (NodeRef::Table(t) | NodeRef::Item(Item::Table(t)), Seg::Key(k)) => {
                NodeRef::Item(t.get(k)?)
            }
            (NodeRef::Item(Item::ArrayOfTables(a)), Seg::Index(i)) => NodeRef::Table(a.get(*i)?),
            (NodeRef::Item(Item::Value(v)) | NodeRef::Value(v), s) => match (v, s) {
                (Value::Array(a), Seg::Index(i)) => NodeRef::Value(a.get(*i)?),
                (Value::InlineTable(t), Seg::Key(k)) => NodeRef::Value(t.get(k)?),
                _ => return None,
            },
            _ => return None,
        };
    }
    Some(node)
}

fn value_matches(v: &Value, u: &Unexpected) -> bool {
    match (v, u) {
        (Value::String(s), Unexpected::Str(x)) => s.value() == x,
        (Value::Integer(n), Unexpected::Int(x)) => n.value() == x,
        (Value::Float(f), Unexpected::Float(x)) => f.value() == x,
        (Value::Boolean(b), Unexpected::Bool(x)) => b.value() == x,
        _ => false,
    }
}

fn collect_in_value(
    v: &Value,
    u: &Unexpected,
    path: &mut Vec<Seg>,
    hits: &mut Vec<(Vec<Seg>, Option<Range<usize>>)>,
) {
    match v {
        Value::Array(a) => {
            for (i, x) in a.iter().enumerate() {
                path.push(Seg::Index(i));
                collect_in_value(x, u, path, hits);
                path.pop();
            }
        }
        Value::InlineTable(t) => {
            for (k, x) in t.iter() {
                path.push(Seg::Key(k.to_string()));
                collect_in_value(x, u, path, hits);
                path.pop();
            }
        }
        leaf => {
            if value_matches(leaf, u) {
                hits.push((path.clone(), leaf.span()));
            }
        }
    }
}

fn collect_in_table(
    t: &Table,
    u: &Unexpected,
    path: &mut Vec<Seg>,
    hits: &mut Vec<(Vec<Seg>, Option<Range<usize>>)>,
) {
    for (k, item) in t.iter() {
        path.push(Seg::Key(k.to_string()));
        collect_in_item(item, u, path, hits);
        path.pop();
    }
}

fn collect_in_item(
    item: &Item,
    u: &Unexpected,
    path: &mut Vec<Seg>,
    hits: &mut Vec<(Vec<Seg>, Option<Range<usize>>)>,
) {
    match item {
        Item::None => {}
        Item::Table(t) => collect_in_table(t, u, path, hits),
        Item::ArrayOfTables(a) => {
            for (i, t) in a.iter().enumerate() {
                path.push(Seg::Index(i));
                collect_in_table(t, u, path, hits);
                path.pop();
            }
        }
        Item::Value(v) => collect_in_value(v, u, path, hits),
    }
}

/// Every key named `name` under `node`, with its path and the span of the key.
fn collect_keys(
    node: NodeRef,
    name: &str,
    path: &mut Vec<Seg>,
    hits: &mut Vec<(Vec<Seg>, Option<Range<usize>>)>,
) {
    fn table(
        t: &Table,
        name: &str,
        path: &mut Vec<Seg>,
        hits: &mut Vec<(Vec<Seg>, Option<Range<usize>>)>,
    ) {
        for (k, item) in t.iter() {
            path.push(Seg::Key(k.to_string()));
            if k == name {
                hits.push((path.clone(), t.key(k).and_then(|k| k.span())));
            }
            collect_keys(NodeRef::Item(item), name, path, hits);
            path.pop();
        }
    }
    match node {
        NodeRef::Table(t) | NodeRef::Item(Item::Table(t)) => table(t, name, path, hits),
        NodeRef::Item(Item::ArrayOfTables(a)) => {
            for (i, t) in a.iter().enumerate() {
                path.push(Seg::Index(i));
                table(t, name, path, hits);
                path.pop();
            }
        }
        NodeRef::Item(Item::Value(v)) | NodeRef::Value(v) => match v {
            Value::Array(a) => {
                for (i, x) in a.iter().enumerate() {
                    path.push(Seg::Index(i));
                    collect_keys(NodeRef::Value(x), name, path, hits);
                    path.pop();
                }
            }
            Value::InlineTable(t) => {
                for (k, x) in t.iter() {
                    path.push(Seg::Key(k.to_string()));
                    if k == name {
                        hits.push((path.clone(), t.key(k).and_then(|k| k.span())));
                    }
                    collect_keys(NodeRef::Value(x), name, path, hits);
                    path.pop();
                }
            }
            _ => {}
        },
        NodeRef::Item(Item::None) => {}
    }
}

fn collect_matches(
    node: NodeRef,
    u: &Unexpected,
    path: &mut Vec<Seg>,
    hits: &mut Vec<(Vec<Seg>, Option<Range<usize>>)>,
) {
    match node {
        NodeRef::Item(i) => collect_in_item(i, u, path, hits),
        NodeRef::Table(t) => collect_in_table(t, u, path, hits),
        NodeRef::Value(v) => collect_in_value(v, u, path, hits),
    }
}
