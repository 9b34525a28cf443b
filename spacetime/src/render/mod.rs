//! Drawing clips: stills (PNG, SVG), animations (GIF) and per-level
//! error plots.
//!
//! A [`Scene`] holds an original clip, its edited versions, and their
//! setting (terrain, doorways, constraint targets). [`render_still`] and
//! [`render_animation`] turn it into [`Figure`]s — display lists in
//! pixel coordinates — drawn from a [`View`]: bones as lines from parent
//! to child world positions (End Sites included, zero-length bones and
//! travel links left out: a still root's link to the child that carries
//! the walk, [`crate::travel_links`]), joints as small dots, the original ghosted in light grey under
//! the edits (each in its own colour), the ground line or terrain
//! profile, doorways, planted feet (contacts detected on each edited
//! clip) and targets. The backends draw a figure: [`to_png`]
//! (`tiny-skia`), [`to_svg`] (hand-written SVG, roles as `class`es) and
//! [`to_gif`] (the `gif` crate, a fixed palette). Text is DejaVu Sans:
//! the raster backend fills the glyph outlines (read by `ab_glyph`) of an
//! embedded subset, SVG writes `<text>` naming the family. [`write_render`] picks
//! the backend from the file extension and writes atomically.
//!
//! Views are in world units with Y up; image coordinates are pixels with
//! y down. One uniform scale fits the drawn frames into the image, so
//! proportions are kept.
//!
//! ```
//! use spacetime::render::{RenderOptions, Scene, render_still, to_svg};
//! let scene = Scene::new(spacetime::example_walk());
//! let fig = render_still(&scene, &RenderOptions::default().size(320, 180)).unwrap();
//! assert!(to_svg(&fig).starts_with("<svg"));
//! ```

mod camera;
mod draw;
mod figure;
pub(crate) mod font;
mod gif;
mod options;
mod output;
pub(crate) mod plot;
mod raster;
mod scene;
mod svg;

pub use camera::View;
pub use draw::{CONTACT, EDIT_COLORS, GHOST, SOLO, TARGET, render_animation, render_still};
pub use figure::{Anchor, Figure, Rgba, Role, Shape};
pub use gif::{GifInfo, read_gif_info, to_gif};
pub use options::{Format, FrameSelection, Layout, MAX_SIDE, RenderOptions};
pub use output::{write_file_atomic, write_render};
pub use plot::{ErrorSeries, error_series_from_json, render_error_plot};
pub use raster::{Image, decode_png, rasterize_image, to_png};
pub use scene::{Doorway, Scene, Target};
pub use svg::to_svg;
