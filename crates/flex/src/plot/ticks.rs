//! Axis ticks and their labels, chosen for the data's range: steps of 1, 2 or 5 × 10ᵏ, and
//! labels with just enough digits that no two ticks read the same — in scientific notation
//! when the values are very small or very large (a strain energy of 1e-7 J must not read
//! "0.0" at every tick).

/// An axis range after padding, and its ticks.
#[derive(Debug, Clone, PartialEq)]
pub struct Ticks {
    /// The axis runs from `range.0` to `range.1` (in the plotted coordinate: log10 of the value
    /// on a log axis).
    pub range: (f64, f64),
    /// Tick positions in the plotted coordinate, increasing, inside `range`.
    pub values: Vec<f64>,
    /// One label per tick, all different.
    pub labels: Vec<String>,
}

/// The half-width given to a range with no extent (a constant series): 5 % of the value, or 1
/// for a value of 0.
fn degenerate_half_width(v: f64) -> f64 {
    if v == 0.0 {
        1.0
    } else {
        0.05 * v.abs()
    }
}

/// `(lo, hi)` widened by `pad` of its span on each side, or around a single value when the
/// span is zero or below round-off of the values (1e-12 relative).
pub fn padded(lo: f64, hi: f64, pad: f64) -> (f64, f64) {
    let (lo, hi) = if lo <= hi { (lo, hi) } else { (hi, lo) };
    let span = hi - lo;
    let scale = lo.abs().max(hi.abs());
    if span <= 1e-12 * scale || span == 0.0 {
        let mid = 0.5 * (lo + hi);
        let w = degenerate_half_width(mid);
        return (mid - w, mid + w);
    }
    (lo - pad * span, hi + pad * span)
}

/// A step of 1, 2 or 5 × 10ᵏ near `span / target`.
fn nice_step(span: f64, target: usize) -> f64 {
    let raw = span / target.max(1) as f64;
    let k = raw.log10().floor();
    let base = 10f64.powf(k);
    let f = raw / base;
    let m = if f < 1.5 {
        1.0
    } else if f < 3.5 {
        2.0
    } else if f < 7.5 {
        5.0
    } else {
        10.0
    };
    m * base
}

/// Ticks of a linear axis over `range`, about `target` of them.
pub fn linear(range: (f64, f64), target: usize) -> Ticks {
    let (lo, hi) = range;
    let step = nice_step(hi - lo, target);
    let first = (lo / step).ceil() as i64;
    let last = (hi / step).floor() as i64;
    let values: Vec<f64> = (first..=last)
        .map(|k| {
            let v = k as f64 * step;
            // k·step carries round-off (0.1·3 = 0.30000000000000004); a tick at 0 must be 0.
            if k == 0 {
                0.0
            } else {
                v
            }
        })
        .collect();
    let labels = labels(&values, step);
    Ticks {
        range,
        values,
        labels,
    }
}

/// Ticks of a log axis whose plotted coordinate is log10 of the value, over `range` (log10
/// units): every decade, and 2 and 5 within it when the range spans fewer than three decades.
/// Labels are the values (`1e-7`, `2e-7`, ...).
pub fn logarithmic(range: (f64, f64)) -> Ticks {
    let (lo, hi) = range;
    let decades = hi - lo;
    let mantissas: &[f64] = if decades < 3.0 {
        &[1.0, 2.0, 5.0]
    } else {
        &[1.0]
    };
    // Every other decade when there are many, to keep the labels apart.
    let every = if decades > 12.0 { 2 } else { 1 };
    let mut values = Vec::new();
    for k in (lo.floor() as i64)..=(hi.ceil() as i64) {
        if k.rem_euclid(every) != 0 {
            continue;
        }
        for &m in mantissas {
            let v = k as f64 + m.log10();
            if v >= lo - 1e-12 && v <= hi + 1e-12 {
                values.push(v);
            }
        }
    }
    let labels = values
        .iter()
        .map(|&v| tidy(format!("{:.0e}", 10f64.powf(v))))
        .collect();
    Ticks {
        range,
        values,
        labels,
    }
}

/// Labels of `values` (spaced by `step`): the fewest digits that keep them apart and within a
/// hundredth of a step of the value; scientific when the largest is below 0.01 or at least 1e5.
pub fn labels(values: &[f64], step: f64) -> Vec<String> {
    let mag = values.iter().fold(0.0f64, |m, v| m.max(v.abs()));
    let scientific = mag > 0.0 && !(1e-2..1e5).contains(&mag);
    for digits in 0..=12 {
        let out: Vec<String> = values
            .iter()
            .map(|&v| {
                if v == 0.0 {
                    "0".to_owned()
                } else if scientific {
                    tidy(format!("{v:.digits$e}"))
                } else {
                    tidy(format!("{v:.digits$}"))
                }
            })
            .collect();
        let accurate = out
            .iter()
            .zip(values)
            .all(|(l, &v)| l.parse::<f64>().is_ok_and(|p| (p - v).abs() <= 0.01 * step));
        let distinct = out.iter().enumerate().all(|(i, a)| !out[..i].contains(a));
        if accurate && distinct {
            return out;
        }
    }
    values.iter().map(|v| format!("{v:e}")).collect()
}

/// "-0" and "-0.00" read as 0.
fn tidy(s: String) -> String {
    if s.starts_with('-') && s[1..].chars().all(|c| c == '0' || c == '.') {
        s[1..].to_owned()
    } else {
        s
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn tiny_values_get_distinct_scientific_labels() {
        let t = linear(padded(0.0, 3.2e-7, 0.05), 6);
        assert!(t.values.len() >= 4, "{t:?}");
        assert!(
            t.labels.iter().all(|l| l == "0" || l.contains('e')),
            "{t:?}"
        );
        let mut sorted = t.labels.clone();
        sorted.dedup();
        assert_eq!(sorted.len(), t.labels.len());
        assert_eq!(linear((-1.2e-5, 1.2e-5), 6).labels.len(), 5);
        assert!(linear((-1.2e-5, 1.2e-5), 6)
            .labels
            .contains(&"-1e-5".to_owned()));
    }

    #[test]
    fn ordinary_ranges_read_plainly() {
        let t = linear((0.0, 5.0), 8);
        assert_eq!(
            t.labels,
            ["0", "0.5", "1.0", "1.5", "2.0", "2.5", "3.0", "3.5", "4.0", "4.5", "5.0"]
                .map(String::from)
        );
        let t = linear((-95.0, 95.0), 6);
        assert_eq!(
            t.labels,
            ["-80", "-60", "-40", "-20", "0", "20", "40", "60", "80"].map(String::from)
        );
    }

    #[test]
    fn a_constant_gets_a_range() {
        assert_eq!(padded(0.0, 0.0, 0.05), (-1.0, 1.0));
        let (a, b) = padded(90.0, 90.0, 0.05);
        assert!((a - 85.5).abs() < 1e-12 && (b - 94.5).abs() < 1e-12);
        assert!(linear(padded(90.0, 90.0, 0.05), 6).values.len() >= 3);
    }

    #[test]
    fn log_ticks_are_decades() {
        let t = logarithmic((-9.3, -2.1));
        assert_eq!(t.labels.first().map(String::as_str), Some("1e-9"));
        assert_eq!(t.labels.last().map(String::as_str), Some("1e-3"));
        let t = logarithmic((-7.2, -5.9));
        assert_eq!(t.labels, ["1e-7", "2e-7", "5e-7", "1e-6"].map(String::from));
    }
}
