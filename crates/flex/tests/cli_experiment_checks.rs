//! `flex run-experiment` refuses a trajectory that is not the task's, and reports an unstable
//! loop as a divergence naming the gains instead of logging it as a run.

use std::path::{Path, PathBuf};

mod common;
use common::{flex, root, simulate_quintic, stderr, temp_dir};

fn s(p: &Path) -> &str {
    p.to_str().unwrap()
}

/// The quintic of `task` simulated by `flex simulate` into `dir/name`: its trajectory.csv.
fn simulated(task: &str, dir: &Path, name: &str) -> PathBuf {
    let out = dir.join(name);
    let o = simulate_quintic(task, 201, &out);
    assert!(o.status.success(), "{}", stderr(&o));
    out.join("trajectory.csv")
}

fn run_experiment(task: &str, trajectory: &Path, out: &Path) -> std::process::Output {
    flex(&[
        "run-experiment",
        task,
        "--trajectory",
        s(trajectory),
        "--out",
        s(out),
    ])
}

/// Reproduces: a trajectory shifted to 10–14 s "tracked" to 0.0006° with exit 0, and the
/// REMSPATIAL trajectory fed to a testbed task reported a 90° error with exit 0. Now both exit
/// 2 saying what differs from the task (its time span, its start or goal), and write nothing.
#[test]
fn a_trajectory_of_another_task_is_refused() {
    let dir = temp_dir("traj-check");
    let own = simulated("tasks/testbed-task1.toml", &dir, "own");
    let out = dir.join("exp");
    let o = run_experiment("tasks/testbed-task1.toml", &own, &out);
    assert!(o.status.success(), "{}", stderr(&o));
    // Shifted by 10 s.
    let text = std::fs::read_to_string(&own).unwrap();
    let mut lines = text.lines();
    let mut shifted = format!("{}\n", lines.next().unwrap());
    for line in lines {
        let (t, rest) = line.split_once(',').unwrap();
        let t: f64 = t.parse().unwrap();
        shifted.push_str(&format!("{},{rest}\n", t + 10.0));
    }
    let late = dir.join("late.csv");
    std::fs::write(&late, shifted).unwrap();
    let out2 = dir.join("exp2");
    let o = run_experiment("tasks/testbed-task1.toml", &late, &out2);
    assert_eq!(o.status.code(), Some(2), "{}", stderr(&o));
    assert!(
        stderr(&o).contains("late.csv: the trajectory runs from t = 10 s"),
        "{}",
        stderr(&o)
    );
    let rem = simulated("tasks/remspatial.toml", &dir, "rem");
    let o = run_experiment("tasks/testbed-task1.toml", &rem, &out2);
    assert_eq!(o.status.code(), Some(2), "{}", stderr(&o));
    assert!(
        stderr(&o).contains("not a trajectory of this task"),
        "{}",
        stderr(&o)
    );
    // Task 2 starts elsewhere; a copy of task 1 going to 100° ends elsewhere.
    let other = simulated("tasks/testbed-task2.toml", &dir, "other");
    let o = run_experiment("tasks/testbed-task1.toml", &other, &out2);
    assert_eq!(o.status.code(), Some(2), "{}", stderr(&o));
    assert!(stderr(&o).contains("start"), "{}", stderr(&o));
    let short = dir.join("short.toml");
    let text = std::fs::read_to_string(root().join("tasks/testbed-task1.toml"))
        .unwrap()
        .replace("../models/", &format!("{}/models/", s(&root())))
        .replace("shoulder = 120.0", "shoulder = 100.0");
    std::fs::write(&short, text).unwrap();
    let o = run_experiment(s(&short), &own, &out2);
    assert_eq!(o.status.code(), Some(2), "{}", stderr(&o));
    assert!(stderr(&o).contains("goal is 100.0000°"), "{}", stderr(&o));
    assert!(!out2.exists());
    std::fs::remove_dir_all(&dir).unwrap();
}

/// Reproduces: the README's quick tour ran `run-experiment` on REMSPATIAL's optimised
/// trajectory with a testbed task. Now the tour's run-experiment line reads a trajectory that
/// an earlier line of the tour writes for the same task.
#[test]
fn the_readme_tour_runs_its_experiment_on_its_own_tasks_trajectory() {
    let readme = std::fs::read_to_string(root().join("README.md")).unwrap();
    let tour: Vec<Vec<&str>> = readme
        .lines()
        .filter(|l| l.starts_with("flex "))
        .map(|l| l.split('#').next().unwrap().split_whitespace().collect())
        .collect();
    let value = |words: &[&str], flag: &str| -> Option<String> {
        let i = words.iter().position(|w| *w == flag)?;
        words.get(i + 1).map(|w| w.to_string())
    };
    let exp = tour
        .iter()
        .find(|w| w[1] == "run-experiment")
        .expect("the tour has a run-experiment line");
    let task = exp[2];
    let traj = value(exp, "--trajectory").unwrap();
    let producer = tour
        .iter()
        .find(|w| {
            value(w, "--out").is_some_and(|out| Path::new(&traj).starts_with(&out))
                && w[1] != "run-experiment"
        })
        .unwrap_or_else(|| panic!("no tour line writes {traj}"));
    assert_eq!(
        producer[2],
        task,
        "the tour's run-experiment reads {traj}, written by `{}` for another task",
        producer.join(" ")
    );
}

/// Reproduces: with a stiff PD loop (shoulder K_p = 1.5e6 N·m/rad, the rest of table 4.3) the
/// emulated plant went unstable silently: exit 0 with 18° and 101° "tracking errors" and a
/// strain cost of 1.7e3. Now the run stops as the loop diverges, exit 1, naming the gains.
#[test]
fn an_unstable_loop_is_a_divergence_naming_the_gains() {
    let dir = temp_dir("stiff");
    let traj = simulated("tasks/testbed-task1.toml", &dir, "sim");
    let task_text = std::fs::read_to_string(root().join("tasks/testbed-task1.toml"))
        .unwrap()
        .replace("../models/", &format!("{}/models/", s(&root())))
        .replace("shoulder = 6400.0", "shoulder = 1.5e6");
    let task = dir.join("stiff.toml");
    std::fs::write(&task, task_text).unwrap();
    let out = dir.join("exp");
    let o = run_experiment(s(&task), &traj, &out);
    assert_eq!(o.status.code(), Some(1), "{}", stderr(&o));
    let err = stderr(&o);
    assert!(
        err.contains("diverged") && err.contains("kp = [1500000.0, 500.0]"),
        "{err}"
    );
    assert!(!out.exists());
    std::fs::remove_dir_all(&dir).unwrap();
}

/// A three-joint arm (the testbed with a light rigid wrist on the beam's tip) runs: with gains
/// suited to the wrist it tracks to a fraction of a degree; with the elbow's gains (too stiff
/// for the wrist's 7e-4 kg·m² at 4000 Hz: K_d T / I ≈ 4.5) the loop diverges, exit 1 naming
/// the gains, where it used to fail with "mass matrix not positive definite".
#[test]
fn a_three_joint_arm_runs_or_names_its_gains() {
    let dir = temp_dir("three");
    let model = std::fs::read_to_string(root().join("models/testbed.toml")).unwrap()
        + "\n[[joint]]\nname = \"wrist\"\naxis = [0, 0, 1]\n\n[joint.link]\ntype = \"rigid\"\nlength = 0.1\ndirection = [1, 0, 0]\nmass = 0.2\n";
    std::fs::write(dir.join("three.toml"), model).unwrap();
    let task = |kp: f64, kd: f64| -> PathBuf {
        let text = std::fs::read_to_string(root().join("tasks/testbed-task1.toml"))
            .unwrap()
            .replace("../models/testbed.toml", "three.toml")
            .replace("elbow = 0.0\n", "elbow = 0.0\nwrist = 0.0\n")
            .replace(
                "elbow = 500.0 }",
                &format!("elbow = 500.0, wrist = {kp} }}"),
            )
            .replace("elbow = 12.0 }", &format!("elbow = 12.0, wrist = {kd} }}"));
        let p = dir.join(format!("three-{kp}.toml"));
        std::fs::write(&p, text).unwrap();
        p
    };
    let good = task(20.0, 0.5);
    let traj = simulated(s(&good), &dir, "sim");
    let out = dir.join("exp");
    let o = run_experiment(s(&good), &traj, &out);
    assert!(o.status.success(), "{}", stderr(&o));
    let summary: serde_json::Value =
        serde_json::from_str(&std::fs::read_to_string(out.join("summary.json")).unwrap()).unwrap();
    let errors = summary["tracking_error"]["angle_deg"].as_array().unwrap();
    assert_eq!(errors.len(), 3);
    for e in errors {
        assert!(e.as_f64().unwrap() < 0.1, "{summary}");
    }
    let stiff = task(500.0, 12.0);
    let out2 = dir.join("exp2");
    let o = run_experiment(s(&stiff), &traj, &out2);
    assert_eq!(o.status.code(), Some(1), "{}", stderr(&o));
    assert!(
        stderr(&o).contains("diverged") && stderr(&o).contains("kd = [150.0, 12.0, 12.0]"),
        "{}",
        stderr(&o)
    );
    std::fs::remove_dir_all(&dir).unwrap();
}
