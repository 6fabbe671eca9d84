//! Result files: written atomically (a temporary file in the same directory, then a rename), so
//! an interrupted run never leaves a half-written result behind.

use crate::error::{CliError, CliResult};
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

/// Writes `bytes` to `path` atomically: to `path.tmp.<pid>` first, synced, then renamed.
pub fn write_atomic(path: &Path, bytes: &[u8]) -> CliResult {
    let tmp: PathBuf = {
        let mut name = path.file_name().unwrap_or_default().to_os_string();
        name.push(format!(".tmp.{}", std::process::id()));
        path.with_file_name(name)
    };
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

/// A table of f64 columns written as CSV (header row, then one row per record).
pub struct Table {
    header: Vec<String>,
    rows: Vec<Vec<f64>>,
}

impl Table {
    /// An empty table with these column names.
    pub fn new(header: Vec<String>) -> Self {
        Table {
            header,
            rows: Vec::new(),
        }
    }

    /// Appends a row (one value per column).
    pub fn push(&mut self, row: Vec<f64>) {
        debug_assert_eq!(row.len(), self.header.len());
        self.rows.push(row);
    }

    /// Writes the table atomically; fails (writing nothing) if any value is not finite.
    pub fn write(&self, path: &Path) -> CliResult {
        if self.rows.iter().flatten().any(|v| !v.is_finite()) {
            return Err(CliError::Failed(format!(
                "{}: refusing to write a non-finite value",
                path.display()
            )));
        }
        let mut w = csv::Writer::from_writer(Vec::new());
        let fail = |e: csv::Error| CliError::Failed(format!("{}: {e}", path.display()));
        w.write_record(&self.header).map_err(fail)?;
        for r in &self.rows {
            w.write_record(r.iter().map(|v| format!("{v:.12e}")))
                .map_err(fail)?;
        }
        let bytes = w
            .into_inner()
            .map_err(|e| CliError::Failed(format!("{}: {e}", path.display())))?;
        write_atomic(path, &bytes)
    }
}
