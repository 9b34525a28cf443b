//! Writing rendered files atomically.

use std::path::Path;

use crate::Error;
use crate::render::{
    Format, RenderOptions, Scene, gif::to_gif, raster::to_png, render_animation, render_still,
    svg::to_svg,
};

pub use crate::atomic::write_file_atomic;

/// Renders `scene` in the format of `path`'s extension (PNG or SVG: a
/// still; GIF: an animation) and writes it atomically. Everything is
/// rendered before anything is written, so on error no file appears.
///
/// # Errors
/// An argument error ([`Error::is_argument`]) for an unknown extension or bad options,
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
