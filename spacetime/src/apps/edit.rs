//! Generic editing (Sec. 6, direct manipulation): a motion adapted to the
//! constraints of a JSON constraint file (documented in
//! `docs/constraints.md`, schema in `docs/constraints.schema.json`).
//!
//! ```json
//! {
//!   "coarsest_spacing": 8,
//!   "levels": 4,
//!   "constraints": [
//!     {"frames": [40, 60], "joint": "LeftHand", "offset": [0, 0, 5],
//!      "position": [10, 120, 30]},
//!     {"frame": 50, "joint": "Head", "below_height": 150}
//!   ]
//! }
//! ```

use std::ops::Range;

use glam::{DQuat, DVec3};
use serde::Deserialize;

use crate::fit::{FitOptions, FitReport, FrameConstraints, fit_motion};
use crate::ik::{BodyPoint, Constraint, ConstraintKind, DEFAULT_CONSTRAINT_WEIGHT, normalize_quat};
use crate::{Clip, Error, Skeleton, character_height};

#[derive(Debug, Deserialize)]
#[serde(deny_unknown_fields)]
struct RawFile {
    constraints: Vec<RawConstraint>,
    #[serde(default)]
    coarsest_spacing: Option<f64>,
    #[serde(default)]
    levels: Option<usize>,
}

#[derive(Debug, Deserialize)]
#[serde(deny_unknown_fields)]
struct RawConstraint {
    #[serde(default)]
    frame: Option<usize>,
    #[serde(default)]
    frames: Option<[usize; 2]>,
    joint: String,
    #[serde(default)]
    offset: Option<[f64; 3]>,
    #[serde(default)]
    position: Option<[f64; 3]>,
    #[serde(default)]
    orientation: Option<RawOrientation>,
    #[serde(default)]
    above_plane: Option<RawPlane>,
    #[serde(default)]
    below_height: Option<f64>,
    #[serde(default)]
    weight: Option<f64>,
    #[serde(default)]
    contact: Option<bool>,
}

#[derive(Debug, Deserialize)]
#[serde(deny_unknown_fields)]
struct RawOrientation {
    #[serde(default)]
    quat: Option<[f64; 4]>,
    #[serde(default)]
    euler_deg: Option<[f64; 3]>,
    #[serde(default)]
    order: Option<String>,
}

#[derive(Debug, Deserialize)]
#[serde(deny_unknown_fields)]
struct RawPlane {
    normal: [f64; 3],
    distance: f64,
}

/// What one constraint of a file asks, in world coordinates and units.
#[derive(Clone, Copy, Debug, PartialEq)]
pub enum EditTarget {
    /// The point is at this position.
    Position(DVec3),
    /// The joint's world orientation (local to world) is this.
    Orientation(DQuat),
    /// The point stays on or above the plane `n · p ≥ distance`.
    AbovePlane {
        /// The plane's normal (not necessarily unit).
        normal: DVec3,
        /// Its distance term.
        distance: f64,
    },
    /// The point stays at or below this height.
    BelowHeight(f64),
}

/// One validated constraint of a constraint file.
#[derive(Clone, Debug, PartialEq)]
pub struct EditConstraint {
    /// Its frames (end exclusive), within the clip.
    pub frames: Range<usize>,
    /// The joint's name, as in the file.
    pub joint_name: String,
    /// The constrained point: the joint, or a point in its frame.
    pub point: BodyPoint,
    /// What is asked.
    pub target: EditTarget,
    /// The penalty weight (default [`DEFAULT_CONSTRAINT_WEIGHT`]).
    pub weight: f64,
    /// Whether it is a ground contact (drives the initial-guess root
    /// shift).
    pub contact: bool,
}

/// A parsed and validated constraint file: the constraints and the fit
/// options it sets.
#[derive(Clone, Debug)]
pub struct EditSpec {
    /// The constraints, in file order.
    pub constraints: Vec<EditConstraint>,
    /// The fitter's options: the defaults with the file's
    /// `coarsest_spacing` and `levels`.
    pub fit: FitOptions,
}

/// The rotation of Euler angles (radians) composed intrinsically in the
/// order named, as BVH channels are: `"ZXY"` is `Rz·Rx·Ry`.
fn euler(order: &str, a: [f64; 3]) -> Option<DQuat> {
    let axis = |c: char, v: f64| match c {
        'X' => Some(DQuat::from_rotation_x(v)),
        'Y' => Some(DQuat::from_rotation_y(v)),
        'Z' => Some(DQuat::from_rotation_z(v)),
        _ => None,
    };
    let chars: Vec<char> = order.chars().map(|c| c.to_ascii_uppercase()).collect();
    if chars.len() != 3 || chars[0] == chars[1] || chars[1] == chars[2] || chars[0] == chars[2] {
        return None;
    }
    Some(axis(chars[0], a[0])? * axis(chars[1], a[1])? * axis(chars[2], a[2])?)
}

impl EditSpec {
    /// Parses a constraint file and validates it against `skeleton` and a
    /// clip of `frames` frames. `file` names the source in errors.
    ///
    /// # Errors
    /// [`Error::Parse`] with line and column for malformed JSON, an unknown
    /// field or a value of the wrong type; [`Error::InvalidArgument`]
    /// naming the constraint (index from 0) and joint for an unknown
    /// joint, a frame range outside the clip, a missing or doubled frame
    /// or target, or a non-finite number.
    pub fn from_json_str(
        json: &str,
        file: &str,
        skeleton: &Skeleton,
        frames: usize,
    ) -> Result<Self, Error> {
        let raw: RawFile = serde_json::from_str(json).map_err(|e| json_error(&e, file))?;
        let bad = |s: String| Error::InvalidArgument(format!("{file}: {s}"));
        let mut fit = FitOptions::default();
        if let Some(s) = raw.coarsest_spacing {
            if !(s.is_finite() && s > 0.0) {
                return Err(bad(format!(
                    "coarsest_spacing {s} is not a positive number of frames"
                )));
            }
            fit = fit.coarsest_spacing(s);
        }
        if let Some(l) = raw.levels {
            if !(1..=30).contains(&l) {
                return Err(bad(format!("levels {l}: use 1 to 30")));
            }
            fit = fit.levels(l);
        }
        if raw.constraints.is_empty() {
            return Err(bad("the file has no constraints".into()));
        }
        let mut constraints = Vec::with_capacity(raw.constraints.len());
        for (i, c) in raw.constraints.into_iter().enumerate() {
            let what = |s: String| bad(format!("constraint {i} (joint '{}'): {s}", c.joint));
            let joint = skeleton.find(&c.joint).ok_or_else(|| {
                what(format!(
                    "no joint named '{}' in the skeleton ({} joints, e.g. '{}')",
                    c.joint,
                    skeleton.len(),
                    skeleton.joint(0).name
                ))
            })?;
            let range = match (c.frame, c.frames) {
                (Some(f), None) => f..f.saturating_add(1),
                (None, Some([a, b])) => a..b,
                (Some(_), Some(_)) => {
                    return Err(what("give either \"frame\" or \"frames\", not both".into()));
                }
                (None, None) => {
                    return Err(what(
                        "missing \"frame\": f or \"frames\": [start, end]".into(),
                    ));
                }
            };
            if range.start >= range.end || range.end > frames {
                return Err(what(format!(
                    "frames {}..{} (end exclusive) are empty or outside the clip's frames 0..{frames}",
                    range.start, range.end
                )));
            }
            let offset = c.offset.map_or(DVec3::ZERO, DVec3::from_array);
            if !offset.is_finite() {
                return Err(what("offset is not finite".into()));
            }
            let mut targets = Vec::new();
            if let Some(p) = c.position {
                targets.push(EditTarget::Position(DVec3::from_array(p)));
            }
            if let Some(o) = &c.orientation {
                let q = match (o.quat, o.euler_deg) {
                    (Some(q), None) => {
                        if o.order.is_some() {
                            return Err(what(
                                "\"order\" goes with \"euler_deg\", not \"quat\"".into(),
                            ));
                        }
                        DQuat::from_xyzw(q[0], q[1], q[2], q[3])
                    }
                    (None, Some(e)) => {
                        let order = o.order.as_deref().unwrap_or("ZXY");
                        euler(order, e.map(f64::to_radians)).ok_or_else(|| {
                            what(format!(
                                "Euler order '{order}' is not three distinct axes of X, Y, Z"
                            ))
                        })?
                    }
                    _ => {
                        return Err(what(
                            "orientation needs exactly one of \"quat\" or \"euler_deg\"".into(),
                        ));
                    }
                };
                if !(q.is_finite() && q.length() > 1e-9) {
                    return Err(what(
                        "orientation is not finite or is the zero quaternion".into(),
                    ));
                }
                if c.offset.is_some() {
                    return Err(what(
                        "\"offset\" names a point; an orientation applies to the whole joint"
                            .into(),
                    ));
                }
                targets.push(EditTarget::Orientation(normalize_quat(q)));
            }
            if let Some(p) = &c.above_plane {
                let n = DVec3::from_array(p.normal);
                if !(n.is_finite() && n.length() > 1e-12 && p.distance.is_finite()) {
                    return Err(what(
                        "above_plane needs a finite non-zero normal and a finite distance".into(),
                    ));
                }
                targets.push(EditTarget::AbovePlane {
                    normal: DVec3::from_array(p.normal),
                    distance: p.distance,
                });
            }
            if let Some(hmax) = c.below_height {
                targets.push(EditTarget::BelowHeight(hmax));
            }
            let [target] = targets[..] else {
                return Err(what(format!(
                    "give exactly one of \"position\", \"orientation\", \"above_plane\", \"below_height\" (found {})",
                    targets.len()
                )));
            };
            let weight = c.weight.unwrap_or(DEFAULT_CONSTRAINT_WEIGHT);
            let point = BodyPoint::at(joint, offset);
            // Validate the numbers once, here, with the constraint's name.
            make(point, target, weight, false).map_err(|e| what(e.to_string()))?;
            constraints.push(EditConstraint {
                frames: range,
                joint_name: c.joint.clone(),
                point,
                target,
                weight,
                contact: c.contact.unwrap_or(false),
            });
        }
        Ok(Self { constraints, fit })
    }

    /// The constraints keyed by frame, for [`fit_motion`].
    ///
    /// # Errors
    /// Only for values that [`EditSpec::from_json_str`] already rejects.
    pub fn frame_constraints(&self) -> Result<FrameConstraints, Error> {
        let mut fc = FrameConstraints::new();
        for c in &self.constraints {
            fc.add_interval(c.frames.clone(), |_| {
                make(c.point, c.target, c.weight, c.contact)
            })?;
        }
        Ok(fc)
    }
}

/// A serde_json error as [`Error::Parse`] (its message without the
/// trailing "at line … column …", which the error carries in fields).
pub(crate) fn json_error(e: &serde_json::Error, file: &str) -> Error {
    let msg = e.to_string();
    let what = match msg.rfind(" at line ") {
        Some(i) => msg[..i].to_string(),
        None => msg,
    };
    Error::Parse {
        file: file.to_string(),
        line: e.line(),
        column: e.column(),
        what,
    }
}

fn make(
    point: BodyPoint,
    target: EditTarget,
    weight: f64,
    contact: bool,
) -> Result<Constraint, Error> {
    let kind = match target {
        EditTarget::Position(p) => ConstraintKind::Position {
            point,
            target_world: p,
        },
        EditTarget::Orientation(q) => ConstraintKind::Orientation {
            joint: point.joint,
            target_world: q,
        },
        EditTarget::AbovePlane { normal, distance } => ConstraintKind::AbovePlane {
            point,
            normal,
            distance,
        },
        EditTarget::BelowHeight(h) => ConstraintKind::BelowHeight {
            point,
            max_height: h,
        },
    };
    Ok(Constraint::with_weight(kind, weight)?.as_contact(contact))
}

/// Edits `clip` to meet `spec` ([`fit_motion`] with the file's options,
/// errors in % of [`character_height`]).
///
/// # Errors
/// The fitter's errors.
pub fn edit_clip(clip: &Clip, spec: &EditSpec) -> Result<(Clip, FitReport), Error> {
    let (sk, m) = (&clip.skeleton, &clip.motion);
    let h = character_height(sk, Some(m));
    let fc = spec.frame_constraints()?;
    let (motion, report) = fit_motion(sk, m, &fc, &[], h, &spec.fit)?;
    Ok((
        Clip {
            skeleton: sk.clone(),
            motion,
        },
        report,
    ))
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn euler_is_intrinsic_in_the_order_named() {
        let a = [0.3, -0.2, 0.5];
        let q = euler("ZXY", a).unwrap();
        let r = DQuat::from_rotation_z(0.3)
            * DQuat::from_rotation_x(-0.2)
            * DQuat::from_rotation_y(0.5);
        assert!(q.abs_diff_eq(r, 1e-14));
        assert!(euler("ZZY", a).is_none() && euler("AB", a).is_none());
    }

    #[test]
    fn pins_a_hand_on_the_example_walk() {
        let clip = crate::example_walk();
        let json = r#"{"levels": 4, "constraints": [
            {"frames": [30, 40], "joint": "LeftHand", "position": [0, 100, 30]}]}"#;
        let spec =
            EditSpec::from_json_str(json, "e.json", &clip.skeleton, clip.motion.len()).unwrap();
        let (out, report) = edit_clip(&clip, &spec).unwrap();
        assert!(report.final_max_error_percent() < 2.0, "{report:?}");
        assert_eq!(out.motion.len(), clip.motion.len());
    }
}
