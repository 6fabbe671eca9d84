//! Gauge-data files, the free-vibration records of the strain gauges. (Every CSV file is a
//! [`Table`]; trajectory files have their schema in `flex_pmp::formats::trajectory`.)
//!
//! A gauge-data file (the input of `flex identify`, the output of `run-experiment --test`) has
//! a `t` column in seconds, uniformly spaced, and one column per strain gauge in N·m, e.g.
//! `t,M1,M2`. Every value must be a finite number.

use crate::error::Result;
use flex_multibody::file::FileError;
pub use flex_pmp::formats::Table;
use std::path::Path;

/// Relative tolerance of a uniform sample interval: every interval must equal the mean to this
/// (files print times to at least 7 significant digits).
pub const UNIFORM_INTERVAL_TOLERANCE: f64 = 1e-6;

/// The sample interval (s) of a uniformly spaced column `col` of `table` (at least 2 rows,
/// strictly increasing, every interval within [`UNIFORM_INTERVAL_TOLERANCE`] of the mean).
pub fn uniform_interval(table: &Table, col: usize) -> Result<f64, FileError> {
    let t = &table.columns()[col];
    if t.len() < 2 {
        return Err(table.file_error(format!("need at least 2 samples, got {}", t.len())));
    }
    table.check_increasing(col)?;
    let dt = (t[t.len() - 1] - t[0]) / (t.len() - 1) as f64;
    for i in 1..t.len() {
        let d = t[i] - t[i - 1];
        if (d - dt).abs() > UNIFORM_INTERVAL_TOLERANCE * dt {
            return Err(table.cell_error(
                i,
                col,
                format!("not uniformly spaced: {d} s after the previous row, the mean interval is {dt} s"),
            ));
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
    gauge_record(Table::read(path)?)
}

/// The gauge record of a parsed table (see [`read_gauge_record`]).
pub fn gauge_record(table: Table) -> Result<GaugeRecord> {
    let ti = table
        .index("t")
        .ok_or_else(|| table.header_error("no `t` column (time in s) in the header"))?;
    if table.header().len() < 3 {
        return Err(table
            .header_error(format!(
                "need two gauge columns (bending moments in N·m) besides `t`, got {}",
                table.header().len() - 1
            ))
            .into());
    }
    let dt = uniform_interval(&table, ti)?;
    let mut names = Vec::new();
    let mut moments = Vec::new();
    let mut t = Vec::new();
    let (header, columns) = table.into_parts();
    for (i, (h, c)) in header.into_iter().zip(columns).enumerate() {
        if i == ti {
            t = c;
        } else {
            names.push(h);
            moments.push(c);
        }
    }
    Ok(GaugeRecord {
        t,
        dt,
        names,
        moments,
    })
}

impl GaugeRecord {
    /// The record as a gauge-data table: `t`, then the gauges' columns.
    pub fn to_table(&self) -> Table {
        let mut header = vec!["t".to_owned()];
        header.extend(self.names.iter().cloned());
        let mut table = Table::new(header);
        let mut row = Vec::with_capacity(1 + self.moments.len());
        for (i, &t) in self.t.iter().enumerate() {
            row.clear();
            row.push(t);
            row.extend(self.moments.iter().map(|c| c[i]));
            table.push(&row);
        }
        table
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn parse(text: &str) -> Table {
        Table::parse(text, Path::new("x.csv")).unwrap()
    }

    #[test]
    fn rejects_bad_records() {
        let e = gauge_record(parse("t,M1,M2\n0,1,1\n0.01,1,1\n0.03,1,1\n"));
        let e = e.unwrap_err().to_string();
        assert!(
            e.starts_with("x.csv:3: column 1 `t`: not uniformly spaced"),
            "{e}"
        );
        let e = gauge_record(parse("t,M1\n0,1\n0.01,1\n")).unwrap_err();
        assert!(
            e.is_input() && e.to_string().contains("two gauge columns"),
            "{e}"
        );
        let e = gauge_record(parse("M1,M2\n0,1\n")).unwrap_err().to_string();
        assert!(e.contains("no `t` column"), "{e}");
        let r = gauge_record(parse("t, M1, M2\n0,1,2\n0.01,3,4\n0.02,5,6\n")).unwrap();
        assert_eq!(r.names, ["M1", "M2"]);
        assert!((r.dt - 0.01).abs() < 1e-15);
        assert_eq!(r.moments[1], [2.0, 4.0, 6.0]);
    }

    /// A record written as a table reads back as the same record (to the 13 digits written).
    #[test]
    fn record_round_trip() {
        let rec = GaugeRecord {
            t: vec![0.0, 0.01, 0.02],
            dt: 0.01,
            names: vec!["M1".into(), "M2".into()],
            moments: vec![vec![1.5, -2.25e-7, 0.0], vec![3.0, 4.0, 5.0]],
        };
        let text = rec.to_table().to_csv().unwrap();
        assert!(text.starts_with("t,M1,M2\n"), "{text}");
        let back = gauge_record(parse(&text)).unwrap();
        assert_eq!((back.names, back.moments), (rec.names, rec.moments));
        assert!((back.dt - rec.dt).abs() < 1e-15);
    }
}
