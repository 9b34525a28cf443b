//! Options of a rendering: view, size, frames, layout, output format.

use std::path::Path;

use crate::Error;
use crate::render::View;

/// Which frames are drawn.
#[derive(Clone, Debug, Default, PartialEq, Eq)]
pub enum FrameSelection {
    /// A still: up to 8 frames spread evenly over the clip (a strip: as
    /// many as fit side by side with the figure at the full height of
    /// the picture, see [`Layout::Strip`]). An animation: every frame,
    /// subsampled to at most 30 frames per second.
    #[default]
    Auto,
    /// These frames, in this order.
    List(Vec<usize>),
    /// Every `n`-th frame from frame 0.
    Every(usize),
}

/// How a still places the frames it draws.
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq)]
pub enum Layout {
    /// [`Layout::Overlay`] when the figure travels across the view by at
    /// least half its height between the first and last of 8 frames
    /// spread over the clip and the overlay still draws it at least half
    /// the picture's height; else [`Layout::Strip`].
    #[default]
    Auto,
    /// All frames in one picture at their world positions (spaced out
    /// along the walk), the scale fitting all of them and the setting.
    Overlay,
    /// Side by side, one panel per frame, each as wide as its pose and
    /// centred on it, all at one scale and on one ground line; the scale
    /// makes the figure as tall as the picture allows (less the legend
    /// and frame-number bands and small margins), unless more frames were
    /// asked for than fit across at that size: then they shrink to fit.
    Strip,
}

/// The file format, from the output's extension.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum Format {
    /// A PNG still (filmstrip).
    Png,
    /// An SVG still (filmstrip).
    Svg,
    /// A GIF animation, one image per frame.
    Gif,
}

impl Format {
    /// The format of `path` from its extension (`.png`, `.svg`, `.gif`,
    /// any case).
    ///
    /// # Errors
    /// An argument error ([`Error::is_argument`]) for another or no extension.
    pub fn from_path(path: &Path) -> Result<Format, Error> {
        let ext = path
            .extension()
            .map(|e| e.to_string_lossy().to_ascii_lowercase());
        match ext.as_deref() {
            Some("png") => Ok(Format::Png),
            Some("svg") => Ok(Format::Svg),
            Some("gif") => Ok(Format::Gif),
            _ => Err(Error::Syntax {
                text: path.display().to_string(),
                what: format!(
                    "{}: unknown output format (expected a .png, .svg or .gif file name)",
                    path.display()
                ),
            }),
        }
    }
}

/// Options of [`crate::render::render_still`] and
/// [`crate::render::render_animation`].
#[derive(Clone, Debug, PartialEq)]
pub struct RenderOptions {
    /// The view (set from the clip's heading). Default [`View::Side`].
    pub view: View,
    /// Image width, pixels. Default 960.
    pub width: u32,
    /// Image height, pixels. Default 540.
    pub height: u32,
    /// The frames drawn. Default [`FrameSelection::Auto`].
    pub frames: FrameSelection,
    /// How a still places its frames. Default [`Layout::Auto`].
    pub layout: Layout,
    /// Whether planted feet are marked. Default true.
    pub contacts: bool,
    /// Whether the frame numbers (under each pose of a still, in a corner
    /// of an animation's frames) and the legend (top right: each clip's
    /// colour and name, the marks and the setting drawn) are drawn.
    /// Default true; pictures under 160 × 100 pixels have neither.
    pub labels: bool,
}

impl Default for RenderOptions {
    fn default() -> Self {
        Self {
            view: View::Side,
            width: 960,
            height: 540,
            frames: FrameSelection::Auto,
            layout: Layout::Auto,
            contacts: true,
            labels: true,
        }
    }
}

/// The largest image side accepted, pixels.
pub const MAX_SIDE: u32 = 8192;

impl RenderOptions {
    /// Sets [`RenderOptions::view`].
    #[must_use]
    pub fn view(mut self, v: View) -> Self {
        self.view = v;
        self
    }

    /// Sets the image size, pixels.
    #[must_use]
    pub fn size(mut self, width: u32, height: u32) -> Self {
        self.width = width;
        self.height = height;
        self
    }

    /// Sets [`RenderOptions::frames`].
    #[must_use]
    pub fn frames(mut self, f: FrameSelection) -> Self {
        self.frames = f;
        self
    }

    /// Sets [`RenderOptions::layout`].
    #[must_use]
    pub fn layout(mut self, l: Layout) -> Self {
        self.layout = l;
        self
    }

    /// Sets [`RenderOptions::contacts`].
    #[must_use]
    pub fn contacts(mut self, on: bool) -> Self {
        self.contacts = on;
        self
    }

    /// Sets [`RenderOptions::labels`].
    #[must_use]
    pub fn labels(mut self, on: bool) -> Self {
        self.labels = on;
        self
    }

    /// Checks the size.
    pub(crate) fn validate(&self) -> Result<(), Error> {
        if !(16..=MAX_SIDE).contains(&self.width) || !(16..=MAX_SIDE).contains(&self.height) {
            return Err(Error::SizeOutOfRange {
                what: "image size".into(),
                width: u64::from(self.width),
                height: u64::from(self.height),
                expected: format!("is outside 16..={MAX_SIDE} pixels per side"),
            });
        }
        Ok(())
    }

    /// The frames to draw of a clip of `len` frames at `fps`; `animation`
    /// chooses the [`FrameSelection::Auto`] rule. Returns the frames and
    /// the step between them (for the animation's frame delay).
    pub(crate) fn resolve_frames(
        &self,
        len: usize,
        fps: f64,
        animation: bool,
    ) -> Result<(Vec<usize>, usize), Error> {
        if len == 0 {
            return Err(Error::Empty {
                what: "the clip has no frames".into(),
            });
        }
        match &self.frames {
            FrameSelection::Auto if animation => {
                let step = if fps.is_finite() && fps > 30.0 {
                    (fps / 30.0).ceil() as usize
                } else {
                    1
                };
                Ok(((0..len).step_by(step).collect(), step))
            }
            FrameSelection::Auto => Ok(spread_frames(len, 8)),
            FrameSelection::Every(n) => {
                if *n == 0 {
                    return Err(Error::out_of_range("--every", 0.0, "at least 1"));
                }
                Ok(((0..len).step_by(*n).collect(), *n))
            }
            FrameSelection::List(list) => {
                if list.is_empty() {
                    return Err(Error::Empty {
                        what: "the frame list is empty".into(),
                    });
                }
                if let Some(&f) = list.iter().find(|&&f| f >= len) {
                    return Err(Error::FrameOutOfRange {
                        what: "render".into(),
                        frame: f,
                        frames: len,
                    });
                }
                Ok((list.clone(), 1))
            }
        }
    }
}

/// `min(n, len)` frames spread evenly over `len` frames (`len` ≥ 1),
/// the first and last included, and the step between them.
pub(crate) fn spread_frames(len: usize, n: usize) -> (Vec<usize>, usize) {
    let n = n.clamp(1, len.max(1));
    if n == 1 {
        return (vec![0], 1);
    }
    let frames = (0..n)
        .map(|i| (i * (len - 1) + (n - 1) / 2) / (n - 1))
        .collect();
    (frames, ((len - 1) / (n - 1)).max(1))
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn frame_rules() {
        let o = RenderOptions::default();
        let (f, step) = o.resolve_frames(120, 120.0, true).unwrap_or_default();
        assert_eq!((f.len(), step), (30, 4));
        let (f, _) = o.resolve_frames(100, 60.0, false).unwrap_or_default();
        assert_eq!(f.len(), 8);
        assert_eq!((f[0], f[7]), (0, 99));
        let o = o.frames(FrameSelection::List(vec![3, 200]));
        assert!(o.resolve_frames(100, 60.0, false).is_err());
        assert!(
            RenderOptions::default()
                .frames(FrameSelection::Every(0))
                .resolve_frames(10, 30.0, true)
                .is_err()
        );
        assert!(Format::from_path(Path::new("a.jpg")).is_err());
        assert_eq!(
            Format::from_path(Path::new("a.GIF")).ok(),
            Some(Format::Gif)
        );
    }
}
