//! What every CLI test needs: running the built `flex` from the repository root, its stderr,
//! and a fresh temporary directory.
#![allow(dead_code)]

use std::path::PathBuf;
use std::process::{Command, Output};
use std::sync::atomic::{AtomicUsize, Ordering};

/// The repository root.
pub fn root() -> PathBuf {
    PathBuf::from(env!("CARGO_MANIFEST_DIR")).join("../..")
}

/// Runs `flex` from the repository root (so relative paths read as a user types them).
pub fn flex(args: &[&str]) -> Output {
    Command::new(env!("CARGO_BIN_EXE_flex"))
        .args(args)
        .current_dir(root())
        .output()
        .expect("run flex")
}

/// The command's stderr as text.
pub fn stderr(o: &Output) -> String {
    String::from_utf8_lossy(&o.stderr).into_owned()
}

/// A fresh directory of its own under the system temp dir (unique per process and call).
pub fn temp_dir(tag: &str) -> PathBuf {
    static NEXT: AtomicUsize = AtomicUsize::new(0);
    let d = std::env::temp_dir().join(format!(
        "flex-cli-{tag}-{}-{}",
        std::process::id(),
        NEXT.fetch_add(1, Ordering::Relaxed)
    ));
    let _ = std::fs::remove_dir_all(&d);
    std::fs::create_dir_all(&d).unwrap();
    d
}

/// The names in `dir` (hidden ones included), sorted.
pub fn entries(dir: &std::path::Path) -> Vec<String> {
    let mut v: Vec<String> = std::fs::read_dir(dir)
        .unwrap()
        .map(|e| e.unwrap().file_name().to_string_lossy().into_owned())
        .collect();
    v.sort();
    v
}

/// `flex simulate TASK --trajectory polynomial --samples N --out OUT` (the quintic of eq. 4.1).
pub fn simulate_quintic(task: &str, samples: usize, out: &std::path::Path) -> Output {
    flex(&[
        "simulate",
        task,
        "--trajectory",
        "polynomial",
        "--samples",
        &samples.to_string(),
        "--out",
        out.to_str().unwrap(),
    ])
}
