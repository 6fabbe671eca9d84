//! Every figure the binary draws, as SVG (plotters' SVG backend needs no system fonts, so
//! figures render the same on a bare machine): line charts here, and the figures of each
//! command in [`trajectory`] (simulations), [`experiment`] (runs on the plant and
//! identification) and [`coupling_map`] (the shaded map with its paths).

pub mod coupling_map;
pub mod experiment;
pub mod trajectory;

use crate::error::{CliError, CliResult};
use crate::output::temp_path;
use plotters::prelude::*;
use std::path::{Path, PathBuf};

/// One curve of a figure: a legend label and its (x, y) points.
pub struct Series {
    pub label: String,
    pub points: Vec<(f64, f64)>,
}

impl Series {
    pub fn new(label: impl Into<String>, points: Vec<(f64, f64)>) -> Self {
        Series {
            label: label.into(),
            points,
        }
    }
}

/// The palette cycled through by the series of a figure.
pub const PALETTE: [RGBColor; 6] = [
    RGBColor(31, 119, 180),
    RGBColor(214, 39, 40),
    RGBColor(44, 160, 44),
    RGBColor(255, 127, 14),
    RGBColor(148, 103, 189),
    RGBColor(23, 190, 207),
];

fn bounds(series: &[Series]) -> ((f64, f64), (f64, f64)) {
    let pts = series
        .iter()
        .flat_map(|s| s.points.iter())
        .filter(|p| p.0.is_finite() && p.1.is_finite());
    let (mut x0, mut x1, mut y0, mut y1) = (
        f64::INFINITY,
        f64::NEG_INFINITY,
        f64::INFINITY,
        f64::NEG_INFINITY,
    );
    for &(x, y) in pts {
        x0 = x0.min(x);
        x1 = x1.max(x);
        y0 = y0.min(y);
        y1 = y1.max(y);
    }
    if !x0.is_finite() {
        return ((0.0, 1.0), (0.0, 1.0));
    }
    let pad = |a: f64, b: f64| {
        let span = (b - a).abs().max(1e-12 * a.abs().max(b.abs())).max(1e-300);
        (a - 0.05 * span, b + 0.05 * span)
    };
    (pad(x0, x1), pad(y0, y1))
}

/// Writes a line chart of `series` to an SVG file at `path`.
pub fn line_chart(
    path: &Path,
    title: &str,
    x_label: &str,
    y_label: &str,
    series: &[Series],
) -> CliResult {
    let fail = |e: String| CliError::Failed(format!("{}: cannot draw figure: {e}", path.display()));
    let ((x0, x1), (y0, y1)) = bounds(series);
    let root = SVGBackend::new(path, (900, 540)).into_drawing_area();
    root.fill(&WHITE).map_err(|e| fail(e.to_string()))?;
    let mut chart = ChartBuilder::on(&root)
        .caption(title, ("sans-serif", 22))
        .margin(12)
        .x_label_area_size(44)
        .y_label_area_size(80)
        .build_cartesian_2d(x0..x1, y0..y1)
        .map_err(|e| fail(e.to_string()))?;
    chart
        .configure_mesh()
        .x_desc(x_label)
        .y_desc(y_label)
        .draw()
        .map_err(|e| fail(e.to_string()))?;
    for (i, s) in series.iter().enumerate() {
        let color = PALETTE[i % PALETTE.len()];
        chart
            .draw_series(LineSeries::new(
                s.points.iter().copied(),
                color.stroke_width(2),
            ))
            .map_err(|e| fail(e.to_string()))?
            .label(s.label.clone())
            .legend(move |(x, y)| {
                PathElement::new(vec![(x, y), (x + 18, y)], color.stroke_width(2))
            });
    }
    if series.len() > 1 || series.iter().any(|s| !s.label.is_empty()) {
        chart
            .configure_series_labels()
            .background_style(WHITE.mix(0.85))
            .border_style(BLACK)
            .draw()
            .map_err(|e| fail(e.to_string()))?;
    }
    root.present().map_err(|e| fail(e.to_string()))?;
    Ok(())
}

/// Draws a figure to a temporary name beside `path` ([`temp_path`]); the caller renames it into
/// place once every file has been produced ([`Drawn`]), so a failure leaves no figure behind.
pub fn draw_to_temp(path: &Path, draw: impl FnOnce(&Path) -> CliResult) -> CliResult<PathBuf> {
    let tmp = temp_path(path);
    if let Err(e) = draw(&tmp) {
        let _ = std::fs::remove_file(&tmp);
        return Err(e);
    }
    Ok(tmp)
}

/// Figures drawn to temporary names, waiting to be renamed into place by [`Drawn::place`]
/// once the other result files are written. Those not placed are removed when it is dropped.
#[derive(Default)]
pub struct Drawn {
    /// (temporary, final) paths.
    files: Vec<(PathBuf, PathBuf)>,
}

impl Drawn {
    /// Draws a figure for `path` to its temporary name ([`draw_to_temp`]).
    pub fn draw(&mut self, path: PathBuf, draw: impl FnOnce(&Path) -> CliResult) -> CliResult {
        let tmp = draw_to_temp(&path, draw)?;
        self.files.push((tmp, path));
        Ok(())
    }

    /// Renames every figure into place.
    pub fn place(mut self) -> CliResult {
        while let Some((tmp, path)) = self.files.pop() {
            if let Err(e) = std::fs::rename(&tmp, &path) {
                let _ = std::fs::remove_file(&tmp);
                return Err(CliError::Failed(format!(
                    "{}: cannot write: {e}",
                    path.display()
                )));
            }
        }
        Ok(())
    }
}

/// Figures already drawn to temporary names: (temporary, final) paths.
impl From<Vec<(PathBuf, PathBuf)>> for Drawn {
    fn from(files: Vec<(PathBuf, PathBuf)>) -> Self {
        Drawn { files }
    }
}

impl Drop for Drawn {
    fn drop(&mut self) {
        for (tmp, _) in &self.files {
            let _ = std::fs::remove_file(tmp);
        }
    }
}
