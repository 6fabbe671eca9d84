//! The long, many-start reference run of a task: what "the best J we find" means when no
//! independent optimum is known (docs/results.md). Against the default `flex optimize`: six
//! swing amplitudes instead of two (±45°, ±90°, ±135°, ±180°, ±270°, ±360° on every joint the
//! bumps apply to, with the quintic and the Coupling Map's path: 14 starts on a two-joint
//! arm), the four best starts (not two) kept through the screening, five times the Newton
//! levels' iteration limit and five times the last level's exact Newton steps.
//! `cargo run --release -p flex-pmp --example reference_run -- TASK [OUT.json]` writes the
//! whole result (J and its parts, per level and per start, the knot values) to OUT.json if
//! given.

use flex_pmp::driver::{Control, Driver};
use flex_pmp::optimize::{Progress, Settings, NEWTON_MAX_ITERS, POLISH_ITERS};
use flex_pmp::problem::Problem;
use flex_pmp::task::load_task;
use std::f64::consts::PI;
use std::path::PathBuf;

fn main() -> Result<(), Box<dyn std::error::Error>> {
    let args: Vec<String> = std::env::args().collect();
    let path = PathBuf::from(args.get(1).ok_or("usage: reference_run TASK [OUT.json]")?);
    let problem = Problem::new(load_task(&path)?)?;
    let mut settings = Settings::for_problem(&problem);
    settings.starts.amplitudes = vec![PI / 4.0, PI / 2.0, 0.75 * PI, PI, 1.5 * PI, 2.0 * PI];
    settings.screening_keep = 4;
    settings.newton.max_iters = 5 * NEWTON_MAX_ITERS;
    settings.polish_iters = 5 * POLISH_ITERS;
    let t0 = std::time::Instant::now();
    let mut last = 0.0;
    let observer = |p: &Progress| {
        let t = t0.elapsed().as_secs_f64();
        if t - last >= 30.0 {
            last = t;
            eprintln!(
                "[{t:7.1} s] level {}/{} ({} knots) start {}/{} iteration {} J {:.6e}",
                p.level + 1,
                p.levels,
                p.knots,
                p.start + 1,
                p.starts,
                p.iteration,
                p.value
            );
        }
        Control::Continue
    };
    let outcome = Driver::new(&problem, settings, None)
        .observe(observer)
        .run()?;
    let r = &outcome.result;
    println!(
        "{}: J = {:.6e} (strain {:.3e}), {} iterations, {} simulations, {:.1} s, start {}, {:?}",
        problem.task.name,
        r.cost.total,
        r.cost.strain,
        r.iterations,
        r.evaluations,
        outcome.elapsed_s,
        r.starts[r.chosen_start].kind.label(),
        r.stop
    );
    for l in &r.levels {
        println!(
            "  {:4} knots {:?}: J {:.6e}, {} iterations, {:?}",
            l.knots, l.method, l.cost.total, l.iterations, l.stop
        );
    }
    for s in &r.starts {
        println!(
            "  start {:14}: J {:.6e} after {} iterations, {:?}",
            s.kind.label(),
            s.cost.total,
            s.iterations,
            s.stop
        );
    }
    if let Some(out) = args.get(2) {
        // The whole result (knot values included, so that the optimum can be re-simulated).
        let summary = serde_json::json!({
            "task": problem.task.name,
            "wall_s": outcome.elapsed_s,
            "result": r,
        });
        std::fs::write(out, serde_json::to_string_pretty(&summary)?)?;
    }
    Ok(())
}
