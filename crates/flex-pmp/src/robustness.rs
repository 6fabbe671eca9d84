//! Robustness to model error: trajectories planned on a task's nominal model, evaluated on
//! models with one parameter changed ([`flex_multibody::params::Sweep`]).
//!
//! Each variant is a task of its own: the same start, goal, duration and weights α, β, γ on the
//! changed model, so its costs are what that model measures — its own stiffness in the strain
//! and final terms, its own E = M L²/T² — and the nominal variant reproduces the nominal costs.

use crate::input::JointInput;
use crate::problem::{Costs, Problem};
use crate::simulate::{costs, integrator_options, simulate, SimError};
use flex_cvode::Integrator;
use flex_multibody::params::{ParamError, Sweep};
use flex_multibody::DynamicsError;

/// Why the variants of a sweep cannot be built or evaluated.
#[derive(Debug, thiserror::Error)]
pub enum RobustnessError {
    #[error(transparent)]
    Param(#[from] ParamError),
    #[error("a changed model: {0}")]
    Dynamics(#[from] DynamicsError),
    #[error("{name} = {value}: {source}")]
    Simulation {
        name: String,
        value: f64,
        #[source]
        source: SimError,
    },
}

/// The variants of `problem` over `sweep`: one problem per relative change, in its order.
pub fn variants(problem: &Problem, sweep: &Sweep) -> Result<Vec<Problem>, RobustnessError> {
    sweep
        .models(&problem.task.model)?
        .into_iter()
        .map(|model| {
            let mut task = problem.task.clone();
            task.model = model;
            Ok(Problem::new(task)?)
        })
        .collect()
}

/// Forwards a borrowed (possibly unsized) input, so that trait objects can be simulated.
struct Borrowed<'a, I: ?Sized>(&'a I);

impl<I: JointInput + ?Sized> JointInput for Borrowed<'_, I> {
    fn accel(&self, t: f64, u: &mut [f64]) {
        self.0.accel(t, u)
    }
    fn breakpoints(&self) -> Vec<f64> {
        self.0.breakpoints()
    }
    fn polynomial_degree(&self) -> Option<usize> {
        self.0.polynomial_degree()
    }
}

/// The costs of `input` on each variant of `sweep` (from [`variants`]), in the sweep's order.
pub fn evaluate<I: JointInput + ?Sized>(
    variants: &[Problem],
    sweep: &Sweep,
    input: &I,
) -> Result<Vec<Costs>, RobustnessError> {
    let input = Borrowed(input);
    let values = sweep.values();
    variants
        .iter()
        .zip(values)
        .map(|(p, value)| {
            let fail = |source| RobustnessError::Simulation {
                name: sweep.name.clone(),
                value,
                source,
            };
            let mut integrator = Integrator::new(p.model.n_state(), integrator_options(p))
                .map_err(|e| fail(e.into()))?;
            let solution = simulate(p, &input, &mut integrator).map_err(fail)?;
            Ok(costs(p, &solution, &input))
        })
        .collect()
}

/// `v` with six significant digits and no trailing zeros (537.6, 672, 0.0025).
fn short(v: f64) -> String {
    let digits = 5 - v.abs().log10().floor().clamp(-12.0, 5.0) as i32;
    let s = format!("{:.*}", digits.max(0) as usize, v);
    if s.contains('.') {
        s.trim_end_matches('0').trim_end_matches('.').to_owned()
    } else {
        s
    }
}

/// One trajectory's costs over a sweep.
#[derive(Debug, Clone, PartialEq, serde::Serialize)]
pub struct RobustnessRow {
    /// The trajectory's name.
    pub name: String,
    /// Its costs on each variant, in the sweep's order.
    pub costs: Vec<Costs>,
    /// The largest Strain over the variants.
    pub worst_strain: f64,
    /// The largest Total over the variants.
    pub worst_total: f64,
}

/// Every trajectory's costs over one sweep: the robustness table of `flex compare --perturb`
/// (compare.md's section and compare.json's `robustness` entries).
#[derive(Debug, Clone, PartialEq, serde::Serialize)]
pub struct RobustnessTable {
    /// The swept parameter, `<joint>.<parameter>`.
    pub parameter: String,
    /// Its unit.
    pub unit: &'static str,
    /// Its nominal value.
    pub nominal: f64,
    /// The relative changes (fractions).
    pub relative: Vec<f64>,
    /// The parameter's values, one per change.
    pub values: Vec<f64>,
    /// One row per trajectory.
    pub trajectories: Vec<RobustnessRow>,
}

impl RobustnessTable {
    /// An empty table for `sweep`.
    pub fn new(sweep: &Sweep) -> Self {
        RobustnessTable {
            parameter: sweep.name.clone(),
            unit: sweep.param.kind.unit(),
            nominal: sweep.nominal,
            relative: sweep.relative.clone(),
            values: sweep.values(),
            trajectories: Vec::new(),
        }
    }

    /// Adds a trajectory's costs over the sweep (from [`evaluate`]).
    pub fn push(&mut self, name: &str, costs: Vec<Costs>) {
        let (worst_strain, worst_total) = costs.iter().fold((0.0_f64, 0.0_f64), |(s, t), c| {
            (s.max(c.strain), t.max(c.total))
        });
        self.trajectories.push(RobustnessRow {
            name: name.to_owned(),
            costs,
            worst_strain,
            worst_total,
        });
    }

    /// The table as a Markdown section: a heading, then Strain and Total of every trajectory on
    /// every variant with the worst case of each.
    pub fn markdown(&self) -> String {
        let changes: Vec<String> = self
            .relative
            .iter()
            .zip(&self.values)
            .map(|(r, v)| {
                if *r == 0.0 {
                    format!("0 ({})", short(*v))
                } else {
                    let sign = if *r > 0.0 { "+" } else { "" };
                    format!("{sign}{} % ({})", short(100.0 * r), short(*v))
                }
            })
            .collect();
        let mut md = format!(
            "\n## Robustness: {} (nominal {} {})\n\nEvery trajectory as planned on the nominal model, simulated on the model with {} changed (its value in brackets); costs as that model measures them.\n",
            self.parameter,
            short(self.nominal),
            self.unit,
            self.parameter
        );
        for (what, pick, worst) in [
            (
                "Strain",
                (|c: &Costs| c.strain) as fn(&Costs) -> f64,
                "worst strain",
            ),
            ("Total", |c: &Costs| c.total, "worst total"),
        ] {
            md.push_str(&format!(
                "\n{what}:\n\n| Trajectory | {} | {worst} |\n|---|{}---|\n",
                changes.join(" | "),
                "---|".repeat(changes.len())
            ));
            for row in &self.trajectories {
                let cells: Vec<String> = row
                    .costs
                    .iter()
                    .map(|c| format!("{:.3e}", pick(c)))
                    .collect();
                let w = row.costs.iter().map(pick).fold(0.0_f64, f64::max);
                md.push_str(&format!(
                    "| {} | {} | {w:.3e} |\n",
                    row.name,
                    cells.join(" | ")
                ));
            }
        }
        md
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn short_numbers_keep_six_digits() {
        for (v, s) in [
            (537.6, "537.6"),
            (672.0, "672"),
            (604.8000000000001, "604.8"),
            (74.79163, "74.7916"),
            (0.0025, "0.0025"),
            (-20.0, "-20"),
            (123456.7, "123457"),
        ] {
            assert_eq!(short(v), s, "{v}");
        }
    }
}
