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
//! clip) and targets, each pose's frame number under it and a legend
//! naming the colours ([`RenderOptions::labels`]). The backends draw a
//! figure: [`to_png`] (`tiny-skia`; text in an embedded DejaVu Sans whose
//! glyph outlines `ab_glyph` reads), [`to_svg`] (hand-written SVG, roles
//! as `class`es, text as `<text>`) and [`to_gif`] (the `gif` crate, a
//! fixed palette). [`write_render`] picks the backend from the file
//! extension and writes atomically.
//!
//! Every [`View`] is set from the original clip's heading
//! ([`travel_heading`]): the principal direction of the root's horizontal
//! path, or where the figure faces when it stays in place; the side view
//! looks across it, the front view along it ([`scene_camera`] is the
//! camera used). Views are in world units with Y up; image coordinates are
//! pixels with y down. One uniform scale, taken from the poses' extents in
//! the view, fits the drawn frames into the image, so proportions are
//! kept.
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
mod heading;
mod legend;
mod options;
mod output;
pub(crate) mod plot;
mod raster;
mod scene;
mod svg;

pub use camera::{Camera, View};
pub use draw::{
    CONTACT, EDIT_COLORS, GHOST, SOLO, TARGET, render_animation, render_still, scene_camera,
};
pub use figure::{Anchor, Figure, Rgba, Role, Shape};
pub use gif::{GifInfo, read_gif_info, to_gif};
pub use heading::{Heading, HeadingSource, travel_heading};
pub use options::{Format, FrameSelection, Layout, MAX_SIDE, RenderOptions};
pub use output::{write_file_atomic, write_render};
pub use plot::{ErrorSeries, error_series_from_json, render_error_plot};
pub use raster::{Image, decode_png, rasterize_image, to_png};
pub use scene::{Doorway, Scene, Target};
pub use svg::to_svg;
