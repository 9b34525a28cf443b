//! The per-level error plot of a fit report: max and mean constraint
//! error (% of height) per level, log scale.

use serde_json::Value;

use crate::Error;
use crate::render::draw::EDIT_COLORS;
use crate::render::font::text_width;
use crate::render::{Anchor, Figure, Rgba, Role, Shape};

/// One fit's levels: `(frames_per_knot, max %, mean %)` per level.
#[derive(Clone, Debug, PartialEq)]
pub struct ErrorSeries {
    /// The scenario's name (empty for a lone fit report).
    pub name: String,
    /// Per level: frames per knot, max and mean error (% of height).
    pub levels: Vec<(f64, f64, f64)>,
}

/// Reads the series of a fit report (`{"levels": [{"frames_per_knot",
/// "max_error_percent", "mean_error_percent", …}]}`, the `--json` output
/// of the fit commands) or of a benchmark (`{"scenarios": [{"name",
/// "levels": […]}]}`). `file` names the source in errors.
///
/// # Errors
/// [`Error::Parse`] for malformed JSON; an argument error ([`Error::is_argument`]) for
/// another shape, a missing or non-finite field (naming it), or no
/// levels at all.
pub fn error_series_from_json(json: &str, file: &str) -> Result<Vec<ErrorSeries>, Error> {
    let v: Value = serde_json::from_str(json).map_err(|e| Error::Parse {
        file: file.to_owned(),
        line: e.line(),
        column: e.column(),
        what: e.to_string(),
    })?;
    let bad = |what: String| Error::InFile {
        file: file.to_string(),
        what,
    };
    let levels = |v: &Value, at: &str| -> Result<Vec<(f64, f64, f64)>, Error> {
        let list = v
            .get("levels")
            .and_then(Value::as_array)
            .ok_or_else(|| bad(format!("{at}levels is missing or not an array")))?;
        list.iter()
            .enumerate()
            .map(|(i, l)| {
                let num = |k: &str| {
                    l.get(k)
                        .and_then(Value::as_f64)
                        .filter(|x| x.is_finite() && *x >= 0.0)
                        .ok_or_else(|| {
                            bad(format!(
                                "{at}levels[{i}].{k} is missing or not a non-negative number"
                            ))
                        })
                };
                Ok((
                    num("frames_per_knot")?,
                    num("max_error_percent")?,
                    num("mean_error_percent")?,
                ))
            })
            .collect()
    };
    let series = if let Some(sc) = v.get("scenarios") {
        let list = sc
            .as_array()
            .ok_or_else(|| bad("scenarios is not an array".into()))?;
        list.iter()
            .enumerate()
            .map(|(i, s)| {
                Ok(ErrorSeries {
                    name: s
                        .get("name")
                        .and_then(Value::as_str)
                        .map_or_else(|| format!("scenario {i}"), str::to_owned),
                    levels: levels(s, &format!("scenarios[{i}]."))?,
                })
            })
            .collect::<Result<Vec<_>, Error>>()?
    } else if v.get("levels").is_some() {
        vec![ErrorSeries {
            name: String::new(),
            levels: levels(&v, "")?,
        }]
    } else {
        return Err(bad(
            "neither a fit report ({\"levels\": [...]}) nor a benchmark ({\"scenarios\": [...]})"
                .into(),
        ));
    };
    if series.iter().all(|s| s.levels.is_empty()) {
        return Err(bad("the report has no levels".into()));
    }
    Ok(series)
}

/// Axis lines and labels of the plots.
pub(crate) const AXIS: Rgba = Rgba::rgb(51, 51, 51);
/// Grid lines of the plots.
pub(crate) const GRID: Rgba = Rgba::rgb(221, 221, 221);

/// A plot's size is 64 to 8192 pixels per side.
///
/// # Errors
/// [`Error::SizeOutOfRange`] outside that.
pub(crate) fn check_plot_size(width: u32, height: u32) -> Result<(), Error> {
    if (64..=8192).contains(&width) && (64..=8192).contains(&height) {
        return Ok(());
    }
    Err(Error::SizeOutOfRange {
        what: "plot size".into(),
        width: u64::from(width),
        height: u64::from(height),
        expected: "is outside 64..=8192 pixels per side".into(),
    })
}

/// A plot's line width and text size, pixels.
#[derive(Clone, Copy, Debug)]
pub(crate) struct Pen {
    pub(crate) lw: f32,
    pub(crate) text: f32,
}

/// A horizontal grid line from `left` across `width` at `y`, with `label`
/// right-aligned one text height left of it.
pub(crate) fn grid_row(
    fig: &mut Figure,
    (left, width): (f64, f64),
    y: f64,
    label: String,
    pen: Pen,
) {
    let px = |x: f64, y: f64| (x as f32, y as f32);
    let t = f64::from(pen.text);
    fig.shapes.push(Shape::Line {
        a: px(left, y),
        b: px(left + width, y),
        color: GRID,
        width: pen.lw,
        dash: None,
        role: Role::Axis,
    });
    fig.shapes.push(Shape::Text {
        at: px(left - t, y + t / 2.0),
        text: label,
        size: pen.text,
        color: AXIS,
        anchor: Anchor::End,
        role: Role::Label,
    });
}

/// A legend entry ending `4·text` left of `right` at baseline `y`: a
/// short line of the series' colour and dash, then its name.
pub(crate) fn legend_entry(
    fig: &mut Figure,
    (right, y): (f64, f64),
    name: String,
    (color, dash): (Rgba, Option<f32>),
    pen: Pen,
) {
    let px = |x: f64, y: f64| (x as f32, y as f32);
    let t = f64::from(pen.text);
    let lx = right - f64::from(text_width(&name, pen.text)) - 4.0 * t;
    fig.shapes.push(Shape::Line {
        a: px(lx, y - t / 2.0),
        b: px(lx + 2.5 * t, y - t / 2.0),
        color,
        width: 1.5 * pen.lw,
        dash,
        role: Role::Series,
    });
    fig.shapes.push(Shape::Text {
        at: px(lx + 3.0 * t, y),
        text: name,
        size: pen.text,
        color: AXIS,
        anchor: Anchor::Start,
        role: Role::Label,
    });
}

fn fmt_value(v: f64) -> String {
    if v >= 1.0 {
        format!("{v:.0}")
    } else {
        let digits = (-v.log10()).ceil().max(0.0) as usize;
        format!("{v:.digits$}")
    }
}

/// The log-scale plot of `series`: level on the horizontal axis (ticks
/// labelled with frames per knot), error in % of the character height
/// on a log vertical axis; per series its max error solid with dots and
/// its mean error dashed. Zero errors are drawn at the axis floor.
///
/// # Errors
/// An argument error ([`Error::is_argument`]) for a size outside 64..=8192 pixels or no
/// levels.
pub fn render_error_plot(series: &[ErrorSeries], width: u32, height: u32) -> Result<Figure, Error> {
    check_plot_size(width, height)?;
    let n_levels = series.iter().map(|s| s.levels.len()).max().unwrap_or(0);
    if n_levels == 0 {
        return Err(Error::Empty {
            what: "the report has no levels".into(),
        });
    }
    let positive = series
        .iter()
        .flat_map(|s| s.levels.iter().flat_map(|l| [l.1, l.2]))
        .filter(|v| *v > 0.0);
    let (mut lo, mut hi) = positive.fold((f64::INFINITY, 0.0f64), |(a, b), v| (a.min(v), b.max(v)));
    if !lo.is_finite() {
        (lo, hi) = (0.01, 1.0);
    }
    let (dlo, dhi) = (
        lo.log10().floor(),
        hi.log10().ceil().max(lo.log10().floor() + 1.0),
    );
    let floor = 10f64.powf(dlo);
    let (w, h) = (f64::from(width), f64::from(height));
    let text = (h / 40.0).clamp(7.0, 20.0) as f32;
    let (left, right, top, bottom) = (
        f64::from(text) * 7.0,
        f64::from(text) * 2.0,
        f64::from(text) * 2.5,
        f64::from(text) * 5.0,
    );
    let (pw, ph) = ((w - left - right).max(10.0), (h - top - bottom).max(10.0));
    let plot = LogPlot {
        n_levels,
        left,
        top,
        pw,
        ph,
        h,
        text,
        lw: (h / 300.0).clamp(1.0, 4.0) as f32,
        floor,
        decades: (dlo, dhi),
    };
    let mut fig = Figure::new(width, height, Rgba::rgb(255, 255, 255));
    plot.axes(&mut fig, series);
    plot.series(&mut fig, series);
    Ok(fig)
}

/// Where the error plot goes, in pixels, and its log scale.
struct LogPlot {
    /// Levels on the horizontal axis.
    n_levels: usize,
    left: f64,
    top: f64,
    /// The plot area's width and height, and the figure's height.
    pw: f64,
    ph: f64,
    h: f64,
    text: f32,
    lw: f32,
    /// The smallest value drawn (zero errors sit there) and the decades
    /// `log10` spans.
    floor: f64,
    decades: (f64, f64),
}

impl LogPlot {
    /// The x of level `i` (from 0).
    fn x_of(&self, i: usize) -> f64 {
        if self.n_levels == 1 {
            self.left + 0.5 * self.pw
        } else {
            self.left + self.pw * i as f64 / (self.n_levels - 1) as f64
        }
    }

    /// The y of error `v` on the log scale.
    fn y_of(&self, v: f64) -> f64 {
        let (dlo, dhi) = self.decades;
        let l = v.max(self.floor).log10();
        self.top + self.ph * (1.0 - (l - dlo) / (dhi - dlo))
    }

    /// The decades with their labels, the level ticks labelled with frames
    /// per knot, the axis lines and the axis labels.
    fn axes(&self, fig: &mut Figure, series: &[ErrorSeries]) {
        let LogPlot {
            n_levels,
            left,
            top,
            pw,
            ph,
            h,
            text,
            lw,
            floor: _,
            decades: (dlo, dhi),
        } = *self;
        let px = |x: f64, y: f64| (x as f32, y as f32);
        let (x_of, y_of) = (|i: usize| self.x_of(i), |v: f64| self.y_of(v));
        // Decades and their labels.
        let mut d = dlo;
        while d <= dhi + 1e-9 {
            let v = 10f64.powf(d);
            grid_row(fig, (left, pw), y_of(v), fmt_value(v), Pen { lw, text });
            d += 1.0;
        }
        // Level ticks labelled with frames per knot (of the first series that has the level).
        for i in 0..n_levels {
            let x = x_of(i);
            fig.shapes.push(Shape::Line {
                a: px(x, top),
                b: px(x, top + ph),
                color: GRID,
                width: lw,
                dash: None,
                role: Role::Axis,
            });
            if let Some(fpk) = series.iter().find_map(|s| s.levels.get(i).map(|l| l.0)) {
                let label = fmt_value(fpk);
                fig.shapes.push(Shape::Text {
                    at: px(x, top + ph + 2.0 * f64::from(text)),
                    text: label,
                    size: text,
                    color: AXIS,
                    anchor: Anchor::Middle,
                    role: Role::Label,
                });
            }
        }
        fig.shapes.push(Shape::Polyline {
            points: vec![px(left, top), px(left, top + ph), px(left + pw, top + ph)],
            color: AXIS,
            width: lw,
            dash: None,
            role: Role::Axis,
        });
        let xlabel = "frames per knot (level)";
        fig.shapes.push(Shape::Text {
            at: px(left + 0.5 * pw, h - f64::from(text)),
            text: xlabel.into(),
            size: text,
            color: AXIS,
            anchor: Anchor::Middle,
            role: Role::Label,
        });
        fig.shapes.push(Shape::Text {
            at: px(f64::from(text), top - f64::from(text)),
            text: "error % of height (log)".into(),
            size: text,
            color: AXIS,
            anchor: Anchor::Start,
            role: Role::Label,
        });
    }

    /// Per series its max error solid with dots and its mean dashed, with
    /// a legend.
    fn series(&self, fig: &mut Figure, series: &[ErrorSeries]) {
        let LogPlot {
            left,
            top,
            pw,
            text,
            lw,
            ..
        } = *self;
        let px = |x: f64, y: f64| (x as f32, y as f32);
        let (x_of, y_of) = (|i: usize| self.x_of(i), |v: f64| self.y_of(v));
        // Series.
        let mut legend_y = top + f64::from(text) * 1.5;
        for (k, s) in series.iter().enumerate() {
            let color = EDIT_COLORS[k % EDIT_COLORS.len()];
            for (which, dash) in [(1usize, None), (2usize, Some(4.0 * lw))] {
                let pts: Vec<(f32, f32)> = s
                    .levels
                    .iter()
                    .enumerate()
                    .map(|(i, l)| px(x_of(i), y_of(if which == 1 { l.1 } else { l.2 })))
                    .collect();
                for &c in &pts {
                    fig.shapes.push(Shape::Dot {
                        c,
                        r: 2.0 * lw,
                        color,
                        role: Role::Series,
                    });
                }
                fig.shapes.push(Shape::Polyline {
                    points: pts,
                    color,
                    width: 1.5 * lw,
                    dash,
                    role: Role::Series,
                });
                let name = if s.name.is_empty() {
                    if which == 1 {
                        "max".to_owned()
                    } else {
                        "mean".to_owned()
                    }
                } else {
                    format!("{} {}", s.name, if which == 1 { "max" } else { "mean" })
                };
                legend_entry(
                    fig,
                    (left + pw, legend_y),
                    name,
                    (color, dash),
                    Pen { lw, text },
                );
                legend_y += f64::from(text) * 1.6;
            }
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::render::rasterize_image;

    #[test]
    fn the_plot_writes_its_labels_in_the_real_font() {
        let series = vec![ErrorSeries {
            name: String::new(),
            levels: vec![(16.0, 4.0, 1.0), (8.0, 1.0, 0.2), (4.0, 0.3, 0.05)],
        }];
        let fig = render_error_plot(&series, 640, 360).unwrap_or_else(|e| panic!("{e}"));
        let labels = fig.texts(Role::Label);
        assert!(labels.contains(&"frames per knot (level)"), "{labels:?}");
        let mut bare = fig.clone();
        bare.shapes.retain(|s| !matches!(s, Shape::Text { .. }));
        let (with, without) = match (rasterize_image(&fig), rasterize_image(&bare)) {
            (Ok(a), Ok(b)) => (a, b),
            _ => panic!("rasterize"),
        };
        // The text's pixels: where the two pictures differ. Glyph
        // outlines filled with anti-aliasing give many partly covered
        // (grey) pixels besides the solid ones, which a bitmap font of
        // square cells drawn without anti-aliasing has none of.
        let (mut ink, mut partial) = (0, 0);
        for (a, b) in with.rgba.chunks_exact(4).zip(without.rgba.chunks_exact(4)) {
            if a != b {
                ink += 1;
                if a[0] > AXIS.r + 20 && a[0] < 235 {
                    partial += 1;
                }
            }
        }
        assert!(ink > 1500, "{ink} text pixels");
        assert!(
            partial > ink / 4,
            "{partial} of {ink} text pixels anti-aliased"
        );
        // The x-axis title is about as wide as DejaVu Sans sets it.
        let w = crate::render::font::text_width("frames per knot (level)", 9.0);
        assert!((100.0..180.0).contains(&w), "{w}");
    }
}
