//! Figures as SVG text: one element per shape, its role as `class`.

use std::fmt::Write;

use crate::render::font;
use crate::render::{Figure, Shape};

fn esc(s: &str) -> String {
    s.replace('&', "&amp;")
        .replace('<', "&lt;")
        .replace('>', "&gt;")
        .replace('"', "&quot;")
}

fn ok(v: f32) -> bool {
    v.is_finite() && v.abs() < 1e7
}

/// `figure` as a standalone SVG document (`<svg …>` first, no XML
/// prologue). Bones are `<line class="bone" …/>`, joints and contact
/// marks `<circle>`, ground and plot series `<polyline>`, labels,
/// frame numbers and the legend's names `<text>` (DejaVu Sans by name,
/// the font the PNG backend embeds). Shapes with non-finite coordinates are left out.
#[must_use]
pub fn to_svg(figure: &Figure) -> String {
    let mut s = String::new();
    let (w, h) = (figure.width, figure.height);
    // Writing to a String cannot fail.
    let _ = writeln!(
        s,
        r#"<svg xmlns="http://www.w3.org/2000/svg" width="{w}" height="{h}" viewBox="0 0 {w} {h}">"#
    );
    let _ = writeln!(
        s,
        r#"<rect width="{w}" height="{h}" fill="{}"/>"#,
        figure.background.to_hex()
    );
    for shape in &figure.shapes {
        match shape {
            Shape::Line {
                a,
                b,
                color,
                width,
                dash,
                role,
            } => {
                if !(ok(a.0) && ok(a.1) && ok(b.0) && ok(b.1)) {
                    continue;
                }
                let d = dash.map_or(String::new(), |d| format!(r#" stroke-dasharray="{d:.1}""#));
                let _ = writeln!(
                    s,
                    r#"<line class="{}" x1="{:.2}" y1="{:.2}" x2="{:.2}" y2="{:.2}" stroke="{}" stroke-width="{:.2}" stroke-linecap="round"{d}/>"#,
                    role.name(),
                    a.0,
                    a.1,
                    b.0,
                    b.1,
                    color.to_hex(),
                    width
                );
            }
            Shape::Polyline {
                points,
                color,
                width,
                dash,
                role,
            } => {
                let pts: Vec<String> = points
                    .iter()
                    .filter(|p| ok(p.0) && ok(p.1))
                    .map(|p| format!("{:.2},{:.2}", p.0, p.1))
                    .collect();
                if pts.len() < 2 {
                    continue;
                }
                let d = dash.map_or(String::new(), |d| format!(r#" stroke-dasharray="{d:.1}""#));
                let _ = writeln!(
                    s,
                    r#"<polyline class="{}" points="{}" fill="none" stroke="{}" stroke-width="{:.2}" stroke-linejoin="round"{d}/>"#,
                    role.name(),
                    pts.join(" "),
                    color.to_hex(),
                    width
                );
            }
            Shape::Dot { c, r, color, role } => {
                if !(ok(c.0) && ok(c.1)) {
                    continue;
                }
                let _ = writeln!(
                    s,
                    r#"<circle class="{}" cx="{:.2}" cy="{:.2}" r="{:.2}" fill="{}"/>"#,
                    role.name(),
                    c.0,
                    c.1,
                    r,
                    color.to_hex()
                );
            }
            Shape::Text {
                at,
                text,
                size,
                color,
                anchor,
                role,
            } => {
                if !(ok(at.0) && ok(at.1) && ok(*size)) {
                    continue;
                }
                let _ = writeln!(
                    s,
                    r#"<text class="{}" x="{:.2}" y="{:.2}" font-family="{}" font-size="{:.2}" text-anchor="{}" fill="{}">{}</text>"#,
                    role.name(),
                    at.0,
                    at.1,
                    font::FAMILY,
                    size / font::CAP_HEIGHT,
                    anchor.name(),
                    color.to_hex(),
                    esc(text)
                );
            }
        }
    }
    s.push_str("</svg>\n");
    s
}
