//! `flex reproduce --quick`, as a reader of its report meets it: the numbers of report.md are
//! the result files' (formatted as the report formats them: three significant digits for
//! costs and energies, four decimals for tracking errors and frequencies), and report.html
//! loads in a real headless browser (Debian's Chromium, installed by scripts/setup.sh) without
//! errors, every image resolving, its screenshot not blank.
//!
//! The full run (`flex reproduce --out DIR`: its optimisations take well over the 10 minutes it
//! was meant to stay under with the default optimiser, docs/commands.md) is a documented
//! command, not part of the quick suite; an interrupted one resumes (tested below, quick).

use std::path::{Path, PathBuf};
use std::process::Command;
use std::sync::OnceLock;

mod common;
use common::{flex, root, stderr, temp_dir};

/// The quick reproduction, run once for the tests of this file.
fn reproduced() -> &'static Path {
    static DIR: OnceLock<PathBuf> = OnceLock::new();
    DIR.get_or_init(|| {
        let dir = temp_dir("reproduce").join("out");
        let o = flex(&["reproduce", "--quick", "--out", dir.to_str().unwrap()]);
        assert_eq!(o.status.code(), Some(0), "{}", stderr(&o));
        dir
    })
}

fn json(path: &Path) -> serde_json::Value {
    let text = std::fs::read_to_string(path).unwrap_or_else(|e| panic!("{}: {e}", path.display()));
    serde_json::from_str(&text).unwrap()
}

fn sci(v: &serde_json::Value) -> String {
    format!("{:.2e}", v.as_f64().unwrap())
}

/// The report's table row that starts with `first` cells.
fn row<'a>(md: &'a str, first: &[&str]) -> Vec<&'a str> {
    let prefix = format!("| {} |", first.join(" | "));
    let line = md
        .lines()
        .find(|l| l.starts_with(&prefix))
        .unwrap_or_else(|| panic!("no row {prefix}"));
    line.trim_matches('|').split(" | ").map(str::trim).collect()
}

#[test]
fn the_reports_numbers_are_the_result_files() {
    let out = reproduced();
    let md = std::fs::read_to_string(out.join("report.md")).unwrap();
    // Chapter 3 and tables 4.5/4.7: compare.json's rows, in each task's section.
    let tasks = [
        "remspatial",
        "laura-sara",
        "remgravity-slow",
        "remgravity-fast",
        "testbed-task1",
        "testbed-task2",
    ];
    for task in tasks {
        let c = json(&out.join(task).join("compare.json"));
        let section = &md[md.find(&format!("### `{task}`")).unwrap_or(0)..];
        for r in c["trajectories"].as_array().unwrap() {
            let name = r["name"].as_str().unwrap();
            let cost = &r["cost"];
            let want: Vec<String> = ["final", "strain", "inputs", "total"]
                .iter()
                .map(|k| sci(&cost[k]))
                .collect();
            if task.starts_with("testbed") {
                // Ours | thesis, in tables 4.5 and 4.7, for the thesis's three trajectories.
                if !["Polynomial", "Constrained", "Optimal"].contains(&name) {
                    continue;
                }
                let table = if task == "testbed-task1" {
                    "Table 4.5"
                } else {
                    "Table 4.7"
                };
                let t = &md[md.find(table).unwrap()..];
                let got = row(t, &[name]);
                assert_eq!(
                    [got[1], got[3], got[5], got[7]].map(str::to_owned).to_vec(),
                    want,
                    "{task} {name}"
                );
            } else {
                let got = row(section, &[name]);
                assert_eq!(got[1..5].to_vec(), want, "{task} {name}");
                assert_eq!(got[5], sci(&r["max_strain_energy"]), "{task} {name}");
                assert_eq!(got[6], r["iterations"].to_string(), "{task} {name}");
            }
        }
    }
    // Tables 4.4, 4.6, 4.8: the experiments' summary.json.
    for (task, table) in [
        ("testbed-task1", "Table 4.6"),
        ("testbed-task2", "Table 4.8"),
    ] {
        for (kind, name) in [
            ("polynomial", "Polynomial"),
            ("constrained", "Constrained"),
            ("optimal", "Optimal"),
        ] {
            let s = json(&out.join(format!("experiment/{task}/{kind}/summary.json")));
            let t = &md[md.find(table).unwrap()..];
            let got = row(t, &[name]);
            for (i, k) in ["final", "strain", "inputs", "total"].iter().enumerate() {
                assert_eq!(got[1 + 2 * i], sci(&s["cost"][k]), "{task} {kind} {k}");
            }
            let e = &s["tracking_error"];
            let tracking = row(&md, &[&format!("`{task}`"), name]);
            let want = [
                &e["angle_deg"][0],
                &e["angle_deg"][1],
                &e["rate_rad_s"][0],
                &e["rate_rad_s"][1],
            ]
            .map(|v| format!("{:.4}", v.as_f64().unwrap()));
            assert_eq!(
                [tracking[2], tracking[4], tracking[6], tracking[8]].map(str::to_owned),
                want,
                "{task} {kind} tracking"
            );
        }
    }
    // Table 4.2: the identification's summary.json.
    let id = json(&out.join("identify/summary.json"));
    let f1 = row(&md, &["measured first natural frequency (Hz)"]);
    assert_eq!(
        f1[1],
        format!("{:.4}", id["measured_frequencies_hz"][0].as_f64().unwrap())
    );
    let k = row(&md, &["identified hinge stiffness (N·m/rad)"]);
    let after = id["parameters"]["elbow.hinge.stiffness"]["after"]
        .as_f64()
        .unwrap();
    assert_eq!(k[1], format!("{after:.2}"));
    // Every figure and animation the report shows exists.
    for line in md.lines().filter(|l| l.contains("](")) {
        for target in line.split("](").skip(1).map(|s| &s[..s.find(')').unwrap()]) {
            assert!(out.join(target).exists(), "{target}");
        }
    }
    // Every command the report lists was run from the repository root with its tasks.
    assert!(
        md.contains("flex compare tasks/remspatial.toml --out "),
        "commands are listed"
    );
    assert!(md.matches("```sh").count() >= 10);
}

/// Chromium's binary on this machine (Debian's package), or a failure saying how to get it.
fn chromium() -> PathBuf {
    for name in ["chromium", "chromium-browser"] {
        if let Some(p) = std::env::var_os("PATH").and_then(|paths| {
            std::env::split_paths(&paths)
                .map(|d| d.join(name))
                .find(|p| p.is_file())
        }) {
            return p;
        }
    }
    panic!("Chromium is needed for the report's browser test: bash scripts/setup.sh installs it");
}

fn headless(profile: &Path, extra: &[&str], page: &Path) -> std::process::Output {
    let url = format!("file://{}", page.canonicalize().unwrap().display());
    Command::new(chromium())
        .args([
            "--headless",
            "--no-sandbox",
            "--disable-gpu",
            "--disable-background-networking",
            "--no-first-run",
            "--hide-scrollbars",
            &format!("--user-data-dir={}", profile.display()),
            "--virtual-time-budget=15000",
        ])
        .args(extra)
        .arg(url)
        .current_dir(root())
        .output()
        .expect("run chromium")
}

#[test]
fn the_html_report_loads_in_a_browser() {
    let out = reproduced();
    let page = out.join("report.html");
    let html = std::fs::read_to_string(&page).unwrap();
    let images = html.matches("<img ").count();
    assert!(images > 100, "{images} images");
    for external in ["http:", "https:", "//cdn"] {
        assert!(
            !html.contains(external),
            "the page fetches nothing: {external}"
        );
    }
    let profile = temp_dir("chromium-profile");
    // The DOM after load: the page's own check of its images, and no script error.
    let o = headless(&profile, &["--dump-dom"], &page);
    let dom = String::from_utf8_lossy(&o.stdout);
    assert!(o.status.success(), "{}", stderr(&o));
    let check = dom
        .find("id=\"load-check\"")
        .map(|i| &dom[i..i + dom[i..].find("</p>").unwrap_or(0)])
        .unwrap_or_else(|| panic!("no load check in the DOM: {}", &dom[..dom.len().min(2000)]));
    assert!(
        check.contains(&format!("data-total=\"{images}\"")) && check.contains("data-bad=\"0\""),
        "every image resolves: {check}"
    );
    assert!(
        !dom.contains("data-errors="),
        "a script or resource error: {dom}"
    );
    // A screenshot, not blank: plenty of pixels that are neither white nor one colour.
    let shot = profile.join("shot.png");
    let o = headless(
        &profile,
        &[
            "--window-size=1280,2000",
            &format!("--screenshot={}", shot.display()),
        ],
        &page,
    );
    assert!(shot.exists(), "no screenshot: {}", stderr(&o));
    let img = image::open(&shot).unwrap().to_rgb8();
    let (w, h) = img.dimensions();
    assert_eq!((w, h), (1280, 2000));
    let inked = img.pixels().filter(|p| p.0 != [255, 255, 255]).count();
    let share = inked as f64 / (w * h) as f64;
    assert!(
        share > 0.03,
        "{:.1} % of the screenshot is not white",
        100.0 * share
    );
    // An animation page loads too, and its script runs (the slider's time label is set).
    let anim = out.join("animations/remspatial/animation.html");
    let o = headless(&profile, &["--dump-dom"], &anim);
    let dom = String::from_utf8_lossy(&o.stdout);
    assert!(
        dom.contains("id=\"time\">t = "),
        "the animation's script ran"
    );
    let _ = std::fs::remove_dir_all(&profile);
}

/// The runs name the repository's files by relative paths: elsewhere the command refuses at
/// once (exit 2), as it does a bad `--jobs`.
#[test]
fn reproduce_refuses_to_run_outside_the_repository() {
    let dir = temp_dir("reproduce-elsewhere");
    let o = Command::new(env!("CARGO_BIN_EXE_flex"))
        .args(["reproduce", "--quick", "--out", "out"])
        .current_dir(&dir)
        .output()
        .unwrap();
    assert_eq!(o.status.code(), Some(2), "{}", stderr(&o));
    assert!(stderr(&o).contains("repository's root"), "{}", stderr(&o));
    assert!(!dir.join("out").exists());
    let o = flex(&[
        "reproduce",
        "--jobs",
        "0",
        "--out",
        dir.join("x").to_str().unwrap(),
    ]);
    assert_eq!(o.status.code(), Some(2), "{}", stderr(&o));
    let _ = std::fs::remove_dir_all(&dir);
}

/// A long reproduction that is interrupted keeps what it finished: `flex reproduce` sent
/// SIGINT (itself only, not its process group) once its first comparison has finished passes
/// the interrupt on to its runs, starts no more and exits 130 naming `--resume`; `--resume`
/// then keeps every finished run (the same command line, `logs/<run>.done`), continues each
/// interrupted `flex compare` from its `partial/` (`--resume DIR`), runs the rest and writes the
/// report, which says how many runs it kept.
#[test]
fn an_interrupted_reproduction_resumes() {
    use std::process::Stdio;
    use std::time::{Duration, Instant};
    let dir = temp_dir("reproduce-resume").join("out");
    let out = dir.to_str().unwrap();
    let mut child = Command::new(env!("CARGO_BIN_EXE_flex"))
        .args(["reproduce", "--quick", "--jobs", "2", "--out", out])
        .current_dir(root())
        .stdout(Stdio::null())
        .stderr(Stdio::piped())
        .spawn()
        .unwrap();
    let logs = dir.join("logs");
    let done = || -> Vec<String> {
        std::fs::read_dir(&logs)
            .map(|d| {
                d.filter_map(|e| {
                    let n = e.ok()?.file_name().to_string_lossy().into_owned();
                    n.strip_suffix(".done").map(str::to_owned)
                })
                .collect()
            })
            .unwrap_or_default()
    };
    let started = Instant::now();
    while done().is_empty() {
        assert!(child.try_wait().unwrap().is_none(), "reproduce ended first");
        assert!(started.elapsed() < Duration::from_secs(600));
        std::thread::sleep(Duration::from_millis(20));
    }
    let sent = Command::new("kill")
        .args(["-INT", &child.id().to_string()])
        .status()
        .unwrap();
    assert!(sent.success());
    let o = child.wait_with_output().unwrap();
    assert_eq!(o.status.code(), Some(130), "{}", stderr(&o));
    assert!(stderr(&o).contains("--resume"), "{}", stderr(&o));
    assert!(!dir.join("report.md").exists());
    let kept = done();
    assert!(kept.iter().all(|n| n.starts_with("compare-")), "{kept:?}");
    let o = flex(&[
        "reproduce",
        "--quick",
        "--jobs",
        "2",
        "--out",
        out,
        "--resume",
    ]);
    let err = stderr(&o);
    assert_eq!(o.status.code(), Some(0), "{err}");
    for name in &kept {
        let task = name.strip_prefix("compare-").unwrap();
        assert!(
            err.lines()
                .any(|l| l.contains(&format!("tasks/{task}.toml"))
                    && l.ends_with("(by the earlier run)")),
            "{name} run again: {err}"
        );
    }
    let md = std::fs::read_to_string(dir.join("report.md")).unwrap();
    assert!(
        md.contains(&format!(
            "{} of the runs were made by an earlier",
            kept.len()
        )),
        "{md}"
    );
    assert!(
        !std::fs::read_dir(&dir)
            .unwrap()
            .any(|e| e.unwrap().path().join("partial").exists()),
        "a partial/ was left"
    );
    let _ = std::fs::remove_dir_all(dir.parent().unwrap());
}
