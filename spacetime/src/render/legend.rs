//! The legend of a still or animation: a swatch and a name per clip, mark
//! and part of the setting drawn, in rows right-aligned at the top right.

use crate::render::font::text_width;
use crate::render::{Anchor, Figure, Rgba, Role, Shape};

/// The colour of the legend's names and of frame numbers.
pub(crate) const INK: Rgba = Rgba::rgb(51, 51, 51);

/// How an entry is shown.
#[derive(Clone, Copy, Debug, PartialEq)]
pub(crate) enum Swatch {
    /// A short line: a clip's bones, the ground, a doorway.
    Line(Rgba, f32),
    /// A dot: a planted foot.
    Dot(Rgba),
    /// A cross: a target.
    Cross(Rgba),
}

/// One entry.
#[derive(Clone, Debug, PartialEq)]
pub(crate) struct Entry {
    pub(crate) name: String,
    pub(crate) swatch: Swatch,
    /// What it names, to check that it was drawn: an entry naming a role
    /// that no shape of the figure has is left out.
    pub(crate) shows: Role,
}

/// The legend's entries at cap height `text`, pixels.
#[derive(Clone, Debug, PartialEq)]
pub(crate) struct Legend {
    pub(crate) entries: Vec<Entry>,
    pub(crate) text: f32,
}

/// Most rows a legend takes; one that needs more is not drawn.
const MAX_ROWS: usize = 3;

impl Legend {
    /// Row height over cap height.
    const ROW: f64 = 1.7;

    fn t(&self) -> f64 {
        f64::from(self.text)
    }

    /// The width of entry `e`: swatch, gap, name.
    fn entry_width(&self, e: &Entry) -> f64 {
        let t = self.t();
        2.6 * t + f64::from(text_width(&e.name, self.text))
    }

    /// The entries' indices per row, filling rows of at most `max_width`
    /// pixels in order; `None` when they need more than 3 rows or one
    /// entry is wider than `max_width`.
    fn rows(&self, max_width: f64) -> Option<Vec<Vec<usize>>> {
        let gap = 1.4 * self.t();
        let mut rows: Vec<Vec<usize>> = Vec::new();
        let mut width = 0.0;
        for (i, e) in self.entries.iter().enumerate() {
            let w = self.entry_width(e);
            if w > max_width {
                return None;
            }
            match rows.last_mut() {
                Some(row) if width + gap + w <= max_width => {
                    row.push(i);
                    width += gap + w;
                }
                _ => {
                    rows.push(vec![i]);
                    width = w;
                }
            }
        }
        (rows.len() <= MAX_ROWS).then_some(rows)
    }

    /// The height the legend takes across `max_width` pixels: 0 for no
    /// entries or when it does not fit.
    pub(crate) fn height(&self, max_width: f64) -> f64 {
        self.rows(max_width)
            .map_or(0.0, |r| r.len() as f64 * Self::ROW * self.t())
    }

    /// Leaves out the entries whose role `fig` has no shape of.
    pub(crate) fn keep_drawn(&mut self, fig: &Figure) {
        self.entries.retain(|e| fig.count(e.shows) > 0);
    }

    /// Draws the legend with its top right corner at `(right, top)`, rows
    /// of at most `max_width` pixels, each right-aligned.
    pub(crate) fn draw(&self, fig: &mut Figure, (right, top): (f64, f64), max_width: f64) {
        let Some(rows) = self.rows(max_width) else {
            return;
        };
        let t = self.t();
        let gap = 1.4 * t;
        let px = |x: f64, y: f64| (x as f32, y as f32);
        for (r, row) in rows.iter().enumerate() {
            let baseline = top + r as f64 * Self::ROW * t + 1.3 * t;
            let mid = baseline - 0.5 * t;
            let width: f64 = row
                .iter()
                .map(|&i| self.entry_width(&self.entries[i]))
                .sum::<f64>()
                + gap * (row.len().saturating_sub(1)) as f64;
            let mut x = right - width;
            for &i in row {
                let e = &self.entries[i];
                let (a, b) = (x, x + 1.8 * t);
                match e.swatch {
                    Swatch::Line(color, width) => fig.shapes.push(Shape::Line {
                        a: px(a, mid),
                        b: px(b, mid),
                        color,
                        width,
                        dash: None,
                        role: Role::Legend,
                    }),
                    Swatch::Dot(color) => fig.shapes.push(Shape::Dot {
                        c: px(0.5 * (a + b), mid),
                        r: (0.4 * t) as f32,
                        color,
                        role: Role::Legend,
                    }),
                    Swatch::Cross(color) => {
                        let (c, d) = (0.5 * (a + b), 0.4 * t);
                        for s in [-1.0, 1.0] {
                            fig.shapes.push(Shape::Line {
                                a: px(c - d, mid - s * d),
                                b: px(c + d, mid + s * d),
                                color,
                                width: (0.15 * t) as f32,
                                dash: None,
                                role: Role::Legend,
                            });
                        }
                    }
                }
                fig.shapes.push(Shape::Text {
                    at: px(x + 2.6 * t, baseline),
                    text: e.name.clone(),
                    size: self.text,
                    color: INK,
                    anchor: Anchor::Start,
                    role: Role::Legend,
                });
                x += self.entry_width(e) + gap;
            }
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn legend(names: &[&str]) -> Legend {
        Legend {
            entries: names
                .iter()
                .map(|n| Entry {
                    name: (*n).to_owned(),
                    swatch: Swatch::Dot(INK),
                    shows: Role::Bone,
                })
                .collect(),
            text: 10.0,
        }
    }

    #[test]
    fn rows_wrap_and_give_up() {
        let l = legend(&["original", "edited", "planted foot"]);
        assert_eq!(l.rows(1000.0), Some(vec![vec![0, 1, 2]]));
        let one = l.height(1000.0);
        assert!((one - 17.0).abs() < 1e-9, "{one}");
        // Narrow: one entry a row; narrower than an entry: none.
        assert_eq!(l.rows(130.0).map(|r| r.len()), Some(3));
        assert_eq!(l.height(20.0), 0.0);
        let mut fig = Figure::new(200, 100, Rgba::rgb(255, 255, 255));
        l.draw(&mut fig, (195.0, 5.0), 190.0);
        assert_eq!(
            fig.texts(Role::Legend),
            ["original", "edited", "planted foot"]
        );
        // Entries naming what was not drawn go.
        let mut l = l;
        l.keep_drawn(&Figure::new(10, 10, Rgba::rgb(0, 0, 0)));
        assert!(l.entries.is_empty());
    }
}
