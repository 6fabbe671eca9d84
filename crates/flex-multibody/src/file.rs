//! Model files (TOML): parsing, validation and located error messages.
//!
//! A model file is deserialised into raw structs that reject unknown keys and wrong types, then
//! checked value by value and converted to a [`ChainDesc`] (SI units, radians). Every error is a
//! [`FileError`] naming the file, the line and the dotted key it concerns. The format is
//! documented in `docs/model-format.md`.

mod build;
mod check;
pub mod limits;
pub mod overrides;
mod raw;
pub mod source;
mod urdf;

use std::path::{Path, PathBuf};

pub use build::STANDARD_GRAVITY;

use crate::desc::ChainDesc;
use overrides::Override;
use source::Source;

/// An error in a model or task file, displayed on one line as `<path>:<line>: <key>: <message>`
/// (`:<line>` omitted when unknown, `<key>: ` omitted for errors not tied to a key, such as a
/// syntax error or an unreadable file).
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
#[error("{}", self.render())]
pub struct FileError {
    /// The file the error is in.
    pub path: PathBuf,
    /// 1-based line of the offending key (or of the table that lacks it), when known.
    pub line: Option<usize>,
    /// Dotted key path, e.g. `joint[1].link.mass` (array indices 0-based); empty when the error
    /// concerns no particular key.
    pub key: String,
    /// What is wrong and what was expected.
    pub message: String,
}

impl FileError {
    /// The one-line form used by `Display`.
    pub fn render(&self) -> String {
        let mut s = self.path.display().to_string();
        if let Some(line) = self.line {
            s.push_str(&format!(":{line}"));
        }
        s.push_str(": ");
        if !self.key.is_empty() {
            s.push_str(&self.key);
            s.push_str(": ");
        }
        s.push_str(&self.message);
        s
    }

    /// An error about the file as a whole (e.g. it cannot be read).
    pub fn whole_file(path: &Path, message: impl Into<String>) -> Self {
        Self {
            path: path.to_owned(),
            line: None,
            key: String::new(),
            message: message.into(),
        }
    }
}

/// Reads, parses and validates the model file at `path`.
pub fn load_model(path: &Path) -> Result<ChainDesc, FileError> {
    load_model_with(path, &[])
}

/// [`load_model`] with `overrides` applied to the file's text first ([`overrides`]; keys with
/// or without the `model.` prefix).
pub fn load_model_with(path: &Path, overrides: &[Override]) -> Result<ChainDesc, FileError> {
    let text = limits::read_input(path, limits::MAX_TOML_BYTES, "model file")?;
    parse_model_with(&text, path, &Override::for_model_file(overrides))
}

/// Loads the model file that another file (a task, a plant) names under `key`, as
/// `model_name` relative to that file's directory: returns the model's path and description.
/// An unreadable model file is an error at `key` of the naming file; the model's own errors
/// name the model file.
pub fn load_referenced_model(
    src: &source::Source,
    key: &source::KeyPath,
    model_name: &str,
) -> Result<(std::path::PathBuf, ChainDesc), FileError> {
    load_referenced_model_with(src, key, model_name, &[])
}

/// [`load_referenced_model`] with `overrides` (model keys, without the `model.` prefix)
/// applied to the model file's text.
pub fn load_referenced_model_with(
    src: &source::Source,
    key: &source::KeyPath,
    model_name: &str,
    overrides: &[Override],
) -> Result<(std::path::PathBuf, ChainDesc), FileError> {
    let model_path = src
        .path()
        .parent()
        .unwrap_or_else(|| Path::new(""))
        .join(model_name);
    let text =
        limits::read_input(&model_path, limits::MAX_TOML_BYTES, "model file").map_err(|e| {
            src.error(
                key,
                // "cannot read model file: …" → "cannot read model file <path>: …".
                e.message.replacen(
                    "model file",
                    &format!("model file {}", model_path.display()),
                    1,
                ),
            )
        })?;
    let model = parse_model_with(&text, &model_path, overrides)?;
    Ok((model_path, model))
}

/// Parses and validates model-file text; `path` is used only in messages and, through its file
/// stem, as the default model name.
pub fn parse_model(text: &str, path: &Path) -> Result<ChainDesc, FileError> {
    let src = Source::new(text, path);
    let raw: raw::RawModel = src.deserialize_with_hint(build::allowed_keys)?;
    build::chain(&src, raw)
}

/// [`parse_model`] of `text` with `overrides` (model keys) applied; an error about an
/// overridden key names its `--set`.
pub fn parse_model_with(
    text: &str,
    path: &Path,
    overrides: &[Override],
) -> Result<ChainDesc, FileError> {
    let changed = overrides::apply(text, path, overrides)?;
    parse_model(&changed, path).map_err(|e| overrides::attribute(e, overrides))
}
