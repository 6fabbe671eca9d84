//! Robust trajectories (`[robust]` in a task, `--robust` on the command line): the optimiser
//! minimises the mean J over a set of model variants instead of J on the nominal model
//! (docs/method.md §10).
//!
//! The variants are the models of one or more one-parameter sweeps
//! ([`flex_multibody::params::Sweep`], `<parameter>=±X%`: the parameter at −X, −X/2, 0, +X/2
//! and +X per cent), the nominal model once. Each variant is the task on its model, scored as
//! that model measures it (its own K, M and energy scale, as [`crate::robustness`] scores
//! them), and the evaluator ([`crate::evaluator::Evaluator`]) sums their J, gradients and
//! Hessians with the weights 1/V.

use flex_multibody::desc::ChainDesc;
use flex_multibody::file::source::{KeyPath, Source};
use flex_multibody::file::FileError;
use flex_multibody::params::{ParamError, Sweep};
use serde::Deserialize;

/// Most variants of a robust objective: each one costs a simulation per evaluation of J.
pub const MAX_VARIANTS: usize = 25;

/// One model of a robust objective.
#[derive(Debug, Clone, PartialEq)]
pub struct Variant {
    /// The swept parameter, `<joint>.<parameter>` (the first sweep's for the nominal model).
    pub parameter: String,
    /// The relative change r (a fraction; 0 for the nominal model).
    pub relative: f64,
    /// The parameter's value, in its unit.
    pub value: f64,
    /// The changed model.
    pub model: ChainDesc,
}

impl Variant {
    /// "elbow.hinge.stiffness −20 %" or "nominal".
    pub fn label(&self) -> String {
        if self.relative == 0.0 {
            "nominal".into()
        } else {
            format!("{} {:+} %", self.parameter, 100.0 * self.relative)
        }
    }
}

/// The robust objective of a task.
#[derive(Debug, Clone, PartialEq)]
pub struct Robust {
    /// The sweeps as written (`elbow.hinge.stiffness=±20%`).
    pub specs: Vec<String>,
    /// The variants: the nominal model first, then every sweep's changed models in order.
    pub variants: Vec<Variant>,
}

#[cfg(test)]
mod tests {
    use super::*;

    /// One sweep gives five models, the nominal first; a second sweep adds its four changed
    /// ones, not the nominal again.
    #[test]
    fn variants_hold_the_nominal_model_once() {
        let path =
            std::path::Path::new(env!("CARGO_MANIFEST_DIR")).join("../../models/testbed.toml");
        let desc = flex_multibody::file::load_model(&path).unwrap();
        let one = Robust::new(&desc, &["elbow.hinge.stiffness=±20%".into()]).unwrap();
        let rel: Vec<f64> = one.variants.iter().map(|v| v.relative).collect();
        assert_eq!(rel, vec![0.0, -0.2, -0.1, 0.1, 0.2]);
        assert_eq!(one.variants[0].model, desc);
        assert_ne!(one.variants[1].model, desc);
        let two = Robust::new(
            &desc,
            &["elbow.hinge.stiffness=±20%".into(), "elbow.ei=±10%".into()],
        )
        .unwrap();
        assert_eq!(two.variants.len(), 9);
        assert_eq!(two.variants.iter().filter(|v| v.relative == 0.0).count(), 1);
        assert!(Robust::new(&desc, &[]).is_err());
    }
}

impl Robust {
    /// The variants of `desc` under the sweeps `specs` (at least one).
    pub fn new(desc: &ChainDesc, specs: &[String]) -> Result<Robust, ParamError> {
        if specs.is_empty() {
            return Err(ParamError(
                "needs at least one sweep <parameter>=±X%, e.g. elbow.hinge.stiffness=±20%".into(),
            ));
        }
        let mut variants: Vec<Variant> = Vec::new();
        for spec in specs {
            let sweep = Sweep::parse(desc, spec)?;
            let models = sweep.models(desc)?;
            for ((r, value), model) in sweep.relative.iter().zip(sweep.values()).zip(models) {
                // The nominal model once.
                if *r == 0.0 && variants.iter().any(|v| v.relative == 0.0) {
                    continue;
                }
                variants.push(Variant {
                    parameter: sweep.name.clone(),
                    relative: *r,
                    value,
                    model,
                });
            }
        }
        // The nominal model first.
        if let Some(i) = variants.iter().position(|v| v.relative == 0.0) {
            let nominal = variants.remove(i);
            variants.insert(0, nominal);
        }
        if variants.len() > MAX_VARIANTS {
            return Err(ParamError(format!(
                "{} model variants; at most {MAX_VARIANTS} (each costs a simulation per evaluation of J)",
                variants.len()
            )));
        }
        Ok(Robust {
            specs: specs.to_vec(),
            variants,
        })
    }
}

/// The raw `[robust]` table of a task file.
#[derive(Debug, Deserialize)]
#[serde(deny_unknown_fields)]
pub(crate) struct RawRobust {
    perturb: Option<Vec<String>>,
    objective: Option<String>,
}

/// The `[robust]` table at `key` of a task on the model `desc`.
pub(crate) fn parse_robust(
    src: &Source,
    key: &KeyPath,
    raw: RawRobust,
    desc: &ChainDesc,
) -> Result<Robust, FileError> {
    if let Some(o) = &raw.objective {
        if o != "mean" {
            return Err(src.error(
                &key.key("objective"),
                format!("must be \"mean\" (the mean J over the model variants), got \"{o}\""),
            ));
        }
    }
    let pk = key.key("perturb");
    let specs = src.required(
        raw.perturb,
        &pk,
        "array of sweeps \"<parameter>=±X%\", e.g. [\"elbow.hinge.stiffness=±20%\"]",
    )?;
    for (i, spec) in specs.iter().enumerate() {
        Sweep::parse(desc, spec).map_err(|e| src.error(&pk.index(i), e.0))?;
    }
    Robust::new(desc, &specs).map_err(|e| src.error(&pk, e.0))
}

/// The costs of `input` on every model of `problem`'s robust objective (none without one), in
/// the variants' order, each as that model measures it.
pub fn variant_costs<I: crate::input::JointInput>(
    problem: &crate::problem::Problem,
    input: &I,
) -> Result<Vec<(Variant, crate::problem::Costs)>, crate::simulate::SimError> {
    let Some(robust) = &problem.task.robust else {
        return Ok(Vec::new());
    };
    robust
        .variants
        .iter()
        .zip(&problem.variants)
        .map(|(v, p)| {
            let mut integ = flex_cvode::Integrator::new(
                p.model.n_state(),
                crate::simulate::integrator_options(p),
            )?;
            let sol = crate::simulate::simulate(p, input, &mut integ)?;
            Ok((v.clone(), crate::simulate::costs(p, &sol, input)))
        })
        .collect()
}
