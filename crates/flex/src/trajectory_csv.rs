//! Knot CSV files: the joint accelerations of a spline trajectory at the N interior knots of a
//! task (the optimiser's unknowns U, thesis eq. 3.9), as `flex simulate --trajectory FILE` reads
//! them and `flex optimize` writes them (`knots.csv`).
//!
//! Format (documented in `docs/commands.md`): a header `t,<joint>,...` with one column per
//! moving joint of the task, by joint name in any order, then one row per interior knot
//! t_i = i·T/(N+1), i = 1..N, in increasing time; times in s, values in rad/s². Every error
//! names the file, the line and the column, on one line.

use crate::error::{CliError, CliResult};
use crate::output::write_atomic;
use flex_pmp::spline::SplineBasis;
use flex_pmp::task::Task;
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
/// [`flex_pmp::input::SplineInput::new`]. Every problem is a [`CliError::Input`].
pub fn read_knots(path: &Path, task: &Task) -> CliResult<Vec<f64>> {
    let text = std::fs::read_to_string(path)
        .map_err(|e| CliError::Input(format!("{}: cannot read knot file: {e}", path.display())))?;
    parse_knots(&text, path, task)
}

/// Parses knot-file text (see [`read_knots`]); `path` only names the file in messages.
pub fn parse_knots(text: &str, path: &Path, task: &Task) -> CliResult<Vec<f64>> {
    let file = path.display();
    let joints = moving_joint_names(task);
    let m = joints.len();
    let n = task.knots;
    let expected_header = format!("t,{}", joints.join(","));
    let err = |line: u64, what: String| CliError::Input(format!("{file}:{line}: {what}"));

    let mut reader = csv::ReaderBuilder::new()
        .has_headers(false)
        .trim(csv::Trim::All)
        .flexible(true)
        .from_reader(text.as_bytes());
    let mut records = reader.records();

    let header = match records.next() {
        None => {
            return Err(CliError::Input(format!(
                "{file}: empty knot file: expected the header `{expected_header}` and {n} rows"
            )))
        }
        Some(r) => r.map_err(|e| csv_error(path, e))?,
    };
    let header_line = header.position().map_or(1, |p| p.line());
    let names: Vec<&str> = header.iter().collect();
    if names.first() != Some(&"t") {
        return Err(err(
            header_line,
            format!(
                "the first column must be `t` (knot time, s); expected the header `{expected_header}`, got `{}`",
                names.join(",")
            ),
        ));
    }
    // column_of[c]: the file column holding moving joint c.
    let mut column_of: Vec<Option<usize>> = vec![None; m];
    for (col, name) in names.iter().enumerate().skip(1) {
        let Some(c) = joints.iter().position(|j| j == name) else {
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
            return Err(err(
                header_line,
                format!(
                    "column {} `{name}`: joint \"{name}\" {why}; the columns must be `{expected_header}` (any order)",
                    col + 1
                ),
            ));
        };
        if let Some(first) = column_of[c] {
            return Err(err(
                header_line,
                format!(
                    "column {} `{name}`: joint \"{name}\" already has column {}",
                    col + 1,
                    first + 1
                ),
            ));
        }
        column_of[c] = Some(col);
    }
    let missing: Vec<&str> = (0..m)
        .filter(|&c| column_of[c].is_none())
        .map(|c| joints[c])
        .collect();
    if !missing.is_empty() {
        return Err(err(
            header_line,
            format!(
                "no column for moving joint{} {}; expected the header `{expected_header}` (any order)",
                if missing.len() > 1 { "s" } else { "" },
                missing
                    .iter()
                    .map(|j| format!("\"{j}\""))
                    .collect::<Vec<_>>()
                    .join(", ")
            ),
        ));
    }
    let columns = names.len();

    let mut times: Vec<(u64, f64)> = Vec::with_capacity(n);
    let mut values = Vec::with_capacity(n * m);
    for record in records {
        let record = record.map_err(|e| csv_error(path, e))?;
        let line = record.position().map_or(0, |p| p.line());
        if record.len() == 1 && record.get(0) == Some("") {
            // A blank line: CSV writers often end with one; it carries no row.
            continue;
        }
        if record.len() != columns {
            return Err(err(
                line,
                format!(
                    "{} fields, but the header has {columns} columns",
                    record.len()
                ),
            ));
        }
        let number = |col: usize, unit: &str| -> CliResult<f64> {
            let field = record.get(col).unwrap_or_default();
            let name = names[col];
            match field.parse::<f64>() {
                Ok(v) if v.is_finite() => Ok(v),
                Ok(_) => Err(err(
                    line,
                    format!(
                        "column {} `{name}`: `{field}` is not a finite number (of {unit})",
                        col + 1
                    ),
                )),
                Err(_) => Err(err(
                    line,
                    format!(
                        "column {} `{name}`: `{field}` is not a number (of {unit})",
                        col + 1
                    ),
                )),
            }
        };
        let t = number(0, "s")?;
        if let Some(&(prev_line, prev)) = times.last() {
            if t <= prev {
                return Err(err(
                    line,
                    format!(
                        "column 1 `t`: knot times must increase strictly, but {t} s follows {prev} s (line {prev_line})"
                    ),
                ));
            }
        }
        times.push((line, t));
        for &col in column_of.iter().flatten() {
            values.push(number(col, "rad/s²")?);
        }
    }

    let duration = task.duration;
    if times.len() != n {
        return Err(CliError::Input(format!(
            "{file}: {} knot rows, but the task {} has N = {n} interior knots (t_i = i·T/(N+1), T = {duration} s): expected {n} rows",
            times.len(),
            task.path.display()
        )));
    }
    let basis = SplineBasis::new(duration, n)
        .map_err(|e| CliError::Input(format!("{}: {e}", task.path.display())))?;
    for (i, &(line, t)) in times.iter().enumerate() {
        let want = basis.knot_time(i + 1);
        if (t - want).abs() > KNOT_TIME_TOLERANCE * duration {
            return Err(err(
                line,
                format!(
                    "column 1 `t`: knot {} is at {t} s, expected t_{} = {}·T/(N+1) = {want} s (T = {duration} s, N = {n} knots of the task {})",
                    i + 1,
                    i + 1,
                    i + 1,
                    task.path.display()
                ),
            ));
        }
    }
    Ok(values)
}

fn csv_error(path: &Path, e: csv::Error) -> CliError {
    let line = e
        .position()
        .map(|p| format!(":{}", p.line()))
        .unwrap_or_default();
    CliError::Input(format!("{}{line}: {e}", path.display()))
}

/// The knot file text for `task` with knot-major `values` (layout of [`read_knots`]): times
/// exactly the basis's knot times and values with round-trip precision, so reading it back gives
/// the same numbers bit for bit.
// Used by `flex optimize` (its knots.csv) and the tests; `flex simulate` only reads.
#[allow(dead_code)]
pub fn knots_csv(task: &Task, values: &[f64]) -> CliResult<String> {
    let joints = moving_joint_names(task);
    let (m, n) = (joints.len(), task.knots);
    if values.len() != n * m {
        return Err(CliError::Failed(format!(
            "knot values: expected {n} knots × {m} joints = {} values, got {}",
            n * m,
            values.len()
        )));
    }
    if let Some(v) = values.iter().find(|v| !v.is_finite()) {
        return Err(CliError::Failed(format!(
            "knot values: refusing to write the non-finite value {v}"
        )));
    }
    let basis = SplineBasis::new(task.duration, n)
        .map_err(|e| CliError::Failed(format!("{}: {e}", task.path.display())))?;
    let mut text = format!("t,{}\n", joints.join(","));
    for k in 0..n {
        // `{}` prints the shortest decimal that parses back to the same f64.
        text.push_str(&basis.knot_time(k + 1).to_string());
        for v in &values[k * m..(k + 1) * m] {
            text.push(',');
            text.push_str(&v.to_string());
        }
        text.push('\n');
    }
    Ok(text)
}

/// Writes the knot file for `task` atomically (see [`knots_csv`]).
#[allow(dead_code)]
pub fn write_knots(path: &Path, task: &Task, values: &[f64]) -> CliResult {
    write_atomic(path, knots_csv(task, values)?.as_bytes())
}

#[cfg(test)]
mod tests {
    use super::*;
    use flex_pmp::task::parse_task;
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

    fn parse(text: &str) -> CliResult<Vec<f64>> {
        parse_knots(text, Path::new("k.csv"), &small_task())
    }

    fn message(r: CliResult<Vec<f64>>) -> String {
        match r {
            Err(CliError::Input(m)) => m,
            other => panic!("expected an input error, got {other:?}"),
        }
    }

    #[test]
    fn written_file_reads_back_bit_for_bit_in_chain_order() {
        let task = small_task();
        let values = [0.1, -0.2, 1.0 / 3.0, 4e-17, -5.5, 6.0];
        let text = knots_csv(&task, &values).unwrap();
        assert!(text.starts_with("t,shoulder,elbow\n"), "{text}");
        let back = parse_knots(&text, Path::new("k.csv"), &task).unwrap();
        assert_eq!(back, values);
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
        let m = message(parse("t,shoulder,elbow,wrist\n"));
        assert!(
            m.starts_with("k.csv:1: column 4 `wrist`: joint \"wrist\" is not a joint"),
            "{m}"
        );
        let m = message(parse("t,shoulder,elbow,elbow\n"));
        assert!(
            m.contains("column 4 `elbow`: joint \"elbow\" already has column 3"),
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
