//! Ctrl-C: a cancellation token set by SIGINT (and SIGTERM, SIGHUP), installed first thing in
//! `main` so that an interrupt at any moment of a run stops it cleanly: the command notices the
//! token at its next check (long library loops poll it through their watch callbacks), writes
//! nothing, and exits 130. A second interrupt exits at once (130); the staging directory it
//! leaves is removed by the next run into the same `--out`.

use crate::error::{CliError, CliResult};
use std::sync::atomic::{AtomicBool, AtomicUsize, Ordering};
use std::sync::Arc;

/// The exit code of an interrupted run (128 + SIGINT, as a shell reports it).
pub const EXIT_INTERRUPTED: u8 = 130;

/// A cancellation token: a shared flag that the signal handler sets and computations poll.
#[derive(Clone, Debug, Default)]
pub struct Cancel(Arc<AtomicBool>);

impl Cancel {
    /// A token no signal sets (for tests and library-style callers).
    pub fn new() -> Cancel {
        Cancel::default()
    }

    /// The process's token, set by the first SIGINT, SIGTERM or SIGHUP; a second one exits the
    /// process with [`EXIT_INTERRUPTED`]. Call once, first thing in `main`.
    pub fn install() -> Cancel {
        let token = Cancel::new();
        let flag = token.flag().clone();
        let count = AtomicUsize::new(0);
        let installed = ctrlc::set_handler(move || {
            if count.fetch_add(1, Ordering::SeqCst) == 0 {
                flag.store(true, Ordering::SeqCst);
                eprintln!("\ninterrupted: stopping (interrupt again to quit at once)");
            } else {
                std::process::exit(EXIT_INTERRUPTED.into());
            }
        });
        if let Err(e) = installed {
            eprintln!("warning: cannot handle Ctrl-C ({e}); an interrupt kills the run");
        }
        token
    }

    /// The shared flag itself, for code that takes a plain `Arc<AtomicBool>`.
    pub fn flag(&self) -> &Arc<AtomicBool> {
        &self.0
    }

    /// Whether an interrupt has arrived.
    pub fn is_set(&self) -> bool {
        self.0.load(Ordering::SeqCst)
    }

    /// [`CliError::Interrupted`] once an interrupt has arrived.
    pub fn check(&self) -> CliResult {
        if self.is_set() {
            Err(CliError::Interrupted(
                "interrupted; nothing was written".into(),
            ))
        } else {
            Ok(())
        }
    }

    /// A watch callback for library loops (`fraction done → keep going?`): reports progress
    /// to `progress` and says stop once an interrupt has arrived.
    pub fn watch<'a>(
        &'a self,
        progress: &'a crate::progress::Progress,
    ) -> impl Fn(f64) -> bool + Sync + 'a {
        move |fraction| {
            progress.set(fraction);
            !self.is_set()
        }
    }
}
