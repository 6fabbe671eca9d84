//! The quintic (eq. 4.1) on all six benchmark tasks against the independent reference
//! (`tests/reference/`: another implementation's Lagrange equations, built symbolically and
//! integrated by CVODES Adams at rtol 1e-11, atol 1e-13; see `tests/reference/README.md`): the
//! costs of J, the strain energy along the motion and the joint motion.
//!
//! Elastic coordinates are not compared: the reference may orient a deflection or slope
//! opposite to ours. The strain energy, the joint motion and the costs do not depend on that.
//! The reference shares no code with `flex`, so a wrong mass matrix, stiffness, gravity term
//! or objective weight here shows up as a difference (docs/method.md, "How the tests catch a
//! wrong model").

mod common;

use common::{root, TASKS};
use flex_cvode::Integrator;
use flex_pmp::input::QuinticInput;
use flex_pmp::problem::Problem;
use flex_pmp::simulate::{costs, integrator_options, simulate};
use std::path::Path;

/// Costs: relative agreement required. With both integrations at rtol 1e-11 the measured
/// differences are ≤ 1.2e-6 (testbed-task2's Final, 1.7e-9 in absolute terms, set by the final
/// elastic state of ~1e-7 m: the integration error of both sides); the others ≤ 2e-9.
const COST_TOL: f64 = 1e-5;
/// Strain energy: agreement required at every reference sample, relative to the task's peak
/// strain energy (measured ≤ 5e-10).
const STRAIN_TOL: f64 = 1e-4;
/// Joint angles (rad) and rates (rad/s): both sides integrate the same closed-form u = q̈, so
/// they differ by integration error alone (measured ≤ 1.3e-12).
const JOINT_TOL: f64 = 1e-9;

/// The task, integrated at the reference's tolerances: the comparison is of the model, so the
/// integration error of both sides must be far below the tolerances above (at the tasks'
/// default rtol 1e-8, testbed-task2's tiny Final differs by 3.7e-5 relative).
fn problem(name: &str) -> Problem {
    let mut p = common::problem(name);
    p.task.integrator.rtol = 1e-11;
    p.task.integrator.atol = 1e-13;
    p
}

/// A reference time series: column names and rows of numbers.
struct Series {
    header: Vec<String>,
    rows: Vec<Vec<f64>>,
}

impl Series {
    fn read(path: &Path) -> Series {
        let text = std::fs::read_to_string(path).unwrap_or_else(|e| panic!("{path:?}: {e}"));
        let mut lines = text.lines();
        let header = lines
            .next()
            .unwrap()
            .split(',')
            .map(str::to_owned)
            .collect();
        let rows = lines
            .map(|l| l.split(',').map(|v| v.parse::<f64>().unwrap()).collect())
            .collect();
        Series { header, rows }
    }

    /// Indices of the columns whose name starts with `prefix`, in file order.
    fn columns(&self, prefix: &str) -> Vec<usize> {
        (0..self.header.len())
            .filter(|&i| self.header[i].starts_with(prefix))
            .collect()
    }

    fn column(&self, name: &str) -> usize {
        self.header.iter().position(|h| h == name).unwrap()
    }
}

#[test]
fn quintic_matches_the_reference_on_every_task() {
    let path = root().join("tests/reference/reference.json");
    let reference: serde_json::Value =
        serde_json::from_str(&std::fs::read_to_string(path).unwrap()).unwrap();
    for name in TASKS {
        let p = problem(name);
        let input = QuinticInput::new(&p).unwrap();
        let mut integ = Integrator::new(p.model.n_state(), integrator_options(&p)).unwrap();
        let sol = simulate(&p, &input, &mut integ).unwrap();

        let c = costs(&p, &sol, &input);
        let r = &reference["polynomial"][name]["costs"];
        for (key, got) in [
            ("Final", c.final_),
            ("Strain", c.strain),
            ("Inputs", c.inputs),
            ("Total", c.total),
        ] {
            let e = r[key].as_f64().unwrap();
            let rel = (got - e).abs() / e;
            eprintln!("{name} {key}: {got:.10e} vs reference {e:.10e} (rel {rel:.1e})");
            assert!(
                rel <= COST_TOL,
                "{name} {key}: {got} vs {e} (rel {rel:.2e})"
            );
        }

        // The reference rows: t, then the moving joints' q and q̇ in chain order, then the
        // strain energy of the beams (J).
        let series = Series::read(&root().join(format!("tests/reference/polynomial/{name}.csv")));
        let (q_cols, qd_cols) = (series.columns("q_"), series.columns("qdot_"));
        assert_eq!(q_cols.len(), p.moving.len(), "{name}: moving joints");
        assert_eq!(qd_cols.len(), p.moving.len(), "{name}: moving joints");
        let se = series.column("strain_energy");
        let peak = series.rows.iter().map(|r| r[se]).fold(0.0, f64::max);
        let nc = p.model.n_coords();
        let mut x = vec![0.0; p.model.n_state()];
        let mut ws = p.workspace();
        let (mut strain_diff, mut joint_diff): (f64, f64) = (0.0, 0.0);
        for row in &series.rows {
            sol.eval(row[0], &mut x);
            let e = p.model.energy(&mut ws, &x[..nc], &x[nc..]).unwrap();
            strain_diff = strain_diff.max((e.strain - row[se]).abs() / peak);
            for (k, &j) in p.moving.iter().enumerate() {
                joint_diff = joint_diff
                    .max((x[j] - row[q_cols[k]]).abs())
                    .max((x[nc + j] - row[qd_cols[k]]).abs());
            }
        }
        eprintln!(
            "{name}: {} samples, strain energy differs by ≤ {strain_diff:.1e} of its peak \
             {peak:.4e} J; joints by ≤ {joint_diff:.1e}",
            series.rows.len()
        );
        assert!(
            strain_diff <= STRAIN_TOL,
            "{name}: strain energy differs by {strain_diff:.2e} of the peak"
        );
        assert!(
            joint_diff <= JOINT_TOL,
            "{name}: joints differ by {joint_diff:.2e}"
        );
    }
}
