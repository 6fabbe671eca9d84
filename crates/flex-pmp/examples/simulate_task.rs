//! Load a task, simulate the quintic of thesis eq. (4.1) and read the result:
//! `cargo run --release -p flex-pmp --example simulate_task [-- TASK]` (default
//! `tasks/testbed-task1.toml`).

use flex_pmp::formats::trajectory::sample_times;
use flex_pmp::input::QuinticInput;
use flex_pmp::problem::Problem;
use flex_pmp::simulate::simulate_and_analyse;
use flex_pmp::task::load_task;
use std::path::PathBuf;

fn main() -> Result<(), Box<dyn std::error::Error>> {
    let path = std::env::args().nth(1).map_or_else(
        || {
            PathBuf::from(concat!(
                env!("CARGO_MANIFEST_DIR"),
                "/../../tasks/testbed-task1.toml"
            ))
        },
        PathBuf::from,
    );
    // A broken task file is a located error: `file:line: key: message`.
    let task = load_task(&path)?;
    let problem = Problem::new(task)?;
    let input = QuinticInput::new(&problem)?;
    // Rows at 11 uniform times over [0, T]; the costs integrate over the whole motion.
    let times = sample_times(problem.task.duration, 11);
    let (analysis, stats) = simulate_and_analyse(&problem, &input, &times)?;
    let c = &analysis.costs;
    println!(
        "{}: J = {:.6e} (final {:.3e}, strain {:.3e}, inputs {:.3e}); {} steps",
        problem.task.name, c.total, c.final_, c.strain, c.inputs, stats.steps
    );
    let m = problem.model.n_rigid();
    println!("    t (s)  strain energy (J)  joint angles (deg)");
    for s in &analysis.samples {
        let q: Vec<String> = s.x[..m]
            .iter()
            .map(|q| format!("{:8.3}", q.to_degrees()))
            .collect();
        println!("{:9.3}  {:17.3e}  {}", s.t, s.strain_energy, q.join(" "));
    }
    // The energy check (thesis §3.2.4): the joints' work equals the change of energy.
    assert!(analysis.energy_check_max_rel_error < 1e-4);
    Ok(())
}
