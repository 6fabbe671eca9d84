//! Result directories as an adversarial user meets them: runs killed at every file-system
//! operation of their commit, figures that must never be truncated in place, a foreign or
//! unwritable `--out`, and two runs into one `--out` at once.
//!
//! The kill tests run `flex` under `strace -e inject=SYSCALL:signal=SIGKILL:when=N`, which kills
//! the process as it enters the N-th call of SYSCALL (scripts/setup.sh installs strace).

use std::collections::BTreeMap;
use std::path::{Path, PathBuf};
use std::process::{Command, Output};

mod common;
use common::{entries, flex, root, simulate_quintic, stderr, temp_dir};

/// Every file under `dir` (relative path → bytes), without the lines that hold a wall time
/// (`"wall_s"` of a summary), the one thing that differs between two identical runs.
fn tree(dir: &Path) -> BTreeMap<PathBuf, Vec<u8>> {
    fn walk(base: &Path, dir: &Path, out: &mut BTreeMap<PathBuf, Vec<u8>>) {
        for e in std::fs::read_dir(dir).unwrap() {
            let p = e.unwrap().path();
            if p.is_dir() {
                walk(base, &p, out);
            } else {
                let bytes = std::fs::read(&p).unwrap();
                let kept: Vec<u8> = bytes
                    .split_inclusive(|&b| b == b'\n')
                    .filter(|line| !line.windows(8).any(|w| w == b"\"wall_s\""))
                    .flatten()
                    .copied()
                    .collect();
                out.insert(p.strip_prefix(base).unwrap().to_owned(), kept);
            }
        }
    }
    let mut out = BTreeMap::new();
    if dir.exists() {
        walk(dir, dir, &mut out);
    }
    out
}

/// Copies the tree `from` to `to` (replacing `to`).
fn copy_tree(from: &Path, to: &Path) {
    let _ = std::fs::remove_dir_all(to);
    for (rel, bytes) in tree(from) {
        let p = to.join(rel);
        std::fs::create_dir_all(p.parent().unwrap()).unwrap();
        std::fs::write(p, bytes).unwrap();
    }
}

fn strace() -> Command {
    let ok = Command::new("strace")
        .arg("-V")
        .output()
        .is_ok_and(|o| o.status.success());
    assert!(
        ok,
        "these tests need strace (bash scripts/setup.sh installs it)"
    );
    Command::new("strace")
}

/// The file-system calls a commit is made of (and that the kill test stops at).
const SYSCALLS: [&str; 8] = [
    "mkdir",
    "flock",
    "fsync",
    "rename",
    "renameat2",
    "unlink",
    "unlinkat",
    "rmdir",
];

/// How often a run of `flex args` makes each call of [`SYSCALLS`].
fn syscall_counts(args: &[&str], scratch: &Path) -> BTreeMap<&'static str, usize> {
    let log = scratch.join("trace.txt");
    let o = strace()
        .args(["-f", "-o"])
        .arg(&log)
        .arg("-e")
        .arg(format!("trace={}", SYSCALLS.join(",")))
        .arg(env!("CARGO_BIN_EXE_flex"))
        .args(args)
        .current_dir(root())
        .output()
        .unwrap();
    assert!(o.status.success(), "{}", stderr(&o));
    let text = std::fs::read_to_string(&log).unwrap();
    let mut counts = BTreeMap::new();
    for line in text.lines() {
        // "<pid> <name>(...": the name up to the parenthesis.
        let call = line.split_whitespace().nth(1).unwrap_or("");
        if let Some(name) = call.split('(').next() {
            if let Some(&s) = SYSCALLS.iter().find(|&&s| s == name) {
                *counts.entry(s).or_insert(0) += 1;
            }
        }
    }
    counts
}

/// Runs `flex args` under strace, killed (SIGKILL) on entering the `when`-th `syscall`.
fn killed_run(args: &[&str], syscall: &str, when: usize) -> Output {
    strace()
        .args(["-f", "-o", "/dev/null", "-e"])
        .arg(format!("trace={syscall}"))
        .arg("-e")
        .arg(format!("inject={syscall}:signal=SIGKILL:when={when}"))
        .arg(env!("CARGO_BIN_EXE_flex"))
        .args(args)
        .current_dir(root())
        .output()
        .unwrap()
}

/// Kills `flex new_args` (which writes `out`) at every call of [`SYSCALLS`] it makes, with
/// `out` holding the result `old` each time, and checks that `out` then holds exactly `old` or
/// exactly `new` (every file, byte for byte), never a `*.tmp*` file, and that the next run
/// removes whatever the killed one left beside `out`. Returns the number of kill points.
fn kill_everywhere(
    new_args: &[&str],
    out: &Path,
    old: &BTreeMap<PathBuf, Vec<u8>>,
    new: &BTreeMap<PathBuf, Vec<u8>>,
    scratch: &Path,
) -> usize {
    let parent = out.parent().unwrap();
    let old_dir = scratch.join("old-copy");
    copy_tree_map(old, &old_dir);
    copy_tree(&old_dir, out);
    let counts = syscall_counts(new_args, scratch);
    let mut points = 0;
    let (mut saw_old, mut saw_new) = (0, 0);
    for (&syscall, &count) in &counts {
        for when in 1..=count {
            copy_tree(&old_dir, out);
            let o = killed_run(new_args, syscall, when);
            assert!(
                !o.status.success(),
                "{syscall} #{when}: the run was not killed"
            );
            let now = tree(out);
            assert!(
                now.keys().all(|k| !k.to_string_lossy().contains(".tmp")),
                "{syscall} #{when}: temporary files in {}: {:?}",
                out.display(),
                now.keys().collect::<Vec<_>>()
            );
            if &now == old {
                saw_old += 1;
            } else if &now == new {
                saw_new += 1;
            } else {
                panic!(
                    "{syscall} #{when}: {} holds neither the old nor the new result: {:?}",
                    out.display(),
                    now.keys().collect::<Vec<_>>()
                );
            }
            // The next run cleans up after the killed one.
            let o = flex(new_args);
            assert!(o.status.success(), "{}", stderr(&o));
            assert_eq!(
                entries(parent),
                [out.file_name().unwrap().to_string_lossy().into_owned()],
                "{syscall} #{when}: left beside --out"
            );
            assert!(&tree(out) == new, "{syscall} #{when}: rerun");
            points += 1;
        }
    }
    assert!(saw_old > 0 && saw_new > 0, "old {saw_old}, new {saw_new}");
    eprintln!(
        "{}: {points} kill points, {saw_old} left the old result, {saw_new} the new",
        new_args[0]
    );
    points
}

fn refs(a: &[String]) -> Vec<&str> {
    a.iter().map(String::as_str).collect()
}

fn copy_tree_map(files: &BTreeMap<PathBuf, Vec<u8>>, to: &Path) {
    let _ = std::fs::remove_dir_all(to);
    std::fs::create_dir_all(to).unwrap();
    for (rel, bytes) in files {
        let p = to.join(rel);
        std::fs::create_dir_all(p.parent().unwrap()).unwrap();
        std::fs::write(p, bytes).unwrap();
    }
}

/// The result of `flex args` (which must write `out`), run into a fresh `out`.
fn reference(args: &[&str], out: &Path) -> BTreeMap<PathBuf, Vec<u8>> {
    let _ = std::fs::remove_dir_all(out);
    let o = flex(args);
    assert!(o.status.success(), "{}", stderr(&o));
    tree(out)
}

/// Reproduces: `flex simulate` of task 1 into `out/a`, then of task 2 killed between the
/// renames that put its files into place, mixed the two runs (task 2's trajectory.csv beside
/// task 1's summary.json) and left `*.tmp.PID` files. Now the run is killed at every mkdir,
/// flock, fsync, rename, renameat2, unlink(at) and rmdir it makes (≥ 20 points, the one
/// rename that swaps the result in among them) and `out` always holds one complete run.
#[test]
fn a_killed_simulate_leaves_the_old_or_the_new_result() {
    let scratch = temp_dir("kill-sim");
    let parent = scratch.join("runs");
    std::fs::create_dir_all(&parent).unwrap();
    let out = parent.join("a");
    let o = out.to_str().unwrap();
    let args = |task: &'static str| -> Vec<String> {
        [
            "simulate",
            task,
            "--trajectory",
            "polynomial",
            "--samples",
            "51",
            "--out",
            o,
        ]
        .map(str::to_owned)
        .to_vec()
    };
    let old_args = args("tasks/testbed-task1.toml");
    let new_args = args("tasks/testbed-task2.toml");
    let new = reference(&refs(&new_args), &out);
    let old = reference(&refs(&old_args), &out);
    assert_ne!(old, new);
    let points = kill_everywhere(&refs(&new_args), &out, &old, &new, &scratch);
    assert!(points >= 20, "only {points} kill points");
    std::fs::remove_dir_all(&scratch).unwrap();
}

/// Reproduces: figures were drawn in place with O_TRUNC, so a kill while drawing left an
/// existing `psd.svg` (identify), `coupling_map.svg` (coupling-map) or `rates.svg` and
/// `strain_energy.svg` (run-experiment) empty. Now each command, killed at every file-system
/// call of its commit with its previous result in `--out`, leaves every figure complete.
#[test]
fn killed_runs_never_leave_a_truncated_figure() {
    let scratch = temp_dir("kill-fig");
    let parent = scratch.join("runs");
    std::fs::create_dir_all(&parent).unwrap();
    let sim = scratch.join("sim");
    let o = simulate_quintic("tasks/testbed-task1.toml", 101, &sim);
    assert!(o.status.success(), "{}", stderr(&o));
    let traj = sim.join("trajectory.csv");
    let out = parent.join("r");
    let o_ = out.to_str().unwrap().to_owned();
    let cases: Vec<(Vec<String>, Vec<String>)> = vec![
        (
            vec!["identify", "data/pluck.csv"],
            vec!["identify", "data/strike.csv"],
        ),
        (
            vec!["coupling-map", "tasks/testbed-task1.toml"],
            vec!["coupling-map", "tasks/testbed-task2.toml"],
        ),
        (
            vec!["run-experiment", "tasks/testbed-task1.toml"],
            vec![
                "run-experiment",
                "tasks/testbed-task1.toml",
                "--feedforward",
            ],
        ),
    ]
    .into_iter()
    .map(|(a, b)| {
        let tail = |cmd: &str| -> Vec<String> {
            match cmd {
                "identify" => vec![
                    "--model",
                    "models/testbed.toml",
                    "--free",
                    "elbow.hinge.stiffness",
                ],
                "coupling-map" => vec!["--joints", "1,2", "--grid", "11"],
                _ => vec!["--trajectory", traj.to_str().unwrap()],
            }
            .into_iter()
            .map(str::to_owned)
            .chain(["--out".to_owned(), o_.clone()])
            .collect()
        };
        let full = |v: Vec<&str>| -> Vec<String> {
            let mut x: Vec<String> = v.iter().map(|s| s.to_string()).collect();
            x.extend(tail(v[0]));
            x
        };
        (full(a), full(b))
    })
    .collect();
    for (old_args, new_args) in &cases {
        let new = reference(&refs(new_args), &out);
        let old = reference(&refs(old_args), &out);
        assert_ne!(old, new, "{}", old_args[0]);
        assert!(
            new.keys()
                .any(|k| k.extension().is_some_and(|e| e == "svg")),
            "{}: no figure",
            old_args[0]
        );
        kill_everywhere(&refs(new_args), &out, &old, &new, &scratch);
        std::fs::remove_dir_all(&out).unwrap();
    }
    std::fs::remove_dir_all(&scratch).unwrap();
}

fn simulate_into(out: &Path, task: &str, extra: &[&str]) -> Output {
    let mut args = vec![
        "simulate",
        task,
        "--trajectory",
        "polynomial",
        "--samples",
        "51",
        "--out",
        out.to_str().unwrap(),
    ];
    args.extend_from_slice(extra);
    flex(&args)
}

/// Reproduces: `flex simulate` into a directory of `flex optimize` left its knots.csv (and
/// the other files simulate does not write) beside the new trajectory. Now a run replaces
/// the whole directory.
#[test]
fn a_run_replaces_the_whole_result_directory() {
    let scratch = temp_dir("replace");
    let out = scratch.join("opt");
    let o = flex(&[
        "optimize",
        "tasks/testbed-task1.toml",
        "--knots",
        "3",
        "--max-iters",
        "2",
        "--no-refine",
        "--out",
        out.to_str().unwrap(),
    ]);
    assert!(o.status.success(), "{}", stderr(&o));
    assert!(out.join("knots.csv").exists());
    let o = simulate_into(&out, "tasks/testbed-task1.toml", &[]);
    assert!(o.status.success(), "{}", stderr(&o));
    assert_eq!(
        entries(&out),
        [
            ".flex-result",
            "joints.png",
            "joints.svg",
            "strain_energy.png",
            "strain_energy.svg",
            "summary.json",
            "trajectory.csv"
        ]
    );
    assert_eq!(entries(&scratch), ["opt"]);
    std::fs::remove_dir_all(&scratch).unwrap();
}

/// An existing `--out` that is not a flex result (no `.flex-result`, not empty) is refused
/// with exit 2 and left as it was; `--force` replaces it; an empty directory is taken as is.
#[test]
fn a_foreign_directory_is_replaced_only_with_force() {
    let scratch = temp_dir("foreign");
    let out = scratch.join("mine");
    std::fs::create_dir_all(&out).unwrap();
    std::fs::write(out.join("thesis.tex"), "keep me").unwrap();
    let o = simulate_into(&out, "tasks/testbed-task1.toml", &[]);
    assert_eq!(o.status.code(), Some(2), "{}", stderr(&o));
    assert!(
        stderr(&o).contains("is not a flex result") && stderr(&o).contains("--force"),
        "{}",
        stderr(&o)
    );
    assert_eq!(entries(&out), ["thesis.tex"]);
    assert_eq!(entries(&scratch), ["mine"]);
    let o = simulate_into(&out, "tasks/testbed-task1.toml", &["--force"]);
    assert!(o.status.success(), "{}", stderr(&o));
    assert!(out.join(".flex-result").exists() && !out.join("thesis.tex").exists());
    let empty = scratch.join("empty");
    std::fs::create_dir_all(&empty).unwrap();
    let o = simulate_into(&empty, "tasks/testbed-task1.toml", &[]);
    assert!(o.status.success(), "{}", stderr(&o));
    // A file, and a path that names no directory of its own.
    let file = scratch.join("file");
    std::fs::write(&file, "x").unwrap();
    for bad in [file.as_path(), Path::new("..")] {
        let o = simulate_into(bad, "tasks/testbed-task1.toml", &["--force"]);
        assert_eq!(o.status.code(), Some(2), "{}", stderr(&o));
    }
    std::fs::remove_dir_all(&scratch).unwrap();
}

/// Reproduces: an immutable `--out` failed only after the whole computation. Now it fails
/// with exit 2 before anything is computed (no progress, no "wrote"), and the previous result
/// is untouched.
#[test]
fn an_unwritable_out_fails_before_computing() {
    let scratch = temp_dir("immutable");
    let out = scratch.join("locked");
    let o = simulate_into(&out, "tasks/testbed-task1.toml", &[]);
    assert!(o.status.success(), "{}", stderr(&o));
    let before = tree(&out);
    let chattr = |flag: &str| {
        Command::new("chattr")
            .arg(flag)
            .arg(&out)
            .status()
            .is_ok_and(|s| s.success())
    };
    assert!(
        chattr("+i"),
        "chattr +i failed: this test needs a file system with immutable directories (ext4) and root"
    );
    let o = simulate_into(&out, "tasks/testbed-task2.toml", &[]);
    chattr("-i");
    assert_eq!(o.status.code(), Some(2), "{}", stderr(&o));
    assert!(stderr(&o).contains("not writable"), "{}", stderr(&o));
    assert!(!stderr(&o).contains("along polynomial"), "{}", stderr(&o));
    assert_eq!(tree(&out), before);
    assert_eq!(entries(&scratch), ["locked"]);
    std::fs::remove_dir_all(&scratch).unwrap();
}

/// Reproduces: two concurrent runs into one `--out` both said "wrote". Now the second exits 2
/// naming the lock while the first holds it: a long optimisation is running into `--out` (its
/// staging directory exists), `flex simulate` into the same directory is refused, the
/// optimisation is then interrupted (exit 130), and `--out` is left free for the next run.
#[test]
fn a_second_run_into_the_same_out_exits_2() {
    let scratch = temp_dir("lock");
    let out = scratch.join("shared");
    let mut first = Command::new(env!("CARGO_BIN_EXE_flex"))
        .args([
            "optimize",
            "tasks/remspatial.toml",
            "--knots",
            "15",
            "--out",
            out.to_str().unwrap(),
        ])
        .current_dir(root())
        .stderr(std::process::Stdio::piped())
        .spawn()
        .unwrap();
    let started = std::time::Instant::now();
    while !entries(&scratch).iter().any(|n| n.contains("flex-staging")) {
        assert!(
            started.elapsed().as_secs() < 60,
            "the first run never started writing"
        );
        std::thread::sleep(std::time::Duration::from_millis(10));
    }
    let o = simulate_into(&out, "tasks/testbed-task1.toml", &[]);
    assert_eq!(o.status.code(), Some(2), "{}", stderr(&o));
    assert!(stderr(&o).contains("another flex run"), "{}", stderr(&o));
    let status = Command::new("kill")
        .args(["-INT", &first.id().to_string()])
        .status()
        .unwrap();
    assert!(status.success());
    let status = first.wait().unwrap();
    assert_eq!(status.code(), Some(130));
    // Nothing of the interrupted optimisation but its checkpoint directory (`--resume`).
    assert!(
        entries(&scratch).iter().all(|n| !n.starts_with('.')),
        "{:?}",
        entries(&scratch)
    );
    let o = simulate_into(&out, "tasks/testbed-task1.toml", &[]);
    assert!(o.status.success(), "{}", stderr(&o));
    std::fs::remove_dir_all(&scratch).unwrap();
}
