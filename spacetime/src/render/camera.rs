//! Views: world points (Y up) to 2-D view coordinates (u right, v up).

use glam::{DVec2, DVec3};

use crate::Error;

/// The direction a figure is looked at from.
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq)]
pub enum View {
    /// Orthographic, looking along −Z: world X to the right, Y up.
    #[default]
    Side,
    /// Orthographic, looking along −X from the +X side: world Z to the
    /// left, Y up (the profile of a walk along Z).
    Front,
    /// Orthographic from above, looking down −Y: X to the right, −Z up.
    Top,
    /// A perspective camera placed in front of and to the right of the
    /// figure's path, a little above it, looking at the middle of it.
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

/// A camera: an orthonormal basis and, for perspective, an eye point.
#[derive(Clone, Copy, Debug, PartialEq)]
pub(crate) struct Camera {
    /// Screen right, world.
    pub(crate) right: DVec3,
    /// Screen up, world.
    pub(crate) up: DVec3,
    /// The looking direction, world.
    pub(crate) forward: DVec3,
    /// The eye (perspective only).
    eye: Option<DVec3>,
}

impl Camera {
    /// The camera of `view` for a scene whose drawn points have bounding
    /// box `lo..hi` and whose root travels along `travel` (world, XZ).
    pub(crate) fn new(view: View, lo: DVec3, hi: DVec3, travel: DVec3) -> Camera {
        let ortho = |right: DVec3, up: DVec3, forward: DVec3| Camera {
            right,
            up,
            forward,
            eye: None,
        };
        match view {
            View::Side => ortho(DVec3::X, DVec3::Y, DVec3::NEG_Z),
            View::Front => ortho(DVec3::NEG_Z, DVec3::Y, DVec3::NEG_X),
            View::Top => ortho(DVec3::X, DVec3::NEG_Z, DVec3::NEG_Y),
            View::Perspective => {
                let center = 0.5 * (lo + hi);
                let radius = (0.5 * (hi - lo).length()).max(1e-9);
                let t = DVec3::new(travel.x, 0.0, travel.z);
                let ahead = if t.length() > 1e-9 * radius {
                    t.normalize()
                } else {
                    DVec3::Z
                };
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

    /// The view coordinates `(u, v)` of `p` (u right, v up), or `None`
    /// behind a perspective camera.
    pub(crate) fn project(&self, p: DVec3) -> Option<DVec2> {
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
    fn side_view_is_x_right_y_up() {
        let c = Camera::new(View::Side, DVec3::ZERO, DVec3::ONE, DVec3::ZERO);
        let p = c.project(DVec3::new(2.0, 3.0, 5.0)).unwrap_or_default();
        assert_eq!((p.x, p.y), (2.0, 3.0));
        let f = Camera::new(View::Front, DVec3::ZERO, DVec3::ONE, DVec3::ZERO);
        let p = f.project(DVec3::new(2.0, 3.0, 5.0)).unwrap_or_default();
        assert_eq!((p.x, p.y), (-5.0, 3.0));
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
