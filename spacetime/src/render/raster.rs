//! Figures to pixels (tiny-skia) and PNG bytes; PNG decoding for checks.

use tiny_skia::{
    FillRule, LineCap, LineJoin, Paint, PathBuilder, Pixmap, Stroke, StrokeDash, Transform,
};

use crate::Error;
use crate::render::font::{self, Segment};
use crate::render::{Figure, Rgba, Shape};

/// A decoded image: straight-alpha RGBA, row-major.
#[derive(Clone, Debug, PartialEq, Eq)]
pub struct Image {
    /// Width, pixels.
    pub width: u32,
    /// Height, pixels.
    pub height: u32,
    /// `4·width·height` bytes: R, G, B, A per pixel.
    pub rgba: Vec<u8>,
}

impl Image {
    /// The colour at `(x, y)`.
    ///
    /// # Panics
    /// Outside the image.
    #[must_use]
    pub fn pixel(&self, x: u32, y: u32) -> Rgba {
        let i = 4 * (y as usize * self.width as usize + x as usize);
        Rgba {
            r: self.rgba[i],
            g: self.rgba[i + 1],
            b: self.rgba[i + 2],
            a: self.rgba[i + 3],
        }
    }

    /// How many pixels are exactly `c`.
    #[must_use]
    pub fn count(&self, c: Rgba) -> usize {
        self.rgba
            .chunks_exact(4)
            .filter(|p| p == &[c.r, c.g, c.b, c.a])
            .count()
    }

    /// How many pixels are within `tolerance` (per channel) of `c`.
    #[must_use]
    pub fn count_near(&self, c: Rgba, tolerance: u8) -> usize {
        let near = |a: u8, b: u8| a.abs_diff(b) <= tolerance;
        self.rgba
            .chunks_exact(4)
            .filter(|p| near(p[0], c.r) && near(p[1], c.g) && near(p[2], c.b))
            .count()
    }
}

fn paint(c: Rgba) -> Paint<'static> {
    let mut p = Paint::default();
    p.set_color_rgba8(c.r, c.g, c.b, c.a);
    p.anti_alias = true;
    p
}

fn stroke(width: f32, dash: Option<f32>) -> Stroke {
    Stroke {
        width: width.max(0.1),
        line_cap: if dash.is_some() {
            LineCap::Butt
        } else {
            LineCap::Round
        },
        line_join: LineJoin::Round,
        dash: dash.and_then(|d| StrokeDash::new(vec![d, d], 0.0)),
        ..Stroke::default()
    }
}

/// The glyph outlines of `text` (baseline start at `at`, cap height
/// `size`) as one path, or `None` for blank text.
fn text_path(text: &str, at: (f32, f32), size: f32) -> Option<tiny_skia::Path> {
    let mut pb = PathBuilder::new();
    for seg in font::outline(text, at, size) {
        match seg {
            Segment::Move(p) => {
                pb.close();
                pb.move_to(p.0, p.1);
            }
            Segment::Line(p) => pb.line_to(p.0, p.1),
            Segment::Quad(c, p) => pb.quad_to(c.0, c.1, p.0, p.1),
            Segment::Cubic(c, d, p) => pb.cubic_to(c.0, c.1, d.0, d.1, p.0, p.1),
        }
    }
    pb.close();
    pb.finish()
}

fn finite(p: (f32, f32)) -> bool {
    p.0.is_finite() && p.1.is_finite() && p.0.abs() < 1e7 && p.1.abs() < 1e7
}

/// Draws `figure` into a new pixmap.
pub(crate) fn rasterize(figure: &Figure) -> Result<Pixmap, Error> {
    let mut pm = Pixmap::new(figure.width, figure.height).ok_or_else(|| Error::SizeOutOfRange {
        what: "an image of".into(),
        width: u64::from(figure.width),
        height: u64::from(figure.height),
        expected: "cannot be made".into(),
    })?;
    let bg = figure.background;
    pm.fill(tiny_skia::Color::from_rgba8(bg.r, bg.g, bg.b, bg.a));
    let id = Transform::identity();
    for s in &figure.shapes {
        match s {
            Shape::Line {
                a,
                b,
                color,
                width,
                dash,
                ..
            } => {
                if !(finite(*a) && finite(*b)) {
                    continue;
                }
                let mut pb = PathBuilder::new();
                pb.move_to(a.0, a.1);
                pb.line_to(b.0, b.1);
                if let Some(path) = pb.finish() {
                    pm.stroke_path(&path, &paint(*color), &stroke(*width, *dash), id, None);
                }
            }
            Shape::Polyline {
                points,
                color,
                width,
                dash,
                ..
            } => {
                let mut pb = PathBuilder::new();
                let mut first = true;
                for &p in points.iter().filter(|p| finite(**p)) {
                    if first {
                        pb.move_to(p.0, p.1);
                        first = false;
                    } else {
                        pb.line_to(p.0, p.1);
                    }
                }
                if let Some(path) = pb.finish() {
                    pm.stroke_path(&path, &paint(*color), &stroke(*width, *dash), id, None);
                }
            }
            Shape::Dot { c, r, color, .. } => {
                if !finite(*c) {
                    continue;
                }
                if let Some(path) = PathBuilder::from_circle(c.0, c.1, r.max(0.3)) {
                    pm.fill_path(&path, &paint(*color), FillRule::Winding, id, None);
                }
            }
            Shape::Text {
                at,
                text,
                size,
                color,
                anchor,
                ..
            } => {
                if !(finite(*at) && size.is_finite() && *size > 0.0) {
                    continue;
                }
                let x = at.0 - anchor.fraction() * font::text_width(text, *size);
                if let Some(path) = text_path(text, (x, at.1), *size) {
                    pm.fill_path(&path, &paint(*color), FillRule::Winding, id, None);
                }
            }
        }
    }
    Ok(pm)
}

fn to_image(pm: &Pixmap) -> Image {
    let mut rgba = Vec::with_capacity(pm.data().len());
    for p in pm.pixels() {
        let c = p.demultiply();
        rgba.extend_from_slice(&[c.red(), c.green(), c.blue(), c.alpha()]);
    }
    Image {
        width: pm.width(),
        height: pm.height(),
        rgba,
    }
}

/// Draws `figure` into an RGBA image.
///
/// # Errors
/// An argument error ([`Error::is_argument`]) for a zero or huge size.
pub fn rasterize_image(figure: &Figure) -> Result<Image, Error> {
    Ok(to_image(&rasterize(figure)?))
}

/// `figure` as PNG bytes.
///
/// # Errors
/// As [`rasterize_image`], and when encoding fails.
pub fn to_png(figure: &Figure) -> Result<Vec<u8>, Error> {
    rasterize(figure)?.encode_png().map_err(|e| Error::Image {
        what: format!("PNG encoding failed: {e}"),
    })
}

/// Decodes PNG bytes (for checks and tests).
///
/// # Errors
/// An argument error ([`Error::is_argument`]) for bytes that are not a PNG.
pub fn decode_png(bytes: &[u8]) -> Result<Image, Error> {
    let pm = Pixmap::decode_png(bytes).map_err(|e| Error::Image {
        what: format!("not a readable PNG: {e}"),
    })?;
    Ok(to_image(&pm))
}
