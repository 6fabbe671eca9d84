//! `flex reproduce --out DIR [--quick] [--jobs N] [--resume]`: every experiment of thesis chapters 3–4
//! that flex covers, run as the `flex` commands a user would type (each a process of this
//! binary, its output in `DIR/logs/`), and one report of them: `DIR/report.md` and
//! `DIR/report.html`, with every figure, every table beside the thesis's numbers, and the
//! commands that made them.
//!
//! The runs: `flex compare` on the six tasks (Polynomial, Constrained, Optimal); the Coupling
//! Maps of figs. 3.5, 3.14, 3.24 and 4.8 with the optimal paths drawn on them; the vibration
//! tests of the emulated testbed and the identification of its hinge (§4.2.3); every testbed
//! trajectory on the emulated plant (§4.3); an animation of each optimal motion. `--quick`
//! optimises with 15 knots and 5 iterations per level (for tests of the report itself; its
//! optimal rows are far from optimal).

use crate::cancel::Cancel;
use crate::error::{CliError, CliResult};
use crate::output::{ensure_dir, write_atomic};
use crate::report::{self, Block, Figure};
use flex_pmp::formats::Table;
use std::path::{Path, PathBuf};
use std::process::{Command, Stdio};
use std::sync::atomic::{AtomicUsize, Ordering};
use std::sync::Mutex;
use std::time::Instant;

/// The options of `flex reproduce`.
#[derive(clap::Args)]
pub struct Args {
    /// Output directory: report.md, report.html, one directory per run, logs/.
    #[arg(long)]
    pub out: PathBuf,
    /// Short optimisations (15 knots, 5 iterations per level) and coarse maps: a check of the
    /// pipeline and the report in about a minute, not the thesis's results.
    #[arg(long)]
    pub quick: bool,
    /// Runs at a time (default: the machine's cores).
    #[arg(long)]
    pub jobs: Option<usize>,
    /// Continue an interrupted reproduction into the same --out: the runs it finished (the
    /// same command lines, recorded in `logs/<run>.done`) are kept, an interrupted `flex
    /// compare` continues from its checkpoints (`--resume`), the rest run.
    #[arg(long)]
    pub resume: bool,
}

/// The six tasks, in the thesis's order.
const TASKS: [&str; 6] = [
    "remspatial",
    "laura-sara",
    "remgravity-slow",
    "remgravity-fast",
    "testbed-task1",
    "testbed-task2",
];
const KINDS: [&str; 3] = ["polynomial", "constrained", "optimal"];
const KIND_NAMES: [&str; 3] = ["Polynomial", "Constrained", "Optimal"];
const TESTS: [&str; 3] = ["pluck", "strike", "slap"];
const TESTBED_TASKS: [&str; 2] = ["testbed-task1", "testbed-task2"];

/// Chapter 3: per task, where the thesis shows it, what it found, and the joint whose
/// excursion shows whether ours found the same.
const CHAPTER3: [(&str, &str, &str, &str); 4] = [
    (
        "remspatial",
        "§3.4.1, figs. 3.3–3.10",
        "The optimal path first rolls the elbow to about ±90°, where the beam bends vertically and the shoulder's slew cannot excite it, then slews the shoulder, then rolls the elbow back; the strain energy stays nearly zero.",
        "elbow",
    ),
    (
        "laura-sara",
        "§3.4.2, figs. 3.12–3.19",
        "SARA's elbow first folds back over its shoulder link (towards ±180°) so that SARA's centre of mass moves along LAURA, then the shoulder slews with the elbow held, then the elbow unfolds.",
        "sara_elbow",
    ),
    (
        "remgravity-slow",
        "§3.4.3, figs. 3.20–3.21",
        "With gravity across the shoulder's plane the zero-vibration path no longer exists: its corners are rounded, and the slow motion rolls the elbow less far than the fast one.",
        "elbow",
    ),
    (
        "remgravity-fast",
        "§3.4.3, figs. 3.22–3.23",
        "The fast motion rolls the elbow almost to 90°.",
        "elbow",
    ),
];

/// Thesis table 4.4: max tracking errors (shoulder °, elbow °, shoulder rad/s, elbow rad/s).
const TABLE_4_4: [[[f64; 4]; 3]; 2] = [
    [
        [0.2885, 0.2690, 0.1107, 0.1100],
        [0.2345, 0.2150, 0.0778, 0.0820],
        [0.7805, 1.0678, 0.2844, 0.4546],
    ],
    [
        [0.2890, 0.5940, 0.1086, 0.0908],
        [0.3965, 0.7040, 0.2009, 0.1414],
        [0.6983, 1.0230, 0.2734, 0.4428],
    ],
];
/// Thesis tables 4.5 and 4.7: simulated costs (Final, Strain, Inputs, Total).
const SIMULATED: [[[f64; 4]; 3]; 2] = [
    [
        [1.69e-4, 1.39e-3, 3.04e-12, 1.56e-3],
        [2.73e-5, 1.00e-3, 2.42e-12, 1.03e-3],
        [4.97e-8, 8.21e-6, 1.84e-10, 8.26e-6],
    ],
    [
        [1.74e-9, 1.27e-3, 3.04e-12, 1.27e-3],
        [3.24e-6, 4.08e-4, 8.54e-12, 4.11e-4],
        [6.58e-8, 1.78e-6, 1.04e-10, 1.84e-6],
    ],
];
/// Thesis tables 4.6 and 4.8: experimental costs.
const EXPERIMENTAL: [[[f64; 4]; 3]; 2] = [
    [
        [1.42e-4, 3.21e-3, 1.29e-9, 3.35e-3],
        [7.73e-4, 2.51e-3, 9.18e-10, 3.28e-3],
        [1.09e-3, 6.92e-4, 3.65e-8, 1.78e-3],
    ],
    [
        [2.18e-4, 3.16e-3, 1.00e-9, 3.37e-3],
        [1.71e-3, 1.81e-3, 1.06e-9, 3.51e-3],
        [1.73e-3, 5.09e-4, 3.14e-8, 2.24e-3],
    ],
];
/// Thesis table 4.2: the identified virtual hinge's stiffness, N·m/rad; §4.2.3: the measured
/// first frequency, Hz.
const THESIS_HINGE_STIFFNESS: f64 = 672.0;
const THESIS_FIRST_FREQUENCY_HZ: f64 = 2.5;

/// One `flex` command of the reproduction.
struct Step {
    /// Its name: the log's file name.
    name: String,
    /// The arguments after `flex`.
    args: Vec<String>,
    /// Steps of stage 2 read what stage 1 wrote.
    stage: u8,
}

fn step(name: impl Into<String>, stage: u8, args: &[&str]) -> Step {
    Step {
        name: name.into(),
        args: args.iter().map(|s| s.to_string()).collect(),
        stage,
    }
}

/// Formats a command line as it would be typed (quoting what a shell would split).
fn command_line(args: &[String]) -> String {
    let quote = |a: &String| {
        if a.is_empty()
            || a.chars()
                .any(|c| c.is_whitespace() || "\"'$`\\*?".contains(c))
        {
            format!("'{}'", a.replace('\'', "'\\''"))
        } else {
            a.clone()
        }
    };
    std::iter::once("flex".to_owned())
        .chain(args.iter().map(quote))
        .collect::<Vec<_>>()
        .join(" ")
}

/// Every step, in the order of the report.
fn steps(out: &Path, quick: bool) -> Vec<Step> {
    let o = |rel: &str| out.join(rel).display().to_string();
    let mut s = Vec::new();
    for task in TASKS {
        let task_file = format!("tasks/{task}.toml");
        let dir = o(task);
        let mut a = vec!["compare", &task_file, "--out", &dir];
        // The testbed's rows also on hinges 20 % softer and stiffer (compare.md's robustness
        // table; docs/results.md discusses it).
        if task.starts_with("testbed") {
            a.extend(["--perturb", "elbow.hinge.stiffness=±20%"]);
        }
        if quick {
            a.extend(["--knots", "15", "--max-iters", "5"]);
        }
        s.push(step(format!("compare-{task}"), 1, &a));
    }
    for test in TESTS {
        let dir = o(&format!("vibration/{test}"));
        s.push(step(
            format!("vibration-{test}"),
            1,
            &[
                "run-experiment",
                "--test",
                test,
                "--plant",
                "plants/testbed.toml",
                "--duration",
                "20",
                "--out",
                &dir,
            ],
        ));
    }
    let grid = if quick { "41" } else { "101" };
    let path = |task: &str| o(&format!("{task}/optimal/trajectory.csv"));
    let maps: [(&str, &str, &str, String); 4] = [
        (
            "remspatial",
            "tasks/remspatial.toml",
            "1,2",
            path("remspatial"),
        ),
        (
            "laura-sara",
            "tasks/laura-sara.toml",
            "sara_shoulder,sara_elbow",
            path("laura-sara"),
        ),
        (
            "remgravity",
            "tasks/remgravity-slow.toml",
            "1,2",
            format!("{},{}", path("remgravity-slow"), path("remgravity-fast")),
        ),
        (
            "testbed",
            "tasks/testbed-task1.toml",
            "1,2",
            path("testbed-task1"),
        ),
    ];
    for (name, task, joints, paths) in &maps {
        let dir = o(&format!("maps/{name}"));
        s.push(step(
            format!("map-{name}"),
            2,
            &[
                "coupling-map",
                task,
                "--joints",
                joints,
                "--grid",
                grid,
                "--path",
                paths,
                "--out",
                &dir,
            ],
        ));
    }
    let records: Vec<String> = TESTS
        .iter()
        .map(|t| o(&format!("vibration/{t}/{t}.csv")))
        .collect();
    let identify = o("identify");
    let mut a: Vec<&str> = vec!["identify"];
    a.extend(records.iter().map(String::as_str));
    a.extend([
        "--model",
        "models/testbed.toml",
        "--free",
        "hinge.stiffness",
        "--out",
        &identify,
    ]);
    s.push(step("identify", 2, &a));
    for free in ["hinge.stiffness", "ei"] {
        let dir = o(&format!("reference-identify/{free}"));
        s.push(step(
            format!("reference-identify-{free}"),
            1,
            &[
                "identify",
                "tests/reference/vibration/pluck.csv",
                "tests/reference/vibration/strike.csv",
                "tests/reference/vibration/slap.csv",
                "--model",
                "models/testbed.toml",
                "--free",
                free,
                "--out",
                &dir,
            ],
        ));
    }
    for task in TESTBED_TASKS {
        for kind in KINDS {
            let traj = o(&format!("{task}/{kind}/trajectory.csv"));
            let dir = o(&format!("experiment/{task}/{kind}"));
            s.push(step(
                format!("experiment-{task}-{kind}"),
                2,
                &[
                    "run-experiment",
                    &format!("tasks/{task}.toml"),
                    "--trajectory",
                    &traj,
                    "--plant",
                    "plants/testbed.toml",
                    "--out",
                    &dir,
                ],
            ));
        }
    }
    for task in TASKS {
        let result = o(&format!("{task}/optimal"));
        let dir = o(&format!("animations/{task}"));
        s.push(step(
            format!("animate-{task}"),
            2,
            &["animate", &result, "--out", &dir],
        ));
    }
    s
}

/// How a step ended: its wall time, s, or why it failed.
type Outcome = Result<f64, String>;

/// The record of a finished run, `logs/<name>.done`: its command line, then its wall time (s).
fn done_path(logs: &Path, st: &Step) -> PathBuf {
    logs.join(format!("{}.done", st.name))
}

/// The wall time of `st`'s earlier run, if it finished with the same command line.
fn done_before(logs: &Path, st: &Step) -> Option<f64> {
    let text = std::fs::read_to_string(done_path(logs, st)).ok()?;
    let mut lines = text.lines();
    (lines.next()? == command_line(&st.args)).then_some(())?;
    lines.next()?.trim().parse().ok()
}

/// `st`'s arguments, with `--resume DIR` for a `flex compare` that an earlier run left
/// interrupted (its `--out` holds `partial/`).
fn resumed_args(st: &Step) -> Vec<String> {
    let mut args = st.args.clone();
    if args.first().is_some_and(|a| a == "compare") {
        let out = args
            .iter()
            .position(|a| a == "--out")
            .and_then(|i| args.get(i + 1));
        if let Some(out) = out
            .filter(|o| Path::new(o).join("partial").is_dir())
            .cloned()
        {
            args.extend(["--resume".to_owned(), out]);
        }
    }
    args
}

/// Waits for a run, passing an interrupt of this process on to it: a Ctrl-C at a terminal
/// reaches the whole process group, but a SIGINT or SIGTERM sent to `flex reproduce` alone
/// must stop its runs too (each then keeps what it can resume from).
fn wait_passing_interrupt(
    mut child: std::process::Child,
    cancel: &Cancel,
) -> std::io::Result<std::process::ExitStatus> {
    let mut passed = false;
    loop {
        if let Some(status) = child.try_wait()? {
            return Ok(status);
        }
        if cancel.is_set() && !passed {
            // SAFETY: kill(2) on the pid of a child not yet reaped (try_wait above saw it
            // running), so the pid cannot have been reused.
            unsafe {
                libc::kill(child.id() as libc::pid_t, libc::SIGINT);
            }
            passed = true;
        }
        std::thread::sleep(std::time::Duration::from_millis(20));
    }
}

/// Runs `steps` (one stage) with `jobs` at a time, each as a process of this binary writing
/// its stdout and stderr to `logs/<name>.log`; with `resume`, a step that finished before
/// ([`done_before`]) is not run again.
fn run_stage(
    steps: &[&Step],
    jobs: usize,
    logs: &Path,
    resume: bool,
    cancel: &Cancel,
) -> CliResult<Vec<Outcome>> {
    let exe = std::env::current_exe()
        .map_err(|e| CliError::Failed(format!("cannot find the flex binary: {e}")))?;
    let next = AtomicUsize::new(0);
    let results: Mutex<Vec<Option<Outcome>>> = Mutex::new(vec![None; steps.len()]);
    std::thread::scope(|scope| {
        for _ in 0..jobs.clamp(1, steps.len().max(1)) {
            scope.spawn(|| loop {
                let k = next.fetch_add(1, Ordering::SeqCst);
                // An interrupt starts no more runs (those running have it too).
                let Some(st) = steps.get(k).filter(|_| !cancel.is_set()) else {
                    break;
                };
                if let Some(wall) = resume.then(|| done_before(logs, st)).flatten() {
                    eprintln!(
                        "{:>6.1} s  done   {} (by the earlier run)",
                        wall,
                        command_line(&st.args)
                    );
                    if let Ok(mut r) = results.lock() {
                        r[k] = Some(Ok(wall));
                    }
                    continue;
                }
                let args = if resume {
                    resumed_args(st)
                } else {
                    st.args.clone()
                };
                let started = Instant::now();
                let log = logs.join(format!("{}.log", st.name));
                let outcome = std::fs::File::create(&log)
                    .and_then(|f| {
                        let err = f.try_clone()?;
                        let child = Command::new(&exe)
                            .args(&args)
                            .stdin(Stdio::null())
                            .stdout(f)
                            .stderr(err)
                            .spawn()?;
                        wait_passing_interrupt(child, cancel)
                    })
                    .map_err(|e| format!("cannot run: {e}"))
                    .and_then(|status| {
                        if status.success() {
                            let wall = started.elapsed().as_secs_f64();
                            // Recorded for a later --resume (a failure to write costs only
                            // that: the run would be made again).
                            let record = format!("{}\n{wall}\n", command_line(&st.args));
                            let _ = write_atomic(&done_path(logs, st), record.as_bytes());
                            Ok(wall)
                        } else {
                            Err(format!("{status}; see {}", log.display()))
                        }
                    });
                eprintln!(
                    "{:>6.1} s  {}  {}",
                    started.elapsed().as_secs_f64(),
                    if outcome.is_ok() { "ok    " } else { "FAILED" },
                    command_line(&args)
                );
                if let Ok(mut r) = results.lock() {
                    r[k] = Some(outcome);
                }
            });
        }
    });
    let results = results
        .into_inner()
        .map_err(|_| CliError::Failed("a run's thread panicked".into()))?;
    Ok(results
        .into_iter()
        .map(|r| r.unwrap_or_else(|| Err("not run".into())))
        .collect())
}

/// Runs `flex reproduce`.
pub fn run(args: Args, cancel: &Cancel) -> CliResult {
    let jobs = args
        .jobs
        .unwrap_or_else(|| std::thread::available_parallelism().map_or(1, |n| n.get()));
    if jobs == 0 {
        return Err(CliError::Input("--jobs: need at least 1".into()));
    }
    // The runs name the repository's tasks, models and plant by relative paths.
    if !Path::new("tasks/remspatial.toml").is_file() || !Path::new("plants/testbed.toml").is_file()
    {
        return Err(CliError::Input(
            "flex reproduce runs the repository's tasks/, models/ and plants/: run it from the repository's root".into(),
        ));
    }
    let out = &args.out;
    let logs = out.join("logs");
    ensure_dir(&logs)?;
    let all = steps(out, args.quick);
    if !args.resume {
        // A fresh reproduction: an earlier one's records are not this one's.
        for st in &all {
            let _ = std::fs::remove_file(done_path(&logs, st));
        }
    }
    let reused = if args.resume {
        all.iter()
            .filter(|st| done_before(&logs, st).is_some())
            .count()
    } else {
        0
    };
    let started = Instant::now();
    let mut outcomes: Vec<Option<Outcome>> = vec![None; all.len()];
    for stage in [1, 2] {
        let idx: Vec<usize> = (0..all.len()).filter(|&i| all[i].stage == stage).collect();
        let these: Vec<&Step> = idx.iter().map(|&i| &all[i]).collect();
        for (i, o) in idx
            .iter()
            .zip(run_stage(&these, jobs, &logs, args.resume, cancel)?)
        {
            outcomes[*i] = Some(o);
        }
    }
    let wall = started.elapsed().as_secs_f64();
    // Ctrl-C reached the runs too (one process group): no report of half the runs.
    if cancel.is_set() {
        return Err(CliError::Interrupted(format!(
            "interrupted; the finished runs are kept in {} — continue with the same command and --resume",
            out.display()
        )));
    }
    let outcomes: Vec<Outcome> = outcomes
        .into_iter()
        .map(|o| o.unwrap_or_else(|| Err("not run".into())))
        .collect();
    let ctx = Context {
        out,
        quick: args.quick,
        steps: &all,
        outcomes: &outcomes,
        wall,
        jobs,
        reused,
    };
    let blocks = ctx.report();
    write_atomic(&out.join("report.md"), report::markdown(&blocks).as_bytes())?;
    write_atomic(
        &out.join("report.html"),
        report::html("flex: the thesis's results reproduced", &blocks).as_bytes(),
    )?;
    let failed: Vec<&str> = all
        .iter()
        .zip(&outcomes)
        .filter(|(_, o)| o.is_err())
        .map(|(s, _)| s.name.as_str())
        .collect();
    eprintln!(
        "{} runs in {wall:.0} s; wrote {}/report.html and report.md",
        all.len(),
        out.display()
    );
    if failed.is_empty() {
        Ok(())
    } else {
        Err(CliError::Failed(format!(
            "{} of {} runs failed ({}); their logs are in {}",
            failed.len(),
            all.len(),
            failed.join(", "),
            logs.display()
        )))
    }
}

/// What the report is made from.
struct Context<'a> {
    out: &'a Path,
    quick: bool,
    steps: &'a [Step],
    outcomes: &'a [Outcome],
    wall: f64,
    jobs: usize,
    /// Runs finished by an earlier, interrupted reproduction (`--resume`).
    reused: usize,
}

fn read_json(path: &Path) -> Option<serde_json::Value> {
    serde_json::from_str(&std::fs::read_to_string(path).ok()?).ok()
}

/// A dimensionless cost or an energy as the report writes it: three significant digits.
pub fn sci(v: f64) -> String {
    format!("{v:.2e}")
}

/// One row of compare.json: costs [final, strain, inputs, total] (1), max strain energy (J),
/// iterations, wall time (s).
type CompareRow = ([f64; 4], f64, u64, f64);

/// A ratio: three significant digits, scientific from 1000 on.
fn ratio(v: f64) -> String {
    if v >= 1000.0 {
        sci(v)
    } else {
        format!("{v:.3}")
    }
}

/// A missing value.
const NONE: &str = "–";

impl Context<'_> {
    /// Command lines of the steps whose names start with `prefix`, with their outcome.
    fn commands(&self, prefix: &str) -> Block {
        Block::Commands(
            self.steps
                .iter()
                .zip(self.outcomes)
                .filter(|(s, _)| s.name.starts_with(prefix))
                .map(|(s, o)| match o {
                    Ok(w) => format!("{}    # {w:.1} s", command_line(&s.args)),
                    Err(e) => format!("{}    # FAILED: {e}", command_line(&s.args)),
                })
                .collect(),
        )
    }

    /// A figure of the run at `rel` (relative to the output directory, without extension),
    /// when its PNG exists.
    fn figure(&self, rel: &str, caption: &str) -> Option<Figure> {
        self.out
            .join(format!("{rel}.png"))
            .exists()
            .then(|| Figure {
                image: format!("{rel}.png"),
                caption: caption.to_owned(),
                link: Some(format!("{rel}.svg")),
            })
    }

    /// The figures of a trajectory's directory `rel`, in the thesis's order.
    fn trajectory_figures(&self, rel: &str, what: &str) -> Vec<Figure> {
        [
            ("joint_path", "joint path"),
            ("path_speed", "path speed"),
            ("joint_angles", "joint angles"),
            ("joint_rates", "joint rates"),
            ("joint_accelerations", "joint accelerations"),
            ("elastic", "elastic coordinates"),
            ("strain_energy", "strain energy"),
        ]
        .iter()
        .filter_map(|(f, c)| self.figure(&format!("{rel}/{f}"), &format!("{what}: {c}")))
        .collect()
    }

    /// compare.json's rows of `task`, per kind.
    fn compare_rows(&self, task: &str) -> Vec<Option<CompareRow>> {
        self.compare_rows_named(task, &KIND_NAMES)
    }

    /// The names of compare.json's rows of `task`, in its order (the thesis's three and the
    /// input-shaped baselines between them); the thesis's three when the file is missing.
    fn row_names(&self, task: &str) -> Vec<String> {
        read_json(&self.out.join(task).join("compare.json"))
            .and_then(|v| {
                Some(
                    v["trajectories"]
                        .as_array()?
                        .iter()
                        .filter_map(|r| r["name"].as_str().map(str::to_owned))
                        .collect(),
                )
            })
            .unwrap_or_else(|| KIND_NAMES.map(String::from).to_vec())
    }

    /// compare.json's rows `names` of `task`.
    fn compare_rows_named<S: AsRef<str>>(
        &self,
        task: &str,
        names: &[S],
    ) -> Vec<Option<CompareRow>> {
        let v = read_json(&self.out.join(task).join("compare.json"));
        names
            .iter()
            .map(|name| {
                let name = name.as_ref();
                let rows = v.as_ref()?.get("trajectories")?.as_array()?;
                let r = rows.iter().find(|r| r["name"] == name)?;
                let c = &r["cost"];
                Some((
                    [
                        c["final"].as_f64()?,
                        c["strain"].as_f64()?,
                        c["inputs"].as_f64()?,
                        c["total"].as_f64()?,
                    ],
                    r["max_strain_energy"].as_f64()?,
                    r["iterations"].as_u64()?,
                    r["wall_s"].as_f64()?,
                ))
            })
            .collect()
    }

    /// Our costs table of `task`'s three trajectories.
    fn costs_table(&self, task: &str) -> Block {
        let json = read_json(&self.out.join(task).join("compare.json"));
        let converged = |name: &str| -> String {
            json.as_ref()
                .and_then(|v| {
                    let rows = v["trajectories"].as_array()?;
                    let r = rows.iter().find(|r| r["name"] == name)?;
                    let c = r["converged"].as_bool()?;
                    Some(format!(
                        "{} ({})",
                        if c { "yes" } else { "no" },
                        r["stop"].as_str().unwrap_or("")
                    ))
                })
                .unwrap_or_else(|| NONE.to_owned())
        };
        let names = self.row_names(task);
        let rows = self
            .compare_rows_named(task, &names)
            .iter()
            .zip(&names)
            .map(|(r, name)| match r {
                Some((c, e, it, w)) => vec![
                    name.to_owned(),
                    sci(c[0]),
                    sci(c[1]),
                    sci(c[2]),
                    sci(c[3]),
                    sci(*e),
                    it.to_string(),
                    format!("{w:.1}"),
                    converged(name),
                ],
                None => std::iter::once(name.to_owned())
                    .chain(std::iter::repeat_n(NONE.to_owned(), 8))
                    .collect(),
            })
            .collect();
        Block::Table(
            [
                "trajectory",
                "Final",
                "Strain",
                "Inputs",
                "Total",
                "max strain energy (J)",
                "iterations",
                "wall (s)",
                "converged (last level's stop)",
            ]
            .map(String::from)
            .to_vec(),
            rows,
        )
    }

    /// The largest |angle| (degrees) of `joint` along `task`'s optimal trajectory.
    fn largest_excursion(&self, task: &str, joint: &str) -> Option<f64> {
        let t = Table::read(&self.out.join(task).join("optimal/trajectory.csv")).ok()?;
        t.column(&flex_pmp::formats::trajectory::angle_column(joint))
            .map(|c| c.iter().fold(0.0f64, |m, v| m.max(v.abs().to_degrees())))
    }

    fn report(&self) -> Vec<Block> {
        let mut b = vec![
            Block::Heading(1, "flex: the thesis's results reproduced".into()),
            Block::Text(format!(
                "Every experiment of Pond (1999), *Motion Planning for Flexible Manipulators*, chapters 3 and 4, that flex covers, run by `flex reproduce --out {}{}` ({} runs, {} at a time, {:.0} s{}). Each section lists the commands it ran (each writes its own directory under `{}`; their output is in `logs/`), its figures (click for the SVG) and its tables, ours beside the thesis's where the thesis gives numbers. Costs are the dimensionless terms of the objective J (docs/method.md §3); the models and tasks are defined in docs/benchmarks.md.",
                self.out.display(),
                if self.quick { " --quick" } else { "" },
                self.steps.len(),
                self.jobs,
                self.wall,
                if self.reused > 0 {
                    format!(
                        "; {} of the runs were made by an earlier, interrupted reproduction and kept by `--resume`",
                        self.reused
                    )
                } else {
                    String::new()
                },
                self.out.display()
            )),
        ];
        if self.quick {
            b.push(Block::Text(
                "**Quick run** (`--quick`): the optimisations stop after 5 iterations at 15 knots, so their Constrained and Optimal rows are far from the optima; this run checks the pipeline and the report, not the thesis's results.".into(),
            ));
        }
        let failed: Vec<String> = self
            .steps
            .iter()
            .zip(self.outcomes)
            .filter(|(_, o)| o.is_err())
            .map(|(s, _)| format!("`{}`", s.name))
            .collect();
        if !failed.is_empty() {
            b.push(Block::Text(format!(
                "**Failed runs**: {} (see logs/); their rows are marked –.",
                failed.join(", ")
            )));
        }
        self.chapter3(&mut b);
        self.chapter4(&mut b);
        b
    }

    fn chapter3(&self, b: &mut Vec<Block>) {
        b.push(Block::Heading(
            2,
            "Chapter 3: optimal motions in simulation".into(),
        ));
        b.push(Block::Text("`flex compare` runs each task's Polynomial (the quintic of eq. 4.1 on every joint), Constrained (the speed along the straight joint-space line optimised) and Optimal (path and speed optimised) trajectories. The thesis gives no cost tables for these tasks; its results are the shapes of the optimal motions, which the last column checks on ours.".into()));
        let mut summary = Vec::new();
        for (task, where_, _, joint) in CHAPTER3 {
            let rows = self.compare_rows(task);
            let ratio = match (&rows[0], &rows[2]) {
                (Some(p), Some(o)) if o.0[1] > 0.0 => ratio(p.0[1] / o.0[1]),
                _ => NONE.to_owned(),
            };
            let exc = self
                .largest_excursion(task, joint)
                .map_or(NONE.to_owned(), |v| format!("{v:.1}"));
            summary.push(vec![
                format!("`{task}`"),
                where_.to_owned(),
                ratio,
                format!("{exc} ({joint})"),
            ]);
        }
        b.push(Block::Table(
            [
                "task",
                "thesis",
                "Polynomial / Optimal strain",
                "largest |angle| on the optimal path (°)",
            ]
            .map(String::from)
            .to_vec(),
            summary,
        ));
        for (task, where_, claim, _) in CHAPTER3 {
            b.push(Block::Heading(3, format!("`{task}` ({where_})")));
            b.push(Block::Text(format!("Thesis: {claim}")));
            b.push(self.commands(&format!("compare-{task}")));
            b.push(self.costs_table(task));
            let mut figs = self.trajectory_figures(&format!("{task}/optimal"), "Optimal");
            figs.extend(self.figure(
                &format!("{task}/strain_energy"),
                "strain energies, the three trajectories (log scale)",
            ));
            figs.extend(self.animation(task));
            b.push(Block::Figures(figs));
            let mut others = self.trajectory_figures(&format!("{task}/polynomial"), "Polynomial");
            others.extend(self.trajectory_figures(&format!("{task}/constrained"), "Constrained"));
            b.push(Block::Figures(others));
        }
        b.push(Block::Heading(
            3,
            "Coupling Maps (§3.3; figs. 3.5, 3.14, 3.24)".into(),
        ));
        b.push(Block::Text("λ_max of the restricted coupling matrix over two joints (darker: more coupling), its least-coupling directions, the task's start and goal, and our optimal paths drawn on it (REMGRAVITY: the slow and the fast).".into()));
        b.push(self.commands("map-"));
        b.push(Block::Figures(
            [
                ("maps/remspatial/coupling_map", "REMSPATIAL (fig. 3.5)"),
                (
                    "maps/laura-sara/coupling_map",
                    "LAURA-SARA, SARA's shoulder and elbow (fig. 3.14)",
                ),
                (
                    "maps/remgravity/coupling_map",
                    "REMGRAVITY, slow and fast optimal paths (fig. 3.24)",
                ),
            ]
            .iter()
            .filter_map(|(f, c)| self.figure(f, c))
            .collect(),
        ));
    }

    /// The snapshot strip of `task`'s optimal motion, linked to its animation.
    fn animation(&self, task: &str) -> Option<Figure> {
        let rel = format!("animations/{task}");
        self.out
            .join(format!("{rel}/arm_snapshots.png"))
            .exists()
            .then(|| Figure {
                image: format!("{rel}/arm_snapshots.png"),
                caption: "Optimal: the arm at eight instants (click for the animation)".into(),
                link: Some(format!("{rel}/animation.html")),
            })
    }

    fn chapter4(&self, b: &mut Vec<Block>) {
        b.push(Block::Heading(
            2,
            "Chapter 4: the experiment, on the emulated testbed".into(),
        ));
        b.push(Block::Text("The real arm is replaced by an emulated plant (`plants/testbed.toml`): two beam elements instead of the planner's one, a hinge 5 % softer (640 N·m/rad), structural damping, noisy sensors, driven by the PD controller of §4.2.4 at 4000 Hz (docs/experiment.md). So ours and the thesis's numbers come from different arms: compare orders and ratios, not digits.".into()));
        // Identification.
        b.push(Block::Heading(
            3,
            "Vibration tests and identification (§4.2.3, fig. 4.3, table 4.2)".into(),
        ));
        b.push(self.commands("vibration-"));
        b.push(self.commands("identify"));
        let id = read_json(&self.out.join("identify/summary.json"));
        let num = |v: Option<&serde_json::Value>| v.and_then(|x| x.as_f64());
        let f1 = num(id
            .as_ref()
            .and_then(|s| s["measured_frequencies_hz"].get(0)));
        let zeta = num(id.as_ref().map(|s| &s["damping_ratio"]));
        let hinge = id.as_ref().and_then(|s| {
            s["parameters"]
                .as_object()?
                .values()
                .next()?
                .get("after")?
                .as_f64()
        });
        let opt = |v: Option<f64>, f: &dyn Fn(f64) -> String| v.map_or(NONE.to_owned(), f);
        b.push(Block::Table(
            ["quantity", "ours", "thesis"].map(String::from).to_vec(),
            vec![
                vec![
                    "measured first natural frequency (Hz)".into(),
                    opt(f1, &|v| format!("{v:.4}")),
                    format!("{THESIS_FIRST_FREQUENCY_HZ}"),
                ],
                vec![
                    "damping ratio of the first mode".into(),
                    opt(zeta, &|v| format!("{v:.4}")),
                    "< 0.01".into(),
                ],
                vec![
                    "identified hinge stiffness (N·m/rad)".into(),
                    opt(hinge, &|v| format!("{v:.2}")),
                    format!("{THESIS_HINGE_STIFFNESS}"),
                ],
            ],
        ));
        b.push(Block::Text("The emulated plant's hinge is 640 N·m/rad, so a correct identification finds about 640 here, where the thesis's real arm gave 672.".into()));
        b.push(Block::Figures(
            self.figure(
                "identify/psd",
                "PSD of the tip slope, pluck, strike and slap (fig. 4.3)",
            )
            .into_iter()
            .collect(),
        ));
        // Reference identification (beyond the thesis).
        b.push(Block::Heading(
            3,
            "Identification on independent records (beyond the thesis)".into(),
        ));
        b.push(Block::Text("Records of an independent implementation's truth testbed (`tests/reference/vibration/`, 4 beam elements, its own hinge and damping), identified with the planning model once fitting the hinge (the right parameter) and once fitting the beam's EI with the hinge held at the model's wrong value: both match f₁, only the right one predicts the higher modes.".into()));
        b.push(self.commands("reference-identify"));
        // The truth of those records: its hinge; its beam's EI is the model's.
        let truth = read_json(Path::new("tests/reference/vibration/truth.json"));
        let truth_hinge = truth.as_ref().and_then(|t| t["hinge_stiffness"].as_f64());
        let mut rows = Vec::new();
        for free in ["hinge.stiffness", "ei"] {
            let s = read_json(
                &self
                    .out
                    .join(format!("reference-identify/{free}/summary.json")),
            );
            let param = s.as_ref().and_then(|s| {
                let (n, p) = s["parameters"].as_object()?.iter().next()?;
                Some((n.clone(), p["before"].as_f64()?, p["after"].as_f64()?))
            });
            let hz = |key: &str| -> Option<Vec<f64>> {
                Some(
                    s.as_ref()?[key]
                        .as_array()?
                        .iter()
                        .filter_map(|v| v.as_f64())
                        .collect(),
                )
            };
            let (after_hz, measured) = (
                hz("model_frequencies_hz_after"),
                hz("measured_frequencies_hz"),
            );
            let list = |v: &Option<Vec<f64>>| {
                v.as_ref().map_or(NONE.to_owned(), |a| {
                    a.iter()
                        .take(3)
                        .map(|f| format!("{f:.3}"))
                        .collect::<Vec<_>>()
                        .join(", ")
                })
            };
            let truth_value = param.as_ref().and_then(|(_, before, _)| {
                if free == "ei" {
                    Some(*before)
                } else {
                    truth_hinge
                }
            });
            let bias = match (&param, truth_value) {
                (Some((_, _, after)), Some(t)) => format!("{:+.3} %", 100.0 * (after / t - 1.0)),
                _ => NONE.to_owned(),
            };
            let f2 = match (&after_hz, &measured) {
                (Some(a), Some(m)) if a.len() > 1 && m.len() > 1 => {
                    format!("{:+.2} %", 100.0 * (a[1] / m[1] - 1.0))
                }
                _ => NONE.to_owned(),
            };
            let name = param.as_ref().map_or(free.to_owned(), |p| p.0.clone());
            rows.push(vec![
                format!(
                    "`{name}`{}",
                    if free == "ei" {
                        " (hinge held wrong)"
                    } else {
                        ""
                    }
                ),
                opt(param.as_ref().map(|p| p.1), &|v| format!("{v:.4}")),
                opt(param.as_ref().map(|p| p.2), &|v| format!("{v:.4}")),
                bias,
                list(&after_hz),
                list(&measured),
                f2,
            ]);
        }
        b.push(Block::Table(
            [
                "fitted",
                "before",
                "after",
                "against the truth",
                "model f₁, f₂, f₃ after (Hz)",
                "measured (Hz)",
                "model f₂ against the measured",
            ]
            .map(String::from)
            .to_vec(),
            rows,
        ));
        b.push(Block::Text("Both fits match f₁, so f₁ alone cannot tell them apart. With the hinge wrong, the fit makes up for it with a softer beam: EI comes out biased, and the model then misplaces the higher modes, which the measured second peak shows. A fitted parameter is only as good as the parameters held fixed: compare the predicted higher frequencies with the measured ones before trusting it.".into()));
        // Trajectories.
        b.push(Block::Heading(
            3,
            "The three trajectories of §4.3.2 (tables 4.5, 4.7; figs. 4.5, 4.6, 4.8, 4.13, 4.15)"
                .into(),
        ));
        b.push(self.commands("compare-testbed"));
        for (t, task) in TESTBED_TASKS.iter().enumerate() {
            let table = if t == 0 { "4.5" } else { "4.7" };
            b.push(Block::Text(format!(
                "Table {table}: `{task}`, simulated on the planning model, ours | thesis."
            )));
            b.push(
                self.cost_comparison(
                    &self
                        .compare_rows(task)
                        .iter()
                        .map(|r| r.map(|r| r.0))
                        .collect::<Vec<_>>(),
                    &SIMULATED[t],
                ),
            );
            let mut figs = vec![];
            figs.extend(self.figure(
                &format!("{task}/strain_energy"),
                &format!(
                    "{task}: simulated strain energies (fig. {})",
                    if t == 0 { "4.13" } else { "4.15" }
                ),
            ));
            figs.extend(self.figure(
                &format!("{task}/optimal/joint_path"),
                &format!(
                    "{task}: optimal path (fig. {})",
                    if t == 0 { "4.5" } else { "4.6" }
                ),
            ));
            figs.extend(self.animation(task));
            b.push(Block::Figures(figs));
            b.push(Block::Figures(
                KINDS
                    .iter()
                    .zip(KIND_NAMES)
                    .flat_map(|(k, n)| {
                        self.trajectory_figures(&format!("{task}/{k}"), &format!("{task} {n}"))
                    })
                    .collect(),
            ));
        }
        b.push(Block::Figures(
            self.figure(
                "maps/testbed/coupling_map",
                "Coupling Map of task 1 with our optimal path (fig. 4.8)",
            )
            .into_iter()
            .collect(),
        ));
        // Experiments.
        b.push(Block::Heading(
            3,
            "On the plant (tables 4.4, 4.6, 4.8; figs. 4.10–4.12, 4.14, 4.16)".into(),
        ));
        b.push(self.commands("experiment-"));
        let mut tracking = Vec::new();
        for (t, task) in TESTBED_TASKS.iter().enumerate() {
            for (k, kind) in KINDS.iter().enumerate() {
                let s = read_json(
                    &self
                        .out
                        .join(format!("experiment/{task}/{kind}/summary.json")),
                );
                let e: Option<Vec<f64>> = s.as_ref().and_then(|s| {
                    let te = &s["tracking_error"];
                    let mut v: Vec<f64> = te["angle_deg"]
                        .as_array()?
                        .iter()
                        .filter_map(|x| x.as_f64())
                        .collect();
                    v.extend(
                        te["rate_rad_s"]
                            .as_array()?
                            .iter()
                            .filter_map(|x| x.as_f64()),
                    );
                    (v.len() == 4).then_some(v)
                });
                let mut row = vec![format!("`{task}`"), KIND_NAMES[k].to_owned()];
                for (i, th) in TABLE_4_4[t][k].iter().enumerate() {
                    row.push(
                        e.as_ref()
                            .map_or(NONE.to_owned(), |e| format!("{:.4}", e[i])),
                    );
                    row.push(format!("{th}"));
                }
                tracking.push(row);
            }
        }
        b.push(Block::Text(
            "Table 4.4: maximum absolute tracking errors, ours | thesis.".into(),
        ));
        b.push(Block::Table(
            [
                "task",
                "trajectory",
                "shoulder (°)",
                "thesis",
                "elbow (°)",
                "thesis",
                "shoulder (rad/s)",
                "thesis",
                "elbow (rad/s)",
                "thesis",
            ]
            .map(String::from)
            .to_vec(),
            tracking,
        ));
        for (t, task) in TESTBED_TASKS.iter().enumerate() {
            let table = if t == 0 { "4.6" } else { "4.8" };
            let costs: Vec<Option<[f64; 4]>> = KINDS
                .iter()
                .map(|kind| {
                    let s = read_json(
                        &self
                            .out
                            .join(format!("experiment/{task}/{kind}/summary.json")),
                    )?;
                    let c = &s["cost"];
                    Some([
                        c["final"].as_f64()?,
                        c["strain"].as_f64()?,
                        c["inputs"].as_f64()?,
                        c["total"].as_f64()?,
                    ])
                })
                .collect();
            b.push(Block::Text(format!(
                "Table {table}: `{task}`, measured on the plant (strain from the gauges, eq. 4.5), ours | thesis."
            )));
            b.push(self.cost_comparison(&costs, &EXPERIMENTAL[t]));
            let lowest = costs
                .iter()
                .enumerate()
                .filter_map(|(k, c)| c.map(|c| (k, c[1])))
                .min_by(|a, b| a.1.total_cmp(&b.1))
                .map(|(k, _)| KIND_NAMES[k]);
            if let Some(l) = lowest {
                b.push(Block::Text(format!(
                    "Lowest measured strain: **{l}** (thesis: Optimal)."
                )));
            }
            b.push(Block::Figures(
                KINDS
                    .iter()
                    .zip(KIND_NAMES)
                    .flat_map(|(k, n)| {
                        [
                            self.figure(
                                &format!("experiment/{task}/{k}/rates"),
                                &format!("{task} {n}: model and experimental joint rates"),
                            ),
                            self.figure(
                                &format!("experiment/{task}/{k}/strain_energy"),
                                &format!("{task} {n}: strain energy from the gauges"),
                            ),
                        ]
                    })
                    .flatten()
                    .collect(),
            ));
        }
        b.push(Block::Text("The thesis's Inputs column is about three orders of magnitude below what R = γT³I gives for these motions (docs/benchmarks.md): compare Final, Strain and Total.".into()));
    }

    /// Final, Strain, Inputs, Total: ours | thesis per trajectory.
    fn cost_comparison(&self, ours: &[Option<[f64; 4]>], thesis: &[[f64; 4]; 3]) -> Block {
        let rows = KIND_NAMES
            .iter()
            .enumerate()
            .map(|(k, name)| {
                let mut row = vec![name.to_string()];
                for i in 0..4 {
                    row.push(
                        ours.get(k)
                            .copied()
                            .flatten()
                            .map_or(NONE.to_owned(), |c| sci(c[i])),
                    );
                    row.push(sci(thesis[k][i]));
                }
                row
            })
            .collect();
        Block::Table(
            [
                "trajectory",
                "Final",
                "thesis",
                "Strain",
                "thesis",
                "Inputs",
                "thesis",
                "Total",
                "thesis",
            ]
            .map(String::from)
            .to_vec(),
            rows,
        )
    }
}
