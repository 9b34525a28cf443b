//! Writing rendered files atomically.

use std::fs::{self, OpenOptions};
use std::io::{self, Write};
use std::path::{Path, PathBuf};
use std::sync::atomic::{AtomicU64, Ordering};

use crate::Error;
use crate::render::{
    Format, RenderOptions, Scene, gif::to_gif, raster::to_png, render_animation, render_still,
    svg::to_svg,
};

fn io_error(path: &Path, source: io::Error) -> Error {
    Error::Io {
        path: path.to_owned(),
        source,
    }
}

/// Writes `bytes` to `path` through a temporary file beside it renamed
/// into place, so a reader never sees a partial file. An existing `path`
/// is replaced only when `overwrite`.
///
/// # Errors
/// [`Error::Io`] when the file exists (and not `overwrite`) or cannot be
/// written.
pub fn write_file_atomic(path: &Path, bytes: &[u8], overwrite: bool) -> Result<(), Error> {
    static COUNTER: AtomicU64 = AtomicU64::new(0);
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
    let dir = match path.parent() {
        Some(d) if !d.as_os_str().is_empty() => d.to_owned(),
        _ => PathBuf::from("."),
    };
    let name = path
        .file_name()
        .map_or_else(|| "render".to_owned(), |n| n.to_string_lossy().into_owned());
    let (tmp, mut file) = loop {
        let n = COUNTER.fetch_add(1, Ordering::Relaxed);
        let tmp = dir.join(format!(".{name}.{}.{n}.tmp", std::process::id()));
        match OpenOptions::new().write(true).create_new(true).open(&tmp) {
            Ok(f) => break (tmp, f),
            Err(e) if e.kind() == io::ErrorKind::AlreadyExists => {}
            Err(e) => return Err(io_error(path, e)),
        }
    };
    let result = (|| -> io::Result<()> {
        file.write_all(bytes)?;
        file.sync_all()?;
        drop(file);
        if overwrite {
            fs::rename(&tmp, path)
        } else {
            // A hard link fails if `path` appeared meanwhile: no race.
            match fs::hard_link(&tmp, path) {
                Ok(()) => fs::remove_file(&tmp),
                Err(e) if e.kind() == io::ErrorKind::AlreadyExists => Err(e),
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

/// Renders `scene` in the format of `path`'s extension (PNG or SVG: a
/// still; GIF: an animation) and writes it atomically. Everything is
/// rendered before anything is written, so on error no file appears.
///
/// # Errors
/// [`Error::InvalidArgument`] for an unknown extension or bad options,
/// [`Error::Io`] as [`write_file_atomic`].
pub fn write_render(
    path: &Path,
    scene: &Scene,
    options: &RenderOptions,
    overwrite: bool,
) -> Result<(), Error> {
    let bytes = match Format::from_path(path)? {
        Format::Png => to_png(&render_still(scene, options)?)?,
        Format::Svg => to_svg(&render_still(scene, options)?).into_bytes(),
        Format::Gif => {
            let (frames, delay) = render_animation(scene, options)?;
            to_gif(&frames, delay)?
        }
    };
    write_file_atomic(path, &bytes, overwrite)
}
