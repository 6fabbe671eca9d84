//! CSV records of numbers with a header row: trajectories, experiment logs and vibration data.
//!
//! A gauge-data file (the input of `flex identify`, the output of `run-experiment --test`) has
//! a `t` column in seconds, uniformly spaced, and one column per strain gauge in N·m, e.g.
//! `t,M1,M2`. Every value must be a finite number.

use crate::error::{input, Result};
use std::path::Path;

/// A table of named f64 columns.
#[derive(Debug, Clone, PartialEq)]
pub struct Table {
    /// Column names from the header row.
    pub header: Vec<String>,
    /// Columns, each as long as the table.
    pub columns: Vec<Vec<f64>>,
}

impl Table {
    /// Number of rows.
    pub fn len(&self) -> usize {
        self.columns.first().map_or(0, Vec::len)
    }

    /// Whether the table has no rows.
    pub fn is_empty(&self) -> bool {
        self.len() == 0
    }

    /// The column named `name`, if any.
    pub fn column(&self, name: &str) -> Option<&[f64]> {
        self.header
            .iter()
            .position(|h| h == name)
            .map(|i| self.columns[i].as_slice())
    }
}

/// Reads a CSV file of numbers with a header row; every cell must parse as a finite number.
/// Errors name the file, and the row (1-based, counting the header as row 1) and column.
pub fn read_table(path: &Path) -> Result<Table> {
    let text = std::fs::read_to_string(path)
        .map_err(|e| input(format!("{}: cannot read: {e}", path.display())))?;
    parse_table(&text, path)
}

/// Parses CSV text as [`read_table`] does; `path` is used in messages.
pub fn parse_table(text: &str, path: &Path) -> Result<Table> {
    let p = path.display();
    let mut rdr = csv::ReaderBuilder::new()
        .trim(csv::Trim::All)
        .from_reader(text.as_bytes());
    let header: Vec<String> = rdr
        .headers()
        .map_err(|e| input(format!("{p}: cannot read the header row: {e}")))?
        .iter()
        .map(str::to_owned)
        .collect();
    if header.is_empty() || header.iter().all(String::is_empty) {
        return Err(input(format!("{p}: no header row")));
    }
    for (i, h) in header.iter().enumerate() {
        if header[..i].contains(h) {
            return Err(input(format!(
                "{p}: column `{h}` appears twice in the header"
            )));
        }
    }
    let mut columns = vec![Vec::new(); header.len()];
    for (r, rec) in rdr.records().enumerate() {
        let row = r + 2;
        let rec = rec.map_err(|e| input(format!("{p}: row {row}: {e}")))?;
        for (c, cell) in rec.iter().enumerate() {
            let v: f64 = cell.parse().map_err(|_| {
                input(format!(
                    "{p}: row {row}, column `{}`: `{cell}` is not a number",
                    header[c]
                ))
            })?;
            if !v.is_finite() {
                return Err(input(format!(
                    "{p}: row {row}, column `{}`: {cell} is not a finite number",
                    header[c]
                )));
            }
            columns[c].push(v);
        }
    }
    Ok(Table { header, columns })
}

/// Checks that `t` (s) increases strictly; returns an error naming `path` and the row.
pub fn check_increasing(t: &[f64], path: &Path) -> Result<()> {
    for i in 1..t.len() {
        if t[i] <= t[i - 1] {
            return Err(input(format!(
                "{}: the `t` column must increase strictly, but row {} has t = {} after {}",
                path.display(),
                i + 2,
                t[i],
                t[i - 1]
            )));
        }
    }
    Ok(())
}

/// The sample interval (s) of a uniformly spaced `t` column: every interval must equal the
/// mean to 1e-6 relative (files print times to at least 7 significant digits).
pub fn uniform_interval(t: &[f64], path: &Path) -> Result<f64> {
    if t.len() < 2 {
        return Err(input(format!(
            "{}: need at least 2 samples, got {}",
            path.display(),
            t.len()
        )));
    }
    check_increasing(t, path)?;
    let dt = (t[t.len() - 1] - t[0]) / (t.len() - 1) as f64;
    for i in 1..t.len() {
        let d = t[i] - t[i - 1];
        if (d - dt).abs() > 1e-6 * dt {
            return Err(input(format!(
                "{}: the `t` column is not uniformly spaced: row {} is {d} s after the previous one, the mean interval is {dt} s",
                path.display(),
                i + 2
            )));
        }
    }
    Ok(dt)
}

/// A free-vibration record: uniform times and the gauge moments.
#[derive(Debug, Clone, PartialEq)]
pub struct GaugeRecord {
    /// Times, s, uniformly spaced.
    pub t: Vec<f64>,
    /// Sample interval, s.
    pub dt: f64,
    /// Gauge column names (header order).
    pub names: Vec<String>,
    /// Bending moments per gauge, N·m.
    pub moments: Vec<Vec<f64>>,
}

/// Reads a gauge-data file: a `t` column (uniform, s) and at least two gauge columns (N·m).
pub fn read_gauge_record(path: &Path) -> Result<GaugeRecord> {
    gauge_record(read_table(path)?, path)
}

/// The gauge record of a parsed table (see [`read_gauge_record`]).
pub fn gauge_record(table: Table, path: &Path) -> Result<GaugeRecord> {
    let ti = table.header.iter().position(|h| h == "t").ok_or_else(|| {
        input(format!(
            "{}: no `t` column (time in s) in the header",
            path.display()
        ))
    })?;
    let mut names = Vec::new();
    let mut moments = Vec::new();
    let mut t = Vec::new();
    for (i, (h, c)) in table.header.into_iter().zip(table.columns).enumerate() {
        if i == ti {
            t = c;
        } else {
            names.push(h);
            moments.push(c);
        }
    }
    if names.len() < 2 {
        return Err(input(format!(
            "{}: need two gauge columns (bending moments in N·m) besides `t`, got {}",
            path.display(),
            names.len()
        )));
    }
    let dt = uniform_interval(&t, path)?;
    Ok(GaugeRecord {
        t,
        dt,
        names,
        moments,
    })
}

/// Writes a table as CSV text (times and values with 12 significant digits).
pub fn to_csv(header: &[String], rows: impl Iterator<Item = Vec<f64>>) -> String {
    let mut s = header.join(",");
    s.push('\n');
    for r in rows {
        let cells: Vec<String> = r.iter().map(|v| format!("{v:.12e}")).collect();
        s.push_str(&cells.join(","));
        s.push('\n');
    }
    s
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn rejects_bad_files() {
        let p = Path::new("x.csv");
        assert!(parse_table("t,M1\n0,abc\n", p)
            .unwrap_err()
            .to_string()
            .contains("row 2"));
        assert!(parse_table("t,M1\n0,NaN\n", p)
            .unwrap_err()
            .to_string()
            .contains("finite"));
        assert!(parse_table("t,t\n0,1\n", p).is_err());
        let nonuniform = parse_table("t,M1,M2\n0,1,1\n0.01,1,1\n0.03,1,1\n", p).unwrap();
        assert!(gauge_record(nonuniform, p)
            .unwrap_err()
            .to_string()
            .contains("uniformly"));
        let one_gauge = parse_table("t,M1\n0,1\n0.01,1\n", p).unwrap();
        assert!(gauge_record(one_gauge, p).is_err());
        let ok = parse_table("t, M1, M2\n0,1,2\n0.01,3,4\n0.02,5,6\n", p).unwrap();
        let r = gauge_record(ok, p).unwrap();
        assert_eq!(r.names, ["M1", "M2"]);
        assert!((r.dt - 0.01).abs() < 1e-15);
        assert_eq!(r.moments[1], [2.0, 4.0, 6.0]);
    }

    #[test]
    fn csv_round_trip() {
        let text = to_csv(
            &["t".into(), "a".into()],
            [vec![0.0, 1.5], vec![0.01, -2.25e-7]].into_iter(),
        );
        let t = parse_table(&text, Path::new("y.csv")).unwrap();
        assert_eq!(t.column("a").unwrap(), [1.5, -2.25e-7]);
    }
}
