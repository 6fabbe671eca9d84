//! Progress of a long computation on stderr: a bar on a terminal, and otherwise (a log file, a
//! pipe) a line at most every [`LOG_EVERY_S`] seconds once the computation has run that long.

use indicatif::{ProgressBar, ProgressStyle};
use std::sync::Mutex;
use std::time::Instant;

/// Seconds between progress lines when stderr is not a terminal.
pub const LOG_EVERY_S: f64 = 10.0;

/// Steps of the bar (the fraction done is shown to 0.1 %).
const STEPS: u64 = 1000;

/// A progress meter for one computation; cleared when dropped.
pub struct Progress {
    bar: ProgressBar,
    label: String,
    started: Instant,
    /// Seconds since `started` of the last line printed without a terminal.
    last_line: Mutex<f64>,
}

impl Progress {
    /// A meter labelled `label` (e.g. "simulating testbed-task1").
    pub fn new(label: impl Into<String>) -> Progress {
        let label = label.into();
        let bar = ProgressBar::new(STEPS);
        bar.set_style(
            ProgressStyle::with_template("{elapsed_precise} {msg} [{bar:30}] {percent:>3} %")
                .unwrap_or_else(|_| ProgressStyle::default_bar())
                .progress_chars("=> "),
        );
        bar.set_message(label.clone());
        Progress {
            bar,
            label,
            started: Instant::now(),
            last_line: Mutex::new(0.0),
        }
    }

    /// Records the fraction done (clamped to [0, 1]).
    pub fn set(&self, fraction: f64) {
        let f = if fraction.is_finite() {
            fraction.clamp(0.0, 1.0)
        } else {
            0.0
        };
        self.bar.set_position((f * STEPS as f64) as u64);
        if self.bar.is_hidden() {
            let now = self.started.elapsed().as_secs_f64();
            if let Ok(mut last) = self.last_line.lock() {
                if now - *last >= LOG_EVERY_S {
                    *last = now;
                    eprintln!("[{now:>7.1} s] {}: {:.0} %", self.label, 100.0 * f);
                }
            }
        }
    }
}

impl Drop for Progress {
    fn drop(&mut self) {
        self.bar.finish_and_clear();
    }
}
