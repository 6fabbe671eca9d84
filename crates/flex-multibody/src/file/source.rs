//! A TOML text with its path, and the means to point at a key in it: turning a key path into a
//! line (for checks made after deserialisation) and a byte offset into a key path (for errors
//! the deserialiser reports). Shared by the model loader and the task loader of `flex-pmp`.

use std::fmt;
use std::ops::Range;
use std::path::Path;

use serde::de::DeserializeOwned;
use toml_edit::{Item, TableLike, Value};

use super::FileError;

/// One step of a [`KeyPath`]: a table key or an array index.
#[derive(Debug, Clone, PartialEq, Eq)]
pub(super) enum Seg {
    Key(String),
    Index(usize),
}

/// A dotted path to a value in a TOML document, such as `joint[1].link.mass` (array indices
/// count from 0, in file order).
#[derive(Debug, Clone, Default, PartialEq, Eq)]
pub struct KeyPath(pub(super) Vec<Seg>);

impl KeyPath {
    /// The document root (renders as the empty string).
    pub fn root() -> Self {
        Self(Vec::new())
    }

    /// This path extended by the table key `key`.
    pub fn key(&self, key: &str) -> Self {
        let mut segs = self.0.clone();
        segs.push(Seg::Key(key.to_owned()));
        Self(segs)
    }

    /// This path extended by the array index `index` (0-based).
    pub fn index(&self, index: usize) -> Self {
        let mut segs = self.0.clone();
        segs.push(Seg::Index(index));
        Self(segs)
    }
}

impl KeyPath {
    /// The path without its last step, and that step's key (None for the root or an index).
    pub fn split_key(&self) -> Option<(KeyPath, &str)> {
        match self.0.split_last() {
            Some((Seg::Key(k), parent)) => Some((KeyPath(parent.to_vec()), k.as_str())),
            _ => None,
        }
    }
}

impl KeyPath {
    /// The path without its last step and that step's index (None unless it is an index).
    pub fn split_index(&self) -> Option<(KeyPath, usize)> {
        match self.0.split_last() {
            Some((Seg::Index(i), parent)) => Some((KeyPath(parent.to_vec()), *i)),
            _ => None,
        }
    }
}

impl fmt::Display for KeyPath {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        for (i, seg) in self.0.iter().enumerate() {
            match seg {
                Seg::Key(k) if i == 0 => write!(f, "{k}")?,
                Seg::Key(k) => write!(f, ".{k}")?,
                Seg::Index(n) => write!(f, "[{n}]")?,
            }
        }
        Ok(())
    }
}

/// A node of the span-preserving parse: tables of an array of tables and array elements are
/// not [`Item`]s, so the walk needs all three kinds.
#[derive(Clone, Copy)]
enum Node<'a> {
    Item(&'a Item),
    Table(&'a dyn TableLike),
    Value(&'a Value),
}

impl<'a> Node<'a> {
    fn table_like(self) -> Option<&'a dyn TableLike> {
        match self {
            Node::Item(item) => item.as_table_like(),
            Node::Table(t) => Some(t),
            Node::Value(v) => v.as_inline_table().map(|t| t as &dyn TableLike),
        }
    }

    fn span(self) -> Option<Range<usize>> {
        match self {
            Node::Item(item) => item.span(),
            // Reached only as an element of an array of tables, whose `[[header]]` span the
            // parent supplies in `children`.
            Node::Table(_) => None,
            Node::Value(v) => v.span(),
        }
    }

    /// Children with their path step and, for table entries, the span of the key.
    fn children(self) -> Vec<(Seg, Option<Range<usize>>, Node<'a>)> {
        if let Node::Item(Item::ArrayOfTables(a)) = self {
            return a
                .iter()
                .enumerate()
                .map(|(i, t)| (Seg::Index(i), t.span(), Node::Table(t)))
                .collect();
        }
        if let Some(Value::Array(a)) = match self {
            Node::Item(Item::Value(v)) | Node::Value(v) => Some(v),
            _ => None,
        } {
            return a
                .iter()
                .enumerate()
                .map(|(i, v)| (Seg::Index(i), v.span(), Node::Value(v)))
                .collect();
        }
        match self.table_like() {
            Some(t) => t
                .iter()
                .map(|(k, item)| {
                    let key_span = t.key(k).and_then(|key| key.span());
                    (Seg::Key(k.to_owned()), key_span, Node::Item(item))
                })
                .collect(),
            None => Vec::new(),
        }
    }

    fn child(self, seg: &Seg) -> Option<(Option<Range<usize>>, Node<'a>)> {
        self.children()
            .into_iter()
            .find(|(s, _, _)| s == seg)
            .map(|(_, span, node)| (span, node))
    }
}

/// A TOML file's text, its path (for messages) and, when the text parses, its span-preserving
/// parse.
pub struct Source<'a> {
    path: &'a Path,
    text: &'a str,
    doc: Option<toml_edit::Document<&'a str>>,
}

impl<'a> Source<'a> {
    /// Wraps `text`, read from `path`. Never fails: a syntax error surfaces in
    /// [`Source::deserialize`].
    pub fn new(text: &'a str, path: &'a Path) -> Self {
        Self {
            path,
            text,
            doc: toml_edit::Document::parse(text).ok(),
        }
    }

    /// The file's path.
    pub fn path(&self) -> &Path {
        self.path
    }

    /// Deserialises the whole document, turning a syntax, type or unknown-key error into a
    /// [`FileError`] naming the line and the key it concerns.
    pub fn deserialize<T: DeserializeOwned>(&self) -> Result<T, FileError> {
        self.deserialize_with_hint(|_, _| None)
    }

    /// As [`Source::deserialize`], but for an unknown key `hint(path, key)` may return the keys
    /// allowed in its table when they depend on the table's contents (e.g. its `type`).
    pub fn deserialize_with_hint<T: DeserializeOwned>(
        &self,
        hint: impl Fn(&Self, &KeyPath) -> Option<Vec<&'static str>>,
    ) -> Result<T, FileError> {
        toml::from_str(self.text).map_err(|e| {
            let start = e.span().map(|s| s.start);
            let key = start.map(|s| self.path_at(s)).unwrap_or_default();
            let message = e.message().trim().replace('\n', "; ");
            let message = match (unknown_key(&message), hint(self, &key)) {
                (Some(name), Some(allowed)) => {
                    format!("unknown key `{name}`; allowed keys: {}", allowed.join(", "))
                }
                (Some(name), None) => match message.split_once(", expected") {
                    Some((_, rest)) => format!(
                        "unknown key `{name}`; allowed keys: {}",
                        rest.trim_start_matches(" one of").trim().replace('`', "")
                    ),
                    None => format!("unknown key `{name}`"),
                },
                (None, _) => plain_types(&message),
            };
            FileError {
                path: self.path.to_owned(),
                line: start.map(|s| self.line_of(s)),
                key: key.to_string(),
                message,
            }
        })
    }

    /// The string value at `key`, if the document has one there.
    pub fn string_at(&self, key: &KeyPath) -> Option<&str> {
        let mut node = Node::Item(self.doc.as_ref()?.as_item());
        for seg in &key.0 {
            node = node.child(seg)?.1;
        }
        match node {
            Node::Item(Item::Value(v)) | Node::Value(v) => v.as_str(),
            _ => None,
        }
    }

    /// An error about the value at `key`, located at that key's line — or, when the key is
    /// absent (a missing field), at the line of the deepest table on its path that exists.
    pub fn error(&self, key: &KeyPath, message: impl Into<String>) -> FileError {
        FileError {
            path: self.path.to_owned(),
            line: self.span_of(key).map(|s| self.line_of(s.start)),
            key: key.to_string(),
            message: message.into(),
        }
    }

    /// An error about a required key that is absent.
    pub fn missing(&self, key: &KeyPath, what: &str) -> FileError {
        let (table, name) = match key.split_key() {
            Some((parent, name)) => (parent, name.to_owned()),
            None => (KeyPath::root(), key.to_string()),
        };
        let table = if table.0.is_empty() {
            "the top level".to_owned()
        } else {
            format!("table `{table}`")
        };
        self.error(
            key,
            format!("missing required key `{name}` in {table} ({what})"),
        )
    }

    /// 1-based line of byte offset `offset`.
    fn line_of(&self, offset: usize) -> usize {
        let end = offset.min(self.text.len());
        1 + self.text.as_bytes()[..end]
            .iter()
            .filter(|&&b| b == b'\n')
            .count()
    }

    /// Span of the deepest node along `key` that exists (the key itself for a table entry).
    fn span_of(&self, key: &KeyPath) -> Option<Range<usize>> {
        let doc = self.doc.as_ref()?;
        let mut node = Node::Item(doc.as_item());
        let mut best = None;
        for seg in &key.0 {
            let Some((span, child)) = node.child(seg) else {
                break;
            };
            if let Some(s) = span.or_else(|| child.span()) {
                best = Some(s);
            }
            node = child;
        }
        best
    }

    /// The path of the smallest key or value whose span contains `offset` (the root when none
    /// does, e.g. for a syntax error, where there is no parse to search).
    fn path_at(&self, offset: usize) -> KeyPath {
        type Best = Option<(usize, KeyPath)>;
        fn consider(span: Option<Range<usize>>, path: &KeyPath, offset: usize, best: &mut Best) {
            if let Some(s) = span {
                if s.contains(&offset) || (s.is_empty() && s.start == offset) {
                    let len = s.len();
                    // Ties go to the later candidate, which is the deeper one.
                    if best.as_ref().is_none_or(|(l, _)| len <= *l) {
                        *best = Some((len, path.clone()));
                    }
                }
            }
        }
        fn walk(node: Node<'_>, path: &KeyPath, offset: usize, best: &mut Best) {
            for (seg, key_span, child) in node.children() {
                let mut child_path = path.clone();
                child_path.0.push(seg);
                consider(key_span, &child_path, offset, best);
                consider(child.span(), &child_path, offset, best);
                walk(child, &child_path, offset, best);
            }
        }
        let Some(doc) = self.doc.as_ref() else {
            return KeyPath::root();
        };
        let mut best = None;
        walk(
            Node::Item(doc.as_item()),
            &KeyPath::root(),
            offset,
            &mut best,
        );
        best.map(|(_, p)| p).unwrap_or_default()
    }
}

/// The key named by serde's "unknown field `x`, expected …" message.
fn unknown_key(message: &str) -> Option<&str> {
    let rest = message.strip_prefix("unknown field `")?;
    rest.split_once('`').map(|(name, _)| name)
}

/// serde names Rust types in its messages; a file's author thinks in TOML values.
fn plain_types(message: &str) -> String {
    let mut m = message
        .replace("expected f64", "expected a number")
        .replace("expected usize", "expected a non-negative integer")
        .replace("expected a string", "expected a string (in double quotes)")
        .replace("invalid type: map", "invalid type: table")
        .replace("expected a map", "expected a table")
        .replace("expected a sequence", "expected an array");
    // "expected struct RawJoint" → "expected a table"
    while let Some(at) = m.find("expected struct ") {
        let name_start = at + "expected struct ".len();
        let name_end = m[name_start..]
            .find(|c: char| !c.is_alphanumeric() && c != '_')
            .map_or(m.len(), |n| name_start + n);
        m.replace_range(at..name_end, "expected a table");
    }
    if m.contains("invalid type: table, expected an array") {
        m.push_str(" (write each entry as its own [[name]] table)");
    }
    m
}
