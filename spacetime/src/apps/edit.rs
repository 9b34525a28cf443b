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

use crate::feet::{Ground, HoldOptions, Placement, add_placed_contact_holds};
use crate::fit::{FitOptions, FitReport, FrameConstraints, fit_motion};
use crate::ik::{
    BodyPoint, Constraint, ConstraintKind, DEFAULT_CONSTRAINT_WEIGHT, HumanoidLimitOptions,
    limits_for, normalize_quat,
};
use crate::{
    Clip, Error, Foot, FootPointKind, HumanoidMap, Skeleton, TravelJoint, character_height,
};

#[derive(Debug, Deserialize)]
#[serde(deny_unknown_fields)]
struct RawFile {
    constraints: Vec<RawConstraint>,
    #[serde(default)]
    coarsest_spacing: Option<f64>,
    #[serde(default)]
    levels: Option<usize>,
    #[serde(default)]
    feet: Option<RawFeet>,
}

/// Per foot name, per point name, frame ranges `[start, end]`.
type RawContacts =
    std::collections::BTreeMap<String, std::collections::BTreeMap<String, Vec<[usize; 2]>>>;

/// `"feet": {"hold": true, "contacts": {"left": {"heel": [[a, b]]}}}`.
#[derive(Debug, Deserialize)]
#[serde(deny_unknown_fields)]
struct RawFeet {
    #[serde(default)]
    hold: Option<bool>,
    #[serde(default)]
    contacts: Option<RawContacts>,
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

/// A contact override of a constraint file: a foot point's contact
/// intervals, replacing the detected ones.
pub type ContactOverride = (Foot, FootPointKind, Vec<Range<usize>>);

/// A parsed and validated constraint file: the constraints and the fit
/// options it sets.
#[derive(Clone, Debug)]
pub struct EditSpec {
    /// The constraints, in file order.
    pub constraints: Vec<EditConstraint>,
    /// The fitter's options: the defaults with the file's
    /// `coarsest_spacing` and `levels`.
    pub fit: FitOptions,
    /// The joint limits of the fit: the humanoid limits measured on the
    /// clip ([`humanoid_limits`](crate::ik::humanoid_limits), default
    /// options); `None`: no limits.
    pub limits: Option<HumanoidLimitOptions>,
    /// Hold the planted feet where the clip has them (the file's
    /// `"feet": {"hold": …}`, default on): through every contact the foot
    /// follows the clip's own foot, eased in and out
    /// ([`HoldOptions::anchor`] off, so frames the edit does not reach stay
    /// as they are); a foot lets go at the frames where a constraint of
    /// the file acts on a joint of its leg.
    pub hold_feet: bool,
    /// Contact intervals that replace the detected ones (the file's
    /// `"feet": {"contacts": …}`): per foot and point, frames `start..end`.
    pub contact_overrides: Vec<ContactOverride>,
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
    /// field or a value of the wrong type; an argument error ([`Error::is_argument`])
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
        let bad = |s: String| Error::InFile {
            file: file.to_string(),
            what: s,
        };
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
            constraints.push(constraint_of(&c, skeleton, frames, &what)?);
        }
        let (hold_feet, contact_overrides) = match raw.feet {
            None => (true, Vec::new()),
            Some(feet) => (
                feet.hold.unwrap_or(true),
                contact_overrides_of(feet.contacts.unwrap_or_default(), frames, &bad)?,
            ),
        };
        Ok(Self {
            constraints,
            fit,
            limits: Some(HumanoidLimitOptions::default()),
            hold_feet,
            contact_overrides,
        })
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
/// errors in % of [`character_height`]). The travel stays on the joint that
/// carried it ([`TravelJoint::carry`]: a still root stays still).
///
/// # Errors
/// The fitter's errors.
pub fn edit_clip(clip: &Clip, spec: &EditSpec) -> Result<(Clip, FitReport), Error> {
    let (sk, m) = (&clip.skeleton, &clip.motion);
    let h = character_height(sk, Some(m));
    let fc = spec.frame_constraints()?;
    let map = spec.fit.humanoid_map(sk);
    let limits = limits_for(sk, m, &map, spec.limits.as_ref())?;
    let fc = if spec.hold_feet
        && map.limb(Foot::Left.leg()).is_some()
        && map.limb(Foot::Right.leg()).is_some()
    {
        with_feet_held(sk, m, &map, h, spec, fc)?
    } else {
        fc
    };
    let (motion, report) = fit_motion(sk, m, &fc, &limits, h, &spec.fit)?;
    let motion = TravelJoint::detect(sk, m, h).carry(sk, &motion)?;
    Ok((
        Clip {
            skeleton: sk.clone(),
            motion,
        },
        report,
    ))
}

/// `fc` with the feet held where the clip has them (the detected contacts,
/// those the spec overrides replaced): each foot follows the clip's own
/// through its contacts ([`crate::feet`], no anchors, no ground
/// inequalities, so what the edit does not reach stays), left out at the
/// frames where `fc` constrains a joint of that leg.
fn with_feet_held(
    sk: &Skeleton,
    m: &crate::Motion,
    map: &HumanoidMap,
    h: f64,
    spec: &EditSpec,
    mut fc: FrameConstraints,
) -> Result<FrameConstraints, Error> {
    let mut contacts =
        crate::detect_contacts_with_height(sk, m, map, h, &crate::ContactOptions::default())?;
    for (foot, kind, ranges) in &spec.contact_overrides {
        contacts
            .override_point(*foot, *kind, ranges.clone())
            .map_err(|e| Error::InFile {
                file: "feet.contacts".into(),
                what: e,
            })?;
    }
    let mut holds = FrameConstraints::new();
    let worlds = crate::feet::all_worlds(sk, m);
    add_placed_contact_holds(
        &mut holds,
        m,
        &worlds,
        &contacts,
        &Ground::Flat(contacts.floor),
        &HoldOptions {
            anchor: false,
            keep_above: false,
            ..HoldOptions::default()
        },
        &|_, _| Placement {
            rotation: DQuat::IDENTITY,
            from: DVec3::ZERO,
            to: DVec3::ZERO,
        },
    )?;
    let in_leg = |foot: Foot, j: usize| {
        map.limb(foot.leg())
            .is_some_and(|l| sk.is_ancestor_or_self(l.upper(), j))
    };
    let frames: Vec<usize> = holds.frames().collect();
    for f in frames {
        let held: Vec<Constraint> = holds
            .at(f)
            .iter()
            .filter(|c| {
                Foot::BOTH.into_iter().any(|foot| {
                    in_leg(foot, c.joint()) && !fc.at(f).iter().any(|u| in_leg(foot, u.joint()))
                })
            })
            .cloned()
            .collect();
        for c in held {
            fc.add(f, c);
        }
    }
    Ok(fc)
}

/// One constraint of a constraint file, checked against the skeleton and
/// the clip's `frames`; `what` turns a message into the error naming the
/// constraint.
fn constraint_of(
    c: &RawConstraint,
    skeleton: &Skeleton,
    frames: usize,
    what: &impl Fn(String) -> Error,
) -> Result<EditConstraint, Error> {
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
                "\"offset\" names a point; an orientation applies to the whole joint".into(),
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
    Ok(EditConstraint {
        frames: range,
        joint_name: c.joint.clone(),
        point,
        target,
        weight,
        contact: c.contact.unwrap_or(false),
    })
}

/// The `feet.contacts` overrides of a constraint file: per foot and point,
/// sorted, non-overlapping frame ranges inside the clip's `frames`; `bad`
/// turns a message into the error naming the file.
fn contact_overrides_of(
    contacts: RawContacts,
    frames: usize,
    bad: &impl Fn(String) -> Error,
) -> Result<Vec<ContactOverride>, Error> {
    let mut overrides = Vec::new();
    for (foot_name, points) in contacts {
        let foot = match foot_name.as_str() {
            "left" => Foot::Left,
            "right" => Foot::Right,
            other => {
                return Err(bad(format!(
                    "feet.contacts: '{other}' is not a foot (\"left\" or \"right\")"
                )));
            }
        };
        for (kind_name, ranges) in points {
            let Some(kind) = FootPointKind::ALL
                .into_iter()
                .find(|k| k.name() == kind_name)
            else {
                return Err(bad(format!(
                    "feet.contacts.{foot_name}: '{kind_name}' is not a foot point (\"heel\", \"ball\" or \"tip\")"
                )));
            };
            let mut rs: Vec<Range<usize>> = Vec::with_capacity(ranges.len());
            for [a, b] in ranges {
                if a >= b || b > frames {
                    return Err(bad(format!(
                        "feet.contacts.{foot_name}.{kind_name}: [{a}, {b}] is not a non-empty range inside the clip's {frames} frames"
                    )));
                }
                rs.push(a..b);
            }
            rs.sort_by_key(|r| r.start);
            if let Some(w) = rs.windows(2).find(|w| w[1].start < w[0].end) {
                return Err(bad(format!(
                    "feet.contacts.{foot_name}.{kind_name}: [{}, {}] overlaps [{}, {}]",
                    w[0].start, w[0].end, w[1].start, w[1].end
                )));
            }
            overrides.push((foot, kind, rs));
        }
    }
    Ok(overrides)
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
        // The goal is 44 % of the height from the hand: only a body whose
        // feet may go along reaches it.
        let json = r#"{"levels": 4, "feet": {"hold": false}, "constraints": [
            {"frames": [30, 40], "joint": "LeftHand", "position": [0, 100, 30]}]}"#;
        let spec =
            EditSpec::from_json_str(json, "e.json", &clip.skeleton, clip.motion.len()).unwrap();
        let (out, report) = edit_clip(&clip, &spec).unwrap();
        assert!(report.final_max_error_percent() < 2.0, "{report:?}");
        assert_eq!(out.motion.len(), clip.motion.len());
    }

    /// A hand dragged far moves the body; the planted feet stay where the
    /// clip has them unless the file lets them go.
    #[test]
    fn a_dragged_hand_leaves_the_feet_planted() {
        let clip = crate::example_walk();
        let (sk, n) = (&clip.skeleton, clip.motion.len());
        let h = character_height(sk, Some(&clip.motion));
        let hand = sk.find("LeftHand").unwrap();
        let w = crate::forward_kinematics(
            sk,
            clip.motion.pose(120),
            clip.motion.frame_translations(120),
        );
        let goal = w[hand].position_world + DVec3::new(0.3 * h, -0.25 * h, 0.2 * h);
        let file = |feet: &str| {
            format!(
                r#"{{{feet} "constraints": [{{"frames": [110, 130], "joint": "LeftHand", "position": [{}, {}, {}]}}]}}"#,
                goal.x, goal.y, goal.z
            )
        };
        let q = crate::quality::QualityOptions::default();
        let slide = |feet: &str| {
            let spec = EditSpec::from_json_str(&file(feet), "e.json", sk, n).unwrap();
            let (out, _) = edit_clip(&clip, &spec).unwrap();
            let r = crate::quality::measure_quality(&clip, &out, None, &q).unwrap();
            r.points
                .iter()
                .filter_map(|p| p.slide_beyond.as_ref().map(|s| s.percent))
                .fold(f64::NEG_INFINITY, f64::max)
        };
        let (held, free) = (slide(""), slide(r#""feet": {"hold": false},"#));
        assert!(held < 0.5, "held feet slide {held} %");
        assert!(free > held + 1.0, "free feet {free} %, held {held} %");
    }

    #[test]
    fn contact_overrides_are_checked() {
        let clip = crate::example_walk();
        let (sk, n) = (&clip.skeleton, clip.motion.len());
        let file = |feet: &str| {
            format!(
                r#"{{"feet": {feet}, "constraints": [{{"frame": 3, "joint": "LeftHand", "below_height": 1000}}]}}"#
            )
        };
        let ok = EditSpec::from_json_str(
            &file(r#"{"contacts": {"left": {"heel": [[20, 10], [0, 5]]}}}"#),
            "e.json",
            sk,
            n,
        );
        assert!(ok.unwrap_err().to_string().contains("[20, 10]"));
        for (bad, says) in [
            (
                r#"{"contacts": {"middle": {"heel": [[0, 5]]}}}"#,
                "'middle' is not a foot",
            ),
            (
                r#"{"contacts": {"left": {"toe": [[0, 5]]}}}"#,
                "'toe' is not a foot point",
            ),
            (
                r#"{"contacts": {"left": {"heel": [[0, 5], [3, 9]]}}}"#,
                "overlaps",
            ),
            (
                r#"{"contacts": {"left": {"heel": [[0, 100000]]}}}"#,
                "inside the clip",
            ),
            (r#"{"hold": 3}"#, "e.json:1:"),
        ] {
            let e = EditSpec::from_json_str(&file(bad), "e.json", sk, n).unwrap_err();
            assert!(e.to_string().contains(says), "{bad}: {e}");
        }
        // An override replaces the detected intervals: no heel contact on
        // the left foot, so its foot contacts are the ball's and tip's.
        let spec = EditSpec::from_json_str(
            &file(r#"{"contacts": {"left": {"heel": []}}}"#),
            "e.json",
            sk,
            n,
        )
        .unwrap();
        assert_eq!(spec.contact_overrides.len(), 1);
        assert!(spec.hold_feet);
        let map = HumanoidMap::detect(sk);
        let mut c =
            crate::detect_contacts(sk, &clip.motion, &map, &crate::ContactOptions::default())
                .unwrap();
        let (foot, kind, ranges) = spec.contact_overrides[0].clone();
        c.override_point(foot, kind, ranges).unwrap();
        assert!(c.left.heel.is_empty());
        assert!(
            c.left
                .point(FootPointKind::Heel)
                .unwrap()
                .intervals
                .is_empty()
        );
        assert!(!c.left.foot.is_empty());
        assert!(edit_clip(&clip, &spec).is_ok());
    }
}
