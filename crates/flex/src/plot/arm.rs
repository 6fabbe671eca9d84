//! Pictures of the manipulator itself: its links' shapes at instants of a motion, projected on
//! the drawing plane, as a strip of snapshots (a [`Render`] figure) and as a self-contained
//! HTML animation (inline SVG and a few lines of JavaScript; nothing is fetched).
//!
//! The shapes come from the model's kinematics (`flex_multibody::Model::link_polyline`); this
//! module only projects and draws them.

use super::{joint_colour, Render};
use plotters::coord::Shift;
use plotters::prelude::*;

/// How world points (m) are projected on the drawing plane.
#[derive(Debug, Clone, Copy, PartialEq)]
pub enum View {
    /// From above: (x, y). For arms that move in the horizontal plane.
    Top,
    /// From azimuth `az` (rad, about z from the x axis) and elevation `el` (rad above the
    /// horizontal): screen right = (−sin az, cos az, 0), screen up = (−sin el cos az,
    /// −sin el sin az, cos el).
    Oblique { az: f64, el: f64 },
}

impl View {
    /// The oblique view of spatial arms, azimuth −50° and elevation 30°: from in front of the
    /// arm's zero configuration and above it, so that horizontal links and vertical beams both
    /// show.
    pub const SPATIAL: View = View::Oblique {
        az: -50.0 * std::f64::consts::PI / 180.0,
        el: 30.0 * std::f64::consts::PI / 180.0,
    };

    /// The projection of the world point `p` (m): (right, up) on the drawing plane, m.
    pub fn project(&self, p: [f64; 3]) -> (f64, f64) {
        match *self {
            View::Top => (p[0], p[1]),
            View::Oblique { az, el } => {
                let (sa, ca) = az.sin_cos();
                let (se, ce) = el.sin_cos();
                (
                    -sa * p[0] + ca * p[1],
                    -se * ca * p[0] - se * sa * p[1] + ce * p[2],
                )
            }
        }
    }

    /// The view's name, for captions.
    pub fn describe(&self) -> String {
        match *self {
            View::Top => "seen from above (x right, y up)".to_owned(),
            View::Oblique { az, el } => format!(
                "oblique view from azimuth {:.0}° and elevation {:.0}° (z up)",
                az.to_degrees(),
                el.to_degrees()
            ),
        }
    }
}

/// The arm at one instant: per link (chain order), its projected shape, m.
#[derive(Debug, Clone, PartialEq)]
pub struct Pose {
    /// Time, s.
    pub t: f64,
    /// Per link, the projected points from its joint to its tip.
    pub links: Vec<Vec<(f64, f64)>>,
}

/// A motion drawn as poses, with what every picture of it states.
#[derive(Debug, Clone, PartialEq)]
pub struct ArmMotion {
    /// The task's name, for titles.
    pub title: String,
    /// How the points were projected.
    pub view: View,
    /// The factor the elastic coordinates were multiplied by before drawing.
    pub exaggeration: f64,
    /// The poses, in time order.
    pub poses: Vec<Pose>,
    /// The task's start and goal poses (no deflection), drawn faintly.
    pub ends: Option<(Pose, Pose)>,
}

impl ArmMotion {
    /// (min x, max x, min y, max y) over every pose, m, padded by 8 % (at least 1 cm).
    pub fn bounds(&self) -> (f64, f64, f64, f64) {
        let mut b = (
            f64::INFINITY,
            f64::NEG_INFINITY,
            f64::INFINITY,
            f64::NEG_INFINITY,
        );
        let ends = self.ends.iter().flat_map(|(s, g)| [s, g]);
        for pose in self.poses.iter().chain(ends) {
            for &(x, y) in pose.links.iter().flatten() {
                b = (b.0.min(x), b.1.max(x), b.2.min(y), b.3.max(y));
            }
        }
        if !b.0.is_finite() {
            return (-1.0, 1.0, -1.0, 1.0);
        }
        let pad = (0.08 * (b.1 - b.0).max(b.3 - b.2)).max(0.01);
        (b.0 - pad, b.1 + pad, b.2 - pad, b.3 + pad)
    }

    /// The exaggeration as a caption: "beam deflection drawn ×F".
    pub fn exaggeration_caption(&self) -> String {
        if self.exaggeration == 1.0 {
            "beam deflection to scale (×1)".to_owned()
        } else {
            format!(
                "beam deflection drawn ×{} (exaggerated; joint angles to scale)",
                tidy_factor(self.exaggeration)
            )
        }
    }
}

/// `f` without trailing zeros: 2000, 0.5, 1e+06 for very large ones.
fn tidy_factor(f: f64) -> String {
    if (1e-3..1e6).contains(&f) {
        let s = format!("{f:.3}");
        s.trim_end_matches('0').trim_end_matches('.').to_owned()
    } else {
        format!("{f:e}")
    }
}

/// The largest 1, 2 or 5 × 10ᵏ not above `x` (x > 0), and 1 for x ≤ 1.
pub fn round_factor(x: f64) -> f64 {
    if x.is_nan() || x <= 1.0 || !x.is_finite() {
        return 1.0;
    }
    let k = x.log10().floor();
    let base = 10f64.powf(k);
    let m = x / base;
    let step = if m >= 5.0 {
        5.0
    } else if m >= 2.0 {
        2.0
    } else {
        1.0
    };
    step * base
}

/// Snapshots of an [`ArmMotion`] in a grid of panels, all at one scale, each labelled with
/// its time: the manipulator's configurations as the thesis shows them.
pub struct SnapshotStrip<'a> {
    pub motion: &'a ArmMotion,
    /// Panels per row.
    pub columns: usize,
}

const PANEL: u32 = 300;
const TITLE_HEIGHT: u32 = 64;

impl Render for SnapshotStrip<'_> {
    fn size(&self) -> (u32, u32) {
        let n = self.motion.poses.len().max(1);
        let cols = self.columns.clamp(1, n);
        let rows = n.div_ceil(cols);
        (PANEL * cols as u32, TITLE_HEIGHT + PANEL * rows as u32)
    }

    fn render<DB: DrawingBackend>(&self, root: &DrawingArea<DB, Shift>) -> Result<(), String> {
        let e = |e: DrawingAreaErrorKind<DB::ErrorType>| e.to_string();
        root.fill(&WHITE).map_err(e)?;
        let m = self.motion;
        let (title, body) = root.split_vertically(TITLE_HEIGHT);
        title
            .draw(&Text::new(
                format!("{}: the arm at {} instants", m.title, m.poses.len()),
                (12, 8),
                ("sans-serif", 20).into_font(),
            ))
            .map_err(e)?;
        title
            .draw(&Text::new(
                format!("{}; {}", m.view.describe(), m.exaggeration_caption()),
                (12, 36),
                ("sans-serif", 14).into_font(),
            ))
            .map_err(e)?;
        let n = m.poses.len().max(1);
        let cols = self.columns.clamp(1, n);
        let rows = n.div_ceil(cols);
        let panels = body.split_evenly((rows, cols));
        // One scale for every panel: the larger extent fills a panel.
        let (x0, x1, y0, y1) = m.bounds();
        let half = 0.5 * (x1 - x0).max(y1 - y0);
        let (cx, cy) = (0.5 * (x0 + x1), 0.5 * (y0 + y1));
        for (pose, panel) in m.poses.iter().zip(&panels) {
            panel
                .draw(&Rectangle::new(
                    [(0, 0), (PANEL as i32 - 1, PANEL as i32 - 1)],
                    RGBColor(200, 200, 200).stroke_width(1),
                ))
                .map_err(e)?;
            let mut chart = ChartBuilder::on(panel)
                .margin(6)
                .build_cartesian_2d((cx - half)..(cx + half), (cy - half)..(cy + half))
                .map_err(e)?;
            let faint = RGBColor(200, 200, 200);
            if let Some((s, g)) = &m.ends {
                for p in [s, g] {
                    for link in &p.links {
                        chart
                            .draw_series(std::iter::once(PathElement::new(
                                link.clone(),
                                faint.stroke_width(2),
                            )))
                            .map_err(e)?;
                    }
                }
            }
            for (j, link) in pose.links.iter().enumerate() {
                chart
                    .draw_series(std::iter::once(PathElement::new(
                        link.clone(),
                        joint_colour(j).stroke_width(4),
                    )))
                    .map_err(e)?;
                if let Some(&p) = link.first() {
                    chart
                        .draw_series(std::iter::once(Circle::new(p, 4, BLACK.filled())))
                        .map_err(e)?;
                }
            }
            if let Some(&tip) = pose.links.last().and_then(|l| l.last()) {
                chart
                    .draw_series(std::iter::once(Circle::new(tip, 6, BLACK.filled())))
                    .map_err(e)?;
            }
            panel
                .draw(&Text::new(
                    format!("t = {:.2} s", pose.t),
                    (10, 10),
                    ("sans-serif", 15).into_font(),
                ))
                .map_err(e)?;
        }
        Ok(())
    }
}

/// Points as SVG `points`, metres with y up turned to SVG's y down.
fn svg_points(link: &[(f64, f64)]) -> String {
    link.iter()
        .map(|(x, y)| format!("{x:.6},{:.6}", -y))
        .collect::<Vec<_>>()
        .join(" ")
}

/// A self-contained HTML page animating `motion` in real time (play/pause, a time slider),
/// with its view and exaggeration stated. The SVG's user units are metres.
pub fn animation_html(motion: &ArmMotion, source: &str) -> String {
    let (x0, x1, y0, y1) = motion.bounds();
    let (w, h) = (x1 - x0, y1 - y0);
    // The drawing fits 720 × 560 pixels at the motion's own aspect.
    let scale = (720.0 / w).min(560.0 / h);
    let (px_w, px_h) = (w * scale, h * scale);
    let frames: Vec<String> = motion
        .poses
        .iter()
        .map(|p| {
            let links: Vec<String> = p
                .links
                .iter()
                .map(|l| format!("\"{}\"", svg_points(l)))
                .collect();
            format!("[{}]", links.join(","))
        })
        .collect();
    let times: Vec<String> = motion.poses.iter().map(|p| format!("{:.4}", p.t)).collect();
    let n_links = motion.poses.first().map_or(0, |p| p.links.len());
    let colour = |j: usize| {
        let c = joint_colour(j);
        format!("rgb({},{},{})", c.0, c.1, c.2)
    };
    let mut ghosts = String::new();
    if let Some((s, g)) = &motion.ends {
        for (pose, dash) in [(s, "none"), (g, "6 4")] {
            for l in &pose.links {
                ghosts.push_str(&format!(
                    "<polyline points=\"{}\" fill=\"none\" stroke=\"#bbb\" stroke-width=\"3\" stroke-dasharray=\"{dash}\" vector-effect=\"non-scaling-stroke\"/>\n",
                    svg_points(l)
                ));
            }
        }
    }
    let tip_trace: Vec<String> = motion
        .poses
        .iter()
        .filter_map(|p| p.links.last().and_then(|l| l.last()))
        .map(|(x, y)| format!("{x:.6},{:.6}", -y))
        .collect();
    let links: String = (0..n_links)
        .map(|j| {
            format!(
                "<polyline id=\"link{j}\" fill=\"none\" stroke=\"{}\" stroke-width=\"6\" stroke-linecap=\"round\" stroke-linejoin=\"round\" vector-effect=\"non-scaling-stroke\"/>\n",
                colour(j)
            )
        })
        .collect();
    let title = html_escape(&motion.title);
    format!(
        r##"<!DOCTYPE html>
<html lang="en">
<head>
<meta charset="utf-8">
<title>{title}: the arm in motion</title>
<style>
body {{ font-family: sans-serif; margin: 1.5em; color: #222; }}
svg {{ border: 1px solid #ccc; background: #fff; }}
.controls {{ margin: 0.5em 0; display: flex; gap: 1em; align-items: center; }}
input[type=range] {{ width: 420px; }}
</style>
</head>
<body>
<h1>{title}: the arm in motion</h1>
<p>From <code>{source}</code>, {view}. <strong>{caption}</strong>. Grey: the start (solid) and goal (dashed) configurations; the dotted line is the path of the last link's tip.</p>
<svg id="arm" width="{px_w:.0}" height="{px_h:.0}" viewBox="{vx:.6} {vy:.6} {w:.6} {h:.6}" preserveAspectRatio="xMidYMid meet">
{ghosts}<polyline points="{trace}" fill="none" stroke="#888" stroke-width="1.5" stroke-dasharray="2 3" vector-effect="non-scaling-stroke"/>
{links}<circle id="tip" r="{tip_r:.6}" fill="#222"/>
</svg>
<div class="controls"><button id="play" type="button">Pause</button><input id="slider" type="range" min="0" max="{last}" value="0"><span id="time">t = 0.00 s</span></div>
<script>
const FRAMES = [{frames}];
const TIMES = [{times}];
const slider = document.getElementById("slider");
const label = document.getElementById("time");
const button = document.getElementById("play");
const tip = document.getElementById("tip");
let frame = 0, playing = true, started = null;
function show(k) {{
  frame = k;
  FRAMES[k].forEach((pts, j) => document.getElementById("link" + j).setAttribute("points", pts));
  const last = FRAMES[k][FRAMES[k].length - 1].split(" ").pop().split(",");
  tip.setAttribute("cx", last[0]);
  tip.setAttribute("cy", last[1]);
  slider.value = k;
  label.textContent = "t = " + TIMES[k].toFixed(2) + " s";
}}
function tick(now) {{
  if (playing) {{
    if (started === null) started = now - 1000 * TIMES[frame];
    const t = (now - started) / 1000;
    const end = TIMES[TIMES.length - 1];
    if (t > end + 1) {{ started = now; show(0); }}
    else {{
      let k = frame;
      while (k + 1 < TIMES.length && TIMES[k + 1] <= t) k++;
      if (k !== frame) show(k);
    }}
  }}
  requestAnimationFrame(tick);
}}
button.addEventListener("click", () => {{
  playing = !playing;
  button.textContent = playing ? "Pause" : "Play";
  started = null;
}});
slider.addEventListener("input", () => {{ playing = false; button.textContent = "Play"; show(Number(slider.value)); }});
show(0);
requestAnimationFrame(tick);
</script>
</body>
</html>
"##,
        view = motion.view.describe(),
        caption = html_escape(&motion.exaggeration_caption()),
        source = html_escape(source),
        vx = x0,
        vy = -y1,
        trace = tip_trace.join(" "),
        tip_r = 0.012 * w.max(h),
        last = motion.poses.len().saturating_sub(1),
        frames = frames.join(",\n"),
        times = times.join(","),
    )
}

/// `s` safe inside HTML text and attributes.
pub fn html_escape(s: &str) -> String {
    s.replace('&', "&amp;")
        .replace('<', "&lt;")
        .replace('>', "&gt;")
        .replace('"', "&quot;")
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn projections() {
        assert_eq!(View::Top.project([1.0, 2.0, 3.0]), (1.0, 2.0));
        // Seen from −y (azimuth −90°) at elevation 0: x to the right, z up.
        let side = View::Oblique {
            az: -std::f64::consts::FRAC_PI_2,
            el: 0.0,
        };
        let (r, u) = side.project([1.0, 2.0, 3.0]);
        assert!(
            (r - 1.0).abs() < 1e-15 && (u - 3.0).abs() < 1e-15,
            "{r} {u}"
        );
    }

    #[test]
    fn factors_round_down_to_1_2_5() {
        assert_eq!(round_factor(0.3), 1.0);
        assert_eq!(round_factor(3.7), 2.0);
        assert_eq!(round_factor(7300.0), 5000.0);
        assert_eq!(round_factor(f64::INFINITY), 1.0);
        assert_eq!(tidy_factor(5000.0), "5000");
        assert_eq!(tidy_factor(2.5), "2.5");
    }
}
