//! Times one exact Hessian of J and its parts (the forward sensitivities, the costate) at
//! several knot counts: `cargo run --release -p flex-pmp --example hessian_timing -- TASK
//! [KNOTS,...]` (the default list: 15, 31, 63, 127 and the task's knots). The first of the
//! three Hessians per knot count also compares the two Hessian quadratures
//! (flex_pmp::evaluator::HESSIAN_COARSE_PERIODS), so the median is a later one's cost.

use flex_pmp::optimize::{initial_guess, Evaluator, GradientKind, Mode};
use flex_pmp::problem::Problem;
use flex_pmp::task::load_task;
use std::time::Instant;

fn median(mut v: Vec<f64>) -> f64 {
    v.sort_by(f64::total_cmp);
    v[v.len() / 2]
}

fn main() {
    let args: Vec<String> = std::env::args().collect();
    let task = load_task(std::path::Path::new(&args[1])).expect("task");
    let p = Problem::new(task).expect("problem");
    let list: Vec<usize> = args
        .get(2)
        .map(|s| {
            s.split(',')
                .map(|k| k.parse().expect("knot count"))
                .collect()
        })
        .unwrap_or_else(|| vec![15, 31, 63, 127, p.task.knots]);
    let reps = 3;
    for knots in list {
        let x = initial_guess(&p, knots, Mode::Free).expect("guess");
        let mut ev = Evaluator::new(&p, knots, Mode::Free, GradientKind::Exact).expect("evaluator");
        let mut whole = Vec::new();
        for r in 0..reps {
            let mut xx = x.clone();
            xx[0] *= 1.0 + 1e-12 * r as f64;
            let t = Instant::now();
            ev.derivatives_at(&xx, true).expect("derivatives");
            whole.push(t.elapsed().as_secs_f64());
        }
        let basis = flex_pmp::spline::SplineBasis::new(p.task.duration, knots).expect("basis");
        let input =
            flex_pmp::input::KnotInput::new(&p, Mode::Free, basis.clone(), &x).expect("input");
        let mut fw = flex_cvode::Integrator::new(
            p.model.n_state(),
            flex_pmp::simulate::integrator_options(&p),
        )
        .expect("integrator");
        let fwd = flex_pmp::simulate::simulate(&p, &input, &mut fw).expect("forward");
        let dirs = flex_pmp::sensitivity::UnitDirections::new(&p, &input, &basis).expect("dirs");
        let mut si = flex_cvode::Integrator::new(
            p.model.n_state() * dirs.count(),
            flex_pmp::sensitivity::sensitivity_options(&p),
        )
        .expect("integrator");
        let mut ci =
            flex_cvode::Integrator::new(p.model.n_state(), flex_pmp::optimize::costate_options(&p))
                .expect("integrator");
        let (mut ts, mut tc) = (Vec::new(), Vec::new());
        let mut steps = 0;
        for _ in 0..reps {
            let t = Instant::now();
            let s = flex_pmp::sensitivity::sensitivities(&p, &input, &dirs, &fwd, &mut si)
                .expect("sensitivities");
            ts.push(t.elapsed().as_secs_f64());
            steps = s.len();
            si.recycle(s);
            let t = Instant::now();
            flex_pmp::costate::costate(&p, &input, &fwd, &mut ci).expect("costate");
            tc.push(t.elapsed().as_secs_f64());
        }
        println!(
            "knots {knots:4} K {:4}: exact derivatives {:.1} ms; sensitivities {:.1} ms ({steps} steps), costate {:.1} ms (forward {} steps; medians of {reps})",
            x.len(),
            median(whole) * 1e3,
            median(ts) * 1e3,
            median(tc) * 1e3,
            fwd.len(),
        );
    }
}
