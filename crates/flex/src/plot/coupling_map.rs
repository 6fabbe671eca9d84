//! The Coupling Map figure (thesis figs. 3.5, 3.14, 3.24, 4.8): λ_max shaded white to dark
//! blue with its colour bar, the least-coupling direction on a coarser lattice, the task's
//! start and goal, the planned path with its corners, and paths read from files.

use super::Render;
use flex_coupling::{CouplingMap, PlannedPath};
use plotters::coord::Shift;
use plotters::prelude::*;

/// Colour scale of the shading.
#[derive(Debug, Clone, Copy, PartialEq, Eq, clap::ValueEnum)]
pub enum Scale {
    /// λ_max / max λ_max, from 0 (white) to 1 (darkest).
    Linear,
    /// log10 λ_max over the six decades below the map's maximum (lower values are white).
    Log,
}

/// A path drawn over the map: its legend label and its points (q_i, q_j), rad.
pub struct OverlayPath {
    /// Legend label.
    pub label: String,
    /// Points (q_i, q_j), rad.
    pub points: Vec<[f64; 2]>,
}

/// Everything the figure shows.
pub struct Figure<'a> {
    /// The map.
    pub map: &'a CouplingMap,
    /// The model's name, for the title.
    pub model_name: &'a str,
    /// The two mapped joints' names (horizontal axis first).
    pub names: [&'a str; 2],
    /// Colour scale of the shading.
    pub scale: Scale,
    /// The task's start and goal in the map's plane, rad, when the input is a task.
    pub ends: Option<([f64; 2], [f64; 2])>,
    /// The planned path, if any.
    pub planned: Option<&'a PlannedPath>,
    /// Paths read from files.
    pub drawn: &'a [OverlayPath],
}

/// Colour levels of the shading: enough for a smooth-looking bar, few enough that runs of
/// equal colour merge into one rectangle (keeping a 201 × 201 map well under 5 MB).
const LEVELS: usize = 64;
/// Decades shown by the log scale.
const LOG_DECADES: f64 = 6.0;
/// Stops of the white-to-dark-blue shading (darker = more coupling, as in the thesis).
const STOPS: [(u8, u8, u8); 5] = [
    (255, 255, 255),
    (198, 219, 239),
    (107, 174, 214),
    (33, 113, 181),
    (8, 48, 107),
];
/// Path colours, chosen to stand out on blue: the planned path first.
const PATH_COLOURS: [RGBColor; 6] = [
    RGBColor(214, 39, 40),
    RGBColor(255, 127, 14),
    RGBColor(44, 160, 44),
    RGBColor(148, 103, 189),
    RGBColor(227, 119, 194),
    RGBColor(140, 86, 75),
];
/// Least-coupling segments per axis (about).
const ARROWS: usize = 24;

fn colour(t: f64) -> RGBColor {
    let x = t.clamp(0.0, 1.0) * (STOPS.len() - 1) as f64;
    let k = (x.floor() as usize).min(STOPS.len() - 2);
    let f = x - k as f64;
    let mix = |a: u8, b: u8| (a as f64 + (b as f64 - a as f64) * f).round() as u8;
    let (a, b) = (STOPS[k], STOPS[k + 1]);
    RGBColor(mix(a.0, b.0), mix(a.1, b.1), mix(a.2, b.2))
}

/// Shade fraction t ∈ [0, 1] of a λ_max value on the figure's scale.
fn shade(v: f64, top: f64, scale: Scale) -> f64 {
    if top <= 0.0 {
        return 0.0;
    }
    match scale {
        Scale::Linear => v / top,
        Scale::Log => {
            let floor = top * 10f64.powf(-LOG_DECADES);
            ((v.max(floor) / floor).log10() / LOG_DECADES).clamp(0.0, 1.0)
        }
    }
}

fn level(t: f64) -> usize {
    ((t * (LEVELS - 1) as f64).round() as usize).min(LEVELS - 1)
}

impl Render for Figure<'_> {
    fn size(&self) -> (u32, u32) {
        (1000, 820)
    }

    fn render<DB: DrawingBackend>(&self, root: &DrawingArea<DB, Shift>) -> Result<(), String> {
        draw(root, self)
    }
}

fn draw<DB: DrawingBackend>(root: &DrawingArea<DB, Shift>, fig: &Figure) -> Result<(), String> {
    let fail = |e: String| e;
    let map = fig.map;
    let spec = map.spec();
    let deg = |r: (f64, f64)| (r.0.to_degrees(), r.1.to_degrees());
    let (xr, yr) = (deg(spec.ranges[0]), deg(spec.ranges[1]));
    root.fill(&WHITE).map_err(|e| fail(e.to_string()))?;
    let (left, right) = root.split_horizontally(870);
    let mut chart = ChartBuilder::on(&left)
        .caption(
            format!(
                "Coupling Map of {}: largest eigenvalue of Q̃ and least-coupling lines",
                fig.model_name
            ),
            ("sans-serif", 20),
        )
        .margin(12)
        .x_label_area_size(48)
        .y_label_area_size(64)
        .build_cartesian_2d(xr.0..xr.1, yr.0..yr.1)
        .map_err(|e| fail(e.to_string()))?;
    chart
        .configure_mesh()
        .disable_mesh()
        .label_style(("sans-serif", 14))
        .axis_desc_style(("sans-serif", 16))
        .x_desc(format!("{} (deg)", fig.names[0]))
        .y_desc(format!("{} (deg)", fig.names[1]))
        .draw()
        .map_err(|e| fail(e.to_string()))?;

    // Shading: node-centred cells, each row's runs of equal colour merged.
    let [ni, nj] = map.grid();
    let h = spec.spacing().map(f64::to_degrees);
    let top = map.max_lambda();
    let cell = |k: usize, a: usize| {
        let c = spec.axis_value(k, a).to_degrees();
        let (lo, hi) = if k == 0 { xr } else { yr };
        ((c - 0.5 * h[k]).max(lo), (c + 0.5 * h[k]).min(hi))
    };
    let mut rects = Vec::new();
    for b in 0..nj {
        let (y0, y1) = cell(1, b);
        let mut a = 0;
        while a < ni {
            let lv = level(shade(map.lambda_max()[map.index(a, b)], top, fig.scale));
            let mut end = a;
            while end + 1 < ni
                && level(shade(
                    map.lambda_max()[map.index(end + 1, b)],
                    top,
                    fig.scale,
                )) == lv
            {
                end += 1;
            }
            let (x0, _) = cell(0, a);
            let (_, x1) = cell(0, end);
            let c = colour(lv as f64 / (LEVELS - 1) as f64);
            rects.push(Rectangle::new([(x0, y0), (x1, y1)], c.filled()));
            a = end + 1;
        }
    }
    chart.draw_series(rects).map_err(|e| fail(e.to_string()))?;

    // Least-coupling segments on a coarser lattice, of constant length on screen.
    let (px, py) = chart.plotting_area().get_pixel_range();
    let sx = (px.end - px.start) as f64 / (xr.1 - xr.0);
    let sy = (py.end - py.start) as f64 / (yr.1 - yr.0);
    let step = [ni, nj].map(|n| (n / ARROWS).max(1));
    let half_px = 0.35 * ((step[0] as f64 * h[0] * sx).min(step[1] as f64 * h[1] * sy));
    let mut segs = Vec::new();
    for b in (step[1] / 2..nj).step_by(step[1]) {
        for a in (step[0] / 2..ni).step_by(step[0]) {
            let idx = map.index(a, b);
            if !map.direction_defined(idx) {
                continue;
            }
            let d = map.directions()[idx];
            let (dx, dy) = (d[0] * sx, d[1] * sy);
            let norm = dx.hypot(dy);
            if norm == 0.0 {
                continue;
            }
            let (ex, ey) = (half_px * dx / norm / sx, half_px * dy / norm / sy);
            let c = map.coord(a, b).map(f64::to_degrees);
            let t = shade(map.lambda_max()[idx], top, fig.scale);
            let ink = if t > 0.55 { WHITE } else { BLACK };
            segs.push(PathElement::new(
                vec![(c[0] - ex, c[1] - ey), (c[0] + ex, c[1] + ey)],
                ink.stroke_width(1),
            ));
        }
    }
    chart
        .draw_series(segs)
        .map_err(|e| fail(e.to_string()))?
        .label("least-coupling direction")
        .legend(|(x, y)| PathElement::new(vec![(x, y), (x + 18, y)], BLACK.stroke_width(1)));

    // Paths: the planned one first, then the files in the order given.
    let mut colours = PATH_COLOURS.iter().cycle();
    let deg_pts = |pts: &[[f64; 2]]| {
        pts.iter()
            .map(|p| (p[0].to_degrees(), p[1].to_degrees()))
            .collect::<Vec<_>>()
    };
    let mut series: Vec<(String, Vec<(f64, f64)>)> = Vec::new();
    if let Some(p) = fig.planned {
        let metric = match p.metric {
            flex_coupling::Metric::LambdaMax => "λ_max metric",
            flex_coupling::Metric::Directional => "directional metric",
        };
        series.push((format!("planned path ({metric})"), deg_pts(&p.points)));
    }
    for d in fig.drawn {
        series.push((d.label.clone(), deg_pts(&d.points)));
    }
    for (label, pts) in series {
        let c = *colours.next().unwrap_or(&PATH_COLOURS[0]);
        chart
            .draw_series(std::iter::once(PathElement::new(pts, c.stroke_width(3))))
            .map_err(|e| fail(e.to_string()))?
            .label(label)
            .legend(move |(x, y)| PathElement::new(vec![(x, y), (x + 18, y)], c.stroke_width(3)));
    }
    if let Some(p) = fig.planned.filter(|p| !p.corners.is_empty()) {
        let corners: Vec<(f64, f64)> = p
            .corners
            .iter()
            .map(|&k| (p.points[k][0].to_degrees(), p.points[k][1].to_degrees()))
            .collect();
        let square = |c: (f64, f64)| {
            EmptyElement::at(c)
                + Rectangle::new([(-5, -5), (5, 5)], WHITE.filled())
                + Rectangle::new([(-5, -5), (5, 5)], PATH_COLOURS[0].stroke_width(2))
        };
        chart
            .draw_series(corners.into_iter().map(square))
            .map_err(|e| fail(e.to_string()))?
            .label("planned path's corners (rest points)")
            .legend(|(x, y)| {
                EmptyElement::at((x + 9, y))
                    + Rectangle::new([(-5, -5), (5, 5)], WHITE.filled())
                    + Rectangle::new([(-5, -5), (5, 5)], PATH_COLOURS[0].stroke_width(2))
            });
    }
    if let Some((s, g)) = fig.ends {
        let s = (s[0].to_degrees(), s[1].to_degrees());
        let g = (g[0].to_degrees(), g[1].to_degrees());
        let ring = |c: (f64, f64)| {
            EmptyElement::at(c)
                + Circle::new((0, 0), 7, WHITE.filled())
                + Circle::new((0, 0), 7, BLACK.stroke_width(2))
        };
        let dot = |c: (f64, f64)| {
            EmptyElement::at(c)
                + Circle::new((0, 0), 7, BLACK.filled())
                + Circle::new((0, 0), 3, WHITE.filled())
        };
        chart
            .draw_series(std::iter::once(ring(s)))
            .map_err(|e| fail(e.to_string()))?
            .label("start")
            .legend(|(x, y)| {
                EmptyElement::at((x + 9, y))
                    + Circle::new((0, 0), 6, WHITE.filled())
                    + Circle::new((0, 0), 6, BLACK.stroke_width(2))
            });
        chart
            .draw_series(std::iter::once(dot(g)))
            .map_err(|e| fail(e.to_string()))?
            .label("goal")
            .legend(|(x, y)| {
                EmptyElement::at((x + 9, y))
                    + Circle::new((0, 0), 6, BLACK.filled())
                    + Circle::new((0, 0), 2, WHITE.filled())
            });
    }
    chart
        .configure_series_labels()
        .position(SeriesLabelPosition::UpperRight)
        .background_style(WHITE.mix(0.9))
        .border_style(BLACK)
        .label_font(("sans-serif", 14))
        .draw()
        .map_err(|e| fail(e.to_string()))?;

    colour_bar(&right, fig, top).map_err(fail)?;
    Ok(())
}

/// The colour bar: λ_max on the figure's scale (log: the axis is log10 λ_max).
fn colour_bar<DB: DrawingBackend>(
    area: &DrawingArea<DB, Shift>,
    fig: &Figure,
    top: f64,
) -> Result<(), String> {
    let (lo, hi, desc) = match fig.scale {
        Scale::Linear => (0.0, if top > 0.0 { top } else { 1.0 }, "λ_max".to_owned()),
        Scale::Log => {
            let t = if top > 0.0 { top.log10() } else { 0.0 };
            (t - LOG_DECADES, t, "λ_max (log scale)".to_owned())
        }
    };
    let mut bar = ChartBuilder::on(area)
        .margin_top(46)
        .margin_bottom(60)
        .margin_right(30)
        .y_label_area_size(84)
        .set_label_area_size(LabelAreaPosition::Bottom, 0)
        .build_cartesian_2d(0.0..1.0, lo..hi)
        .map_err(|e| e.to_string())?;
    bar.configure_mesh()
        .disable_mesh()
        .disable_x_axis()
        .set_tick_mark_size(LabelAreaPosition::Left, 6)
        .label_style(("sans-serif", 13))
        .axis_desc_style(("sans-serif", 15))
        .y_desc(desc)
        .y_label_formatter(&|v| match fig.scale {
            Scale::Linear => format!("{v:.2e}"),
            Scale::Log => format!("{:.1e}", 10f64.powf(*v)),
        })
        .draw()
        .map_err(|e| e.to_string())?;
    let rects = (0..LEVELS).map(|k| {
        let (a, b) = (k as f64 / LEVELS as f64, (k + 1) as f64 / LEVELS as f64);
        Rectangle::new(
            [(0.0, lo + (hi - lo) * a), (1.0, lo + (hi - lo) * b)],
            colour(k as f64 / (LEVELS - 1) as f64).filled(),
        )
    });
    bar.draw_series(rects).map_err(|e| e.to_string())?;
    bar.draw_series(std::iter::once(Rectangle::new(
        [(0.0, lo), (1.0, hi)],
        BLACK.stroke_width(1),
    )))
    .map_err(|e| e.to_string())?;
    Ok(())
}
