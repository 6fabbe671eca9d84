//! Value checks shared by the model and task loaders: each returns the checked (and, for
//! directions, normalised) value or an error located at the key.

use super::source::{KeyPath, Source};
use super::FileError;

impl Source<'_> {
    /// `value`, or a "missing required key" error at `key`; `what` says what the key holds.
    pub fn required<T>(&self, value: Option<T>, key: &KeyPath, what: &str) -> Result<T, FileError> {
        value.ok_or_else(|| self.missing(key, what))
    }

    /// `x` if finite; `unit` names what it measures, e.g. "m" or "kg" (empty when
    /// dimensionless).
    pub fn finite(&self, key: &KeyPath, x: f64, unit: &str) -> Result<f64, FileError> {
        if x.is_finite() {
            Ok(x)
        } else {
            Err(self.error(key, format!("must be a finite number{}, got {x}", of(unit))))
        }
    }

    /// `x` if finite and > 0.
    pub fn positive(&self, key: &KeyPath, x: f64, unit: &str) -> Result<f64, FileError> {
        self.finite(key, x, unit)?;
        if x > 0.0 {
            Ok(x)
        } else {
            Err(self.error(
                key,
                format!("must be a positive number{}, got {x}", of(unit)),
            ))
        }
    }

    /// `x` if finite and ≥ 0.
    pub fn non_negative(&self, key: &KeyPath, x: f64, unit: &str) -> Result<f64, FileError> {
        self.finite(key, x, unit)?;
        if x >= 0.0 {
            Ok(x)
        } else {
            Err(self.error(
                key,
                format!("must be a non-negative number{}, got {x}", of(unit)),
            ))
        }
    }

    /// `v` if every component is finite (errors name the component, e.g. `origin[2]`).
    pub fn vector(&self, key: &KeyPath, v: [f64; 3], unit: &str) -> Result<[f64; 3], FileError> {
        for (i, &x) in v.iter().enumerate() {
            self.finite(&key.index(i), x, unit)?;
        }
        Ok(v)
    }

    /// `v` scaled to unit length; an error if it is not finite or has zero length.
    pub fn direction(&self, key: &KeyPath, v: [f64; 3]) -> Result<[f64; 3], FileError> {
        self.vector(key, v, "(direction components)")?;
        // Scaling by the largest component first keeps the norm finite for huge entries and
        // non-zero for tiny ones.
        let scale = v.iter().fold(0.0_f64, |m, x| m.max(x.abs()));
        if scale == 0.0 {
            return Err(self.error(
                key,
                format!("must be a direction (non-zero vector), got zero length {v:?}"),
            ));
        }
        let w = v.map(|x| x / scale);
        let norm = w.iter().map(|x| x * x).sum::<f64>().sqrt();
        Ok(w.map(|x| x / norm))
    }
}

/// " of <unit>" for messages, nothing for a dimensionless value.
fn of(unit: &str) -> String {
    if unit.is_empty() {
        String::new()
    } else {
        format!(" of {unit}")
    }
}
