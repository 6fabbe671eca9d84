//! Seeded Gaussian noise for the emulated sensors (reproducible from the plant file's seed).

use rand::rngs::StdRng;
use rand::{Rng, SeedableRng};

/// Standard normal samples by the Box–Muller transform over a seeded generator.
#[derive(Debug, Clone)]
pub struct Noise {
    rng: StdRng,
    spare: Option<f64>,
}

impl Noise {
    /// A generator seeded with `seed` (same seed, same sequence).
    pub fn new(seed: u64) -> Self {
        Noise {
            rng: StdRng::seed_from_u64(seed),
            spare: None,
        }
    }

    /// One sample of N(0, 1).
    pub fn standard(&mut self) -> f64 {
        if let Some(z) = self.spare.take() {
            return z;
        }
        // u1 in (0, 1] keeps the logarithm finite.
        let u1: f64 = 1.0 - self.rng.random::<f64>();
        let u2: f64 = self.rng.random::<f64>();
        let r = (-2.0 * u1.ln()).sqrt();
        let (s, c) = (2.0 * std::f64::consts::PI * u2).sin_cos();
        self.spare = Some(r * s);
        r * c
    }

    /// One sample of N(0, sigma²); exactly 0, consuming no draw, when `sigma` is 0.
    pub fn gaussian(&mut self, sigma: f64) -> f64 {
        if sigma == 0.0 {
            0.0
        } else {
            sigma * self.standard()
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    /// Mean and variance of 200 000 samples: the standard errors are 1/√n ≈ 0.0022 for the mean
    /// and √(2/n) ≈ 0.0032 for the variance, so 0.01 is over 3 standard errors.
    #[test]
    fn standard_normal_moments() {
        let mut n = Noise::new(7);
        let k = 200_000;
        let xs: Vec<f64> = (0..k).map(|_| n.standard()).collect();
        let mean = xs.iter().sum::<f64>() / k as f64;
        let var = xs.iter().map(|x| (x - mean).powi(2)).sum::<f64>() / k as f64;
        assert!(mean.abs() < 0.01, "mean {mean}");
        assert!((var - 1.0).abs() < 0.01, "variance {var}");
        let mut again = Noise::new(7);
        assert_eq!(again.standard(), xs[0]);
    }
}
