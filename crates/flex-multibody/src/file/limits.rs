//! Ceilings on what an input may ask for, checked before anything is allocated for it: the
//! sizes of a model, and the size and kind of every input file. Each is generous for the arms
//! this toolkit is meant for (the thesis's have two or three joints and one or two elements per
//! beam) and keeps every allocation within megabytes; docs/results-and-limits.md lists them with
//! the reasons. (Time is another matter: a beam's highest mode grows as the square of its
//! elements, and the integrator's steps with it, within its `max_steps`.)

use super::source::{KeyPath, Source};
use super::FileError;
use std::io::Read;
use std::path::Path;

/// Most joints of a model. Forward dynamics is O(joints²) with dense matrices of the size of
/// the state; 16 joints with rigid links simulate in well under a second per second of motion.
pub const MAX_JOINTS: usize = 16;

/// Most beam elements of one flexible link (`elements`): each adds two elastic coordinates.
pub const MAX_ELEMENTS: usize = 50;

/// Most elastic coordinates of a whole model (two per element, one per hinge). The dense
/// eigenproblem of the modes and the dense Jacobians of the integrator grow as its square and
/// cube: `flex modes` takes 0.4 s for 99 coordinates.
pub const MAX_ELASTIC_COORDINATES: usize = 200;

/// Most attachments of one link.
pub const MAX_ATTACHMENTS: usize = 32;

/// Largest model, task or plant file, bytes (the project's are about 2 kB).
pub const MAX_TOML_BYTES: u64 = 1 << 20;

/// Largest CSV file read (knot, trajectory and gauge-data files), bytes: a trajectory of
/// 100 000 rows of a two-joint arm is about 25 MB.
pub const MAX_CSV_BYTES: u64 = 256 << 20;

/// Reads the text of the input file `path` (`what` names it in messages, e.g. "model file"):
/// it must be a regular file (not a device, a FIFO or a directory: `/dev/zero` would never
/// end) of at most `max_bytes` bytes. Errors are [`FileError`]s about the whole file.
pub fn read_input(path: &Path, max_bytes: u64, what: &str) -> Result<String, FileError> {
    let fail = |m: String| FileError::whole_file(path, m);
    // Before opening: opening a FIFO for reading would block until something writes to it.
    let meta = std::fs::metadata(path).map_err(|e| fail(format!("cannot read {what}: {e}")))?;
    if !meta.is_file() {
        return Err(fail(format!(
            "cannot read {what}: not a regular file (a directory, a device or a pipe)"
        )));
    }
    if meta.len() > max_bytes {
        return Err(fail(format!(
            "{what} of {} bytes is larger than the ceiling of {max_bytes} bytes",
            meta.len()
        )));
    }
    let file = std::fs::File::open(path).map_err(|e| fail(format!("cannot read {what}: {e}")))?;
    // The cap holds even for a file that grows while it is read (or a /proc file of size 0).
    let mut bytes = Vec::new();
    file.take(max_bytes + 1)
        .read_to_end(&mut bytes)
        .map_err(|e| fail(format!("cannot read {what}: {e}")))?;
    if bytes.len() as u64 > max_bytes {
        return Err(fail(format!(
            "{what} is larger than the ceiling of {max_bytes} bytes"
        )));
    }
    String::from_utf8(bytes).map_err(|e| {
        let at = e.utf8_error().valid_up_to();
        let line = 1 + e.as_bytes()[..at].iter().filter(|&&b| b == b'\n').count();
        FileError {
            line: Some(line),
            ..fail(format!(
                "{what} is not UTF-8 text (an invalid byte at offset {at})"
            ))
        }
    })
}

/// `count` if at most `max`, else an error at `key` naming the ceiling; `what` says what is
/// counted.
pub(super) fn at_most(
    src: &Source,
    key: &KeyPath,
    count: usize,
    max: usize,
    what: &str,
) -> Result<usize, FileError> {
    if count > max {
        Err(src.error(
            key,
            format!("at most {max} {what} (the ceiling of a model), got {count}"),
        ))
    } else {
        Ok(count)
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    /// Devices, directories and oversized files are refused before any reading.
    #[test]
    fn only_regular_files_within_the_cap_are_read() {
        let e = read_input(Path::new("/dev/zero"), 10, "model file").unwrap_err();
        assert!(e.to_string().contains("not a regular file"), "{e}");
        let e = read_input(Path::new("/"), 10, "model file").unwrap_err();
        assert!(e.to_string().contains("not a regular file"), "{e}");
        let dir = std::env::temp_dir().join(format!("flex-limits-{}", std::process::id()));
        std::fs::create_dir_all(&dir).unwrap();
        let f = dir.join("big.toml");
        std::fs::write(&f, "x".repeat(11)).unwrap();
        let e = read_input(&f, 10, "model file").unwrap_err();
        assert!(e.to_string().contains("ceiling of 10 bytes"), "{e}");
        assert_eq!(read_input(&f, 11, "model file").unwrap().len(), 11);
        std::fs::write(&f, b"a\nb\n\xff\xfe").unwrap();
        let e = read_input(&f, 11, "model file").unwrap_err();
        assert!(e.to_string().contains(":3: model file is not UTF-8"), "{e}");
        std::fs::remove_dir_all(&dir).unwrap();
    }
}
