//! Times the parts of one optimiser evaluation (forward solve, costs, costate, gradient
//! projection) for a task: `cargo run --release -p flex-pmp --example eval_timing -- TASK [KNOTS]`.

use flex_pmp::optimize::{initial_guess, Evaluator, GradientKind, Mode};
use flex_pmp::problem::Problem;
use flex_pmp::task::load_task;
use std::time::Instant;

fn main() {
    let args: Vec<String> = std::env::args().collect();
    let task = load_task(std::path::Path::new(&args[1])).expect("task");
    let p = Problem::new(task).expect("problem");
    let knots = args
        .get(2)
        .and_then(|s| s.parse().ok())
        .unwrap_or(p.task.knots);
    let x = initial_guess(&p, knots, Mode::Free).expect("guess");
    let mut ev = Evaluator::new(&p, knots, Mode::Free, GradientKind::Exact).expect("evaluator");
    let mut g = vec![0.0; x.len()];
    let reps = 5;
    let t0 = Instant::now();
    for _ in 0..reps {
        let mut xx = x.clone();
        xx[0] += 1e-9 * t0.elapsed().as_nanos() as f64;
        ev.costs_at(&xx).expect("costs");
    }
    let forward = t0.elapsed().as_secs_f64() / reps as f64;
    let sol = ev.last_solution().expect("solution");
    println!(
        "forward + costs: {:.1} ms ({} steps, {:?})",
        forward * 1e3,
        sol.len(),
        sol.stats()
    );
    let t1 = Instant::now();
    for _ in 0..reps {
        let mut xx = x.clone();
        xx[0] += 1e-9 * t1.elapsed().as_nanos() as f64;
        ev.gradient_at(&xx, &mut g).expect("gradient");
    }
    let full = t1.elapsed().as_secs_f64() / reps as f64;
    println!("forward + costs + costate + gradient: {:.1} ms", full * 1e3);
    // Costate + projection at a point whose forward solve is cached.
    let t9 = Instant::now();
    for _ in 0..reps {
        ev.gradient_at(&x, &mut g).expect("gradient");
    }
    let tcp = t9.elapsed().as_secs_f64() / reps as f64;
    println!("costate + projection (forward cached): {:.1} ms", tcp * 1e3);
    // The costate alone, along the last forward solution.
    let basis = flex_pmp::spline::SplineBasis::new(p.task.duration, knots).expect("basis");
    let input = flex_pmp::input::SplineInput::new(&p, basis, &x).expect("input");
    let mut fw_integ = flex_cvode::Integrator::new(
        p.model.n_state(),
        flex_pmp::simulate::integrator_options(&p),
    )
    .expect("integrator");
    let fwd = flex_pmp::simulate::simulate(&p, &input, &mut fw_integ).expect("forward");
    let t6 = Instant::now();
    for _ in 0..reps {
        flex_pmp::simulate::simulate(&p, &input, &mut fw_integ).expect("forward");
    }
    let ts = t6.elapsed().as_secs_f64() / reps as f64;
    let t7 = Instant::now();
    for _ in 0..reps {
        flex_pmp::simulate::costs(&p, &fwd, &input);
    }
    let tq = t7.elapsed().as_secs_f64() / reps as f64;
    println!(
        "forward solve alone: {:.1} ms ({} steps); cost quadrature alone: {:.1} ms",
        ts * 1e3,
        fwd.len(),
        tq * 1e3
    );
    let mut co_integ =
        flex_cvode::Integrator::new(p.model.n_state(), flex_pmp::optimize::costate_options(&p))
            .expect("integrator");
    let t5 = Instant::now();
    let mut bwd = None;
    for _ in 0..reps {
        bwd = Some(flex_pmp::costate::costate(&p, &input, &fwd, &mut co_integ).expect("costate"));
    }
    let tc = t5.elapsed().as_secs_f64() / reps as f64;
    println!(
        "costate alone: {:.1} ms ({:?})",
        tc * 1e3,
        bwd.expect("costate ran").stats()
    );
    let mut ws = p.workspace();
    let n = p.model.n_state();
    let m = p.model.n_rigid();
    let xs = p.x0.clone();
    let u = vec![0.1; m];
    let mut xd = vec![0.0; n];
    let (mut fx, mut fu) = (
        nalgebra::DMatrix::zeros(n, n),
        nalgebra::DMatrix::zeros(n, m),
    );
    let k = 20000;
    let t2 = Instant::now();
    for _ in 0..k {
        p.model.state_derivative(&mut ws, &xs, &u, &mut xd).unwrap();
    }
    let tf = t2.elapsed().as_secs_f64() / k as f64;
    let t3 = Instant::now();
    for _ in 0..k / 10 {
        p.model
            .state_jacobians(&mut ws, &xs, &u, &mut xd, &mut fx, &mut fu)
            .unwrap();
    }
    let tj = t3.elapsed().as_secs_f64() / (k / 10) as f64;
    let pc = vec![0.3; n];
    let mut out = vec![0.0; n];
    let t4 = Instant::now();
    for _ in 0..k / 10 {
        p.model
            .state_jacobian_transpose_product(&mut ws, &xs, &u, &pc, &mut xd, &mut out)
            .unwrap();
    }
    let tv = t4.elapsed().as_secs_f64() / (k / 10) as f64;
    let mut du = vec![0.0; m];
    let t8 = Instant::now();
    for _ in 0..k / 10 {
        p.model
            .input_jacobian_transpose_product(&mut ws, &xs, &pc, &mut du)
            .unwrap();
    }
    let tu = t8.elapsed().as_secs_f64() / (k / 10) as f64;
    println!("(df/du)^T p: {:.2} us", tu * 1e6);
    let (dx, dun) = (vec![0.01; n], vec![0.2; m]);
    let mut dxd = vec![0.0; n];
    let t10 = Instant::now();
    for _ in 0..k / 10 {
        p.model
            .state_tangent(&mut ws, &xs, &u, &dx, &dun, &mut xd, &mut dxd)
            .unwrap();
    }
    let tt = t10.elapsed().as_secs_f64() / (k / 10) as f64;
    let mut dout = vec![0.0; n];
    let t11 = Instant::now();
    for _ in 0..k / 10 {
        p.model
            .state_jacobian_transpose_product_tangent(
                &mut ws, &xs, &u, &pc, &dx, &dun, &pc, &mut out, &mut dout,
            )
            .unwrap();
    }
    let tst = t11.elapsed().as_secs_f64() / (k / 10) as f64;
    println!(
        "state tangent: {:.2} us, (df/dx)^T p tangent: {:.2} us",
        tt * 1e6,
        tst * 1e6
    );
    println!(
        "f: {:.2} us, Jacobians: {:.2} us, (df/dx)^T p: {:.2} us",
        tf * 1e6,
        tj * 1e6,
        tv * 1e6
    );
}
