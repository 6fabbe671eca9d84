//! CSV tables of numbers with a header row: the one table type behind every CSV file the
//! project reads or writes (trajectories, knot files, experiment logs, gauge records, maps).
//!
//! Reading is strict: a header row of distinct names, then rows with one finite number per
//! column. Spaces around fields and blank lines are allowed. Every error is a [`FileError`]
//! naming the file, the line and the column (`<file>:<line>: column <k> `<name>`: <message>`).
//! Writing refuses non-finite values: a failed computation must not be written as a number.

use super::WriteError;
use flex_multibody::file::limits::{read_input, MAX_CSV_BYTES};
use flex_multibody::file::FileError;
use std::path::{Path, PathBuf};

/// A table of named f64 columns, as read from a CSV file or built to be written as one.
#[derive(Debug, Clone, PartialEq)]
pub struct Table {
    /// The file the table was read from (empty for a table built in memory): errors name it.
    path: PathBuf,
    /// Column names, in file order.
    header: Vec<String>,
    /// 1-based line of the header in the file.
    header_line: usize,
    /// Columns, each as long as the table.
    columns: Vec<Vec<f64>>,
    /// 1-based line of each row in the file (for a built table: the line it would have).
    lines: Vec<usize>,
}

/// How numbers are printed by [`Table::to_csv_with`].
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Digits {
    /// 13 significant digits in scientific notation (`1.234567890123e-4`): result tables.
    Thirteen,
    /// The shortest decimal that parses back to the same f64: files that are read back as
    /// inputs (knot files), so a round trip is exact.
    RoundTrip,
}

impl Table {
    /// An empty table with these column names.
    pub fn new(header: Vec<String>) -> Self {
        let columns = vec![Vec::new(); header.len()];
        Table {
            path: PathBuf::new(),
            header,
            header_line: 1,
            columns,
            lines: Vec::new(),
        }
    }

    /// Appends a row, one value per column (a row of another length is a programming error).
    pub fn push(&mut self, row: impl AsRef<[f64]>) {
        let row = row.as_ref();
        assert_eq!(
            row.len(),
            self.header.len(),
            "a table row needs one value per column"
        );
        for (c, &v) in self.columns.iter_mut().zip(row) {
            c.push(v);
        }
        let line = self.lines.last().map_or(self.header_line + 1, |l| l + 1);
        self.lines.push(line);
    }

    /// Column names, in file order.
    pub fn header(&self) -> &[String] {
        &self.header
    }

    /// The columns, in header order.
    pub fn columns(&self) -> &[Vec<f64>] {
        &self.columns
    }

    /// The names and the columns.
    pub fn into_parts(self) -> (Vec<String>, Vec<Vec<f64>>) {
        (self.header, self.columns)
    }

    /// Number of rows.
    pub fn len(&self) -> usize {
        self.lines.len()
    }

    /// Whether the table has no rows.
    pub fn is_empty(&self) -> bool {
        self.lines.is_empty()
    }

    /// The file the table was read from (empty for a built table).
    pub fn path(&self) -> &Path {
        &self.path
    }

    /// Index of the column named `name`, if any.
    pub fn index(&self, name: &str) -> Option<usize> {
        self.header.iter().position(|h| h == name)
    }

    /// The column named `name`, if any.
    pub fn column(&self, name: &str) -> Option<&[f64]> {
        self.index(name).map(|i| self.columns[i].as_slice())
    }

    /// 1-based file line of row `row` (0-based).
    pub fn line(&self, row: usize) -> usize {
        self.lines[row]
    }

    /// The error key of column `col` (0-based): ``column <col+1> `<name>` ``.
    pub fn column_key(&self, col: usize) -> String {
        format!("column {} `{}`", col + 1, self.header[col])
    }

    /// An error at the header line, not tied to a column.
    pub fn header_error(&self, message: impl Into<String>) -> FileError {
        self.error(Some(self.header_line), String::new(), message)
    }

    /// An error at row `row` (0-based) and column `col` (0-based).
    pub fn cell_error(&self, row: usize, col: usize, message: impl Into<String>) -> FileError {
        self.error(Some(self.lines[row]), self.column_key(col), message)
    }

    /// An error about the file as a whole.
    pub fn file_error(&self, message: impl Into<String>) -> FileError {
        FileError::whole_file(&self.path, message)
    }

    fn error(&self, line: Option<usize>, key: String, message: impl Into<String>) -> FileError {
        FileError {
            path: self.path.clone(),
            line,
            key,
            message: message.into(),
        }
    }

    /// Checks that column `col` increases strictly down the table.
    pub fn check_increasing(&self, col: usize) -> Result<(), FileError> {
        let c = &self.columns[col];
        for r in 1..c.len() {
            if c[r] <= c[r - 1] {
                return Err(self.cell_error(
                    r,
                    col,
                    format!(
                        "must increase strictly, but {} follows {} (line {})",
                        c[r],
                        c[r - 1],
                        self.lines[r - 1]
                    ),
                ));
            }
        }
        Ok(())
    }

    /// Reads the CSV file at `path` (see the module documentation).
    pub fn read(path: &Path) -> Result<Table, FileError> {
        let text = read_input(path, MAX_CSV_BYTES, "CSV file")?;
        Table::parse(&text, path)
    }

    /// Parses CSV text as [`Table::read`] does; `path` names the file in errors.
    pub fn parse(text: &str, path: &Path) -> Result<Table, FileError> {
        Table::parse_with(text, path, |_| Ok(()))
    }

    /// Parses CSV text as [`Table::parse`] does, calling `check_header` with the table as soon
    /// as its header is read (no rows yet): a file's schema can refuse its columns before a
    /// bad row elsewhere is reported.
    pub fn parse_with(
        text: &str,
        path: &Path,
        check_header: impl FnOnce(&Table) -> Result<(), FileError>,
    ) -> Result<Table, FileError> {
        let mut reader = csv::ReaderBuilder::new()
            .has_headers(false)
            .trim(csv::Trim::All)
            .flexible(true)
            .from_reader(text.as_bytes());
        // Lines from byte offsets: the csv crate counts no empty lines, and a record's position
        // is where the reader stood before it, ahead of the empty lines it skipped.
        let bytes = text.as_bytes();
        let mut counted = (0usize, 1usize); // (byte offset, its 1-based line)
        let mut line_at = |byte: u64| -> usize {
            let mut byte = (byte as usize).min(bytes.len());
            while byte < bytes.len() && matches!(bytes[byte], b'\n' | b'\r') {
                byte += 1;
            }
            if byte < counted.0 {
                counted = (0, 1);
            }
            counted.1 += bytes[counted.0..byte]
                .iter()
                .filter(|&&b| b == b'\n')
                .count();
            counted.0 = byte;
            counted.1
        };
        // The csv crate's own errors (a malformed quote, bad UTF-8) know their line.
        let csv_error = |e: csv::Error| FileError {
            path: path.to_owned(),
            line: e.position().map(|p| p.line() as usize),
            key: String::new(),
            message: match e.kind() {
                csv::ErrorKind::Utf8 { err, .. } => format!("not UTF-8 text: {err}"),
                _ => e.to_string(),
            },
        };
        // A line of spaces reads as one empty field: it carries no row.
        let blank = |r: &csv::StringRecord| r.len() == 1 && r.get(0) == Some("");
        let mut records = reader.records();
        let header = loop {
            match records.next() {
                None => return Err(FileError::whole_file(path, "empty file: no header row")),
                Some(r) => {
                    let r = r.map_err(csv_error)?;
                    if !blank(&r) {
                        break r;
                    }
                }
            }
        };
        let mut table = Table::new(header.iter().map(str::to_owned).collect());
        table.path = path.to_owned();
        table.header_line = header.position().map_or(1, |p| line_at(p.byte()));
        for (c, name) in table.header.iter().enumerate() {
            if name.is_empty() {
                return Err(table.error(
                    Some(table.header_line),
                    format!("column {}", c + 1),
                    "empty column name in the header",
                ));
            }
            if let Some(first) = table.header[..c].iter().position(|h| h == name) {
                return Err(table.error(
                    Some(table.header_line),
                    table.column_key(c),
                    format!("the header already has this column (column {})", first + 1),
                ));
            }
        }
        check_header(&table)?;
        let columns = table.header.len();
        for record in records {
            let record = record.map_err(csv_error)?;
            if blank(&record) {
                continue;
            }
            let line = record.position().map_or(0, |p| line_at(p.byte()));
            if record.len() != columns {
                return Err(table.error(
                    Some(line),
                    String::new(),
                    format!(
                        "{} fields, but the header has {columns} columns",
                        record.len()
                    ),
                ));
            }
            for (c, field) in record.iter().enumerate() {
                let bad = |what: &str| {
                    table.error(
                        Some(line),
                        table.column_key(c),
                        format!("`{field}` is not {what}"),
                    )
                };
                match field.parse::<f64>() {
                    Ok(v) if v.is_finite() => table.columns[c].push(v),
                    Ok(_) => return Err(bad("a finite number")),
                    Err(_) => return Err(bad("a number")),
                }
            }
            table.lines.push(line);
        }
        Ok(table)
    }

    /// The table as CSV text with 13 significant digits (see [`Table::to_csv_with`]).
    pub fn to_csv(&self) -> Result<String, WriteError> {
        self.to_csv_with(Digits::Thirteen)
    }

    /// The table as CSV text: the header row, then one line per row. Fails, writing nothing,
    /// if a value is not finite.
    pub fn to_csv_with(&self, digits: Digits) -> Result<String, WriteError> {
        for (name, column) in self.header.iter().zip(&self.columns) {
            if let Some(&value) = column.iter().find(|v| !v.is_finite()) {
                return Err(WriteError::NonFinite {
                    column: name.clone(),
                    value,
                });
            }
        }
        let mut w = csv::Writer::from_writer(Vec::new());
        let fail = |e: csv::Error| WriteError::Csv(e.to_string());
        w.write_record(&self.header).map_err(fail)?;
        for r in 0..self.len() {
            w.write_record(self.columns.iter().map(|c| match digits {
                Digits::Thirteen => format!("{:.12e}", c[r]),
                // `{}` prints the shortest decimal that parses back to the same f64.
                Digits::RoundTrip => c[r].to_string(),
            }))
            .map_err(fail)?;
        }
        let bytes = w.into_inner().map_err(|e| WriteError::Csv(e.to_string()))?;
        String::from_utf8(bytes).map_err(|e| WriteError::Csv(e.to_string()))
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn parse(text: &str) -> Result<Table, FileError> {
        Table::parse(text, Path::new("x.csv"))
    }

    #[test]
    fn errors_name_file_line_and_column() {
        let e = parse("").unwrap_err().to_string();
        assert_eq!(e, "x.csv: empty file: no header row");
        let e = parse("t,M1\n0,abc\n").unwrap_err().to_string();
        assert_eq!(e, "x.csv:2: column 2 `M1`: `abc` is not a number");
        let e = parse("t,M1\n0,1\n\n1,NaN\n").unwrap_err().to_string();
        assert_eq!(e, "x.csv:4: column 2 `M1`: `NaN` is not a finite number");
        let e = parse("t,a,t\n").unwrap_err().to_string();
        assert_eq!(
            e,
            "x.csv:1: column 3 `t`: the header already has this column (column 1)"
        );
        let e = parse("t,,a\n").unwrap_err().to_string();
        assert_eq!(e, "x.csv:1: column 2: empty column name in the header");
        let e = parse("t,a\n0,1\n1\n").unwrap_err().to_string();
        assert_eq!(e, "x.csv:3: 1 fields, but the header has 2 columns");
        let t = parse("t,a\n0,1\n0,2\n").unwrap();
        let e = t.check_increasing(0).unwrap_err().to_string();
        assert_eq!(
            e,
            "x.csv:3: column 1 `t`: must increase strictly, but 0 follows 0 (line 2)"
        );
    }

    #[test]
    fn spaces_and_blank_lines_are_allowed_and_lines_are_kept() {
        let t = parse("\n t , a \n0, 1.5\n   \n2 ,-3e-7\n\n").unwrap();
        assert_eq!(t.header(), ["t", "a"]);
        assert_eq!(t.column("a").unwrap(), [1.5, -3e-7]);
        assert_eq!((t.len(), t.line(0), t.line(1)), (2, 3, 5));
        assert!(t.column("b").is_none());
    }

    /// Both digit counts read back as written: round-trip exactly, 13 digits to 5e-13.
    #[test]
    fn written_tables_read_back() {
        let mut t = Table::new(vec!["t".into(), "a".into()]);
        let rows = [[0.0, 1.0 / 3.0], [0.01, -2.25e-7], [1e300, 4e-17]];
        for r in rows {
            t.push(r);
        }
        let exact = Table::parse(&t.to_csv_with(Digits::RoundTrip).unwrap(), Path::new("y"));
        assert_eq!(exact.unwrap().columns(), t.columns());
        let text = t.to_csv().unwrap();
        assert!(
            text.starts_with("t,a\n0.000000000000e0,3.333333333333e-1\n"),
            "{text}"
        );
        let back = Table::parse(&text, Path::new("y")).unwrap();
        for (a, b) in back
            .columns()
            .iter()
            .flatten()
            .zip(t.columns().iter().flatten())
        {
            assert!((a - b).abs() <= 5e-13 * b.abs(), "{a} {b}");
        }
        t.push([1.0, f64::NAN]);
        assert_eq!(
            t.to_csv().unwrap_err().to_string(),
            "refusing to write the non-finite value NaN in column `a`"
        );
    }
}
