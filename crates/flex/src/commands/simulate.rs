//! `flex simulate TASK --trajectory polynomial|zv|zvd|ei|FILE.csv --out DIR [--samples N]
//! [--knots N] [--set KEY=VALUE]...`: integrates a task's dynamics along the quintic of thesis
//! eq. (4.1), the quintic shaped by a ZV, ZVD or EI shaper, or a knot file's splines, and writes
//! the trajectory, its costs and two figures.

use crate::cancel::Cancel;
use crate::commands::SetArgs;
use crate::error::{CliError, CliResult};
use crate::output::{write_json, ResultDir, WriteTable};
use crate::plot::trajectory::simulation_figures;
use crate::trajectory_out::{compute, failed, trajectory_table, Computed};
use flex_pmp::formats::knots::read_knots;
use flex_pmp::formats::trajectory::MAX_SAMPLES;
use flex_pmp::input::{QuinticInput, SplineInput};
use flex_pmp::problem::Problem;
use flex_pmp::shaping::{ShaperKind, ShapingDesign, ShapingError};
use flex_pmp::simulate::integration_warning;
use flex_pmp::spline::SplineBasis;
use flex_pmp::task::load_task_with;
use std::path::{Path, PathBuf};
use std::time::Instant;

/// The keyword of `--trajectory` for the quintic of eq. (4.1).
const POLYNOMIAL: &str = "polynomial";

/// The options of `flex simulate`.
#[derive(clap::Args)]
pub struct Args {
    /// Task file (TOML).
    pub task: PathBuf,
    /// `polynomial` (the quintic of thesis eq. 4.1 on every moving joint), `zv`, `zvd` or `ei`
    /// (that quintic, shortened, convolved with the input shaper designed for the model's
    /// modes at the start, so that it still takes the task's duration), or a knot CSV file
    /// (`t,<joint>,...` at the task's N interior knots, rad/s²).
    #[arg(long)]
    pub trajectory: String,
    /// Output directory (created if needed; replaced as a whole).
    #[arg(long)]
    pub out: PathBuf,
    /// Replace an existing --out that is not a flex result.
    #[arg(long)]
    pub force: bool,
    /// Rows of trajectory.csv, uniformly spaced over [0, T] (2 to 100 000).
    #[arg(long, default_value_t = 1001)]
    pub samples: usize,
    /// Interior knots of the knot file (default: the task's `knots`), e.g. 31 for the
    /// knots.csv of `flex optimize --knots 31`; the same as `--set knots=N`.
    #[arg(long)]
    pub knots: Option<usize>,
    #[command(flatten)]
    pub overrides: SetArgs,
}

/// Runs `flex simulate`: exit 2 ([`CliError::Input`]) for a bad task, knot file or option, exit 1
/// ([`CliError::Failed`]) if the integration fails; nothing is written unless everything worked.
pub fn run(args: Args, cancel: &Cancel) -> CliResult {
    if args.samples < 2 {
        return Err(CliError::Input(format!(
            "--samples: need at least 2 rows (t = 0 and t = T), got {}",
            args.samples
        )));
    }
    if args.samples > MAX_SAMPLES {
        return Err(CliError::Input(format!(
            "--samples: at most {MAX_SAMPLES} rows, got {}",
            args.samples
        )));
    }
    if let Some(n) = args.knots {
        flex_pmp::task::check_knots(n).map_err(|m| CliError::Input(format!("--knots: {m}")))?;
    }
    let mut task = load_task_with(&args.task, &args.overrides.set)?;
    if let Some(n) = args.knots {
        task.knots = n;
    }
    let shaper = ShaperKind::from_keyword(&args.trajectory);
    let keyword = args.trajectory == POLYNOMIAL || shaper.is_some();
    // A bare word that is no file (`zvx`) is a mistyped keyword rather than a missing file.
    let path = Path::new(&args.trajectory);
    let bare_word = path.extension().is_none() && path.components().count() == 1;
    if !keyword && bare_word && !path.exists() {
        return Err(CliError::Input(format!(
            "--trajectory: `{}` is none of {POLYNOMIAL}, {}, and no such knot file exists",
            args.trajectory,
            ShaperKind::ALL.map(ShaperKind::keyword).join(", ")
        )));
    }
    // Read the knot file before any computation, so a bad file costs nothing and writes nothing.
    let knots = if keyword {
        None
    } else {
        Some(read_knots(Path::new(&args.trajectory), &task)?)
    };
    let out = ResultDir::create(&args.out, args.force, "simulate")?;
    let problem = Problem::new(task).map_err(|e| failed(&args.task, e))?;
    if let Some(w) = integration_warning(&problem) {
        eprintln!("warning: {}: {w}", problem.task.model_path.display());
    }
    let started = Instant::now();
    let mut shaping = None;
    let result = match (&knots, shaper) {
        (None, None) => {
            let input = QuinticInput::new(&problem).map_err(|e| failed(&args.task, e))?;
            compute(&problem, &input, args.samples, cancel)?
        }
        (None, Some(kind)) => {
            let shaping_error = |e: ShapingError| match e {
                ShapingError::DoesNotFit { .. } => {
                    CliError::Input(format!("--trajectory {}: {e}", kind.keyword()))
                }
                e => failed(&args.task, e),
            };
            let design = ShapingDesign::for_problem(&problem).map_err(shaping_error)?;
            let input = design.input(&problem, kind).map_err(shaping_error)?;
            let result = compute(&problem, &input, args.samples, cancel)?;
            shaping = Some(serde_json::json!({
                "design": design,
                "impulses": input.shaper().impulses(),
                "base_duration_s": input.base_duration(),
            }));
            result
        }
        (Some(values), _) => {
            let basis = SplineBasis::new(problem.task.duration, problem.task.knots)
                .map_err(|e| failed(&args.task, e))?;
            let input = SplineInput::new(&problem, basis, values)
                .map_err(|e| CliError::Input(format!("{}: {e}", args.trajectory)))?;
            compute(&problem, &input, args.samples, cancel)?
        }
    };
    let wall = started.elapsed().as_secs_f64();
    write_results(&out, &args, &problem, &result, shaping, wall)?;
    out.commit(cancel)?;
    let c = &result.analysis.costs;
    eprintln!(
        "{} along {}: cost final {:.6e}, strain {:.6e}, inputs {:.6e}, total {:.6e}",
        problem.task.name, args.trajectory, c.final_, c.strain, c.inputs, c.total
    );
    if problem.model.is_damped() {
        eprintln!(
            "work dissipated by structural damping {:.6e} J",
            result.analysis.dissipated_work
        );
    }
    eprintln!(
        "max strain energy {:.6e} J, energy check {:.2e}; {} steps, {} rhs, {} jac evaluations; {:.3} s wall ({:.0}× real time)",
        result.analysis.max_strain_energy,
        result.analysis.energy_check_max_rel_error,
        result.stats.steps,
        result.stats.rhs_evals,
        result.stats.jac_evals,
        wall,
        problem.task.duration / wall
    );
    eprintln!("wrote {}", args.out.display());
    Ok(())
}

fn summary(args: &Args, problem: &Problem, result: &Computed, wall: f64) -> serde_json::Value {
    let a = &result.analysis;
    let st = &result.stats;
    let trajectory = &args.trajectory;
    serde_json::json!({
        "task": problem.task.name,
        "task_file": args.task.display().to_string(),
        "set": args.overrides.texts(),
        "knots": problem.task.knots,
        "trajectory": trajectory,
        "cost": a.costs,
        "max_strain_energy": a.max_strain_energy,
        "energy_check_max_rel_error": a.energy_check_max_rel_error,
        "wall_s": wall,
        "dissipated_work": a.dissipated_work,
        "integrator": {
            "steps": st.steps,
            "rhs_evals": st.rhs_evals,
            "jac_evals": st.jac_evals,
        },
    })
}

/// Writes the files into `out`; `shaping` (the shaper's design and impulses) goes into
/// summary.json.
fn write_results(
    out: &ResultDir,
    args: &Args,
    problem: &Problem,
    result: &Computed,
    shaping: Option<serde_json::Value>,
    wall: f64,
) -> CliResult {
    let a = &result.analysis;
    let numbers = [
        a.costs.final_,
        a.costs.strain,
        a.costs.inputs,
        a.costs.total,
        a.max_strain_energy,
        a.energy_check_max_rel_error,
        a.dissipated_work,
    ];
    if numbers.iter().any(|v| !v.is_finite()) {
        return Err(failed(
            &args.task,
            format!("the simulation produced non-finite costs {numbers:?}"),
        ));
    }
    let table = trajectory_table(problem, a)?;
    let mut json = summary(args, problem, result, wall);
    if let Some(s) = shaping {
        json["shaping"] = s;
    }

    let dir = out.path();
    let figures = simulation_figures(dir, problem, a, &args.trajectory)?;
    table.write(&dir.join("trajectory.csv"))?;
    write_json(&dir.join("summary.json"), &json)?;
    figures.place()
}
