//! The per-frame plot of a quality report: the pop series over the
//! planted-point slide speeds, two panels sharing the frame axis, in the
//! style of the per-level error plot (`render::render_error_plot`).

use crate::Error;
use crate::quality::QualityReport;
use crate::render::plot::{AXIS, GRID, Pen, check_plot_size, grid_row, legend_entry};
use crate::render::{Anchor, EDIT_COLORS, Figure, Rgba, Role, Shape};

/// The original's series: darker than the renderer's ghost so that a thin
/// dashed line still shows.
const ORIGINAL: Rgba = Rgba::rgb(128, 128, 128);

/// A step of 1, 2 or 5 times a power of ten giving about `ticks` ticks
/// over `range` (> 0).
fn nice_step(range: f64, ticks: f64) -> f64 {
    let raw = (range / ticks).max(f64::MIN_POSITIVE);
    let p = 10f64.powf(raw.log10().floor());
    let m = raw / p;
    p * if m <= 1.0 {
        1.0
    } else if m <= 2.0 {
        2.0
    } else if m <= 5.0 {
        5.0
    } else {
        10.0
    }
}

fn fmt_tick(v: f64, step: f64) -> String {
    let digits = if step >= 1.0 {
        0
    } else {
        (-step.log10()).ceil().max(0.0) as usize
    };
    format!("{v:.digits$}")
}

/// `values` reduced to at most about `columns` points: the maximum of each
/// run of frames that shares a pixel column (so one-frame spikes stay
/// visible), as `(frame, value)`.
fn envelope(values: &[f64], columns: usize) -> Vec<(f64, f64)> {
    let n = values.len();
    if n <= 2 * columns.max(1) {
        return values
            .iter()
            .enumerate()
            .map(|(f, &v)| (f as f64, v))
            .collect();
    }
    let cols = columns.max(1);
    (0..cols)
        .filter_map(|c| {
            let (a, b) = (c * n / cols, ((c + 1) * n / cols).min(n));
            let (f, v) = (a..b)
                .map(|f| (f, values[f]))
                .max_by(|x, y| x.1.total_cmp(&y.1))?;
            Some((f as f64, v))
        })
        .collect()
}

/// One panel's series: name, values, colour, dashed.
type Series<'a> = (&'a str, &'a [f64], Rgba, bool);

/// The per-frame plot of `report`: on top the pop (% of the edited
/// height, max over joints, [`crate::quality::QualitySeries::pop`]) with
/// its largest value marked, below the largest slide speed of the planted
/// foot points (% of the height per frame) of the edited clip (solid) and
/// of the original (dashed grey). Frames on the shared horizontal axis,
/// linear vertical axes from 0. Long clips are drawn as the per-pixel
/// maximum, so a one-frame pop stays visible.
///
/// ```
/// use spacetime::quality::{QualityOptions, measure_quality, render_quality_plot};
/// let walk = spacetime::example_walk();
/// let r = measure_quality(&walk, &walk, None, &QualityOptions::default()).unwrap();
/// let fig = render_quality_plot(&r, 640, 400).unwrap();
/// assert!(spacetime::render::to_png(&fig).unwrap().starts_with(b"\x89PNG"));
/// ```
///
/// # Errors
/// An argument error ([`Error::is_argument`]) for a size outside 64..=8192 pixels per
/// side.
pub fn render_quality_plot(
    report: &QualityReport,
    width: u32,
    height: u32,
) -> Result<Figure, Error> {
    check_plot_size(width, height)?;
    let s = &report.series;
    let n = s.pop.len().max(1);
    let (w, h) = (f64::from(width), f64::from(height));
    let text = (h / 40.0).clamp(7.0, 20.0) as f32;
    let t = f64::from(text);
    let (left, right, top, bottom, gap) = (t * 7.0, t * 2.0, t * 2.5, t * 4.5, t * 4.0);
    let pw = (w - left - right).max(10.0);
    let ph = ((h - top - bottom - gap) / 2.0).max(10.0);
    let lw = (h / 300.0).clamp(1.0, 4.0) as f32;
    let px = |x: f64, y: f64| (x as f32, y as f32);
    let mut fig = Figure::new(width, height, Rgba::rgb(255, 255, 255));
    let pop_name = match &report.pop {
        Some(p) => format!(
            "pop % of height, max {:.2} at frame {} ({})",
            p.percent, p.frame, p.joint
        ),
        None => "pop % of height".to_owned(),
    };
    let panels: [(String, Vec<Series<'_>>); 2] = [
        (pop_name, vec![("pop", &s.pop, EDIT_COLORS[0], false)]),
        (
            "planted slide per frame % of height".to_owned(),
            vec![
                ("edited", &s.slide_speed_edited, EDIT_COLORS[1], false),
                ("original", &s.slide_speed_original, ORIGINAL, true),
            ],
        ),
    ];
    let frame_step = nice_step((n - 1).max(1) as f64, (pw / (8.0 * t)).max(2.0)).max(1.0);
    let layout = Layout {
        n,
        left,
        top,
        gap,
        pw,
        ph,
        lw,
        text,
        frame_step,
    };
    for (k, (title, series)) in panels.iter().enumerate() {
        layout.panel(&mut fig, k, title, series, report);
    }
    let xlabel = "frame";
    fig.shapes.push(Shape::Text {
        at: px(left + 0.5 * pw, h - t),
        text: xlabel.into(),
        size: text,
        color: AXIS,
        anchor: Anchor::Middle,
        role: Role::Label,
    });
    Ok(fig)
}

/// Where the quality plot's panels go, in pixels.
struct Layout {
    /// Frames.
    n: usize,
    left: f64,
    top: f64,
    gap: f64,
    /// A panel's width and height.
    pw: f64,
    ph: f64,
    /// Line width and text size.
    lw: f32,
    text: f32,
    /// Frames between the frame grid's lines.
    frame_step: f64,
}

impl Layout {
    /// The x of frame `f`.
    fn x_of(&self, f: f64) -> f64 {
        if self.n == 1 {
            self.left + 0.5 * self.pw
        } else {
            self.left + self.pw * f / (self.n - 1) as f64
        }
    }

    /// The frame grid of the panel at `y0`, labelled under it.
    fn frame_grid(&self, fig: &mut Figure, y0: f64) {
        let (text, lw, ph) = (self.text, self.lw, self.ph);
        let t = f64::from(text);
        let px = |x: f64, y: f64| (x as f32, y as f32);
        let mut f = 0.0;
        while f <= (self.n - 1) as f64 + 1e-9 {
            let x = self.x_of(f);
            fig.shapes.push(Shape::Line {
                a: px(x, y0),
                b: px(x, y0 + ph),
                color: GRID,
                width: lw,
                dash: None,
                role: Role::Axis,
            });
            let label = fmt_tick(f, self.frame_step);
            fig.shapes.push(Shape::Text {
                at: px(x, y0 + ph + 1.8 * t),
                text: label,
                size: text,
                color: AXIS,
                anchor: Anchor::Middle,
                role: Role::Label,
            });
            f += self.frame_step;
        }
    }

    /// Panel `k` (0: pop, 1: slide): grids, labels, the series and their
    /// legend, and the pop's peak marked.
    fn panel(
        &self,
        fig: &mut Figure,
        k: usize,
        title: &str,
        series: &[Series<'_>],
        report: &QualityReport,
    ) {
        let Layout {
            left,
            top,
            gap,
            pw,
            ph,
            lw,
            text,
            ..
        } = *self;
        let t = f64::from(text);
        let px = |x: f64, y: f64| (x as f32, y as f32);
        let x_of = |f: f64| self.x_of(f);
        let y0 = top + k as f64 * (ph + gap);
        let vmax = series
            .iter()
            .flat_map(|(_, v, _, _)| v.iter().copied())
            .filter(|v| v.is_finite())
            .fold(0.0f64, f64::max);
        let step = nice_step(if vmax > 0.0 { vmax } else { 1.0 }, 4.0);
        let top_value = (vmax / step).ceil().max(1.0) * step;
        let y_of = |v: f64| y0 + ph * (1.0 - (v.max(0.0) / top_value).min(1.0));
        // Horizontal grid and value labels.
        let mut v = 0.0;
        while v <= top_value + 1e-9 * step {
            grid_row(
                fig,
                (left, pw),
                y_of(v),
                fmt_tick(v, step),
                Pen { lw, text },
            );
            v += step;
        }
        self.frame_grid(fig, y0);
        fig.shapes.push(Shape::Polyline {
            points: vec![px(left, y0), px(left, y0 + ph), px(left + pw, y0 + ph)],
            color: AXIS,
            width: lw,
            dash: None,
            role: Role::Axis,
        });
        fig.shapes.push(Shape::Text {
            at: px(left, y0 - 0.8 * t),
            text: title.to_owned(),
            size: text,
            color: AXIS,
            anchor: Anchor::Start,
            role: Role::Label,
        });
        let mut legend_y = y0 + 1.5 * t;
        for (name, values, color, dashed) in series {
            let points: Vec<(f32, f32)> = envelope(values, pw as usize)
                .into_iter()
                .map(|(f, v)| px(x_of(f), y_of(if v.is_finite() { v } else { 0.0 })))
                .collect();
            let dash = dashed.then_some(4.0 * lw);
            fig.shapes.push(Shape::Polyline {
                points,
                color: *color,
                width: 1.5 * lw,
                dash,
                role: Role::Series,
            });
            if series.len() > 1 {
                legend_entry(
                    fig,
                    (left + pw, legend_y),
                    (*name).to_owned(),
                    (*color, dash),
                    Pen { lw, text },
                );
                legend_y += 1.6 * t;
            }
        }
        if k == 0
            && let Some(p) = &report.pop
            && p.percent > 0.0
        {
            fig.shapes.push(Shape::Dot {
                c: px(x_of(p.frame as f64), y_of(p.percent)),
                r: 3.0 * lw,
                color: EDIT_COLORS[0],
                role: Role::Series,
            });
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn envelope_keeps_spikes() {
        let mut v = vec![0.0; 10_000];
        v[4321] = 7.0;
        let e = envelope(&v, 100);
        assert!(e.len() <= 100);
        assert!(e.contains(&(4321.0, 7.0)));
        assert_eq!(envelope(&[1.0, 2.0], 100), vec![(0.0, 1.0), (1.0, 2.0)]);
    }

    #[test]
    fn nice_steps() {
        assert_eq!(nice_step(10.0, 4.0), 5.0);
        assert_eq!(nice_step(0.3, 4.0), 0.1);
        assert_eq!(nice_step(265.0, 10.0), 50.0);
    }
}
