//! The label font: DejaVu Sans (a subset, `fonts/` in the crate, under the
//! DejaVu fonts licence) read by `ab_glyph`. Text is laid out on one
//! baseline with the font's advances and kerning pairs; the raster
//! backend fills the glyph outlines ([`outline`]) as tiny-skia paths, the
//! SVG backend writes `<text>` and names the family.
//!
//! Sizes are **cap heights** in pixels (the height of a capital letter),
//! so a label of size `s` stands `s` pixels above its baseline whatever
//! the font; the em size is `s / CAP_HEIGHT`.

use std::sync::OnceLock;

use ab_glyph::{Font, FontRef, GlyphId, OutlineCurve};

/// The font file, embedded.
const DEJAVU_SANS: &[u8] = include_bytes!("../../fonts/DejaVuSans-subset.ttf");

/// The family name SVG output asks for.
pub(crate) const FAMILY: &str = "DejaVu Sans, Verdana, sans-serif";

/// DejaVu Sans's cap height over its em (1493 / 2048 units).
pub(crate) const CAP_HEIGHT: f32 = 1493.0 / 2048.0;

/// The parsed font, or `None` if the embedded file were unreadable (a
/// test checks it is not); then text is measured as nothing and drawn as
/// nothing rather than panicking.
fn font() -> Option<&'static FontRef<'static>> {
    static FONT: OnceLock<Option<FontRef<'static>>> = OnceLock::new();
    FONT.get_or_init(|| FontRef::try_from_slice(DEJAVU_SANS).ok())
        .as_ref()
}

/// Pixels per font unit at cap height `size`.
fn scale(f: &FontRef<'_>, size: f32) -> f32 {
    let upem = f.units_per_em().filter(|u| *u > 0.0).unwrap_or(2048.0);
    size / CAP_HEIGHT / upem
}

/// The glyphs of `text` with their pen positions (pixels from the start
/// of the baseline, kerning applied), and the total advance.
fn layout(f: &FontRef<'_>, text: &str, size: f32) -> (Vec<(GlyphId, f32)>, f32) {
    let k = scale(f, size);
    let mut x = 0.0f32;
    let mut prev: Option<GlyphId> = None;
    let mut out = Vec::with_capacity(text.len());
    for c in text.chars() {
        let id = f.glyph_id(c);
        if let Some(p) = prev {
            x += f.kern_unscaled(p, id) * k;
        }
        out.push((id, x));
        x += f.h_advance_unscaled(id) * k;
        prev = Some(id);
    }
    (out, x)
}

/// The advance width of `text` at cap height `size`, pixels.
pub(crate) fn text_width(text: &str, size: f32) -> f32 {
    font().map_or(0.0, |f| layout(f, text, size).1)
}

/// One piece of a glyph outline in image pixels (y down).
#[derive(Clone, Copy, Debug, PartialEq)]
pub(crate) enum Segment {
    /// Start a contour at this point.
    Move((f32, f32)),
    /// A straight line to this point.
    Line((f32, f32)),
    /// A quadratic curve: control point, end point.
    Quad((f32, f32), (f32, f32)),
    /// A cubic curve: two control points, end point.
    Cubic((f32, f32), (f32, f32), (f32, f32)),
}

/// The outlines of `text` at cap height `size` with its baseline starting
/// at `(x, y)` (pixels, y down), as contours of segments: a [`Segment::Move`]
/// opens each contour (glyph contours are closed). Fill with the non-zero
/// rule. Characters the font lacks draw as its missing-glyph box.
pub(crate) fn outline(text: &str, (x, y): (f32, f32), size: f32) -> Vec<Segment> {
    let Some(f) = font() else {
        return Vec::new();
    };
    let k = scale(f, size);
    let (glyphs, _) = layout(f, text, size);
    let mut out = Vec::new();
    for (id, pen) in glyphs {
        let Some(o) = f.outline(id) else { continue };
        let px = |p: ab_glyph::Point| (x + pen + p.x * k, y - p.y * k);
        let mut last: Option<(f32, f32)> = None;
        for c in &o.curves {
            let (start, seg) = match *c {
                OutlineCurve::Line(a, b) => (px(a), Segment::Line(px(b))),
                OutlineCurve::Quad(a, b, c) => (px(a), Segment::Quad(px(b), px(c))),
                OutlineCurve::Cubic(a, b, c, d) => (px(a), Segment::Cubic(px(b), px(c), px(d))),
            };
            if last != Some(start) {
                out.push(Segment::Move(start));
            }
            last = Some(match seg {
                Segment::Move(p)
                | Segment::Line(p)
                | Segment::Quad(_, p)
                | Segment::Cubic(_, _, p) => p,
            });
            out.push(seg);
        }
    }
    out
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn the_embedded_font_reads_and_measures() {
        let f = font();
        assert!(f.is_some(), "the embedded font does not parse");
        // Cap height as documented: an 'H' at size 10 is 10 px tall.
        let ys: Vec<f32> = outline("H", (0.0, 100.0), 10.0)
            .iter()
            .filter_map(|s| match s {
                Segment::Move(p) | Segment::Line(p) => Some(p.1),
                _ => None,
            })
            .collect();
        let top = ys.iter().copied().fold(f32::MAX, f32::min);
        let bottom = ys.iter().copied().fold(f32::MIN, f32::max);
        assert!((bottom - 100.0).abs() < 0.05, "baseline {bottom}");
        assert!(
            (bottom - top - 10.0).abs() < 0.05,
            "cap height {}",
            bottom - top
        );
        // Proportional: 'W' is wider than 'i'; widths add up; kerning
        // pulls "AV" together.
        assert!(text_width("W", 10.0) > 2.0 * text_width("i", 10.0));
        let (a, v) = (text_width("A", 10.0), text_width("V", 10.0));
        assert!(text_width("AV", 10.0) < a + v - 0.1, "no kerning");
        assert!((text_width("AB", 20.0) - 2.0 * text_width("AB", 10.0)).abs() < 1e-3);
        assert_eq!(text_width("", 10.0), 0.0);
        // Every character labels use has a glyph of its own.
        for c in "0123456789 frame%()-+.,:/×–—…≈≤≥µ° éÅ".chars() {
            let id = f.map(|f| f.glyph_id(c).0).unwrap_or(0);
            assert!(c == ' ' || id != 0, "no glyph for {c:?}");
        }
    }
}
