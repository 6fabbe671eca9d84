//! Shared test helpers: loading the benchmark models and a classical fixed-step RK4.
#![allow(dead_code)]

use flex_multibody::file::load_model;
use flex_multibody::Model;
use std::path::PathBuf;

/// The four benchmark models of docs/benchmarks.md.
pub const BENCHMARKS: [&str; 4] = ["remspatial", "remgravity", "laura-sara", "testbed"];

pub fn repo_root() -> PathBuf {
    PathBuf::from(env!("CARGO_MANIFEST_DIR")).join("../..")
}

pub fn benchmark(name: &str) -> Model {
    let path = repo_root().join("models").join(format!("{name}.toml"));
    Model::new(load_model(&path).unwrap_or_else(|e| panic!("{e}")))
}

/// One classical Runge–Kutta step of ẏ = f(t, y), in place.
pub fn rk4_step(f: &mut impl FnMut(f64, &[f64], &mut [f64]), t: f64, y: &mut [f64], h: f64) {
    let n = y.len();
    let (mut k1, mut k2, mut k3, mut k4) = (vec![0.0; n], vec![0.0; n], vec![0.0; n], vec![0.0; n]);
    let mut tmp = vec![0.0; n];
    f(t, y, &mut k1);
    for i in 0..n {
        tmp[i] = y[i] + 0.5 * h * k1[i];
    }
    f(t + 0.5 * h, &tmp, &mut k2);
    for i in 0..n {
        tmp[i] = y[i] + 0.5 * h * k2[i];
    }
    f(t + 0.5 * h, &tmp, &mut k3);
    for i in 0..n {
        tmp[i] = y[i] + h * k3[i];
    }
    f(t + h, &tmp, &mut k4);
    for i in 0..n {
        y[i] += h / 6.0 * (k1[i] + 2.0 * k2[i] + 2.0 * k3[i] + k4[i]);
    }
}

/// A small deterministic pseudo-random generator (xorshift) so tests need no seed plumbing.
pub struct Rng(u64);
impl Rng {
    pub fn new(seed: u64) -> Self {
        Rng(seed.wrapping_mul(0x9E37_79B9_7F4A_7C15) | 1)
    }
    /// Uniform in [lo, hi).
    pub fn uniform(&mut self, lo: f64, hi: f64) -> f64 {
        self.0 ^= self.0 << 13;
        self.0 ^= self.0 >> 7;
        self.0 ^= self.0 << 17;
        lo + (hi - lo) * ((self.0 >> 11) as f64 / (1u64 << 53) as f64)
    }
}

/// A random state: joint angles in [−π, π], elastic coordinates of a few mm / mrad, rates of
/// order 1 rad/s and 0.1 m/s.
pub fn random_state(model: &Model, rng: &mut Rng) -> Vec<f64> {
    let (m, s) = (model.n_rigid(), model.n_elastic());
    let mut x = Vec::with_capacity(2 * (m + s));
    for _ in 0..m {
        x.push(rng.uniform(-3.1, 3.1));
    }
    for _ in 0..s {
        x.push(rng.uniform(-0.01, 0.01));
    }
    for _ in 0..m {
        x.push(rng.uniform(-1.0, 1.0));
    }
    for _ in 0..s {
        x.push(rng.uniform(-0.1, 0.1));
    }
    x
}

/// Variants of the benchmark models with the features the benchmarks do not use: finer meshes,
/// modal reduction and structural damping (name, base model, elements, modes, damping ratio of
/// every flexible link).
pub const VARIANTS: [(&str, &str, usize, Option<usize>, f64); 4] = [
    ("testbed-8el-2modes-damped", "testbed", 8, Some(2), 0.02),
    ("remgravity-1el-damped", "remgravity", 1, None, 0.03),
    ("laura-sara-3el-2modes", "laura-sara", 3, Some(2), 0.0),
    (
        "remspatial-6el-3modes-damped",
        "remspatial",
        6,
        Some(3),
        0.05,
    ),
];

/// The description of a benchmark model with every flexible link meshed, reduced and damped
/// as given.
pub fn variant_desc(
    base: &str,
    elements: usize,
    modes: Option<usize>,
    damping_ratio: f64,
) -> flex_multibody::desc::ChainDesc {
    let path = repo_root().join("models").join(format!("{base}.toml"));
    let mut desc = load_model(&path).unwrap_or_else(|e| panic!("{e}"));
    for j in &mut desc.joints {
        if let flex_multibody::desc::LinkDesc::Flexible(f) = &mut j.link {
            f.elements = elements;
            f.modes = modes;
            f.damping_ratio = damping_ratio;
        }
    }
    desc
}

/// The benchmark models and their [`VARIANTS`], by name.
pub fn all_models() -> Vec<(String, Model)> {
    let mut out: Vec<(String, Model)> = BENCHMARKS
        .iter()
        .map(|n| (n.to_string(), benchmark(n)))
        .collect();
    for (name, base, el, modes, zeta) in VARIANTS {
        out.push((
            name.to_string(),
            Model::new(variant_desc(base, el, modes, zeta)),
        ));
    }
    out
}
