//! Animations as GIF: frames quantized to a fixed palette.

use std::io::Cursor;

use crate::Error;
use crate::render::raster::rasterize;
use crate::render::{Figure, Image};

/// The fixed palette: the 6×6×6 colour cube (levels 0, 51, …, 255, which
/// hold every colour the renderer draws with) and 40 greys.
fn palette() -> Vec<u8> {
    let mut p = Vec::with_capacity(768);
    for r in 0..6u8 {
        for g in 0..6u8 {
            for b in 0..6u8 {
                p.extend_from_slice(&[r * 51, g * 51, b * 51]);
            }
        }
    }
    for i in 0..40u32 {
        let v = u8::try_from((i * 255 + 20) / 39).unwrap_or(255);
        p.extend_from_slice(&[v, v, v]);
    }
    p
}

/// The palette index nearest to `(r, g, b)`: the nearest cube colour or
/// grey, whichever is closer.
fn index(r: u8, g: u8, b: u8) -> u8 {
    let level = |c: u8| (u16::from(c) + 25) / 51;
    let (lr, lg, lb) = (level(r), level(g), level(b));
    let cube = (lr * 36 + lg * 6 + lb) as u8;
    let d = |a: u8, b: u16| (i32::from(a) - i32::from(b)).pow(2);
    let dc = d(r, lr * 51) + d(g, lg * 51) + d(b, lb * 51);
    let mean = (u32::from(r) + u32::from(g) + u32::from(b)) / 3;
    let gi = ((mean * 39 + 127) / 255).min(39);
    let gv = ((gi * 255 + 20) / 39) as u16;
    let dg = d(r, gv) + d(g, gv) + d(b, gv);
    if dg < dc { 216 + gi as u8 } else { cube }
}

/// The figures as a looping GIF, `delay_seconds` between frames (rounded
/// to the GIF's hundredths, at least 0.02 s).
///
/// # Errors
/// An argument error ([`Error::is_argument`]) for no frames, frames of different or too
/// large sizes (GIF sides are at most 65535), or an encoding failure.
pub fn to_gif(figures: &[Figure], delay_seconds: f64) -> Result<Vec<u8>, Error> {
    let Some(first) = figures.first() else {
        return Err(Error::Empty {
            what: "an animation needs at least one frame".into(),
        });
    };
    let (w, h) = (first.width, first.height);
    let (Ok(w16), Ok(h16)) = (u16::try_from(w), u16::try_from(h)) else {
        return Err(Error::SizeOutOfRange {
            what: "an animation of".into(),
            width: u64::from(w),
            height: u64::from(h),
            expected: "is too large for a GIF".into(),
        });
    };
    let enc = |e: gif::EncodingError| Error::Image {
        what: format!("GIF encoding failed: {e}"),
    };
    let centis = if delay_seconds.is_finite() {
        (delay_seconds * 100.0).round().clamp(2.0, 65535.0) as u16
    } else {
        10
    };
    let mut out = Vec::new();
    {
        let mut encoder = gif::Encoder::new(&mut out, w16, h16, &palette()).map_err(enc)?;
        encoder.set_repeat(gif::Repeat::Infinite).map_err(enc)?;
        for fig in figures {
            if (fig.width, fig.height) != (w, h) {
                return Err(Error::Incompatible {
                    what: "animation frames differ in size".into(),
                });
            }
            let pm = rasterize(fig)?;
            let indices: Vec<u8> = pm
                .pixels()
                .iter()
                .map(|p| {
                    let c = p.demultiply();
                    index(c.red(), c.green(), c.blue())
                })
                .collect();
            let mut frame = gif::Frame::from_indexed_pixels(w16, h16, indices, None);
            frame.delay = centis;
            encoder.write_frame(&frame).map_err(enc)?;
        }
    }
    Ok(out)
}

/// What a GIF holds: size, frame count and delays.
#[derive(Clone, Debug, PartialEq, Eq)]
pub struct GifInfo {
    /// Width, pixels.
    pub width: u32,
    /// Height, pixels.
    pub height: u32,
    /// Each frame's delay, hundredths of a second.
    pub delays: Vec<u16>,
    /// The first frame, decoded to RGBA (the renderer writes whole
    /// frames; a partial first frame is placed on a transparent canvas).
    pub first: Image,
}

/// Decodes a GIF far enough to describe it (for checks and tests).
///
/// # Errors
/// An argument error ([`Error::is_argument`]) for bytes that are not a GIF.
pub fn read_gif_info(bytes: &[u8]) -> Result<GifInfo, Error> {
    let dec = |e: gif::DecodingError| Error::Image {
        what: format!("not a readable GIF: {e}"),
    };
    let mut options = gif::DecodeOptions::new();
    options.set_color_output(gif::ColorOutput::RGBA);
    let mut d = options.read_info(Cursor::new(bytes)).map_err(dec)?;
    let (width, height) = (u32::from(d.width()), u32::from(d.height()));
    let mut first = Image {
        width,
        height,
        rgba: vec![0; 4 * width as usize * height as usize],
    };
    let mut delays = Vec::new();
    while let Some(f) = d.read_next_frame().map_err(dec)? {
        if delays.is_empty() {
            let fw = usize::from(f.width);
            for (row, line) in f.buffer.chunks_exact(4 * fw.max(1)).enumerate() {
                let y = usize::from(f.top) + row;
                let x = usize::from(f.left);
                if y >= height as usize || x >= width as usize {
                    continue;
                }
                let n = fw.min(width as usize - x);
                let at = 4 * (y * width as usize + x);
                first.rgba[at..at + 4 * n].copy_from_slice(&line[..4 * n]);
            }
        }
        delays.push(f.delay);
    }
    Ok(GifInfo {
        width,
        height,
        delays,
        first,
    })
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn palette_holds_the_drawing_colours_exactly() {
        let p = palette();
        assert_eq!(p.len(), 768);
        for c in crate::render::EDIT_COLORS
            .iter()
            .chain([&crate::render::GHOST, &crate::render::SOLO])
        {
            let i = usize::from(index(c.r, c.g, c.b));
            assert_eq!(&p[3 * i..3 * i + 3], &[c.r, c.g, c.b], "{c:?}");
        }
        assert_eq!(index(255, 255, 255), 215);
    }
}
