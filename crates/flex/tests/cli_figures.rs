//! The figures as a reader sees them: every SVG that an optimisation, a comparison and an
//! experiment write has, on each axis, tick labels that differ from one another (an optimum's
//! strain energy of ~1e-7 J must not read "0.0" at every tick), and a PNG beside it. Quick
//! runs: 15 knots and a few iterations.

use std::collections::BTreeMap;
use std::path::{Path, PathBuf};

mod common;
use common::{flex, stderr, temp_dir};

/// One `<text>` element of plotters' SVG: position, anchor, rotation and content.
#[derive(Debug)]
struct Label {
    x: String,
    y: String,
    anchor: String,
    rotated: bool,
    text: String,
}

fn attr(tag: &str, name: &str) -> Option<String> {
    let key = format!(" {name}=\"");
    let start = tag.find(&key)? + key.len();
    let end = tag[start..].find('"')? + start;
    Some(tag[start..end].to_owned())
}

fn labels(svg: &str) -> Vec<Label> {
    svg.split("<text")
        .skip(1)
        .filter_map(|chunk| {
            let (tag, rest) = chunk.split_once('>')?;
            let (text, _) = rest.split_once("</text>")?;
            Some(Label {
                x: attr(tag, "x")?,
                y: attr(tag, "y")?,
                anchor: attr(tag, "text-anchor").unwrap_or_default(),
                rotated: tag.contains("rotate("),
                text: text.trim().to_owned(),
            })
        })
        .collect()
}

/// The tick labels of each axis: x-axis labels are centred texts sharing a baseline, y-axis
/// labels right-aligned texts sharing a column (plotters' mesh layout). Groups of at least
/// two, keyed by "x@<y>" or "y@<x>".
fn axes(svg: &str) -> BTreeMap<String, Vec<String>> {
    let mut groups: BTreeMap<String, Vec<String>> = BTreeMap::new();
    for l in labels(svg).into_iter().filter(|l| !l.rotated) {
        let key = match l.anchor.as_str() {
            "middle" => format!("x@{}", l.y),
            "end" => format!("y@{}", l.x),
            _ => continue,
        };
        groups.entry(key).or_default().push(l.text);
    }
    groups.retain(|_, v| v.len() >= 2);
    groups
}

fn svgs(dir: &Path) -> Vec<PathBuf> {
    let mut out: Vec<PathBuf> = walk(dir)
        .into_iter()
        .filter(|p| p.extension().is_some_and(|e| e == "svg"))
        .collect();
    out.sort();
    out
}

fn walk(dir: &Path) -> Vec<PathBuf> {
    let mut out = Vec::new();
    for e in std::fs::read_dir(dir).unwrap() {
        let p = e.unwrap().path();
        if p.is_dir() {
            out.extend(walk(&p));
        } else {
            out.push(p);
        }
    }
    out
}

fn run(args: &[&str]) {
    let o = flex(args);
    assert_eq!(o.status.code(), Some(0), "flex {args:?}: {}", stderr(&o));
}

#[test]
fn every_axis_of_every_figure_has_distinct_tick_labels() {
    let dir = temp_dir("figures");
    let s = |p: &Path| p.to_str().unwrap().to_owned();
    let (opt, cmp, exp) = (
        dir.join("optimize"),
        dir.join("compare"),
        dir.join("experiment"),
    );
    let task = "tasks/testbed-task1.toml";
    run(&[
        "optimize",
        task,
        "--knots",
        "15",
        "--max-iters",
        "5",
        "--out",
        &s(&opt),
    ]);
    run(&[
        "compare",
        task,
        "--knots",
        "15",
        "--max-iters",
        "3",
        "--out",
        &s(&cmp),
    ]);
    run(&[
        "run-experiment",
        task,
        "--trajectory",
        &s(&opt.join("trajectory.csv")),
        "--plant",
        "plants/testbed.toml",
        "--out",
        &s(&exp),
    ]);
    let files = svgs(&dir);
    // optimize 7; compare 1 + 7 for each of its six rows (Polynomial, ZV, ZVD, EI,
    // Constrained, Optimal); run-experiment 2.
    assert_eq!(files.len(), 7 + (1 + 6 * 7) + 2, "{files:?}");
    for f in &files {
        let svg = std::fs::read_to_string(f).unwrap();
        let groups = axes(&svg);
        let xs = groups.keys().filter(|k| k.starts_with("x@")).count();
        let ys = groups.keys().filter(|k| k.starts_with("y@")).count();
        assert!(xs >= 1 && ys >= 1, "{}: axes {groups:?}", f.display());
        for (axis, ticks) in &groups {
            assert!(ticks.len() >= 3, "{} {axis}: {ticks:?}", f.display());
            for (i, t) in ticks.iter().enumerate() {
                assert!(
                    !ticks[..i].contains(t),
                    "{} {axis}: the label {t} repeats: {ticks:?}",
                    f.display()
                );
            }
        }
        let png = f.with_extension("png");
        let bytes = std::fs::read(&png).unwrap_or_else(|e| panic!("{}: {e}", png.display()));
        assert!(bytes.starts_with(b"\x89PNG\r\n\x1a\n"), "{}", png.display());
    }
    // The optimum's strain energy is small: its labels are scientific, and the compare
    // figure's log axis spans decades.
    let strain = std::fs::read_to_string(opt.join("strain_energy.svg")).unwrap();
    let y = axes(&strain)
        .into_iter()
        .find(|(k, _)| k.starts_with("y@"))
        .unwrap()
        .1;
    assert!(y.iter().any(|l| l.contains("e-")), "{y:?}");
    let overlay = std::fs::read_to_string(cmp.join("strain_energy.svg")).unwrap();
    let y = axes(&overlay)
        .into_iter()
        .find(|(k, _)| k.starts_with("y@"))
        .unwrap()
        .1;
    assert!(
        y.iter().filter(|l| l.starts_with("1e")).count() >= 3,
        "a log axis over several decades: {y:?}"
    );
    // The joint path marks its start and goal in the legend.
    let path = std::fs::read_to_string(opt.join("joint_path.svg")).unwrap();
    let texts: Vec<String> = labels(&path).into_iter().map(|l| l.text).collect();
    assert!(
        texts.iter().any(|t| t == "start") && texts.iter().any(|t| t == "goal"),
        "{texts:?}"
    );
    let _ = std::fs::remove_dir_all(&dir);
}
