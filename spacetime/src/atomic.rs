//! Writing output files atomically: a temporary file beside the target,
//! flushed to disk, then renamed (or hard-linked) into place.

use std::fs::{self, File, OpenOptions};
use std::io::{self, BufWriter, Write};
use std::path::{Path, PathBuf};
use std::sync::atomic::{AtomicU64, Ordering};
use std::time::SystemTime;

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
/// What `path` is matters:
///
/// * `-` and `/dev/stdout` are the process's **standard output**, and
///   `/dev/stderr` its standard error, written directly (whatever the
///   shell made of them: a pipe, a terminal, a file it redirected to);
/// * a **character device, FIFO or socket** (`/dev/null`, `/dev/stdout`
///   on a pipe, `/dev/full`) is written to directly, with or without
///   `overwrite` (there is no file to keep), never replaced by a regular
///   file (as root a rename would replace `/dev/null` itself); there is no
///   atomicity to keep there;
/// * a **symbolic link** to a file is kept (with `overwrite`): the file it
///   points to is replaced (the temporary file goes beside that file);
///   a **dangling link** is kept too, and its target created the same way
///   (with or without `overwrite`: nothing is replaced), followed through
///   further links;
/// * a **block device** is refused.
///
/// [`would_replace`] tells a caller beforehand whether a write without
/// `overwrite` would be refused.
///
/// On any failure, a panic of `write` included, the temporary file is
/// removed. Temporary files of the same output left behind by writers
/// that were killed (their process no longer exists) are removed when a
/// write begins and again after it succeeds (see *Stale temporary files*).
///
/// # Stale temporary files
///
/// A writer killed between creating its temporary file and renaming it
/// leaves `.<name>.<pid>.<n>.tmp` beside the output. The next write of the
/// same output removes, before it creates its own temporary file, every
/// such file (exactly that pattern: the output's name, decimal `<pid>`
/// and `<n>`) whose `<pid>` is not a running process and which was last
/// modified no later than that moment; after a successful write it
/// removes those modified no later than the write began (a writer killed
/// meanwhile). A writer that is still going, this process's own included,
/// keeps its file. Liveness is read from `/proc`, so this happens only
/// on systems that have it (Linux); elsewhere stale files stay and are
/// harmless (hidden, never read). A writer in another PID namespace
/// (another container sharing the folder) looks dead from here; if it
/// were writing the same output at the same moment and its file were
/// older than this write's, its own rename would fail with an error
/// naming the output — never a partial output.
///
/// # Errors
/// [`Error::Io`] naming `path` when it exists and `overwrite` is false
/// (kind [`io::ErrorKind::AlreadyExists`]), when it is a block device,
/// or when creating, writing or moving fails (including the error
/// `write` returns).
pub fn write_atomic(
    path: impl AsRef<Path>,
    overwrite: bool,
    write: impl FnOnce(&mut dyn Write) -> io::Result<()>,
) -> Result<(), Error> {
    let path = path.as_ref();
    if path == Path::new("-") || path == Path::new("/dev/stdout") {
        // The process's own standard output (whatever the shell made of it:
        // a pipe, a terminal, a file it truncated or appends to).
        let stdout = io::stdout();
        let mut w = BufWriter::with_capacity(1 << 16, stdout.lock());
        return write(&mut w)
            .and_then(|()| w.flush())
            .map_err(|e| io_error(Path::new("<standard output>"), e));
    }
    if path == Path::new("/dev/stderr") {
        let mut w = BufWriter::with_capacity(1 << 16, io::stderr().lock());
        return write(&mut w)
            .and_then(|()| w.flush())
            .map_err(|e| io_error(Path::new("<standard error>"), e));
    }
    let exists = || {
        io_error(
            path,
            io::Error::new(
                io::ErrorKind::AlreadyExists,
                "the file exists; refusing to overwrite it without the overwrite option",
            ),
        )
    };
    let link = fs::symlink_metadata(path).ok();
    // What the path leads to (following links), when it exists.
    let target_meta = link.as_ref().and_then(|_| fs::metadata(path).ok());
    if let Some(meta) = &target_meta {
        match special_kind(meta) {
            Special::Regular => {}
            Special::Stream => return write_direct(path, write),
            Special::Block => {
                return Err(io_error(
                    path,
                    io::Error::new(
                        io::ErrorKind::InvalidInput,
                        "is a block device; refusing to write an output onto it",
                    ),
                ));
            }
        }
    }
    let is_link = link.as_ref().is_some_and(|l| l.file_type().is_symlink());
    // A link whose target does not exist: the write creates the target
    // (replacing nothing, so without `overwrite` too) and keeps the link.
    let dangling = is_link && target_meta.is_none();
    if !overwrite && link.is_some() && !dangling {
        return Err(exists());
    }
    // A link to an existing file: replace the file, keep the link.
    let resolved;
    let target = if is_link {
        resolved = if dangling {
            dangling_target(path).map_err(|e| io_error(path, e))?
        } else {
            fs::canonicalize(path).map_err(|e| io_error(path, e))?
        };
        resolved.as_path()
    } else {
        path
    };
    // Temporary files of this output left by killed writers go first, so
    // they never pile up, whether or not this write succeeds.
    remove_stale_temps(target, SystemTime::now());
    let (tmp, file) = create_temp_beside(target).map_err(|e| io_error(path, e))?;
    // Removes the temporary file on every way out but success: an error,
    // and a panic of `write` (unwinding drops the guard).
    let mut guard = TempGuard {
        path: &tmp,
        armed: true,
    };
    let started = file.metadata().and_then(|m| m.modified()).ok();
    let result = (|| -> io::Result<()> {
        let mut w = BufWriter::with_capacity(1 << 16, file);
        write(&mut w)?;
        let file = w.into_inner().map_err(|e| e.into_error())?;
        file.sync_all()?;
        drop(file);
        if overwrite {
            fs::rename(&tmp, target)
        } else {
            match fs::hard_link(&tmp, target) {
                Ok(()) => fs::remove_file(&tmp),
                Err(e) if e.kind() == io::ErrorKind::AlreadyExists => Err(e),
                // No hard links on this file system: rename, unless the
                // target appeared meanwhile.
                Err(_) if fs::symlink_metadata(target).is_ok() => {
                    Err(io::Error::from(io::ErrorKind::AlreadyExists))
                }
                Err(_) => fs::rename(&tmp, target),
            }
        }
    })();
    match result {
        Ok(()) => {
            guard.armed = false;
            if let Some(started) = started {
                remove_stale_temps(target, started);
            }
            Ok(())
        }
        Err(e) => {
            drop(guard);
            if e.kind() == io::ErrorKind::AlreadyExists {
                Err(exists())
            } else {
                Err(io_error(path, e))
            }
        }
    }
}

/// A temporary file that is removed when dropped while armed.
struct TempGuard<'a> {
    path: &'a Path,
    armed: bool,
}

impl Drop for TempGuard<'_> {
    fn drop(&mut self) {
        if self.armed {
            let _ = fs::remove_file(self.path);
        }
    }
}

/// The file a dangling symbolic link leads to: its target, followed
/// through further links (a relative target is relative to the link's
/// folder), up to 40 links as the kernel does.
fn dangling_target(link: &Path) -> io::Result<PathBuf> {
    let mut at = link.to_owned();
    for _ in 0..40 {
        let to = fs::read_link(&at)?;
        let next = if to.is_absolute() {
            to
        } else {
            folder_of(&at).join(to)
        };
        match fs::symlink_metadata(&next) {
            Ok(m) if m.file_type().is_symlink() => at = next,
            _ => return Ok(next),
        }
    }
    Err(io::Error::other("too many levels of symbolic links"))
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

/// What kind of existing file an output lands on.
enum Special {
    /// A regular file (or a folder, which the rename then refuses).
    Regular,
    /// A character device, FIFO or socket: written to in place.
    Stream,
    /// A block device: refused.
    Block,
}

#[cfg(unix)]
fn special_kind(meta: &fs::Metadata) -> Special {
    use std::os::unix::fs::FileTypeExt;
    let t = meta.file_type();
    if t.is_block_device() {
        Special::Block
    } else if t.is_char_device() || t.is_fifo() || t.is_socket() {
        Special::Stream
    } else {
        Special::Regular
    }
}

#[cfg(not(unix))]
fn special_kind(_meta: &fs::Metadata) -> Special {
    Special::Regular
}

/// Whether writing `path` without the overwrite option would be refused
/// because something is there to replace: a file, a link to one, or a
/// folder. `-` and `/dev/stdout` (standard output), `/dev/stderr`,
/// character devices, FIFOs and sockets are written to, not replaced, and
/// a dangling link's target is created: `false`.
#[must_use]
pub fn would_replace(path: impl AsRef<Path>) -> bool {
    let path = path.as_ref();
    if [
        Path::new("-"),
        Path::new("/dev/stdout"),
        Path::new("/dev/stderr"),
    ]
    .contains(&path)
    {
        return false;
    }
    match fs::symlink_metadata(path) {
        Err(_) => false,
        Ok(link) => match fs::metadata(path) {
            Ok(m) => !matches!(special_kind(&m), Special::Stream),
            // A dangling link: its target is created.
            Err(_) => !link.file_type().is_symlink(),
        },
    }
}

/// Writes straight into an existing device or FIFO.
fn write_direct(
    path: &Path,
    write: impl FnOnce(&mut dyn Write) -> io::Result<()>,
) -> Result<(), Error> {
    let result = (|| -> io::Result<()> {
        let file = OpenOptions::new().write(true).open(path)?;
        let mut w = BufWriter::with_capacity(1 << 16, file);
        write(&mut w)?;
        w.flush()
    })();
    result.map_err(|e| io_error(path, e))
}

/// A new, empty temporary file in `path`'s folder.
fn create_temp_beside(path: &Path) -> io::Result<(PathBuf, File)> {
    static COUNTER: AtomicU64 = AtomicU64::new(0);
    let dir = folder_of(path);
    let name = temp_stem(path);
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

fn folder_of(path: &Path) -> PathBuf {
    match path.parent() {
        Some(d) if !d.as_os_str().is_empty() => d.to_owned(),
        _ => PathBuf::from("."),
    }
}

/// The output's name as it appears in its temporary files' names.
fn temp_stem(path: &Path) -> String {
    path.file_name()
        .map_or_else(|| "output".to_owned(), |n| n.to_string_lossy().into_owned())
}

/// The process id in a temporary file name of the output named `stem`:
/// `.<stem>.<pid>.<n>.tmp` with decimal `pid` and `n`.
fn temp_owner(file_name: &str, stem: &str) -> Option<u32> {
    let rest = file_name
        .strip_prefix('.')?
        .strip_prefix(stem)?
        .strip_prefix('.')?
        .strip_suffix(".tmp")?;
    let (pid, n) = rest.split_once('.')?;
    let decimal = |s: &str| !s.is_empty() && s.bytes().all(|b| b.is_ascii_digit());
    if !(decimal(pid) && decimal(n)) {
        return None;
    }
    pid.parse().ok()
}

/// Whether process `pid` is running, when this system can tell (`/proc`).
fn process_alive(pid: u32) -> Option<bool> {
    let proc = Path::new("/proc");
    if !proc.join("self").exists() {
        return None;
    }
    Some(proc.join(pid.to_string()).exists())
}

/// Removes the temporary files of `output` whose writer process is gone
/// and which were last modified no later than `started` (best effort:
/// errors are ignored).
fn remove_stale_temps(output: &Path, started: SystemTime) {
    let own = std::process::id();
    let stem = temp_stem(output);
    let Ok(entries) = fs::read_dir(folder_of(output)) else {
        return;
    };
    for entry in entries.filter_map(Result::ok) {
        let name = entry.file_name();
        let Some(pid) = name.to_str().and_then(|n| temp_owner(n, &stem)) else {
            continue;
        };
        if pid == own || process_alive(pid) != Some(false) {
            continue;
        }
        let old = entry
            .metadata()
            .ok()
            .filter(fs::Metadata::is_file)
            .and_then(|m| m.modified().ok())
            .is_some_and(|m| m <= started);
        if old {
            let _ = fs::remove_file(entry.path());
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn scratch(name: &str) -> PathBuf {
        let d =
            std::env::temp_dir().join(format!("spacetime-atomic-{}-{name}", std::process::id()));
        let _ = fs::remove_dir_all(&d);
        fs::create_dir_all(&d).unwrap();
        d
    }

    fn names(d: &Path) -> Vec<String> {
        let mut v: Vec<String> = fs::read_dir(d)
            .unwrap()
            .map(|e| e.unwrap().file_name().to_string_lossy().into_owned())
            .collect();
        v.sort();
        v
    }

    /// The id of a process that has exited (and was reaped).
    fn dead_pid() -> u32 {
        let mut child = std::process::Command::new("true")
            .spawn()
            .or_else(|_| std::process::Command::new("/bin/true").spawn())
            .unwrap();
        let pid = child.id();
        child.wait().unwrap();
        pid
    }

    #[test]
    fn temp_names_parse_only_in_the_exact_form() {
        assert_eq!(temp_owner(".out.bvh.123.4.tmp", "out.bvh"), Some(123));
        assert_eq!(temp_owner(".a.b.c.bvh.7.0.tmp", "a.b.c.bvh"), Some(7));
        for bad in [
            "out.bvh.123.4.tmp",
            ".out.bvh.123.tmp",
            ".out.bvh.x.4.tmp",
            ".out.bvh.123.4.tmp.bak",
            ".other.bvh.123.4.tmp",
            ".out.bvh.123.4.5.tmp",
            ".out.bvh..4.tmp",
        ] {
            assert_eq!(temp_owner(bad, "out.bvh"), None, "{bad}");
        }
    }

    #[test]
    fn writes_refuses_and_leaves_no_temporary_file() {
        let d = scratch("basic");
        let out = d.join("out.txt");
        write_file_atomic(&out, b"one", false).unwrap();
        let e = write_file_atomic(&out, b"two", false).unwrap_err();
        assert!(e.to_string().contains("out.txt"), "{e}");
        assert_eq!(fs::read(&out).unwrap(), b"one");
        write_file_atomic(&out, b"two", true).unwrap();
        assert_eq!(fs::read(&out).unwrap(), b"two");
        // A failing writer leaves the old file and no temporary file.
        let e = write_atomic(&out, true, |w| {
            w.write_all(b"partial")?;
            Err(io::Error::other("the writer gave up"))
        })
        .unwrap_err();
        assert!(e.to_string().contains("gave up"), "{e}");
        assert_eq!(fs::read(&out).unwrap(), b"two");
        assert_eq!(names(&d), vec!["out.txt"]);
        let _ = fs::remove_dir_all(&d);
    }

    #[test]
    fn a_write_removes_temporary_files_of_dead_writers_only() {
        if process_alive(std::process::id()) != Some(true) {
            eprintln!("SKIPPED: no /proc here; stale temporary files are kept (documented)");
            return;
        }
        let d = scratch("stale");
        let out = d.join("walk.bvh");
        let dead = dead_pid();
        assert_eq!(process_alive(dead), Some(false), "pid {dead} was reused");
        let own = std::process::id();
        // Left by a killed writer of this output, and of another output.
        let stale = [
            format!(".walk.bvh.{dead}.0.tmp"),
            format!(".walk.bvh.{dead}.17.tmp"),
        ];
        let keep = [
            format!(".other.bvh.{dead}.0.tmp"),
            // A live process (this one) may still be writing.
            format!(".walk.bvh.{own}.999999.tmp"),
            // Not a temporary file of ours.
            format!(".walk.bvh.{dead}.tmp"),
            "walk.bvh.bak".to_owned(),
        ];
        for n in stale.iter().chain(&keep) {
            fs::write(d.join(n), b"partial").unwrap();
        }
        // A write cleans up when it begins, so a failed one does too.
        assert!(write_atomic(&out, true, |_| Err(io::Error::other("no"))).is_err());
        let mut expected: Vec<String> = keep.to_vec();
        expected.sort();
        assert_eq!(names(&d), expected);
        for n in &stale {
            fs::write(d.join(n), b"partial").unwrap();
        }
        write_file_atomic(&out, b"done", false).unwrap();
        expected.push("walk.bvh".into());
        expected.sort();
        assert_eq!(names(&d), expected);
        assert_eq!(fs::read(&out).unwrap(), b"done");
        let _ = fs::remove_dir_all(&d);
    }

    #[test]
    fn a_stale_file_modified_after_the_write_began_is_kept() {
        if process_alive(std::process::id()) != Some(true) {
            eprintln!("SKIPPED: no /proc here");
            return;
        }
        let d = scratch("recent");
        let out = d.join("walk.bvh");
        let recent = d.join(format!(".walk.bvh.{}.0.tmp", dead_pid()));
        write_atomic(&out, false, |w| {
            // Another writer's file, touched while this write is going on
            // and dated clearly after its start.
            let f = File::create(&recent)?;
            f.set_modified(SystemTime::now() + std::time::Duration::from_secs(3600))?;
            w.write_all(b"done")
        })
        .unwrap();
        assert!(recent.exists());
        let _ = fs::remove_dir_all(&d);
    }

    #[cfg(unix)]
    #[test]
    fn a_link_is_kept_and_its_target_replaced() {
        let d = scratch("link");
        let real = d.join("real.txt");
        fs::write(&real, b"old").unwrap();
        let link = d.join("link.txt");
        std::os::unix::fs::symlink(&real, &link).unwrap();
        write_file_atomic(&link, b"new", true).unwrap();
        assert!(
            fs::symlink_metadata(&link)
                .unwrap()
                .file_type()
                .is_symlink()
        );
        assert_eq!(fs::read(&real).unwrap(), b"new");
        assert_eq!(names(&d), vec!["link.txt", "real.txt"]);
        let _ = fs::remove_dir_all(&d);
    }

    /// A dangling link as output (#22): the write creates the file the link
    /// points to (relative to the link's folder, through a chain of links),
    /// with or without `overwrite` (nothing is replaced), and the link
    /// stays a link. A link to a missing folder is an error naming the
    /// output, with no file left.
    #[cfg(unix)]
    #[test]
    fn a_dangling_link_output_creates_its_target_and_stays_a_link() {
        use std::os::unix::fs::symlink;
        let d = scratch("dangling");
        fs::create_dir_all(d.join("real")).unwrap();
        let link = d.join("out.bvh");
        symlink("real/target.bvh", &link).unwrap();
        assert!(!would_replace(&link));
        write_file_atomic(&link, b"first", false).unwrap();
        assert!(
            fs::symlink_metadata(&link)
                .unwrap()
                .file_type()
                .is_symlink()
        );
        assert_eq!(fs::read_link(&link).unwrap(), Path::new("real/target.bvh"));
        assert_eq!(fs::read(d.join("real/target.bvh")).unwrap(), b"first");
        // Now the link leads to a file: replaced only with `overwrite`.
        assert!(would_replace(&link));
        assert!(write_file_atomic(&link, b"second", false).is_err());
        write_file_atomic(&link, b"second", true).unwrap();
        assert_eq!(fs::read(d.join("real/target.bvh")).unwrap(), b"second");
        // A chain: link2 -> link3 -> real/chained.bvh (missing).
        symlink("link3", d.join("link2")).unwrap();
        symlink(d.join("real/chained.bvh"), d.join("link3")).unwrap();
        write_file_atomic(d.join("link2"), b"chained", true).unwrap();
        assert_eq!(fs::read(d.join("real/chained.bvh")).unwrap(), b"chained");
        for l in ["link2", "link3"] {
            assert!(
                fs::symlink_metadata(d.join(l))
                    .unwrap()
                    .file_type()
                    .is_symlink()
            );
        }
        // Into a folder that does not exist.
        symlink("missing/x.bvh", d.join("nowhere.bvh")).unwrap();
        let e = write_file_atomic(d.join("nowhere.bvh"), b"x", true).unwrap_err();
        assert!(e.to_string().contains("nowhere.bvh"), "{e}");
        // A cycle.
        symlink("cycle_b", d.join("cycle_a")).unwrap();
        symlink("cycle_a", d.join("cycle_b")).unwrap();
        let e = write_file_atomic(d.join("cycle_a"), b"x", true).unwrap_err();
        assert!(e.to_string().contains("cycle_a"), "{e}");
        assert!(
            !names(&d).iter().any(|n| n.ends_with(".tmp")),
            "{:?}",
            names(&d)
        );
        assert!(!names(&d.join("real")).iter().any(|n| n.ends_with(".tmp")));
        let _ = fs::remove_dir_all(&d);
    }

    /// A writer that panics (unwinding) leaves no temporary file.
    #[test]
    fn a_panicking_writer_leaves_no_temporary_file() {
        let d = scratch("panic");
        let out = d.join("out.bvh");
        let r = std::panic::catch_unwind(|| {
            let _ = write_atomic(&out, false, |w| {
                w.write_all(b"partial")?;
                panic!("the writer panicked");
            });
        });
        assert!(r.is_err());
        assert!(names(&d).is_empty(), "{:?}", names(&d));
        let _ = fs::remove_dir_all(&d);
    }

    /// `(null, full)` character devices safe to write to: private copies
    /// made with `mknod` where that works (as root, where a regression
    /// could replace the real `/dev/null`), else the real ones when this
    /// process is not root; `None` (skip) otherwise.
    #[cfg(unix)]
    fn devices(d: &Path) -> Option<(PathBuf, PathBuf)> {
        let (null, full) = (d.join("null"), d.join("full"));
        let made = [(&null, "3"), (&full, "7")].iter().all(|(p, minor)| {
            std::process::Command::new("mknod")
                .arg(p)
                .args(["c", "1", minor])
                .stderr(std::process::Stdio::null())
                .status()
                .is_ok_and(|s| s.success())
        });
        if made {
            return Some((null, full));
        }
        let status = fs::read_to_string("/proc/self/status").unwrap_or_default();
        let uid = status
            .lines()
            .find_map(|l| l.strip_prefix("Uid:"))
            .and_then(|l| l.split_whitespace().nth(1));
        match uid {
            Some(u) if u != "0" && Path::new("/dev/full").exists() => {
                Some(("/dev/null".into(), "/dev/full".into()))
            }
            _ => {
                eprintln!("SKIPPED: cannot make private devices and may be root");
                None
            }
        }
    }

    #[cfg(unix)]
    #[test]
    fn a_character_device_is_written_to_not_replaced() {
        use std::os::unix::fs::FileTypeExt;
        // A null device takes anything; a full one reports a full disk.
        // Neither may be replaced by a regular file.
        // (would_replace: a stream is written to, not replaced.)
        let d = scratch("devices");
        let Some((null, full)) = devices(&d) else {
            return;
        };
        // A stream has no file to keep: written with or without overwrite.
        write_file_atomic(&null, b"gone", false).unwrap();
        write_file_atomic(&null, b"gone", true).unwrap();
        assert!(!would_replace(&null));
        let e = write_file_atomic(&full, &[b'x'; 1 << 17], true).unwrap_err();
        let Error::Io { path, source } = &e else {
            panic!("{e}")
        };
        assert_eq!(path, &full);
        assert_eq!(source.raw_os_error(), Some(28), "ENOSPC: {e}");
        for p in [&null, &full] {
            assert!(fs::metadata(p).unwrap().file_type().is_char_device());
        }
        // No temporary file beside them.
        assert!(
            !names(&d).iter().any(|n| n.ends_with(".tmp")),
            "{:?}",
            names(&d)
        );
        let _ = fs::remove_dir_all(&d);
    }
}
