//! Writing output files atomically: a temporary file beside the target,
//! flushed to disk, then renamed (or hard-linked) into place.

use std::fs::{self, File, OpenOptions};
use std::io::{self, BufWriter, Write};
use std::path::{Path, PathBuf};
use std::sync::atomic::{AtomicU64, Ordering};

use crate::Error;

/// Writes `path` through `write` without ever leaving a half-written file
/// there: the text goes to a temporary file in the same folder
/// (`.<name>.<pid>.<n>.tmp`), is flushed to disk, then moved onto `path`.
/// On any failure the temporary file is removed and `path` is untouched.
///
/// Refuses to replace an existing file unless `overwrite`; without it the
/// file is put in place by a hard link, which fails if `path` appeared
/// meanwhile (no race).
///
/// # Errors
/// [`Error::Io`] naming `path` when it exists and `overwrite` is false
/// (kind [`io::ErrorKind::AlreadyExists`]), or when creating, writing or
/// moving fails (including the error `write` returns).
pub fn write_atomic(
    path: impl AsRef<Path>,
    overwrite: bool,
    write: impl FnOnce(&mut dyn Write) -> io::Result<()>,
) -> Result<(), Error> {
    let path = path.as_ref();
    let exists = || {
        io_error(
            path,
            io::Error::new(
                io::ErrorKind::AlreadyExists,
                "the file exists; refusing to overwrite it without the overwrite option",
            ),
        )
    };
    if !overwrite && fs::symlink_metadata(path).is_ok() {
        return Err(exists());
    }
    let (tmp, file) = create_temp_beside(path).map_err(|e| io_error(path, e))?;
    let result = (|| -> io::Result<()> {
        let mut w = BufWriter::with_capacity(1 << 16, file);
        write(&mut w)?;
        let file = w.into_inner().map_err(|e| e.into_error())?;
        file.sync_all()?;
        drop(file);
        if overwrite {
            fs::rename(&tmp, path)
        } else {
            match fs::hard_link(&tmp, path) {
                Ok(()) => fs::remove_file(&tmp),
                Err(e) if e.kind() == io::ErrorKind::AlreadyExists => Err(e),
                // No hard links on this file system: rename, unless the
                // target appeared meanwhile.
                Err(_) if fs::symlink_metadata(path).is_ok() => {
                    Err(io::Error::from(io::ErrorKind::AlreadyExists))
                }
                Err(_) => fs::rename(&tmp, path),
            }
        }
    })();
    match result {
        Ok(()) => Ok(()),
        Err(e) => {
            let _ = fs::remove_file(&tmp);
            if e.kind() == io::ErrorKind::AlreadyExists {
                Err(exists())
            } else {
                Err(io_error(path, e))
            }
        }
    }
}

/// [`write_atomic`] of a byte buffer.
///
/// # Errors
/// As [`write_atomic`].
pub fn write_file_atomic(
    path: impl AsRef<Path>,
    bytes: &[u8],
    overwrite: bool,
) -> Result<(), Error> {
    write_atomic(path, overwrite, |w| w.write_all(bytes))
}

pub(crate) fn io_error(path: &Path, source: io::Error) -> Error {
    Error::Io {
        path: path.to_owned(),
        source,
    }
}

/// A new, empty temporary file in `path`'s folder.
fn create_temp_beside(path: &Path) -> io::Result<(PathBuf, File)> {
    static COUNTER: AtomicU64 = AtomicU64::new(0);
    let dir = match path.parent() {
        Some(d) if !d.as_os_str().is_empty() => d.to_owned(),
        _ => PathBuf::from("."),
    };
    let name = path
        .file_name()
        .map_or_else(|| "output".to_owned(), |n| n.to_string_lossy().into_owned());
    loop {
        let n = COUNTER.fetch_add(1, Ordering::Relaxed);
        let tmp = dir.join(format!(".{name}.{}.{n}.tmp", std::process::id()));
        match OpenOptions::new().write(true).create_new(true).open(&tmp) {
            Ok(f) => return Ok((tmp, f)),
            Err(e) if e.kind() == io::ErrorKind::AlreadyExists => {}
            Err(e) => return Err(e),
        }
    }
}
