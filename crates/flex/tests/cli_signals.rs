//! Ctrl-C (SIGINT) at any moment of a run: the run stops, exits 130, and leaves `--out` as it
//! was, or (if it had finished) complete; never a partial result.

use std::process::{Command, Stdio};
use std::time::{Duration, Instant};

mod common;
use common::{entries, root, simulate_quintic, temp_dir};

/// Whether process `pid` catches SIGINT (bit 2 of SigCgt in /proc/PID/status): its handler
/// is installed. False once the process has ended.
fn catches_sigint(pid: u32) -> bool {
    std::fs::read_to_string(format!("/proc/{pid}/status"))
        .ok()
        .and_then(|status| {
            let line = status.lines().find(|l| l.starts_with("SigCgt:"))?;
            u64::from_str_radix(line["SigCgt:".len()..].trim(), 16).ok()
        })
        .is_some_and(|mask| mask & (1 << (2 - 1)) != 0)
}

/// Starts `flex args`, sends SIGINT `delay` after its start (or, if later, as soon as it catches
/// SIGINT: the moments before `main` runs belong to the system's loader, and on a loaded machine
/// they can outlast a short delay), and returns its exit code (None: killed by a signal) and
/// stderr.
fn interrupted(args: &[&str], delay: Duration) -> (Option<i32>, String) {
    let mut child = Command::new(env!("CARGO_BIN_EXE_flex"))
        .args(args)
        .current_dir(root())
        .stdout(Stdio::null())
        .stderr(Stdio::piped())
        .spawn()
        .unwrap();
    let started = Instant::now();
    while !catches_sigint(child.id()) && child.try_wait().unwrap().is_none() {
        assert!(
            started.elapsed() < Duration::from_secs(10),
            "flex never installed its SIGINT handler"
        );
        std::thread::sleep(Duration::from_micros(200));
    }
    std::thread::sleep(delay.saturating_sub(started.elapsed()));
    let sent = Command::new("kill")
        .args(["-INT", &child.id().to_string()])
        .status()
        .unwrap();
    assert!(sent.success());
    let o = child.wait_with_output().unwrap();
    (
        o.status.code(),
        String::from_utf8_lossy(&o.stderr).into_owned(),
    )
}

/// Reproduces: Ctrl-C in the first ~50 ms of `flex optimize tasks/remspatial.toml` was not
/// caught (the handler was installed only when the optimiser started). Now the handler is the
/// first thing `main` installs: interrupted 20 ms to 1 s after its start, the run exits 130
/// every time and writes nothing — no `--out`, no staging directory, no lock file. (The
/// moments before `main` runs are the system's: [`interrupted`] waits for the handler.)
#[test]
fn ctrl_c_in_the_first_milliseconds_exits_130_and_writes_nothing() {
    let scratch = temp_dir("sigint-early");
    for ms in [20, 50, 100, 300, 1000] {
        let out = scratch.join(format!("r{ms}"));
        let (code, err) = interrupted(
            &[
                "optimize",
                "tasks/remspatial.toml",
                "--knots",
                "15",
                "--out",
                out.to_str().unwrap(),
            ],
            Duration::from_millis(ms),
        );
        assert_eq!(code, Some(130), "after {ms} ms: {err}");
        assert!(err.contains("interrupted"), "after {ms} ms: {err}");
        // The optimiser's checkpoint directory once it has started iterating (for --resume),
        // nothing else.
        for e in entries(&scratch) {
            assert!(!e.starts_with('.'), "after {ms} ms: left {e}");
        }
        if out.exists() {
            let inside = entries(&out);
            assert!(
                inside
                    .iter()
                    .all(|e| e == ".flex-result" || e == "checkpoint.json"),
                "after {ms} ms: {inside:?}"
            );
        }
    }
    std::fs::remove_dir_all(&scratch).unwrap();
}

/// Every command writing a result, interrupted at several moments: it exits 130 with
/// nothing written, or, when it had already finished, 0 with its complete result; at least
/// one interrupt of each lands mid-run. `compare` interrupted during its optimisations writes
/// no partial tree, only the `partial/` record its `--resume` reads.
#[test]
fn every_command_stops_cleanly_on_ctrl_c() {
    let scratch = temp_dir("sigint-all");
    let sim = scratch.join("sim");
    let o = simulate_quintic("tasks/testbed-task1.toml", 1001, &sim);
    assert!(o.status.success());
    let traj = sim.join("trajectory.csv");
    let traj = traj.to_str().unwrap();
    let commands: Vec<(Vec<&str>, &str)> = vec![
        (
            vec![
                "simulate",
                "tasks/remgravity-slow.toml",
                "--trajectory",
                "polynomial",
            ],
            "trajectory.csv",
        ),
        (
            vec![
                "run-experiment",
                "tasks/testbed-task1.toml",
                "--trajectory",
                traj,
                "--settle",
                "4",
            ],
            "log.csv",
        ),
        (
            vec![
                "run-experiment",
                "--plant",
                "plants/testbed.toml",
                "--test",
                "pluck",
                "--duration",
                "60",
            ],
            "pluck.csv",
        ),
        (
            vec![
                "coupling-map",
                "tasks/remspatial.toml",
                "--joints",
                "1,2",
                "--grid",
                "301",
            ],
            "coupling.csv",
        ),
        (
            vec![
                "identify",
                "data/pluck.csv",
                "data/strike.csv",
                "data/slap.csv",
                "--model",
                "models/testbed.toml",
                "--free",
                "elbow.hinge.stiffness,ei",
            ],
            "summary.json",
        ),
        (
            vec!["compare", "tasks/testbed-task1.toml", "--knots", "15"],
            "compare.json",
        ),
    ];
    for (i, (args, file)) in commands.iter().enumerate() {
        let mut stopped = 0;
        for ms in [30, 150, 600] {
            let out = scratch.join(format!("{}-{i}-{ms}", args[0]));
            let mut full = args.clone();
            full.extend(["--out", out.to_str().unwrap()]);
            let (code, err) = interrupted(&full, Duration::from_millis(ms));
            match code {
                Some(130) => {
                    stopped += 1;
                    // `compare` keeps its optimised rows in `partial/` for `--resume`
                    // (cli_compare.rs); nothing else of a result is written.
                    if args[0] == "compare" && out.exists() {
                        assert_eq!(entries(&out), [".flex-result", "partial"], "{err}");
                        assert!(err.contains("--resume"), "{err}");
                    } else {
                        assert!(!out.exists(), "{} after {ms} ms: {err}", args[0]);
                    }
                }
                Some(0) => assert!(out.join(file).exists() && out.join(".flex-result").exists()),
                other => panic!("{} after {ms} ms: exit {other:?}: {err}", args[0]),
            }
            let left: Vec<String> = entries(&scratch)
                .into_iter()
                .filter(|e| e.starts_with('.'))
                .collect();
            assert!(left.is_empty(), "{} after {ms} ms: left {left:?}", args[0]);
        }
        assert!(stopped > 0, "{}: never interrupted mid-run", args[0]);
    }
    std::fs::remove_dir_all(&scratch).unwrap();
}
