//! Every figure the binary draws, each written twice side by side: `NAME.svg` and `NAME.png`
//! (the PNG to paste into a document or a message). The text is set in DejaVu Sans, embedded in
//! the binary, so the PNG renders the same on a bare machine without system fonts.
//!
//! Line charts are here ([`LineChart`]); the figures of each command are in [`trajectory`]
//! (simulations), [`experiment`] (runs on the plant and identification), [`coupling_map`] (the
//! shaded map with its paths) and [`arm`] (the manipulator's configurations). Every figure
//! implements [`Render`], drawn once per backend.
//!
//! Conventions shared by every figure: ticks chosen for the data's range with labels that
//! differ ([`ticks`]), legends in a strip to the right of the plot (never over the data), a
//! colour per joint ([`joint_colour`], by the joint's index in chain order) and per compared
//! trajectory ([`trajectory_colour`]), log axes where values span decades.

pub mod arm;
pub mod coupling_map;
pub mod experiment;
pub mod ticks;
pub mod trajectory;

use crate::error::{CliError, CliResult};
use crate::output::temp_path;
use plotters::coord::Shift;
use plotters::prelude::*;
use std::path::{Path, PathBuf};
use std::sync::Once;

/// The palette of joints (index = joint in chain order, cycled) and of other series.
pub const PALETTE: [RGBColor; 8] = [
    RGBColor(31, 119, 180),
    RGBColor(214, 39, 40),
    RGBColor(44, 160, 44),
    RGBColor(255, 127, 14),
    RGBColor(148, 103, 189),
    RGBColor(23, 190, 207),
    RGBColor(140, 86, 75),
    RGBColor(227, 119, 194),
];

/// Colours of the compared trajectories by name, the same in every figure: Polynomial grey,
/// ZV green, ZVD purple, EI brown, Constrained orange, Optimal blue.
pub const TRAJECTORY_COLOURS: [(&str, RGBColor); 6] = [
    ("Polynomial", RGBColor(110, 110, 110)),
    ("ZV", RGBColor(44, 160, 44)),
    ("ZVD", RGBColor(148, 103, 189)),
    ("EI", RGBColor(140, 86, 75)),
    ("Constrained", RGBColor(255, 127, 14)),
    ("Optimal", RGBColor(31, 119, 180)),
];

/// The colour of the compared trajectory `name` ([`TRAJECTORY_COLOURS`]; pink for others).
pub fn trajectory_colour(name: &str) -> RGBColor {
    TRAJECTORY_COLOURS
        .iter()
        .find(|(n, _)| *n == name)
        .map_or(RGBColor(227, 119, 194), |(_, c)| *c)
}

/// The colour of joint `j` (chain order) in every figure.
pub fn joint_colour(j: usize) -> RGBColor {
    PALETTE[j % PALETTE.len()]
}

/// A figure that can be drawn on any plotters backend.
pub trait Render {
    /// Width and height, pixels.
    fn size(&self) -> (u32, u32);
    /// Draws the figure on `root`, which has [`Render::size`].
    fn render<DB: DrawingBackend>(&self, root: &DrawingArea<DB, Shift>) -> Result<(), String>;
}

/// DejaVu Sans as plotters' "sans-serif", registered once per process.
fn register_fonts() {
    static FONTS: Once = Once::new();
    FONTS.call_once(|| {
        // The bytes are a valid TrueType font shipped by the `dejavu` crate: this cannot fail.
        let _ = plotters::style::register_font(
            "sans-serif",
            FontStyle::Normal,
            dejavu::sans::regular(),
        );
    });
}

/// The figure as SVG text.
pub fn svg_text(fig: &impl Render) -> Result<String, String> {
    register_fonts();
    let mut text = String::new();
    {
        let root = SVGBackend::with_string(&mut text, fig.size()).into_drawing_area();
        fig.render(&root)?;
        root.present().map_err(|e| e.to_string())?;
    }
    Ok(text)
}

/// The figure as PNG bytes.
pub fn png_bytes(fig: &impl Render) -> Result<Vec<u8>, String> {
    register_fonts();
    let (w, h) = fig.size();
    let mut rgb = vec![0u8; 3 * w as usize * h as usize];
    {
        let root = BitMapBackend::with_buffer(&mut rgb, (w, h)).into_drawing_area();
        fig.render(&root)?;
        root.present().map_err(|e| e.to_string())?;
    }
    let mut png = Vec::new();
    image::codecs::png::PngEncoder::new(&mut png)
        .write_image(&rgb, w, h, image::ColorType::Rgb8)
        .map_err(|e| e.to_string())?;
    Ok(png)
}

use image::ImageEncoder;

/// Figures drawn to temporary names, waiting to be renamed into place by [`Drawn::place`]
/// once the other result files are written. Those not placed are removed when it is dropped.
#[derive(Default)]
pub struct Drawn {
    /// (temporary, final) paths.
    files: Vec<(PathBuf, PathBuf)>,
}

impl Drawn {
    /// Draws `fig` as `svg_path` (which ends in `.svg`) and the PNG beside it, both to their
    /// temporary names.
    pub fn add(&mut self, svg_path: PathBuf, fig: &impl Render) -> CliResult {
        let fail = |e: String| {
            CliError::Failed(format!("{}: cannot draw figure: {e}", svg_path.display()))
        };
        let svg = svg_text(fig).map_err(fail)?;
        let png = png_bytes(fig).map_err(fail)?;
        let png_path = svg_path.with_extension("png");
        for (path, bytes) in [(svg_path.clone(), svg.into_bytes()), (png_path, png)] {
            let tmp = temp_path(&path);
            if let Err(e) = std::fs::write(&tmp, bytes) {
                let _ = std::fs::remove_file(&tmp);
                return Err(CliError::Failed(format!(
                    "{}: cannot write: {e}",
                    path.display()
                )));
            }
            self.files.push((tmp, path));
        }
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

impl Drop for Drawn {
    fn drop(&mut self) {
        for (tmp, _) in &self.files {
            let _ = std::fs::remove_file(tmp);
        }
    }
}

/// Draws `fig` as `svg_path` and its PNG, placed at once.
pub fn save(svg_path: &Path, fig: &impl Render) -> CliResult {
    let mut d = Drawn::default();
    d.add(svg_path.to_owned(), fig)?;
    d.place()
}

/// How an axis maps values.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Scale {
    Linear,
    /// Log10 of the value; values ≤ 0 are drawn at the axis's floor.
    Log,
}

/// An axis: its label (with the unit) and scale.
#[derive(Debug, Clone)]
pub struct Axis {
    pub label: String,
    pub scale: Scale,
}

impl Axis {
    pub fn linear(label: impl Into<String>) -> Self {
        Axis {
            label: label.into(),
            scale: Scale::Linear,
        }
    }

    pub fn log(label: impl Into<String>) -> Self {
        Axis {
            label: label.into(),
            scale: Scale::Log,
        }
    }
}

/// How a curve is stroked.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Stroke {
    Solid,
    Dashed,
}

/// One curve of a figure: a legend label (empty: none), its (x, y) points, colour and stroke.
#[derive(Debug, Clone)]
pub struct Series {
    pub label: String,
    pub points: Vec<(f64, f64)>,
    pub colour: RGBColor,
    pub stroke: Stroke,
}

impl Series {
    pub fn new(label: impl Into<String>, points: Vec<(f64, f64)>, colour: RGBColor) -> Self {
        Series {
            label: label.into(),
            points,
            colour,
            stroke: Stroke::Solid,
        }
    }

    pub fn dashed(mut self) -> Self {
        self.stroke = Stroke::Dashed;
        self
    }
}

/// A marked point: the start (open ring) or the goal (filled dot) of a path.
#[derive(Debug, Clone, Copy, PartialEq)]
pub enum Marker {
    Start((f64, f64)),
    Goal((f64, f64)),
}

impl Marker {
    fn at(&self) -> (f64, f64) {
        match *self {
            Marker::Start(p) | Marker::Goal(p) => p,
        }
    }

    fn label(&self) -> &'static str {
        match self {
            Marker::Start(_) => "start",
            Marker::Goal(_) => "goal",
        }
    }
}

/// Draws marker `m`'s symbol centred at pixel `c`.
fn marker_symbol<DB: DrawingBackend>(
    area: &DrawingArea<DB, Shift>,
    m: &Marker,
    c: (i32, i32),
) -> Result<(), String> {
    let e = |e: DrawingAreaErrorKind<DB::ErrorType>| e.to_string();
    match m {
        Marker::Start(_) => {
            area.draw(&Circle::new(c, 7, WHITE.filled())).map_err(e)?;
            area.draw(&Circle::new(c, 7, BLACK.stroke_width(2)))
                .map_err(e)
        }
        Marker::Goal(_) => {
            area.draw(&Circle::new(c, 7, BLACK.filled())).map_err(e)?;
            area.draw(&Circle::new(c, 3, WHITE.filled())).map_err(e)
        }
    }
}

/// One entry of a legend.
pub enum LegendEntry {
    Line {
        label: String,
        colour: RGBColor,
        stroke: Stroke,
        width: u32,
    },
    Marker(Marker),
}

impl LegendEntry {
    fn label(&self) -> &str {
        match self {
            LegendEntry::Line { label, .. } => label,
            LegendEntry::Marker(m) => m.label(),
        }
    }
}

/// Width (pixels) of a legend strip for `entries`: 0 when there are none.
pub fn legend_width(entries: &[LegendEntry]) -> u32 {
    let longest = entries
        .iter()
        .map(|e| e.label().chars().count())
        .max()
        .unwrap_or(0);
    if entries.is_empty() {
        0
    } else {
        (48 + 8 * longest as u32).clamp(110, 320)
    }
}

/// Draws `entries` down the strip `area`, from `top` pixels.
pub fn draw_legend<DB: DrawingBackend>(
    area: &DrawingArea<DB, Shift>,
    entries: &[LegendEntry],
    top: i32,
) -> Result<(), String> {
    let e = |e: DrawingAreaErrorKind<DB::ErrorType>| e.to_string();
    let font = ("sans-serif", 14).into_font();
    for (k, entry) in entries.iter().enumerate() {
        let y = top + 22 * k as i32;
        let (x0, x1) = (8, 34);
        match entry {
            LegendEntry::Line {
                colour,
                stroke,
                width,
                ..
            } => {
                let style = colour.stroke_width(*width);
                match stroke {
                    Stroke::Solid => {
                        area.draw(&PathElement::new(vec![(x0, y), (x1, y)], style))
                            .map_err(e)?;
                    }
                    Stroke::Dashed => {
                        for s in [x0, x0 + 10, x0 + 20] {
                            area.draw(&PathElement::new(vec![(s, y), (s + 6, y)], style))
                                .map_err(e)?;
                        }
                    }
                }
            }
            LegendEntry::Marker(m) => marker_symbol(area, m, ((x0 + x1) / 2, y))?,
        }
        area.draw(&Text::new(
            entry.label().to_owned(),
            (x1 + 8, y - 8),
            font.clone(),
        ))
        .map_err(e)?;
    }
    Ok(())
}

/// A line chart: curves over linear or log axes, optional start/goal markers, and a legend
/// to the right of the plot when any curve is labelled.
#[derive(Debug, Clone)]
pub struct LineChart {
    pub title: String,
    pub x: Axis,
    pub y: Axis,
    pub series: Vec<Series>,
    pub markers: Vec<Marker>,
}

/// The figure size of a line chart, pixels.
const LINE_CHART_SIZE: (u32, u32) = (900, 540);
/// Ticks aimed at along x and y.
const X_TICKS: usize = 8;
const Y_TICKS: usize = 6;
/// Decades a log axis shows at most below its largest value.
const LOG_DECADES_SHOWN: f64 = 10.0;

impl LineChart {
    pub fn new(title: impl Into<String>, x: Axis, y: Axis, series: Vec<Series>) -> Self {
        LineChart {
            title: title.into(),
            x,
            y,
            series,
            markers: Vec::new(),
        }
    }

    pub fn with_markers(mut self, markers: Vec<Marker>) -> Self {
        self.markers = markers;
        self
    }

    fn legend(&self) -> Vec<LegendEntry> {
        let mut out: Vec<LegendEntry> = self
            .series
            .iter()
            .filter(|s| !s.label.is_empty())
            .map(|s| LegendEntry::Line {
                label: s.label.clone(),
                colour: s.colour,
                stroke: s.stroke,
                width: 2,
            })
            .collect();
        out.extend(self.markers.iter().copied().map(LegendEntry::Marker));
        out
    }

    /// The plotted coordinates of the series' finite points along `axis` (x: 0, y: 1).
    fn plotted(&self, axis: usize) -> Vec<f64> {
        let scale = if axis == 0 {
            self.x.scale
        } else {
            self.y.scale
        };
        let mut v: Vec<f64> = self
            .series
            .iter()
            .flat_map(|s| s.points.iter())
            .chain(self.markers.iter().map(|m| match m {
                Marker::Start(p) | Marker::Goal(p) => p,
            }))
            .map(|p| if axis == 0 { p.0 } else { p.1 })
            .filter(|v| v.is_finite())
            .collect();
        if scale == Scale::Log {
            v.retain(|&x| x > 0.0);
            v.iter_mut().for_each(|x| *x = x.log10());
        }
        v
    }

    /// The axis's ticks over the data (log: at most [`LOG_DECADES_SHOWN`] below the top).
    fn ticks(&self, axis: usize) -> ticks::Ticks {
        let scale = if axis == 0 {
            self.x.scale
        } else {
            self.y.scale
        };
        let v = self.plotted(axis);
        let lo = v.iter().copied().fold(f64::INFINITY, f64::min);
        let hi = v.iter().copied().fold(f64::NEG_INFINITY, f64::max);
        let (lo, hi) = if lo.is_finite() { (lo, hi) } else { (0.0, 1.0) };
        match scale {
            Scale::Linear => ticks::linear(
                ticks::padded(lo, hi, 0.03),
                if axis == 0 { X_TICKS } else { Y_TICKS },
            ),
            Scale::Log => {
                let lo = lo.max(hi - LOG_DECADES_SHOWN);
                let (a, b) = if hi - lo < 0.5 {
                    (lo - 0.5, hi + 0.5)
                } else {
                    (lo - 0.05 * (hi - lo), hi + 0.05 * (hi - lo))
                };
                ticks::logarithmic((a, b))
            }
        }
    }
}

/// A linear coordinate with the ticks of [`ticks`] as its key points (plotters' own choice of
/// key points cannot be told to keep the labels apart).
struct TickedAxis {
    range: (f64, f64),
    ticks: Vec<f64>,
}

impl From<&ticks::Ticks> for TickedAxis {
    fn from(t: &ticks::Ticks) -> Self {
        TickedAxis {
            range: t.range,
            ticks: t.values.clone(),
        }
    }
}

impl Ranged for TickedAxis {
    type FormatOption = plotters::coord::ranged1d::DefaultFormatting;
    type ValueType = f64;

    fn map(&self, value: &f64, limit: (i32, i32)) -> i32 {
        let (lo, hi) = self.range;
        let f = (value - lo) / (hi - lo);
        limit.0 + (f * (limit.1 - limit.0) as f64).round() as i32
    }

    fn key_points<H: plotters::coord::ranged1d::KeyPointHint>(&self, _hint: H) -> Vec<f64> {
        self.ticks.clone()
    }

    fn range(&self) -> std::ops::Range<f64> {
        self.range.0..self.range.1
    }
}

/// The value `v` in the plotted coordinate of `scale`, clamped into `range` for a log axis
/// (zero and negative values sit on the axis's floor).
fn to_plot(v: f64, scale: Scale, range: (f64, f64)) -> f64 {
    match scale {
        Scale::Linear => v,
        Scale::Log => {
            if v > 0.0 {
                v.log10().clamp(range.0, range.1)
            } else {
                range.0
            }
        }
    }
}

impl Render for LineChart {
    fn size(&self) -> (u32, u32) {
        LINE_CHART_SIZE
    }

    fn render<DB: DrawingBackend>(&self, root: &DrawingArea<DB, Shift>) -> Result<(), String> {
        let e = |e: DrawingAreaErrorKind<DB::ErrorType>| e.to_string();
        root.fill(&WHITE).map_err(e)?;
        let legend = self.legend();
        let lw = legend_width(&legend);
        let (w, _) = self.size();
        let (plot_area, legend_area) = root.split_horizontally(w - lw);
        let (xt, yt) = (self.ticks(0), self.ticks(1));
        let mut chart = ChartBuilder::on(&plot_area)
            .caption(&self.title, ("sans-serif", 20))
            .margin(12)
            .margin_right(if lw > 0 { 4 } else { 24 })
            .x_label_area_size(48)
            .y_label_area_size(84)
            .build_cartesian_2d(TickedAxis::from(&xt), TickedAxis::from(&yt))
            .map_err(e)?;
        let label_of = |t: &ticks::Ticks, v: f64| {
            t.values
                .iter()
                .position(|&x| x == v)
                .map_or_else(String::new, |i| t.labels[i].clone())
        };
        chart
            .configure_mesh()
            .light_line_style(TRANSPARENT)
            .bold_line_style(RGBColor(225, 225, 225))
            .label_style(("sans-serif", 14))
            .axis_desc_style(("sans-serif", 16))
            .x_desc(self.x.label.clone())
            .y_desc(self.y.label.clone())
            .x_label_formatter(&|v| label_of(&xt, *v))
            .y_label_formatter(&|v| label_of(&yt, *v))
            .draw()
            .map_err(e)?;
        for s in &self.series {
            let pts: Vec<(f64, f64)> = s
                .points
                .iter()
                .filter(|p| p.0.is_finite() && p.1.is_finite())
                .map(|&(x, y)| {
                    (
                        to_plot(x, self.x.scale, xt.range),
                        to_plot(y, self.y.scale, yt.range),
                    )
                })
                .collect();
            let style = s.colour.stroke_width(2);
            match s.stroke {
                Stroke::Solid => {
                    chart.draw_series(LineSeries::new(pts, style)).map_err(e)?;
                }
                Stroke::Dashed => {
                    chart
                        .draw_series(DashedLineSeries::new(pts, 6, 4, style))
                        .map_err(e)?;
                }
            }
        }
        for m in &self.markers {
            let (x, y) = m.at();
            let c = chart.backend_coord(&(
                to_plot(x, self.x.scale, xt.range),
                to_plot(y, self.y.scale, yt.range),
            ));
            // Markers are drawn on the whole figure, in pixels of the root area.
            marker_symbol(root, m, c)?;
        }
        if lw > 0 {
            draw_legend(&legend_area, &legend, 60)?;
        }
        Ok(())
    }
}
