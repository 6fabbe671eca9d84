//! Result directories and the files in them.
//!
//! Every command writes its whole result through a [`ResultDir`]: into a fresh staging
//! directory beside `--out` (`.<name>.flex-staging.<pid>`), which is synced and then swapped in
//! with one rename. Until that rename the previous result in `--out` is untouched; after it the
//! new one is complete, so a run killed at any point leaves either the old or the new result
//! (docs/results-and-limits.md). A failed or interrupted run removes its staging directory; one
//! left by a killed run is removed by the next run into the same `--out`.
//!
//! A result directory holds a [`MARKER`] file. An existing `--out` without one (and not empty)
//! is somebody else's directory and is replaced only with `--force`. An advisory lock on
//! `.<name>.flex-lock` beside it keeps a second run from writing the same `--out` at the same
//! time.

use crate::cancel::Cancel;
use crate::error::{CliError, CliResult};
use flex_pmp::formats::knots::knots_csv;
use flex_pmp::formats::Table;
use flex_pmp::task::Task;
use std::fs::{self, File, OpenOptions};
use std::io::{self, Write};
use std::path::{Path, PathBuf};

/// The file that marks a directory as a flex result (its first line names the command).
pub const MARKER: &str = ".flex-result";

/// Creates `dir` and its parents if needed (for the commands that add files to a directory
/// rather than commit a whole result: `flex animate` beside the result it draws, the report of
/// `flex reproduce` beside its runs' own committed directories).
pub fn ensure_dir(dir: &Path) -> CliResult {
    std::fs::create_dir_all(dir)
        .map_err(|e| CliError::Input(format!("{}: cannot create directory: {e}", dir.display())))
}

/// The temporary name beside `path` that a file is written to before it is renamed into place.
pub fn temp_path(path: &Path) -> PathBuf {
    let mut name = path.file_name().unwrap_or_default().to_os_string();
    name.push(format!(".tmp.{}", std::process::id()));
    path.with_file_name(name)
}

/// Writes `bytes` to `path` atomically: to [`temp_path`] first, synced, then renamed.
pub fn write_atomic(path: &Path, bytes: &[u8]) -> CliResult {
    let tmp = temp_path(path);
    let fail =
        |e: std::io::Error| CliError::Failed(format!("{}: cannot write: {e}", path.display()));
    let result = (|| {
        let mut f = File::create(&tmp)?;
        f.write_all(bytes)?;
        f.sync_all()?;
        fs::rename(&tmp, path)
    })();
    if result.is_err() {
        let _ = fs::remove_file(&tmp);
    }
    result.map_err(fail)
}

/// A result directory being written: files go into [`ResultDir::path`] (the staging
/// directory); [`ResultDir::commit`] swaps it in as `--out`. Dropped without a commit (an
/// error, an interruption, a panic), it removes the staging directory and leaves `--out` as it
/// was.
pub struct ResultDir {
    /// `--out` as given (for messages).
    out: PathBuf,
    /// The staging directory.
    staging: PathBuf,
    committed: bool,
    /// Held until the result is in place (dropped after `staging` is cleaned up).
    _lock: OutLock,
}

impl ResultDir {
    /// Prepares a result for `out` written by `command`, before anything is computed: creates
    /// its parent, takes the lock, removes staging directories of dead runs, checks that an
    /// existing `out` is a writable flex result (or empty, or `force`), and creates the staging
    /// directory with its [`MARKER`]. Exit 2 for an `out` that cannot or must not be written.
    pub fn create(out: &Path, force: bool, command: &str) -> CliResult<ResultDir> {
        let (parent, name) = split(out)?;
        fs::create_dir_all(&parent).map_err(|e| {
            CliError::Input(format!(
                "{}: cannot create the directory of --out: {e}",
                parent.display()
            ))
        })?;
        let lock = OutLock::acquire(&parent.join(format!(".{name}.flex-lock")), out)?;
        remove_stale_staging(&parent, &name)?;
        check_existing(out, force)?;
        let staging = parent.join(format!("{}{}", staging_prefix(&name), std::process::id()));
        let dir = ResultDir {
            out: out.to_owned(),
            staging,
            committed: false,
            _lock: lock,
        };
        fs::create_dir(&dir.staging).map_err(|e| {
            CliError::Input(format!(
                "{}: cannot write beside --out {}: {e}",
                dir.staging.display(),
                out.display()
            ))
        })?;
        let marker = format!(
            "flex {command} (flex {}): a flex result directory, replaced as a whole by the next run into it\n",
            env!("CARGO_PKG_VERSION")
        );
        write_file(&dir.staging.join(MARKER), marker.as_bytes())?;
        Ok(dir)
    }

    /// The directory to write the result's files into (the staging directory).
    pub fn path(&self) -> &Path {
        &self.staging
    }

    /// `name` inside the staging directory.
    pub fn join(&self, name: &str) -> PathBuf {
        self.staging.join(name)
    }

    /// Creates the sub-directory `name` of the result and returns its (staging) path.
    pub fn subdir(&self, name: &str) -> CliResult<PathBuf> {
        let dir = self.staging.join(name);
        fs::create_dir_all(&dir)
            .map_err(|e| CliError::Failed(format!("{}: cannot create: {e}", dir.display())))?;
        Ok(dir)
    }

    /// `--out` itself, created as an empty flex result if it does not exist, for a file that
    /// must outlive a killed run before the result is committed (the optimiser's checkpoint,
    /// which `--resume DIR` reads); [`ResultDir::carry_over`] brings it into the new result.
    pub fn live_dir(&self) -> CliResult<&Path> {
        if !self.out.exists() {
            let fail = |e: io::Error| {
                CliError::Failed(format!("{}: cannot create: {e}", self.out.display()))
            };
            fs::create_dir(&self.out).map_err(fail)?;
            write_atomic(
                &self.out.join(MARKER),
                b"flex: a result directory being written\n",
            )?;
        }
        Ok(&self.out)
    }

    /// Copies the file `name` of the live `--out` ([`ResultDir::live_dir`]), if it has one,
    /// into the result being written.
    pub fn carry_over(&self, name: &str) -> CliResult {
        let from = self.out.join(name);
        if from.is_file() {
            fs::copy(&from, self.join(name))
                .map_err(|e| CliError::Failed(format!("{}: cannot copy: {e}", from.display())))?;
        }
        Ok(())
    }

    /// Puts the result in place: syncs every file and directory of the staging directory, then
    /// swaps it with `--out` in one rename (or renames it to `--out` if there is none) and
    /// removes the previous result. Fails with [`CliError::Interrupted`], writing nothing, if
    /// `cancel` is set.
    pub fn commit(mut self, cancel: &Cancel) -> CliResult {
        cancel.check()?;
        let fail =
            |e: io::Error| CliError::Failed(format!("{}: cannot write: {e}", self.out.display()));
        sync_tree(&self.staging).map_err(fail)?;
        let exists = match fs::symlink_metadata(&self.out) {
            Ok(_) => true,
            Err(e) if e.kind() == io::ErrorKind::NotFound => false,
            Err(e) => return Err(fail(e)),
        };
        if exists {
            swap(&self.staging, &self.out).map_err(fail)?;
        } else {
            fs::rename(&self.staging, &self.out).map_err(fail)?;
        }
        self.committed = true;
        let (parent, _) = split(&self.out)?;
        sync_dir(&parent).map_err(fail)?;
        // The staging name now holds the previous result (if any): remove it. A kill here leaves
        // it for the next run to remove.
        if exists {
            if let Err(e) = fs::remove_dir_all(&self.staging) {
                eprintln!(
                    "warning: cannot remove the previous result, now at {}: {e}",
                    self.staging.display()
                );
            }
        }
        Ok(())
    }
}

impl Drop for ResultDir {
    fn drop(&mut self) {
        if !self.committed {
            let _ = fs::remove_dir_all(&self.staging);
        }
    }
}

/// The parent directory (`.` for a bare name) and the file name of `out`; exit 2 for a path
/// that names no directory of its own (`/`, `.`, `..`).
fn split(out: &Path) -> CliResult<(PathBuf, String)> {
    let name = out
        .file_name()
        .filter(|_| !out.ends_with(".."))
        .ok_or_else(|| {
            CliError::Input(format!(
                "--out {}: give a directory by name (e.g. out/run), not `.`, `..` or `/`",
                out.display()
            ))
        })?
        .to_string_lossy()
        .into_owned();
    let parent = match out.parent() {
        Some(p) if !p.as_os_str().is_empty() => p.to_owned(),
        _ => PathBuf::from("."),
    };
    Ok((parent, name))
}

fn staging_prefix(name: &str) -> String {
    format!(".{name}.flex-staging.")
}

/// Removes the staging directories of earlier runs into `parent/name` (the caller holds the
/// lock, so none of them belongs to a live run): those of killed runs, and a previous result
/// whose removal a kill cut short.
fn remove_stale_staging(parent: &Path, name: &str) -> CliResult {
    let prefix = staging_prefix(name);
    let entries = fs::read_dir(parent)
        .map_err(|e| CliError::Input(format!("{}: cannot read: {e}", parent.display())))?;
    for entry in entries.flatten() {
        let name = entry.file_name().to_string_lossy().into_owned();
        // `<prefix><pid>` or `<prefix><pid>.old`, nothing else (another --out may be named
        // like a staging directory).
        let is_staging = name.strip_prefix(&prefix).is_some_and(|rest| {
            let pid = rest.strip_suffix(".old").unwrap_or(rest);
            !pid.is_empty() && pid.bytes().all(|b| b.is_ascii_digit())
        });
        if is_staging {
            let path = entry.path();
            let removed = if path.is_dir() {
                fs::remove_dir_all(&path)
            } else {
                fs::remove_file(&path)
            };
            removed.map_err(|e| {
                CliError::Failed(format!(
                    "{}: cannot remove the staging directory of an earlier run: {e}",
                    path.display()
                ))
            })?;
        }
    }
    Ok(())
}

/// Checks an existing `out`: a directory, writable, and a flex result or empty unless `force`.
fn check_existing(out: &Path, force: bool) -> CliResult {
    let meta = match fs::symlink_metadata(out) {
        Ok(m) => m,
        Err(e) if e.kind() == io::ErrorKind::NotFound => return Ok(()),
        Err(e) => {
            return Err(CliError::Input(format!(
                "--out {}: cannot inspect: {e}",
                out.display()
            )))
        }
    };
    let fail = |what: String| CliError::Input(format!("--out {}: {what}", out.display()));
    if meta.file_type().is_symlink() {
        return Err(fail(
            "is a symbolic link; give the directory it points to".into(),
        ));
    }
    if !meta.is_dir() {
        return Err(fail("exists and is not a directory".into()));
    }
    if !writable(out) {
        return Err(fail(
            "is not writable (read-only or immutable), so it cannot be replaced".into(),
        ));
    }
    let is_result = fs::symlink_metadata(out.join(MARKER)).is_ok_and(|m| m.is_file());
    let empty = fs::read_dir(out)
        .map_err(|e| fail(format!("cannot read: {e}")))?
        .next()
        .is_none();
    if !(is_result || empty || force) {
        return Err(fail(format!(
            "exists and is not a flex result (it has no {MARKER} file); flex replaces its --out as a whole, so give a new directory, or --force to replace this one"
        )));
    }
    Ok(())
}

/// Whether the process may write `path` (access(2) with W_OK: false for a read-only mode, an
/// immutable directory or a read-only file system).
fn writable(path: &Path) -> bool {
    use std::os::unix::ffi::OsStrExt;
    let Ok(c) = std::ffi::CString::new(path.as_os_str().as_bytes()) else {
        return false;
    };
    // SAFETY: `c` is a valid NUL-terminated string that outlives the call.
    unsafe { libc::access(c.as_ptr(), libc::W_OK) == 0 }
}

/// Exchanges the directories `a` and `b` atomically (renameat2 with RENAME_EXCHANGE: at every
/// instant `b` names one complete directory). On a file system without it, `b` is renamed away
/// first (a short window without `b`).
fn swap(a: &Path, b: &Path) -> io::Result<()> {
    use std::os::unix::ffi::OsStrExt;
    let cs = |p: &Path| {
        std::ffi::CString::new(p.as_os_str().as_bytes())
            .map_err(|e| io::Error::new(io::ErrorKind::InvalidInput, e))
    };
    let (ca, cb) = (cs(a)?, cs(b)?);
    // SAFETY: both are valid NUL-terminated strings that outlive the call.
    let r = unsafe {
        libc::renameat2(
            libc::AT_FDCWD,
            ca.as_ptr(),
            libc::AT_FDCWD,
            cb.as_ptr(),
            libc::RENAME_EXCHANGE,
        )
    };
    if r == 0 {
        return Ok(());
    }
    let e = io::Error::last_os_error();
    if !matches!(e.raw_os_error(), Some(libc::EINVAL) | Some(libc::ENOSYS)) {
        return Err(e);
    }
    // No exchange here: move the old result to a staging name (removed by the caller, or by
    // the next run if this one is killed), then the new one into place.
    let mut old = a.as_os_str().to_owned();
    old.push(".old");
    let old = PathBuf::from(old);
    fs::rename(b, &old)?;
    fs::rename(a, b)?;
    fs::rename(&old, a)
}

/// fsync of every file and directory under `dir` (and `dir` itself), so that the rename that
/// publishes them never publishes a directory whose data is still only in memory.
fn sync_tree(dir: &Path) -> io::Result<()> {
    for entry in fs::read_dir(dir)? {
        let entry = entry?;
        let path = entry.path();
        if entry.file_type()?.is_dir() {
            sync_tree(&path)?;
        } else {
            File::open(&path)?.sync_all()?;
        }
    }
    sync_dir(dir)
}

fn sync_dir(dir: &Path) -> io::Result<()> {
    File::open(dir)?.sync_all()
}

/// An exclusive advisory lock (flock(2)) on a lock file, held while a result is written; the
/// file is removed when the lock is released. A lock file left by a killed run is not locked
/// (the kernel drops the lock with the process) and is taken over by the next run.
struct OutLock {
    path: PathBuf,
    _file: File,
}

impl OutLock {
    fn acquire(path: &Path, out: &Path) -> CliResult<OutLock> {
        use std::os::unix::fs::MetadataExt;
        use std::os::unix::io::AsRawFd;
        let cannot = |e: io::Error| {
            CliError::Input(format!(
                "{}: cannot create the lock file of --out {}: {e}",
                path.display(),
                out.display()
            ))
        };
        loop {
            let file = OpenOptions::new()
                .read(true)
                .write(true)
                .create(true)
                .truncate(false)
                .open(path)
                .map_err(cannot)?;
            // SAFETY: flock on a file descriptor this function owns.
            if unsafe { libc::flock(file.as_raw_fd(), libc::LOCK_EX | libc::LOCK_NB) } != 0 {
                let e = io::Error::last_os_error();
                return Err(if e.raw_os_error() == Some(libc::EWOULDBLOCK) {
                    CliError::Input(format!(
                        "--out {}: another flex run is writing it (it holds {}); wait for that run or give another --out",
                        out.display(),
                        path.display()
                    ))
                } else {
                    cannot(e)
                });
            }
            // The previous holder removes the file as it releases the lock: if the path no longer
            // names the file locked here, lock the one it names now.
            let held = file.metadata().map_err(cannot)?;
            match fs::metadata(path) {
                Ok(m) if m.ino() == held.ino() && m.dev() == held.dev() => {
                    return Ok(OutLock {
                        path: path.to_owned(),
                        _file: file,
                    })
                }
                _ => continue,
            }
        }
    }
}

impl Drop for OutLock {
    fn drop(&mut self) {
        // Removed while still locked (the file closes after this), see `acquire`.
        let _ = fs::remove_file(&self.path);
    }
}

/// Writes a new file in a staging directory (no one else sees it until the commit, which
/// syncs it).
pub fn write_file(path: &Path, bytes: &[u8]) -> CliResult {
    (|| {
        let mut f = OpenOptions::new().write(true).create_new(true).open(path)?;
        f.write_all(bytes)
    })()
    .map_err(|e| CliError::Failed(format!("{}: cannot write: {e}", path.display())))
}

/// Writes a JSON value, pretty-printed, atomically. Refuses non-finite numbers: serde_json would
/// write them as `null`, which silently hides a failed computation.
pub fn write_json(path: &Path, value: &serde_json::Value) -> CliResult {
    if has_non_finite(value) {
        return Err(CliError::Failed(format!(
            "{}: refusing to write a non-finite number",
            path.display()
        )));
    }
    let mut text = serde_json::to_string_pretty(value)
        .map_err(|e| CliError::Failed(format!("{}: {e}", path.display())))?;
    text.push('\n');
    write_atomic(path, text.as_bytes())
}

fn has_non_finite(v: &serde_json::Value) -> bool {
    match v {
        serde_json::Value::Null => true,
        serde_json::Value::Number(n) => n.as_f64().is_some_and(|x| !x.is_finite()),
        serde_json::Value::Array(a) => a.iter().any(has_non_finite),
        serde_json::Value::Object(o) => o.values().any(has_non_finite),
        _ => false,
    }
}

/// A table written as a result file.
pub trait WriteTable {
    /// Writes the table atomically as CSV (13 significant digits); fails, writing nothing, if
    /// a value is not finite.
    fn write(&self, path: &Path) -> CliResult;
}

impl WriteTable for Table {
    fn write(&self, path: &Path) -> CliResult {
        let text = self
            .to_csv()
            .map_err(|e| CliError::Failed(format!("{}: {e}", path.display())))?;
        write_atomic(path, text.as_bytes())
    }
}

/// Writes the knot file of `task` with knot-major `values` atomically
/// ([`flex_pmp::formats::knots`]).
pub fn write_knots(path: &Path, task: &Task, values: &[f64]) -> CliResult {
    let text = knots_csv(task, values)
        .map_err(|e| CliError::Failed(format!("{}: {e}", path.display())))?;
    write_atomic(path, text.as_bytes())
}

#[cfg(test)]
mod tests {
    use super::*;

    fn temp(tag: &str) -> PathBuf {
        let d = std::env::temp_dir().join(format!("flex-output-{tag}-{}", std::process::id()));
        let _ = fs::remove_dir_all(&d);
        fs::create_dir_all(&d).unwrap();
        d
    }

    fn names(dir: &Path) -> Vec<String> {
        let mut v: Vec<String> = fs::read_dir(dir)
            .unwrap()
            .map(|e| e.unwrap().file_name().to_string_lossy().into_owned())
            .collect();
        v.sort();
        v
    }

    /// A commit replaces the previous result as a whole (no file of it survives), leaves no
    /// staging directory or lock file behind, and a dropped (failed) result changes nothing.
    #[test]
    fn commit_replaces_the_whole_directory_and_leaves_nothing_behind() {
        let root = temp("commit");
        let out = root.join("run");
        let cancel = Cancel::new();
        let r = ResultDir::create(&out, false, "test").unwrap();
        write_file(&r.join("a.txt"), b"first").unwrap();
        write_file(&r.join("old_only.txt"), b"x").unwrap();
        r.commit(&cancel).unwrap();
        assert_eq!(names(&out), [MARKER, "a.txt", "old_only.txt"]);
        let r = ResultDir::create(&out, false, "test").unwrap();
        write_file(&r.join("a.txt"), b"second").unwrap();
        drop(r);
        assert_eq!(fs::read(out.join("a.txt")).unwrap(), b"first");
        let r = ResultDir::create(&out, false, "test").unwrap();
        write_file(&r.join("a.txt"), b"second").unwrap();
        r.commit(&cancel).unwrap();
        assert_eq!(names(&out), [MARKER, "a.txt"]);
        assert_eq!(fs::read(out.join("a.txt")).unwrap(), b"second");
        assert_eq!(names(&root), ["run"]);
        fs::remove_dir_all(&root).unwrap();
    }

    /// A foreign directory is refused without --force; a held lock refuses a second writer;
    /// an interrupted commit writes nothing; a stale staging directory is removed.
    #[test]
    fn refusals_and_stale_staging() {
        let root = temp("refuse");
        let out = root.join("mine");
        fs::create_dir_all(&out).unwrap();
        fs::write(out.join("notes.txt"), "keep").unwrap();
        let e = ResultDir::create(&out, false, "test").err().unwrap();
        assert!(e.to_string().contains("not a flex result"), "{e}");
        assert_eq!(e.exit_code(), 2);
        let held = ResultDir::create(&out, true, "test").unwrap();
        let e = ResultDir::create(&out, true, "test").err().unwrap();
        assert!(e.to_string().contains("another flex run"), "{e}");
        assert_eq!(e.exit_code(), 2);
        let cancel = Cancel::new();
        cancel
            .flag()
            .store(true, std::sync::atomic::Ordering::SeqCst);
        let e = held.commit(&cancel).unwrap_err();
        assert_eq!(e.exit_code(), 130);
        assert_eq!(names(&out), ["notes.txt"]);
        fs::create_dir_all(root.join(".mine.flex-staging.999999999/sub")).unwrap();
        let r = ResultDir::create(&out, true, "test").unwrap();
        r.commit(&Cancel::new()).unwrap();
        assert_eq!(names(&root), ["mine"]);
        assert_eq!(names(&out), [MARKER]);
        let e = ResultDir::create(Path::new(".."), false, "test")
            .err()
            .unwrap();
        assert_eq!(e.exit_code(), 2);
        fs::remove_dir_all(&root).unwrap();
    }
}
