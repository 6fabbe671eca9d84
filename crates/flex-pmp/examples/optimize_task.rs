//! Load a task, optimise it through the driver with a progress observer, and read the result:
//! `cargo run --release -p flex-pmp --example optimize_task [-- TASK [KNOTS [MAX_ITERS]]]`
//! (default `tasks/testbed-task1.toml` at 15 knots and 5 iterations per level, quick; `0` for
//! KNOTS or MAX_ITERS keeps the task's knots or the default limits: the full optimisation).

use flex_pmp::driver::{Control, Driver};
use flex_pmp::optimize::Progress;
use flex_pmp::options::OptimizeOptions;
use flex_pmp::problem::Problem;
use flex_pmp::starts::apply_choice;
use flex_pmp::task::load_task;
use std::path::PathBuf;

fn main() -> Result<(), Box<dyn std::error::Error>> {
    let args: Vec<String> = std::env::args().collect();
    let path = args.get(1).map_or_else(
        || {
            PathBuf::from(concat!(
                env!("CARGO_MANIFEST_DIR"),
                "/../../tasks/testbed-task1.toml"
            ))
        },
        PathBuf::from,
    );
    let number = |i: usize, default: usize| -> Result<Option<usize>, String> {
        let n = match args.get(i) {
            Some(s) => s.parse().map_err(|_| format!("`{s}` is not a count"))?,
            None => default,
        };
        Ok((n > 0).then_some(n))
    };
    // The options of `flex optimize` (its defaults but for these two).
    let options = OptimizeOptions {
        knots: number(2, 15)?,
        max_iters: number(3, 5)?,
        ..OptimizeOptions::default()
    };
    let mut task = load_task(&path)?;
    options.apply_knots(&mut task)?;
    let problem = Problem::new(task)?;
    let mut settings = options.settings(&problem)?;
    // The start policy (`--init`): the family of starts by default.
    let start = apply_choice(&problem, &mut settings, options.init)?;

    // The observer sees every iteration of every start (one call at a time); returning
    // Control::Stop would end the run with the best point so far.
    let mut best = f64::INFINITY;
    let observer = |p: &Progress| {
        if p.value < best {
            best = p.value;
            println!(
                "level {}/{} ({} knots) start {}/{} iteration {:3}: J = {:.6e}, |∇J| = {:.2e}",
                p.level + 1,
                p.levels,
                p.knots,
                p.start + 1,
                p.starts,
                p.iteration,
                p.value,
                p.gradient_norm
            );
        }
        Control::Continue
    };
    let outcome = Driver::new(&problem, settings, start)
        .observe(observer)
        .run()?;
    let r = &outcome.result;
    println!(
        "{}: J = {:.6e} (strain {:.3e}) after {} iterations, {} simulations, {:.2} s; start {}, {:?}",
        problem.task.name,
        r.cost.total,
        r.cost.strain,
        r.iterations,
        r.evaluations,
        outcome.elapsed_s,
        r.starts[r.chosen_start].kind.label(),
        r.stop
    );
    // The knot values: knot-major, one column per moving joint (rad/s²).
    let channels = r.values.len() / r.knots;
    for (k, row) in r.values.chunks(channels).enumerate().take(3) {
        println!("knot {k}: {row:?}");
    }
    // Lower than the quintic's J, which is the first start's initial value.
    assert!(r.cost.total < r.starts[0].initial_cost);
    Ok(())
}
