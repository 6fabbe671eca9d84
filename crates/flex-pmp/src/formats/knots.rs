//! Knot files: the joint accelerations of a spline trajectory at the N interior knots of a
//! task (the optimiser's unknowns U, thesis eq. 3.9), as `flex simulate --trajectory FILE`
//! reads them and `flex optimize` writes them (`knots.csv`).
//!
//! Format (documented in `docs/commands.md`): a header `t,<joint>,...` with one column per
//! moving joint of the task, by joint name in any order, then one row per interior knot
//! t_i = i·T/(N+1), i = 1..N, in increasing time; times in s, values in rad/s². Values are
//! written with round-trip precision, so a file read back gives the same numbers bit for bit.

use super::table::{Digits, Table};
use super::WriteError;
use crate::spline::SplineBasis;
use crate::task::Task;
use flex_multibody::file::limits::{read_input, MAX_CSV_BYTES};
use flex_multibody::file::FileError;
use std::path::Path;

/// How far (relative to T) a knot time may be from i·T/(N+1): far above the ~1e-16·T of a time
/// printed with round-trip precision, far below the knot spacing T/(N+1) of any sane N, so a
/// file made for another duration or knot count is always caught.
pub const KNOT_TIME_TOLERANCE: f64 = 1e-9;

/// Names of the task's moving joints in chain order: the value columns of a knot file, and
/// the channel order of the knot-major values.
pub fn moving_joint_names(task: &Task) -> Vec<&str> {
    task.moving_joints()
        .into_iter()
        .map(|i| task.model.joints[i].name.as_str())
        .collect()
}

/// Reads the knot file at `path` for `task`: knot-major values (`values[k·m + c]` = moving joint
/// c, in chain order, at knot t_{k+1}; rad/s²), the layout of
/// [`crate::input::SplineInput::new`].
pub fn read_knots(path: &Path, task: &Task) -> Result<Vec<f64>, FileError> {
    let text = read_input(path, MAX_CSV_BYTES, "knot file")?;
    parse_knots(&text, path, task)
}

/// Parses knot-file text (see [`read_knots`]); `path` only names the file in messages.
pub fn parse_knots(text: &str, path: &Path, task: &Task) -> Result<Vec<f64>, FileError> {
    let joints = moving_joint_names(task);
    let n = task.knots;
    let expected_header = format!("t,{}", joints.join(","));
    if text.trim().is_empty() {
        return Err(FileError::whole_file(
            path,
            format!("empty knot file: expected the header `{expected_header}` and {n} rows"),
        ));
    }
    let header_ok = |table: &Table| -> Result<(), FileError> {
        let names = table.header();
        if names.first().map(String::as_str) != Some("t") {
            return Err(table.header_error(format!(
                "the first column must be `t` (knot time, s); expected the header `{expected_header}`, got `{}`",
                names.join(",")
            )));
        }
        for (col, name) in names.iter().enumerate().skip(1) {
            if !joints.contains(&name.as_str()) {
                let locked = task
                    .model
                    .joints
                    .iter()
                    .zip(&task.locked)
                    .any(|(j, &l)| l && j.name == *name);
                let why = if locked {
                    "is locked in this task, so it has no input".to_owned()
                } else {
                    format!("is not a joint of the model {}", task.model_path.display())
                };
                return Err(FileError {
                    key: table.column_key(col),
                    ..table.header_error(format!(
                        "joint \"{name}\" {why}; the columns must be `{expected_header}` (any order)"
                    ))
                });
            }
        }
        let missing: Vec<String> = joints
            .iter()
            .filter(|j| table.index(j).is_none())
            .map(|j| format!("\"{j}\""))
            .collect();
        if !missing.is_empty() {
            return Err(table.header_error(format!(
                "no column for moving joint{} {}; expected the header `{expected_header}` (any order)",
                if missing.len() > 1 { "s" } else { "" },
                missing.join(", ")
            )));
        }
        Ok(())
    };
    let table = Table::parse_with(text, path, header_ok)?;
    // column_of[c]: the file column holding moving joint c (every one has a column now).
    let column_of: Vec<usize> = joints.iter().filter_map(|j| table.index(j)).collect();

    let times = &table.columns()[0];
    for r in 1..times.len() {
        if times[r] <= times[r - 1] {
            return Err(table.cell_error(
                r,
                0,
                format!(
                    "knot times must increase strictly, but {} s follows {} s (line {})",
                    times[r],
                    times[r - 1],
                    table.line(r - 1)
                ),
            ));
        }
    }
    let duration = task.duration;
    if times.len() != n {
        return Err(table.file_error(format!(
            "{} knot rows, but the task {} has N = {n} interior knots (t_i = i·T/(N+1), T = {duration} s): expected {n} rows",
            times.len(),
            task.path.display()
        )));
    }
    let basis = SplineBasis::new(duration, n)
        .map_err(|e| FileError::whole_file(&task.path, e.to_string()))?;
    for (i, &t) in times.iter().enumerate() {
        let want = basis.knot_time(i + 1);
        if (t - want).abs() > KNOT_TIME_TOLERANCE * duration {
            return Err(table.cell_error(
                i,
                0,
                format!(
                    "knot {} is at {t} s, expected t_{} = {}·T/(N+1) = {want} s (T = {duration} s, N = {n} knots of the task {})",
                    i + 1,
                    i + 1,
                    i + 1,
                    task.path.display()
                ),
            ));
        }
    }
    let columns = table.columns();
    Ok((0..n)
        .flat_map(|k| column_of.iter().map(move |&col| columns[col][k]))
        .collect())
}

/// The knot table for `task` with knot-major `values` (layout of [`read_knots`]): times
/// exactly the basis's knot times.
pub fn knots_table(task: &Task, values: &[f64]) -> Result<Table, WriteError> {
    let joints = moving_joint_names(task);
    let (m, n) = (joints.len(), task.knots);
    if values.len() != n * m {
        return Err(WriteError::Shape {
            what: format!("knot values ({n} knots × {m} joints)"),
            expected: n * m,
            got: values.len(),
        });
    }
    let basis = SplineBasis::new(task.duration, n)?;
    let mut header = vec!["t".to_owned()];
    header.extend(joints.iter().map(|&j| j.to_owned()));
    let mut table = Table::new(header);
    let mut row = Vec::with_capacity(m + 1);
    for k in 0..n {
        row.clear();
        row.push(basis.knot_time(k + 1));
        row.extend_from_slice(&values[k * m..(k + 1) * m]);
        table.push(&row);
    }
    Ok(table)
}

/// The knot file text for `task` with knot-major `values` (see [`knots_table`]), with
/// round-trip precision, so reading it back gives the same numbers bit for bit.
pub fn knots_csv(task: &Task, values: &[f64]) -> Result<String, WriteError> {
    knots_table(task, values)?.to_csv_with(Digits::RoundTrip)
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::task::parse_task;
    use std::path::PathBuf;

    fn tasks_dir() -> PathBuf {
        PathBuf::from(env!("CARGO_MANIFEST_DIR")).join("../../tasks")
    }

    /// testbed-task1 with N shrunk to 3 knots, so files can be written by hand.
    fn small_task() -> Task {
        let path = tasks_dir().join("testbed-task1.toml");
        let text = std::fs::read_to_string(&path).unwrap();
        let text = text.replace("knots = 400", "knots = 3");
        parse_task(&text, &path).unwrap()
    }

    fn parse(text: &str) -> Result<Vec<f64>, FileError> {
        parse_knots(text, Path::new("k.csv"), &small_task())
    }

    fn message(r: Result<Vec<f64>, FileError>) -> String {
        r.expect_err("expected an error").to_string()
    }

    #[test]
    fn written_file_reads_back_bit_for_bit_in_chain_order() {
        let task = small_task();
        let values = [0.1, -0.2, 1.0 / 3.0, 4e-17, -5.5, 6.0];
        let text = knots_csv(&task, &values).unwrap();
        assert!(text.starts_with("t,shoulder,elbow\n"), "{text}");
        let back = parse_knots(&text, Path::new("k.csv"), &task).unwrap();
        assert_eq!(back, values);
        let short = knots_csv(&task, &values[1..]).unwrap_err().to_string();
        assert!(short.contains("expected 6 values, got 5"), "{short}");
        let nan = knots_csv(&task, &[f64::NAN; 6]).unwrap_err().to_string();
        assert!(nan.contains("non-finite value NaN"), "{nan}");
    }

    #[test]
    fn columns_in_any_order_map_to_chain_order() {
        // T = 4 s, N = 3: knots at 1, 2, 3 s.
        let m = message(parse("elbow,t,shoulder\n"));
        assert!(
            m.starts_with("k.csv:1: the first column must be `t`"),
            "{m}"
        );
        let v = parse("t, elbow ,shoulder\n1,10,1\n2,20,2\n3.0000000001,30,3\n").unwrap();
        assert_eq!(v, [1.0, 10.0, 2.0, 20.0, 3.0, 30.0]);
    }

    #[test]
    fn errors_name_line_column_and_expectation() {
        let m = message(parse(""));
        assert!(
            m.starts_with("k.csv: empty knot file") && m.contains("t,shoulder,elbow"),
            "{m}"
        );
        let m = message(parse("t,shoulder\n1,0\n2,0\n3,0\n"));
        assert!(
            m.starts_with("k.csv:1: no column for moving joint \"elbow\""),
            "{m}"
        );
        // The header is checked before the rows: a column too many is named as such.
        let m = message(parse("t,shoulder,elbow,wrist\n1,0,0\n"));
        assert!(
            m.starts_with("k.csv:1: column 4 `wrist`: joint \"wrist\" is not a joint"),
            "{m}"
        );
        let m = message(parse("t,shoulder,elbow,elbow\n"));
        assert!(
            m.contains("column 4 `elbow`: the header already has this column (column 3)"),
            "{m}"
        );
        let m = message(parse("t,shoulder,elbow\n1,0,0\n2,NaN,0\n3,0,0\n"));
        assert!(
            m.starts_with("k.csv:3: column 2 `shoulder`: `NaN` is not a finite number"),
            "{m}"
        );
        let m = message(parse("t,shoulder,elbow\n1,0,0\n2,0,x\n3,0,0\n"));
        assert!(
            m.starts_with("k.csv:3: column 3 `elbow`: `x` is not a number"),
            "{m}"
        );
        let m = message(parse("t,shoulder,elbow\n1,0,0\n3,0,0\n2,0,0\n"));
        assert!(
            m.starts_with("k.csv:4: column 1 `t`: knot times must increase strictly"),
            "{m}"
        );
        let m = message(parse("t,shoulder,elbow\n1,0,0\n2,0\n3,0,0\n"));
        assert!(
            m.starts_with("k.csv:3: 2 fields, but the header has 3 columns"),
            "{m}"
        );
        let m = message(parse("t,shoulder,elbow\n1,0,0\n2,0,0\n"));
        assert!(
            m.contains("2 knot rows") && m.contains("expected 3 rows"),
            "{m}"
        );
        let m = message(parse("t,shoulder,elbow\n1,0,0\n2.01,0,0\n3,0,0\n"));
        assert!(
            m.starts_with("k.csv:3: column 1 `t`: knot 2 is at 2.01 s, expected t_2"),
            "{m}"
        );
        assert!(m.contains("= 2 s"), "{m}");
    }

    #[test]
    fn a_locked_joint_column_is_named_as_locked() {
        let path = tasks_dir().join("laura-sara.toml");
        let task = parse_task(&std::fs::read_to_string(&path).unwrap(), &path).unwrap();
        let names = moving_joint_names(&task);
        let locked = task
            .model
            .joints
            .iter()
            .zip(&task.locked)
            .find(|(_, &l)| l)
            .map(|(j, _)| j.name.clone())
            .unwrap();
        let text = format!("t,{},{locked}\n", names.join(","));
        let m = message(parse_knots(&text, Path::new("k.csv"), &task));
        assert!(m.contains(&format!("joint \"{locked}\" is locked")), "{m}");
    }
}
