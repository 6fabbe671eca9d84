//! Coupling Map speed: the 201 × 201 map of the testbed (thesis fig. 4.8's arm) over ±180° on
//! both joints, on all cores (rayon) and on one, and the planner on that map.
//!
//! Run: `cargo bench -p flex-coupling --bench testbed_map [-- --reps N --grid N]`. Target:
//! the 201 × 201 map in under 2 s on the project's machine. Results are in
//! docs/performance.md.

use flex_coupling::{plan, CouplingMap, MapSpec, Metric, PlanOptions};
use flex_multibody::file::load_model;
use flex_multibody::Model;
use std::path::PathBuf;
use std::time::Instant;

fn median(v: &mut [f64]) -> f64 {
    v.sort_by(|a, b| a.total_cmp(b));
    let n = v.len();
    if n % 2 == 1 {
        v[n / 2]
    } else {
        0.5 * (v[n / 2 - 1] + v[n / 2])
    }
}

/// Fastest and median of `reps` timings of `f`, s.
fn time(reps: usize, mut f: impl FnMut()) -> (f64, f64) {
    let mut t: Vec<f64> = (0..reps)
        .map(|_| {
            let start = Instant::now();
            f();
            start.elapsed().as_secs_f64()
        })
        .collect();
    let min = t.iter().copied().fold(f64::INFINITY, f64::min);
    (min, median(&mut t))
}

fn main() {
    let mut reps = 5;
    let mut grid = 201;
    let args: Vec<String> = std::env::args().collect();
    let mut i = 1;
    while i < args.len() {
        match args[i].as_str() {
            "--reps" => reps = args[i + 1].parse().expect("--reps N"),
            "--grid" => grid = args[i + 1].parse().expect("--grid N"),
            // `cargo bench` passes `--bench`; ignore it and anything else.
            _ => {
                i += 1;
                continue;
            }
        }
        i += 2;
    }
    let root = PathBuf::from(env!("CARGO_MANIFEST_DIR")).join("../..");
    let model = Model::new(load_model(&root.join("models/testbed.toml")).expect("testbed model"));
    let pi = std::f64::consts::PI;
    let spec = MapSpec {
        joints: [0, 1],
        ranges: [(-pi, pi), (-pi, pi)],
        grid: [grid, grid],
        base: vec![0.0, 0.0],
    };
    let points = (grid * grid) as f64;
    let threads = rayon::current_num_threads();
    let warm = CouplingMap::compute(&model, spec.clone()).expect("map");
    let (min, med) = time(reps, || {
        std::hint::black_box(CouplingMap::compute(&model, spec.clone()).expect("map"));
    });
    println!(
        "testbed {grid}x{grid} map, {threads} threads: fastest {:.3} s, median {:.3} s ({:.2} µs per point); max λ_max {:.6e}",
        min,
        med,
        1e6 * min * threads as f64 / points,
        warm.max_lambda()
    );
    let one = rayon::ThreadPoolBuilder::new()
        .num_threads(1)
        .build()
        .expect("pool");
    let (min1, med1) = one.install(|| {
        time(reps, || {
            std::hint::black_box(CouplingMap::compute(&model, spec.clone()).expect("map"));
        })
    });
    println!(
        "testbed {grid}x{grid} map, 1 thread: fastest {:.3} s, median {:.3} s ({:.2} µs per point; speed-up {:.2}×)",
        min1,
        med1,
        1e6 * min1 / points,
        min1 / min
    );
    for metric in [Metric::LambdaMax, Metric::Directional] {
        let options = PlanOptions {
            metric,
            ..PlanOptions::default()
        };
        let (s, g) = ([0.0, 0.0], [120f64.to_radians(), 0.0]);
        let (pmin, pmed) = time(reps, || {
            std::hint::black_box(plan(&warm, s, g, &options).expect("plan"));
        });
        let p = plan(&warm, s, g, &options).expect("plan");
        println!(
            "planner ({metric:?}) on it, task 1 (0°, 0°) → (120°, 0°): fastest {:.3} s, median {:.3} s; cost {:.3e} vs straight {:.3e}",
            pmin, pmed, p.cost, p.straight_cost
        );
    }
}
