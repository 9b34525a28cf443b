//! Views: world points (Y up) to 2-D view coordinates (u right, v up).

use glam::{DVec2, DVec3};

use crate::Error;

/// The direction a figure is looked at from. Every view is set from the
/// clip's **heading** ([`crate::render::travel_heading`]): the principal
/// direction of the root's horizontal path, or, when the root hardly
/// travels, the way the figure faces. So the side view of a walk shows
/// its profile whichever world axis it walks along.
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq)]
pub enum View {
    /// Orthographic, looking horizontally across the heading: the heading
    /// to the right (a walk goes left to right), Y up. The profile of the
    /// figure.
    #[default]
    Side,
    /// Orthographic, looking along the heading against it, from ahead of
    /// the figure: it faces the camera, Y up.
    Front,
    /// Orthographic from above, looking down −Y: the heading to the
    /// right.
    Top,
    /// A perspective camera placed ahead of and to the right of the
    /// figure's path (by its heading), a little above it, looking at the
    /// middle of it.
    Perspective,
}

impl View {
    /// Parses `side`, `front`, `top` or `persp`.
    ///
    /// # Errors
    /// An argument error ([`Error::is_argument`]) for any other name.
    pub fn from_name(s: &str) -> Result<View, Error> {
        match s.to_ascii_lowercase().as_str() {
            "side" => Ok(View::Side),
            "front" => Ok(View::Front),
            "top" => Ok(View::Top),
            "persp" | "perspective" => Ok(View::Perspective),
            _ => Err(Error::Syntax {
                text: s.to_string(),
                what: format!("unknown view '{s}' (expected side, front, top or persp)"),
            }),
        }
    }

    /// Whether the view looks horizontally with Y up on the screen (so
    /// the ground shows as a profile line).
    #[must_use]
    pub fn is_elevation(self) -> bool {
        matches!(self, View::Side | View::Front)
    }
}

/// A camera: an orthonormal basis and, for perspective, an eye point; the
/// one [`crate::render::render_still`] and
/// [`crate::render::render_animation`] draw with
/// ([`crate::render::scene_camera`]).
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Camera {
    right: DVec3,
    up: DVec3,
    forward: DVec3,
    eye: Option<DVec3>,
}

impl Camera {
    /// The camera of `view` for a scene whose drawn points have bounding
    /// box `lo..hi` (world) and whose heading is `heading` (world, unit,
    /// horizontal).
    pub(crate) fn new(view: View, lo: DVec3, hi: DVec3, heading: DVec3) -> Camera {
        let ahead = {
            let t = heading.with_y(0.0);
            if t.length() > 1e-12 {
                t.normalize()
            } else {
                DVec3::X
            }
        };
        let ortho = |right: DVec3, up: DVec3, forward: DVec3| Camera {
            right,
            up,
            forward,
            eye: None,
        };
        match view {
            View::Side => ortho(ahead, DVec3::Y, DVec3::Y.cross(ahead)),
            View::Front => ortho((-ahead).cross(DVec3::Y), DVec3::Y, -ahead),
            View::Top => ortho(ahead, DVec3::Y.cross(ahead), DVec3::NEG_Y),
            View::Perspective => {
                let center = 0.5 * (lo + hi);
                let radius = (0.5 * (hi - lo).length()).max(1e-9);
                // The figure's right when facing `ahead` with Y up.
                let right_of_path = ahead.cross(DVec3::Y);
                let dir = (ahead + right_of_path + 0.5 * DVec3::Y).normalize();
                let eye = center + 2.8 * radius * dir;
                let forward = (center - eye).normalize();
                let right = forward.cross(DVec3::Y).normalize();
                let up = right.cross(forward);
                Camera {
                    right,
                    up,
                    forward,
                    eye: Some(eye),
                }
            }
        }
    }

    /// Screen right, world, unit length.
    #[must_use]
    pub fn right(&self) -> DVec3 {
        self.right
    }

    /// Screen up, world, unit length.
    #[must_use]
    pub fn up(&self) -> DVec3 {
        self.up
    }

    /// The looking direction (into the screen), world, unit length.
    #[must_use]
    pub fn forward(&self) -> DVec3 {
        self.forward
    }

    /// The eye, world; `None` for an orthographic view.
    #[must_use]
    pub fn eye(&self) -> Option<DVec3> {
        self.eye
    }

    /// The view coordinates `(u, v)` of `p` (world; u right, v up; world
    /// units for an orthographic view, the tangent of the angle off the
    /// axis for perspective), or `None` behind a perspective camera.
    #[must_use]
    pub fn project(&self, p: DVec3) -> Option<DVec2> {
        match self.eye {
            None => Some(DVec2::new(p.dot(self.right), p.dot(self.up))),
            Some(eye) => {
                let q = p - eye;
                let z = q.dot(self.forward);
                (z > 1e-9).then(|| DVec2::new(q.dot(self.right) / z, q.dot(self.up) / z))
            }
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn views_follow_the_heading() {
        // Heading +X: the classic side view, X right, Y up.
        let c = Camera::new(View::Side, DVec3::ZERO, DVec3::ONE, DVec3::X);
        let p = c.project(DVec3::new(2.0, 3.0, 5.0)).unwrap_or_default();
        assert_eq!((p.x, p.y), (2.0, 3.0));
        assert_eq!(c.forward(), DVec3::NEG_Z);
        // Heading +Z: the side view puts Z to the right, the front view
        // looks back along −Z at the figure's front, its left (+X) on
        // the screen's right.
        let c = Camera::new(View::Side, DVec3::ZERO, DVec3::ONE, DVec3::Z);
        let p = c.project(DVec3::new(2.0, 3.0, 5.0)).unwrap_or_default();
        assert_eq!((p.x, p.y), (5.0, 3.0));
        let f = Camera::new(View::Front, DVec3::ZERO, DVec3::ONE, DVec3::Z);
        assert_eq!(f.forward(), DVec3::NEG_Z);
        let p = f.project(DVec3::new(2.0, 3.0, 5.0)).unwrap_or_default();
        assert_eq!((p.x, p.y), (2.0, 3.0));
        // Top: the heading to the right, looking down; every basis is
        // right-handed (right × up = −forward).
        let t = Camera::new(View::Top, DVec3::ZERO, DVec3::ONE, DVec3::Z);
        assert_eq!(t.right(), DVec3::Z);
        for cam in [c, f, t] {
            let e = cam.right().cross(cam.up()) + cam.forward();
            assert!(e.length() < 1e-12, "{cam:?}");
        }
    }

    #[test]
    fn perspective_keeps_up_up_and_sees_the_centre() {
        let lo = DVec3::new(-1.0, 0.0, -1.0);
        let hi = DVec3::new(1.0, 2.0, 5.0);
        let c = Camera::new(View::Perspective, lo, hi, DVec3::Z);
        let centre = c.project(0.5 * (lo + hi)).unwrap_or(DVec2::splat(9.0));
        assert!(centre.length() < 1e-9, "{centre}");
        let a = c.project(DVec3::new(0.0, 0.0, 2.0)).unwrap_or_default();
        let b = c.project(DVec3::new(0.0, 2.0, 2.0)).unwrap_or_default();
        assert!(b.y > a.y, "higher points are higher on screen: {a} {b}");
        assert!(View::from_name("sideways").is_err());
    }
}
