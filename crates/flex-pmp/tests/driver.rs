//! The optimiser's driver and pipeline on a small real problem (the testbed's task 1 at 15 and
//! 31 knots, a few Newton steps per level): the result does not depend on the thread count,
//! a run stopped by an observer leaves a checkpoint that a later run resumes with its counters
//! and budgets continued, and a checkpoint refuses a run that is not the one that wrote it.

use flex_pmp::driver::{Checkpoint, Control, Driver, DriverError};
use flex_pmp::optimize::{OptimizeResult, ResumeState, Settings};
use flex_pmp::problem::Problem;
use flex_pmp::task::load_task;
use std::path::PathBuf;
use std::sync::atomic::AtomicBool;
use std::sync::Arc;

/// Newton steps per level: enough to move far from every start, few enough for the quick suite.
const STEPS: usize = 6;

fn problem(knots: usize) -> Problem {
    let path = PathBuf::from(env!("CARGO_MANIFEST_DIR")).join("../../tasks/testbed-task1.toml");
    let mut task = load_task(&path).unwrap();
    task.knots = knots;
    Problem::new(task).unwrap()
}

/// The default pipeline, shortened: every level at most `STEPS` Newton steps, the starts
/// screened after 2 and 2 more steps.
fn settings(p: &Problem, threads: usize) -> Settings {
    let mut s = Settings::for_problem(p);
    s.newton.max_iters = STEPS;
    s.coarse_max_iters = STEPS;
    s.bfgs.max_iters = STEPS;
    s.screening = vec![2, 2];
    s.threads = Some(threads);
    s
}

fn run(p: &Problem, s: Settings) -> OptimizeResult {
    Driver::new(p, s, None).run().unwrap().result
}

fn temp_dir(name: &str) -> PathBuf {
    let d = std::env::temp_dir().join(format!("flex-driver-{name}-{}", std::process::id()));
    let _ = std::fs::remove_dir_all(&d);
    std::fs::create_dir_all(&d).unwrap();
    d
}

/// The starts run in parallel, but the choice between them and every sum of the derivatives'
/// quadrature are made in a fixed order: one thread and two give the same bits.
#[test]
fn the_result_does_not_depend_on_the_thread_count() {
    let p = problem(15);
    let one = run(&p, settings(&p, 1));
    let two = run(&p, settings(&p, 2));
    assert!(
        one.starts.len() >= 4,
        "a family of starts: {:?}",
        one.starts
    );
    assert_eq!(one.chosen_start, two.chosen_start);
    assert_eq!(one.cost.total.to_bits(), two.cost.total.to_bits());
    assert_eq!(one.values, two.values);
    assert_eq!(one.iterations, two.iterations);
    // The chosen start is the one with the lowest J among those that finished the level.
    let best = one
        .starts
        .iter()
        .map(|s| s.cost.total)
        .fold(f64::INFINITY, f64::min);
    assert_eq!(one.starts[one.chosen_start].cost.total, best);
    // And every start ends below where it began.
    for s in &one.starts {
        assert!(s.cost.total < s.initial_cost, "{s:?}");
    }
}

/// A run stopped by an observer on its second level leaves a checkpoint there; the resumed
/// run continues that level from the checkpoint's point (J never above it), with the run's
/// iteration counter continued and the level's budget not restarted.
#[test]
fn a_stopped_run_resumes_from_its_checkpoint() {
    let p = problem(31);
    let dir = temp_dir("resume");
    let path = dir.join("checkpoint.json");
    let mut seen_at_stop = 0;
    let stopped = Driver::new(&p, settings(&p, 2), None)
        .checkpoint(&path, 1000)
        .observe(|pr: &flex_pmp::optimize::Progress| {
            if pr.level == 1 && pr.iteration >= 2 {
                seen_at_stop = pr.total_iterations;
                Control::Stop
            } else {
                Control::Continue
            }
        })
        .run()
        .unwrap();
    assert!(stopped.interrupted);
    assert!(!stopped.result.converged);
    let c = Checkpoint::read(&path).unwrap();
    assert_eq!(c.resume.iterations, seen_at_stop);
    let ResumeState::Level {
        level, iterations, ..
    } = &c.resume.state
    else {
        panic!("expected a checkpoint on a level: {:?}", c.resume.state);
    };
    assert_eq!((*level, *iterations), (1, 2));
    // The result's costs are evaluated again at the same point: equal to round-off.
    let rel = (c.value - stopped.result.cost.total).abs() / c.value;
    assert!(
        rel <= 1e-12,
        "checkpoint J {} vs result {}",
        c.value,
        stopped.result.cost.total
    );

    let resumed = Driver::resume(&p, settings(&p, 2), c.clone(), &path)
        .unwrap()
        .run()
        .unwrap();
    assert!(!resumed.interrupted);
    let r = resumed.result;
    assert!(r.cost.total <= c.value, "{} > {}", r.cost.total, c.value);
    assert!(r.iterations > seen_at_stop, "counters continue");
    // The resumed level had 2 of its STEPS done before the stop: at most STEPS − 2 more.
    let last = r.levels.last().unwrap();
    assert_eq!(last.knots, 31);
    assert!(
        r.iterations - seen_at_stop <= STEPS - 2,
        "level budget restarted: {} more iterations",
        r.iterations - seen_at_stop
    );
    // The records of the first level and of the starts are carried over.
    assert_eq!(r.levels.len(), 2);
    assert_eq!(r.starts.len(), stopped.result.starts.len());
    std::fs::remove_dir_all(&dir).unwrap();
}

/// A checkpoint resumes only its own run: other options (or another task) are refused, naming
/// what differs; a damaged file is refused with its path.
#[test]
fn a_checkpoint_refuses_another_run() {
    let p = problem(15);
    let dir = temp_dir("mismatch");
    let path = dir.join("checkpoint.json");
    let cancel = Arc::new(AtomicBool::new(true));
    let out = Driver::new(&p, settings(&p, 1), None)
        .checkpoint(&path, 1000)
        .cancel(cancel)
        .run()
        .unwrap();
    assert!(
        out.interrupted,
        "a set flag stops the run at its first iteration"
    );
    let c = Checkpoint::read(&path).unwrap();

    let mut other = settings(&p, 1);
    other.newton.max_iters = STEPS + 1;
    match Driver::resume(&p, other, c.clone(), &path) {
        Err(DriverError::Mismatch { what, .. }) => assert_eq!(what, "the optimiser's options"),
        Err(e) => panic!("unexpected error {e}"),
        Ok(_) => panic!("resumed with other options"),
    }
    // The thread count does not change the result, so it may differ.
    assert!(Driver::resume(&p, settings(&p, 2), c.clone(), &path).is_ok());

    let p2 = {
        let path = PathBuf::from(env!("CARGO_MANIFEST_DIR")).join("../../tasks/testbed-task2.toml");
        let mut task = load_task(&path).unwrap();
        task.knots = 15;
        Problem::new(task).unwrap()
    };
    match Driver::resume(&p2, settings(&p2, 1), c, &path) {
        Err(DriverError::Mismatch { what, .. }) => assert_eq!(what, "the task file"),
        Err(e) => panic!("unexpected error {e}"),
        Ok(_) => panic!("resumed another task"),
    }

    std::fs::write(&path, "{\"format\": 2, \"value\": ").unwrap();
    let e = Checkpoint::read(&path).unwrap_err().to_string();
    assert!(
        e.contains("checkpoint.json") && e.contains("not a flex checkpoint"),
        "{e}"
    );
    std::fs::remove_dir_all(&dir).unwrap();
}

/// A last level with more unknowns than the Newton levels take runs BFGS and then at most
/// `polish_iters` exact Newton steps (0: none): the same BFGS iterations either way (the run is
/// deterministic), the exact steps only added after them, and J never above BFGS's.
#[test]
fn the_exact_last_steps_follow_bfgs_up_to_their_limit() {
    let p = problem(15);
    let with = |polish: usize| {
        let mut s = settings(&p, 1);
        s.starts = flex_pmp::starts::StartSettings::polynomial_only();
        s.newton_max_unknowns = 10; // the 15-knot level (30 unknowns) is a BFGS level
        s.polish_iters = polish;
        run(&p, s)
    };
    let (none, three) = (with(0), with(3));
    let (l0, l3) = (none.levels.last().unwrap(), three.levels.last().unwrap());
    assert!(l0.iterations <= STEPS, "{l0:?}");
    assert!(
        l3.iterations > l0.iterations && l3.iterations <= l0.iterations + 3,
        "BFGS's {} iterations, then at most 3 exact steps: {}",
        l0.iterations,
        l3.iterations
    );
    assert!(three.cost.total <= none.cost.total);
}
