//! Result files: written atomically (a temporary file in the same directory, then a rename), so
//! an interrupted run never leaves a half-written result behind.

use crate::error::{CliError, CliResult};
use flex_pmp::formats::knots::knots_csv;
use flex_pmp::formats::Table;
use flex_pmp::task::Task;
use std::io::Write;
use std::path::{Path, PathBuf};

/// Creates the output directory (and parents) if needed.
pub fn ensure_dir(dir: &Path) -> CliResult {
    std::fs::create_dir_all(dir).map_err(|e| {
        CliError::Input(format!(
            "{}: cannot create output directory: {e}",
            dir.display()
        ))
    })
}

/// The temporary name beside `path` that a file is written to before it is renamed into place.
pub fn temp_path(path: &Path) -> PathBuf {
    let mut name = path.file_name().unwrap_or_default().to_os_string();
    name.push(format!(".tmp.{}", std::process::id()));
    path.with_file_name(name)
}

/// Writes `bytes` to `path` atomically: to [`temp_path`] first, synced, then renamed.
pub fn write_atomic(path: &Path, bytes: &[u8]) -> CliResult {
    let tmp = temp_path(path);
    let fail =
        |e: std::io::Error| CliError::Failed(format!("{}: cannot write: {e}", path.display()));
    let result = (|| {
        let mut f = std::fs::File::create(&tmp)?;
        f.write_all(bytes)?;
        f.sync_all()?;
        std::fs::rename(&tmp, path)
    })();
    if result.is_err() {
        let _ = std::fs::remove_file(&tmp);
    }
    result.map_err(fail)
}

/// Writes a JSON value, pretty-printed, atomically. Refuses non-finite numbers: serde_json would
/// write them as `null`, which silently hides a failed computation.
pub fn write_json(path: &Path, value: &serde_json::Value) -> CliResult {
    if has_non_finite(value) {
        return Err(CliError::Failed(format!(
            "{}: refusing to write a non-finite number",
            path.display()
        )));
    }
    let mut text = serde_json::to_string_pretty(value)
        .map_err(|e| CliError::Failed(format!("{}: {e}", path.display())))?;
    text.push('\n');
    write_atomic(path, text.as_bytes())
}

fn has_non_finite(v: &serde_json::Value) -> bool {
    match v {
        serde_json::Value::Null => true,
        serde_json::Value::Number(n) => n.as_f64().is_some_and(|x| !x.is_finite()),
        serde_json::Value::Array(a) => a.iter().any(has_non_finite),
        serde_json::Value::Object(o) => o.values().any(has_non_finite),
        _ => false,
    }
}

/// A table written as a result file.
pub trait WriteTable {
    /// Writes the table atomically as CSV (13 significant digits); fails, writing nothing, if
    /// a value is not finite.
    fn write(&self, path: &Path) -> CliResult;
}

impl WriteTable for Table {
    fn write(&self, path: &Path) -> CliResult {
        let text = self
            .to_csv()
            .map_err(|e| CliError::Failed(format!("{}: {e}", path.display())))?;
        write_atomic(path, text.as_bytes())
    }
}

/// Writes the knot file of `task` with knot-major `values` atomically
/// ([`flex_pmp::formats::knots`]).
pub fn write_knots(path: &Path, task: &Task, values: &[f64]) -> CliResult {
    let text = knots_csv(task, values)
        .map_err(|e| CliError::Failed(format!("{}: {e}", path.display())))?;
    write_atomic(path, text.as_bytes())
}
