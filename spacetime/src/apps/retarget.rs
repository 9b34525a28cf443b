//! Retargeting (Sec. 6): a clip moved onto a character with other
//! proportions, feet kept planted and the stride scaled by leg length.
//!
//! # Method
//!
//! 1. **The target skeleton** is another rig's hierarchy
//!    ([`RetargetTarget::Skeleton`]) or the source skeleton with per-part
//!    scale factors ([`RetargetTarget::Scale`], parts found through the
//!    [`HumanoidMap`]).
//! 2. **Joint matching** ([`JointMatch`]), in order of priority: an
//!    explicit mapping ([`JointMapping`], source name → target name); the
//!    humanoid parts of both rigs (pelvis, limb chains upper/middle/lower/
//!    end, neck, head, chest; spine joints by their relative position along
//!    the spine); equal names, for joints neither of those used. Target
//!    joints left unmatched keep identity local rotations and are reported.
//! 3. **Rest-pose correction.** At rest every BVH joint's world rotation is
//!    the identity, so two rigs differ at rest only in where their bones
//!    point. Per matched pair `(s, t)` a rotation `A_t` (world space, at
//!    rest) maps the source's rest bone direction `d_s` onto the target's
//!    `d_t`: `A_t·d_s = d_t`. `d` points from the joint to its nearest
//!    matched descendant pair with non-zero bones on both sides (else to
//!    the End Site). For the pelvis and the chest `A_t` is the rotation
//!    between two-vector frames (up to the head; right hip → left hip,
//!    right shoulder → left shoulder), which fixes the twist as well; for
//!    the other joints it is the shortest arc from `A_parent·d_s` to `d_t`
//!    composed after `A_parent`, so the twist about the bone follows the
//!    parent's; a joint without a direction takes `A_parent`. The target's
//!    world rotation at every frame is then `R_t = R_s·A_t⁻¹`, so each
//!    target bone points where the source bone points
//!    (`R_t·d_t = R_s·d_s`); in local terms the source's local rotation is
//!    conjugated, `q_t = A_parent·q_s·A_t⁻¹`. For a scaled copy of the
//!    source every `A` is the identity and the local rotations are copied.
//! 4. **Feet** ([`crate::Contacts`] detected on the source) stay planted
//!    where the source's were, with the stride scaled by the leg-length
//!    ratio `r` (target hip–knee–ankle length over the source's, at rest):
//!    through each contact the target ankle is constrained in position —
//!    the source ankle's horizontal position scaled by `r` about the source
//!    pelvis's position at frame 0, its height above the source's planted
//!    ankle height scaled by `r` above the target's — and in world
//!    orientation (the corrected source ankle's): that is the foot's free
//!    trajectory. Each foot point (heel, ball, tip of the target's foot,
//!    their clearances the source's scaled by the feet's size ratio) is
//!    then held through its own contacts where it is stillest, eased in
//!    and out, a pivoting ball or tip let go, every point kept above the
//!    target's floor ([`crate::feet`]), so nothing slides where the
//!    capture's foot was still (captured feet slide 1.5–2.7 % of the
//!    height in the shared clips) and captured pivots stay. The
//!    target's planted ankle height is the source's less the source foot's
//!    ankle-to-sole drop plus the target foot's, both measured in the
//!    transferred poses at the middle frames of the heel contacts, so the
//!    target's foot stands on the source's ground.
//! 5. **Initial guess.** The root placed so that the target's mid-hip
//!    point follows the source's scaled the same way, so every hip–ankle
//!    vector starts as `r` times the source's.
//! 6. **Hands** may be pinned over frame intervals to the source wrist's
//!    world positions ([`RetargetOptions::pin_hand`]): grasps held in place.
//! 7. [`fit_motion`] adapts the motion level by level.
//! 8. **Travel** stays on the joint that carries it ([`TravelJoint`]): on
//!    most rigs the root, but a rig may keep its root still and carry the
//!    walk on a child with position channels (Bandai's `joint_Root` and
//!    `Hips`). The fitter displaces only the root position, so the fitted
//!    motion is rewritten ([`TravelJoint::carry`]) with the joints above
//!    the travel joint at their still values and the travel joint's
//!    translation and rotation holding the rest; every joint's world
//!    transform is the fit's. For a scaled copy the travel joint and the
//!    root's still values are the source's; for another rig it is the
//!    target joint matched to the source's travel joint when that joint
//!    can carry it (six channels, hanging from the root through joints
//!    with one child each), its chain held at rest, else the target's
//!    root.

use std::collections::BTreeMap;
use std::ops::Range;

use glam::{DQuat, DVec3};
use quatmap::Pose;
use serde::Serialize;

use crate::feet::{FitFoot, Ground, HoldOptions, HoldProblem, Placement, add_contact_holds};
use crate::fit::{FitOptions, FitReport, FrameConstraints, fit_motion};
use crate::humanoid::rest_positions;
use crate::ik::{BodyPoint, Constraint, HumanoidLimitOptions, limits_for};
use crate::{
    Clip, ContactOptions, Error, Foot, HumanoidMap, HumanoidNames, LimbId, Motion, Skeleton,
    TravelJoint, character_height, detect_contacts_with_height, foot_points,
    forward_kinematics_into,
};

/// Per-part scale factors for [`RetargetTarget::Scale`]; 1 leaves a part
/// as it is.
///
/// A bone belongs to the part of the joint it ends at: `legs` are the
/// bones below each hip joint (thigh, shin, foot, toes), `arms` those below
/// each shoulder joint (upper arm, forearm, hand, fingers), `head` the neck
/// bone and those below the neck, `spine` every other bone (pelvis, spine,
/// the hip and collar offsets). `all` multiplies every bone, after the
/// part's factor.
#[derive(Clone, Copy, Debug, PartialEq, Serialize)]
pub struct PartScales {
    /// Every bone.
    pub all: f64,
    /// The legs below the hip joints.
    pub legs: f64,
    /// The arms below the shoulder joints.
    pub arms: f64,
    /// The torso.
    pub spine: f64,
    /// The neck and head.
    pub head: f64,
}

impl Default for PartScales {
    fn default() -> Self {
        Self {
            all: 1.0,
            legs: 1.0,
            arms: 1.0,
            spine: 1.0,
            head: 1.0,
        }
    }
}

impl PartScales {
    /// The part names [`PartScales::parse`] accepts.
    pub const PARTS: [&'static str; 5] = ["all", "legs", "arms", "spine", "head"];

    /// Parses `legs=1.2,arms=0.9,spine=0.8` (parts of [`PartScales::PARTS`],
    /// each at most once, factors finite and positive).
    ///
    /// # Errors
    /// An argument error ([`Error::is_argument`]) naming the bad item.
    pub fn parse(spec: &str) -> Result<PartScales, Error> {
        let mut out = PartScales::default();
        let mut seen = Vec::new();
        for item in spec.split(',') {
            let item = item.trim();
            let Some((part, value)) = item.split_once('=') else {
                return Err(Error::Syntax {
                    text: item.to_string(),
                    what: format!(
                        "scale item '{item}' is not of the form PART=FACTOR (parts: {})",
                        Self::PARTS.join(", ")
                    ),
                });
            };
            let part = part.trim();
            let v: f64 = value.trim().parse().map_err(|_| Error::Syntax {
                text: value.to_string(),
                what: format!("scale factor '{value}' of '{part}' is not a number"),
            })?;
            if seen.contains(&part) {
                return Err(Error::Syntax {
                    text: part.to_string(),
                    what: format!("scale part '{part}' is given twice"),
                });
            }
            seen.push(part);
            let slot = match part {
                "all" => &mut out.all,
                "legs" => &mut out.legs,
                "arms" => &mut out.arms,
                "spine" => &mut out.spine,
                "head" => &mut out.head,
                _ => {
                    return Err(Error::Syntax {
                        text: part.to_string(),
                        what: format!(
                            "unknown scale part '{part}' (parts: {})",
                            Self::PARTS.join(", ")
                        ),
                    });
                }
            };
            *slot = v;
        }
        out.validate()?;
        Ok(out)
    }

    fn validate(&self) -> Result<(), Error> {
        for (name, v) in Self::PARTS
            .iter()
            .zip([self.all, self.legs, self.arms, self.spine, self.head])
        {
            if !(v.is_finite() && v > 0.0) {
                return Err(Error::out_of_range(
                    format!("scale factor of '{name}'"),
                    v,
                    "a positive number",
                ));
            }
        }
        Ok(())
    }

    /// The source skeleton with these factors applied to its bones.
    ///
    /// # Errors
    /// An argument error ([`Error::is_argument`]) when a factor is not positive, or a part
    /// scaled by other than 1 is not found in `map` (no legs, no arms, no
    /// head).
    pub fn apply(&self, skeleton: &Skeleton, map: &HumanoidMap) -> Result<Skeleton, Error> {
        self.validate()?;
        let n = skeleton.len();
        let mut part = vec![Part::Spine; n];
        let mark = |root: usize, p: Part, part: &mut [Part], include_root: bool| {
            for (j, slot) in part.iter_mut().enumerate() {
                if (include_root || j != root) && skeleton.is_ancestor_or_self(root, j) {
                    *slot = p;
                }
            }
        };
        let need = |what: &str, found: bool, factor: f64| {
            if factor != 1.0 && !found {
                Err(Error::missing_part(
                    what,
                    format!(
                        "scale part '{what}': the skeleton has no {what} (humanoid map misses {})",
                        map.missing_in_words()
                    ),
                ))
            } else {
                Ok(())
            }
        };
        let legs: Vec<_> = [LimbId::LeftLeg, LimbId::RightLeg]
            .iter()
            .filter_map(|&id| map.limb(id))
            .collect();
        let arms: Vec<_> = [LimbId::LeftArm, LimbId::RightArm]
            .iter()
            .filter_map(|&id| map.limb(id))
            .collect();
        need("legs", !legs.is_empty(), self.legs)?;
        need("arms", !arms.is_empty(), self.arms)?;
        let head_root = map.neck().or(map.head());
        need("head", head_root.is_some(), self.head)?;
        if let Some(h) = head_root {
            mark(h, Part::Head, &mut part, true);
        }
        for l in legs {
            mark(l.upper(), Part::Legs, &mut part, false);
        }
        for l in arms {
            mark(l.upper(), Part::Arms, &mut part, false);
        }
        let mut out = skeleton.clone();
        for (j, p) in part.iter().enumerate() {
            let f = self.all
                * match p {
                    Part::Spine => self.spine,
                    Part::Legs => self.legs,
                    Part::Arms => self.arms,
                    Part::Head => self.head,
                };
            // The root OFFSET is a world position, not a bone.
            if j > 0 {
                out.set_offset(j, skeleton.joint(j).offset * f)?;
            }
        }
        // An End Site belongs to its joint's part.
        let mut joints = out.joints().to_vec();
        for (joint, p) in joints.iter_mut().zip(&part) {
            let f = self.all
                * match p {
                    Part::Spine => self.spine,
                    Part::Legs => self.legs,
                    Part::Arms => self.arms,
                    Part::Head => self.head,
                };
            joint.end_site = joint.end_site.map(|e| e * f);
        }
        Skeleton::new(joints)
    }
}

#[derive(Clone, Copy, Debug, PartialEq)]
enum Part {
    Spine,
    Legs,
    Arms,
    Head,
}

/// The character to retarget onto.
#[derive(Clone, Debug)]
pub enum RetargetTarget {
    /// Another rig's hierarchy (for example a BVH file's skeleton; its
    /// motion is not used). Its rest pose may differ from the source's.
    Skeleton(Skeleton),
    /// The source skeleton with per-part scale factors.
    Scale(PartScales),
}

/// An explicit joint mapping, source joint name → target joint name
/// (the JSON form is `{"source joint": "target joint", ...}`). It takes
/// precedence over the humanoid map and over equal names.
#[derive(Clone, Debug, Default, PartialEq)]
pub struct JointMapping {
    pairs: BTreeMap<String, String>,
}

impl JointMapping {
    /// A mapping from `(source, target)` name pairs.
    ///
    /// # Errors
    /// An argument error ([`Error::is_argument`]) when a source or target name is used
    /// twice or is empty.
    pub fn new<I, S, T>(pairs: I) -> Result<JointMapping, Error>
    where
        I: IntoIterator<Item = (S, T)>,
        S: Into<String>,
        T: Into<String>,
    {
        let mut out = BTreeMap::new();
        let mut targets = std::collections::HashSet::new();
        for (s, t) in pairs {
            let (s, t): (String, String) = (s.into(), t.into());
            if s.trim().is_empty() || t.trim().is_empty() {
                return Err(Error::Syntax {
                    text: format!("{s}={t}"),
                    what: format!("joint mapping '{s}' → '{t}' has an empty name"),
                });
            }
            if !targets.insert(t.clone()) {
                return Err(Error::joint(
                    t.as_str(),
                    format!("joint mapping: target joint '{t}' is mapped twice"),
                ));
            }
            if out.insert(s.clone(), t).is_some() {
                return Err(Error::joint(
                    s.as_str(),
                    format!("joint mapping: source joint '{s}' is mapped twice"),
                ));
            }
        }
        Ok(JointMapping { pairs: out })
    }

    /// Parses `{"source joint": "target joint", ...}`.
    ///
    /// # Errors
    /// [`Error::Parse`] (file `<input>`) with the line and column of the
    /// first JSON error (not an object, a value that is not a string, a
    /// key given twice); else as [`JointMapping::new`].
    pub fn from_json_str(json: &str) -> Result<JointMapping, Error> {
        let parse_err = |line: usize, column: usize, what: String| Error::Parse {
            file: "<input>".into(),
            line,
            column,
            what: format!("joint mapping: {what}"),
        };
        let value: serde_json::Value = serde_json::from_str(json)
            .map_err(|e| parse_err(e.line(), e.column(), e.to_string()))?;
        let serde_json::Value::Object(obj) = value else {
            return Err(parse_err(
                1,
                1,
                "expected an object {\"source joint\": \"target joint\", ...}".into(),
            ));
        };
        let mut pairs = Vec::new();
        for (k, v) in obj {
            let serde_json::Value::String(t) = v else {
                return Err(parse_err(
                    1,
                    1,
                    format!("the value of '{k}' is {v}, not a target joint name"),
                ));
            };
            pairs.push((k, t));
        }
        JointMapping::new(pairs)
    }

    /// The pairs, source name → target name.
    #[must_use]
    pub fn pairs(&self) -> &BTreeMap<String, String> {
        &self.pairs
    }
}

/// Options of [`retarget`].
#[derive(Clone, Debug)]
pub struct RetargetOptions {
    /// An explicit joint mapping (default: humanoid map and names only).
    pub mapping: Option<JointMapping>,
    /// Hands pinned to the source wrist's world positions: (arm, frames).
    pub pin_hands: Vec<(LimbId, Range<usize>)>,
    /// The fitter's options (default: the paper's four levels). The
    /// exact finish ([`FitOptions::exact_finish`]) is off: it interpolates
    /// every frame's IK answer, and those jitter from frame to frame (one
    /// closed-form, the next numerical), which brought back one-frame pops
    /// of 1–11 % of the height on the shared clips; the eased holds meet
    /// the feet to the fourth level's residual instead.
    pub fit: FitOptions,
    /// Contact detection on the source.
    pub contacts: ContactOptions,
    /// How the feet are held ([`crate::feet`]): each foot point through its
    /// own contacts, eased in and out, every point kept above the floor.
    pub holds: HoldOptions,
    /// The joint limits of the fit: the humanoid limits
    /// ([`humanoid_limits`](crate::ik::humanoid_limits), default options)
    /// measured on the motion transferred to the target, so the source's
    /// ranges in the target's joint frames; `None`: no limits.
    pub limits: Option<HumanoidLimitOptions>,
    /// Humanoid-map overrides for the source clip (`--humanoid`), for rigs
    /// whose names detection misses. With a [`RetargetTarget::Scale`]
    /// target (the same joint names) they apply to the target too.
    pub humanoid: Option<HumanoidNames>,
    /// Humanoid-map overrides for a [`RetargetTarget::Skeleton`] target
    /// (`--target-humanoid`).
    pub target_humanoid: Option<HumanoidNames>,
}

impl Default for RetargetOptions {
    fn default() -> Self {
        Self {
            mapping: None,
            pin_hands: Vec::new(),
            fit: FitOptions::default(),
            contacts: ContactOptions::default(),
            holds: HoldOptions::default(),
            limits: Some(HumanoidLimitOptions::default()),
            humanoid: None,
            target_humanoid: None,
        }
    }
}

impl RetargetOptions {
    /// Sets the explicit joint mapping.
    #[must_use]
    pub fn mapping(mut self, mapping: JointMapping) -> Self {
        self.mapping = Some(mapping);
        self
    }
    /// Pins `arm`'s wrist to the source wrist's world positions over
    /// `frames` (end exclusive).
    #[must_use]
    pub fn pin_hand(mut self, arm: LimbId, frames: Range<usize>) -> Self {
        self.pin_hands.push((arm, frames));
        self
    }
    /// Sets the fitter's options.
    #[must_use]
    pub fn fit(mut self, fit: FitOptions) -> Self {
        self.fit = fit;
        self
    }
    /// Sets the contact detection options.
    #[must_use]
    pub fn contacts(mut self, contacts: ContactOptions) -> Self {
        self.contacts = contacts;
        self
    }
    /// Sets the joint limits (`None`: none).
    #[must_use]
    pub fn limits(mut self, limits: Option<HumanoidLimitOptions>) -> Self {
        self.limits = limits;
        self
    }
    /// Sets the source's humanoid-map overrides.
    #[must_use]
    pub fn humanoid(mut self, names: HumanoidNames) -> Self {
        self.humanoid = Some(names);
        self
    }
    /// Sets the target's humanoid-map overrides.
    #[must_use]
    pub fn target_humanoid(mut self, names: HumanoidNames) -> Self {
        self.target_humanoid = Some(names);
        self
    }
}

/// How a target joint was matched.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Serialize)]
#[serde(rename_all = "snake_case")]
pub enum MatchRule {
    /// From the explicit mapping.
    Mapping,
    /// Through the humanoid maps of both rigs.
    Humanoid,
    /// By equal names.
    Name,
}

/// One matched joint pair.
#[derive(Clone, Debug, PartialEq, Serialize)]
pub struct JointMatch {
    /// The source joint's name.
    pub source: String,
    /// The target joint's name.
    pub target: String,
    /// How it was matched.
    pub rule: MatchRule,
    /// The rest-pose correction `A` (see the module docs), degrees.
    pub rest_correction_degrees: f64,
}

/// What [`retarget`] did.
#[derive(Clone, Debug, Serialize)]
pub struct RetargetReport {
    /// The matched joints, in target joint order.
    pub matched: Vec<JointMatch>,
    /// Target joints without a source joint (identity local rotations).
    pub unmatched_target: Vec<String>,
    /// Target over source hip–knee–ankle length: the stride scale.
    pub leg_ratio: f64,
    /// The source's character height (its units).
    pub source_height: f64,
    /// The target's character height (its units), the fit's reference.
    pub target_height: f64,
    /// Foot contacts planted (intervals, both feet).
    pub contacts: usize,
    /// Frames with a pinned hand.
    pub pinned_frames: usize,
    /// The fitter's per-level report.
    pub fit: FitReport,
}

impl RetargetReport {
    /// The summary `spacetime retarget --json` (and the Python package's
    /// report) carries: `height` (the target's), `source_height`,
    /// `leg_ratio`, `contacts`, `pinned_frames`, the fit's `constraints`,
    /// `initial_max_error_percent` and `levels`, `matched` and
    /// `unmatched_target`.
    #[must_use]
    pub fn to_json(&self) -> serde_json::Value {
        serde_json::json!({
            "levels": self.fit.levels,
            "height": self.target_height,
            "source_height": self.source_height,
            "leg_ratio": self.leg_ratio,
            "contacts": self.contacts,
            "pinned_frames": self.pinned_frames,
            "constraints": self.fit.constraints,
            "initial_max_error_percent": self.fit.initial_max_error_percent,
            "matched": self.matched,
            "unmatched_target": self.unmatched_target,
        })
    }
}

/// Retargets `clip` onto `target`; see the module docs for the method.
///
/// Returns the clip of the target skeleton (the source's frame time; the
/// target's translated joints keep their OFFSETs, except the travel joint
/// of step 8 of the module docs) and a report.
///
/// # Errors
/// An argument error ([`Error::is_argument`]) when the skeletons share no joint or the
/// target's pelvis or legs match nothing ("incompatible skeletons"), a
/// mapping names a joint that does not exist, a scale part is missing, a
/// hand pin is not an arm or lies outside the clip; errors of contact
/// detection and of [`fit_motion`].
pub fn retarget(
    clip: &Clip,
    target: &RetargetTarget,
    options: &RetargetOptions,
) -> Result<(Clip, RetargetReport), Error> {
    // 1–2. The target skeleton and the joint matches.
    let rigs = Rigs::new(clip, target, options)?;
    // 3. The rest-pose corrections, and the stride's leg-length ratio.
    let rest_s = rest_positions(rigs.sk_s);
    let rest_t = rest_positions(&rigs.sk_t);
    let torso = torso_frames(&rigs.map_s, &rest_s, &rigs.map_t, &rest_t);
    let a_inv = rest_corrections(
        rigs.sk_s,
        &rest_s,
        &rigs.sk_t,
        &rest_t,
        &rigs.source_of,
        &torso,
    );
    let ratio = leg_ratio(&rigs.legs, &rest_s, &rest_t)?;
    let h_s = character_height(rigs.sk_s, Some(rigs.m_s));
    // 8. (chosen now) the joint that carries the travel.
    let travel_t = rigs.travel_joint(target, h_s);
    // 4–5. Every frame transferred; the initial guess.
    let contacts =
        detect_contacts_with_height(rigs.sk_s, rigs.m_s, &rigs.map_s, h_s, &options.contacts)?;
    let mut frames = Transfer::run(&rigs, &a_inv, &contacts);
    let planted_s = contacts.ground_heel;
    let planted_t = frames.planted_height(planted_s);
    let motion0 = frames.initial_guess(&rigs, ratio, planted_s, planted_t)?;
    // 4. The feet held; 6. the hands pinned.
    let mut constraints = FrameConstraints::new();
    let scaling = Scaling {
        start: frames.start,
        ratio,
        planted_s,
        planted_t,
    };
    let n_contacts = hold_feet(
        &mut constraints,
        &rigs,
        &frames,
        &motion0,
        &contacts,
        &Stride {
            scaling,
            rest_s: &rest_s,
            rest_t: &rest_t,
        },
        &options.holds,
    )?;
    let pinned = pin_hands(&mut constraints, &rigs, &frames, &options.pin_hands)?;
    // 7. The fit.
    let h_t = character_height(&rigs.sk_t, Some(&motion0));
    let limits = limits_for(&rigs.sk_t, &motion0, &rigs.map_t, options.limits.as_ref())?;
    let fit_options = options.fit.clone().humanoid(rigs.map_t.clone());
    let (motion, fit) = fit_motion(
        &rigs.sk_t,
        &motion0,
        &constraints,
        &limits,
        h_t,
        &fit_options,
    )?;
    // 8. The travel back on its joint.
    let motion = travel_t.carry(&rigs.sk_t, &motion)?;
    let report = RetargetReport {
        matched: rigs.joint_matches(&a_inv),
        unmatched_target: rigs.unmatched_target(),
        leg_ratio: ratio,
        source_height: h_s,
        target_height: h_t,
        contacts: n_contacts,
        pinned_frames: pinned,
        fit,
    };
    Ok((
        Clip {
            skeleton: rigs.sk_t,
            motion,
        },
        report,
    ))
}

/// Steps 1–2: the source and target rigs, their humanoid maps and the
/// joint matches, with the parts the method needs (pelvis, legs).
struct Rigs<'a> {
    sk_s: &'a Skeleton,
    m_s: &'a Motion,
    map_s: HumanoidMap,
    sk_t: Skeleton,
    map_t: HumanoidMap,
    /// `(source, target, rule)` per matched pair.
    matches: Vec<(usize, usize, MatchRule)>,
    /// Per target joint, its source joint.
    source_of: Vec<Option<usize>>,
    pelvis_s: usize,
    /// Per foot, the source's and the target's leg.
    legs: Vec<(Foot, crate::Limb, crate::Limb)>,
}

impl<'a> Rigs<'a> {
    fn new(
        clip: &'a Clip,
        target: &RetargetTarget,
        options: &RetargetOptions,
    ) -> Result<Self, Error> {
        let (sk_s, m_s) = (&clip.skeleton, &clip.motion);
        let detect = |sk: &Skeleton, names: Option<&HumanoidNames>| match names {
            Some(n) => HumanoidMap::detect_with(sk, n),
            None => Ok(HumanoidMap::detect(sk)),
        };
        let map_s = detect(sk_s, options.humanoid.as_ref())?;
        let (sk_t, map_t) = match target {
            RetargetTarget::Skeleton(s) => {
                let m = detect(s, options.target_humanoid.as_ref())?;
                (s.clone(), m)
            }
            RetargetTarget::Scale(p) => {
                let s = p.apply(sk_s, &map_s)?;
                let m = detect(&s, options.humanoid.as_ref())?;
                (s, m)
            }
        };
        let matches = match_joints(sk_s, &map_s, &sk_t, &map_t, options.mapping.as_ref())?;
        let mut source_of = vec![None; sk_t.len()];
        for &(s, t, _) in &matches {
            source_of[t] = Some(s);
        }
        // The parts the method needs: pelvis and legs, matched.
        let pelvis_t = map_t.pelvis();
        let pelvis_s = source_of[pelvis_t].ok_or_else(|| {
            Error::Incompatible { what: format!(
                "incompatible skeletons: the target's pelvis '{}' matches no source joint ({} of {} target joints matched); give a joint mapping",
                sk_t.joint(pelvis_t).name,
                matches.len(),
                sk_t.len()
            ) }
        })?;
        let mut legs = Vec::new();
        for foot in Foot::BOTH {
            let (Some(ls), Some(lt)) = (map_s.limb(foot.leg()), map_t.limb(foot.leg())) else {
                return Err(Error::MissingPart {
                    part: format!("{} leg", foot.name()),
                    what: format!(
                        "incompatible skeletons: the {} leg is missing (source misses {}, target misses {})",
                        foot.name(),
                        map_s.missing_in_words(),
                        map_t.missing_in_words()
                    ),
                });
            };
            legs.push((foot, *ls, *lt));
        }
        Ok(Rigs {
            sk_s,
            m_s,
            map_s,
            sk_t,
            map_t,
            matches,
            source_of,
            pelvis_s,
            legs,
        })
    }

    /// Step 8's travel joint of the target: the source's for a scaled copy;
    /// for another rig the target joint matched to the source's travel
    /// joint when it can carry the travel, else the target's root.
    fn travel_joint(&self, target: &RetargetTarget, h_s: f64) -> TravelJoint {
        let travel_s = TravelJoint::detect(self.sk_s, self.m_s, h_s);
        match target {
            RetargetTarget::Scale(_) => travel_s,
            RetargetTarget::Skeleton(_) => self
                .source_of
                .iter()
                .position(|&s| s == Some(travel_s.joint()))
                .and_then(|t| TravelJoint::at_rest(&self.sk_t, t))
                .unwrap_or_else(TravelJoint::root),
        }
    }

    /// The report's matches, with each target joint's rest correction.
    fn joint_matches(&self, a_inv: &[DQuat]) -> Vec<JointMatch> {
        self.matches
            .iter()
            .map(|&(s, t, rule)| JointMatch {
                source: self.sk_s.joint(s).name.clone(),
                target: self.sk_t.joint(t).name.clone(),
                rule,
                rest_correction_degrees: a_inv[t].angle_between(DQuat::IDENTITY).to_degrees(),
            })
            .collect()
    }

    /// The names of the target joints no source joint matched.
    fn unmatched_target(&self) -> Vec<String> {
        (0..self.sk_t.len())
            .filter(|&t| self.source_of[t].is_none())
            .map(|t| self.sk_t.joint(t).name.clone())
            .collect()
    }
}

/// The leg-length ratio `r`: the target's hip–knee–ankle lengths at rest
/// over the source's, both legs summed.
fn leg_ratio(
    legs: &[(Foot, crate::Limb, crate::Limb)],
    rest_s: &[DVec3],
    rest_t: &[DVec3],
) -> Result<f64, Error> {
    let leg_len = |rest: &[DVec3], l: &crate::Limb| {
        (rest[l.middle()] - rest[l.upper()]).length()
            + (rest[l.lower()] - rest[l.middle()]).length()
    };
    let (mut ls_sum, mut lt_sum) = (0.0, 0.0);
    for (_, ls, lt) in legs {
        ls_sum += leg_len(rest_s, ls);
        lt_sum += leg_len(rest_t, lt);
    }
    let ratio = lt_sum / ls_sum;
    if !(ratio.is_finite() && ratio > 0.0) {
        return Err(Error::out_of_range(
            "leg length ratio",
            ratio,
            "a positive number",
        ));
    }
    Ok(ratio)
}

/// Step 4's transfer of every frame onto the target: the world rotations
/// corrected, and what the later steps read of each frame.
struct Transfer {
    /// The target's poses (root at the origin until the initial guess).
    poses: Vec<Pose>,
    /// Per frame, every target joint's world rotation.
    world_rot_t: Vec<Vec<DQuat>>,
    /// Per frame, every source joint's world position.
    source_world: Vec<Vec<DVec3>>,
    /// Per frame, the source's and the target's mid-hip points.
    mids: Vec<(DVec3, DVec3)>,
    /// Per leg, at the middle frames of the heel contacts: the source's
    /// and the target's drop from ankle to sole.
    drops: [Vec<(f64, f64)>; 2],
    /// The source pelvis at frame 0 (the centre the stride scales about).
    start: DVec3,
}

impl Transfer {
    fn run(rigs: &Rigs<'_>, a_inv: &[DQuat], contacts: &crate::Contacts) -> Transfer {
        let (sk_s, m_s, sk_t) = (rigs.sk_s, rigs.m_s, &rigs.sk_t);
        let hips_s = [rigs.legs[0].1.upper(), rigs.legs[1].1.upper()];
        let hips_t = [rigs.legs[0].2.upper(), rigs.legs[1].2.upper()];
        let n = m_s.len();
        let translations_t = sk_t.rest_pose().1;
        let (mut ws, mut wt) = (Vec::new(), Vec::new());
        let mut out = Transfer {
            poses: Vec::with_capacity(n),
            world_rot_t: Vec::with_capacity(n),
            source_world: Vec::with_capacity(n),
            mids: Vec::with_capacity(n),
            drops: [Vec::new(), Vec::new()],
            start: DVec3::ZERO,
        };
        let mut r_world = vec![DQuat::IDENTITY; sk_t.len()];
        for f in 0..n {
            forward_kinematics_into(sk_s, m_s.pose(f), m_s.frame_translations(f), &mut ws);
            if f == 0 {
                out.start = ws[rigs.pelvis_s].position_world;
            }
            let mut pose = Pose::identity(sk_t.len());
            for t in 0..sk_t.len() {
                let parent_rot = sk_t.parent(t).map_or(DQuat::IDENTITY, |p| r_world[p]);
                r_world[t] = match rigs.source_of[t] {
                    Some(s) => (ws[s].rotation_world * a_inv[t]).normalize(),
                    None => parent_rot,
                };
                pose.rotations[t] = (parent_rot.inverse() * r_world[t]).normalize();
            }
            forward_kinematics_into(sk_t, &pose, &translations_t, &mut wt);
            // Mid-hip points (the target's with its root at the origin).
            out.mids.push((
                (ws[hips_s[0]].position_world + ws[hips_s[1]].position_world) / 2.0,
                (wt[hips_t[0]].position_world + wt[hips_t[1]].position_world) / 2.0,
            ));
            for (k, (foot, ls, lt)) in rigs.legs.iter().enumerate() {
                if contacts
                    .foot(*foot)
                    .heel
                    .iter()
                    .any(|r| f == (r.start + r.end - 1) / 2)
                {
                    out.drops[k].push((
                        foot_drop(sk_s, &ws, ls.lower()),
                        foot_drop(sk_t, &wt, lt.lower()),
                    ));
                }
            }
            out.poses.push(pose);
            out.world_rot_t.push(r_world.clone());
            out.source_world
                .push(ws.iter().map(|w| w.position_world).collect());
        }
        out
    }

    /// The target's planted ankle height: the source's, less the source
    /// foot's drop from ankle to sole, plus the target foot's, both
    /// measured in the transferred poses at the middle frames of the heel
    /// contacts.
    fn planted_height(&self, planted_s: f64) -> f64 {
        let all: Vec<(f64, f64)> = self.drops.iter().flatten().copied().collect();
        if all.is_empty() {
            return planted_s;
        }
        let k = all.len() as f64;
        planted_s - all.iter().map(|d| d.0).sum::<f64>() / k
            + all.iter().map(|d| d.1).sum::<f64>() / k
    }

    /// Step 5: the target's mid-hip point where the source's is, scaled
    /// like the ankle goals, so each hip–ankle vector starts as `r` times
    /// the source's.
    fn initial_guess(
        &mut self,
        rigs: &Rigs<'_>,
        ratio: f64,
        planted_s: f64,
        planted_t: f64,
    ) -> Result<Motion, Error> {
        let mut poses = std::mem::take(&mut self.poses);
        for (pose, (mid_s, mid_t)) in poses.iter_mut().zip(&self.mids) {
            pose.root_position =
                scale_about(*mid_s, self.start, ratio, planted_s, planted_t) - *mid_t;
        }
        let translations_t = rigs.sk_t.rest_pose().1;
        Motion::new(
            &rigs.sk_t,
            rigs.m_s.frame_time(),
            poses,
            translations_t.repeat(rigs.m_s.len()),
        )
    }
}

/// How a source point is moved onto the target (`scale_about`): about the
/// source pelvis at frame 0 by the leg ratio, its height above the
/// source's planted ankle height scaled above the target's.
#[derive(Clone, Copy, Debug)]
struct Scaling {
    start: DVec3,
    ratio: f64,
    planted_s: f64,
    planted_t: f64,
}

/// Step 4's inputs besides the rigs: the scaling and the rest poses (for
/// the feet's size ratio).
struct Stride<'a> {
    scaling: Scaling,
    rest_s: &'a [DVec3],
    rest_t: &'a [DVec3],
}

/// Step 4: the target's feet (their points, the clearances the source's
/// scaled by the feet's size ratio), their free trajectory (the source
/// ankle scaled onto the target with the corrected source rotation), and
/// each foot point held through its own contacts above the target's floor
/// ([`crate::feet`]). Returns the number of foot contacts.
fn hold_feet(
    constraints: &mut FrameConstraints,
    rigs: &Rigs<'_>,
    frames: &Transfer,
    motion0: &Motion,
    contacts: &crate::Contacts,
    stride: &Stride<'_>,
    holds: &HoldOptions,
) -> Result<usize, Error> {
    let Scaling {
        start,
        ratio,
        planted_s,
        planted_t,
    } = stride.scaling;
    let sk_t = &rigs.sk_t;
    let mut n_contacts = 0;
    let mut feet_t = [None, None];
    for (k, (foot, ls, lt)) in rigs.legs.iter().enumerate() {
        n_contacts += contacts.foot(*foot).foot.len();
        let foot_len = |rest: &[DVec3], l: &crate::Limb| {
            l.end()
                .map(|t| (rest[t] - rest[l.lower()]).length())
                .filter(|v| *v > 0.0)
        };
        let size = match (foot_len(stride.rest_s, ls), foot_len(stride.rest_t, lt)) {
            (Some(s), Some(t)) => t / s,
            _ => ratio,
        };
        let source_foot = FitFoot::of_contacts(contacts, *foot);
        let mut points = [None; 3];
        for (kind, p) in foot_points(sk_t, lt.lower(), lt.end()) {
            points[kind as usize] = Some(p);
        }
        feet_t[k] = Some(FitFoot {
            ankle: lt.lower(),
            points,
            clearance: source_foot.clearance.map(|c| c * size),
        });
    }
    let (Some(left_t), Some(right_t)) = (feet_t[0], feet_t[1]) else {
        return Err(Error::missing_part(
            "legs",
            "retargeting needs two legs on the target",
        ));
    };
    // The target's floor: its planted ankle height less the heel's
    // clearance.
    let floor_t = planted_t - left_t.clearance[0];
    let ankles_s = [rigs.legs[0].1.lower(), rigs.legs[1].1.lower()];
    let ankle = |foot: Foot, f: usize| {
        let k = usize::from(foot == Foot::Right);
        (
            scale_about(
                frames.source_world[f][ankles_s[k]],
                start,
                ratio,
                planted_s,
                planted_t,
            ),
            frames.world_rot_t[f][[left_t, right_t][k].ankle],
        )
    };
    let placement = |_: Foot, _: usize| Placement {
        rotation: DQuat::IDENTITY,
        from: DVec3::ZERO,
        to: DVec3::ZERO,
    };
    let worlds_t = crate::feet::all_worlds(sk_t, motion0);
    let h_t0 = character_height(sk_t, Some(motion0));
    add_contact_holds(
        constraints,
        &HoldProblem {
            motion: motion0,
            worlds: &worlds_t,
            contacts,
            feet: [left_t, right_t],
            height: h_t0,
            ground: &Ground::Flat(floor_t),
            ankle: &ankle,
            placement: &placement,
            clearance_scale: &|_, _| 1.0,
        },
        holds,
    )?;
    Ok(n_contacts)
}

/// Step 6: each pinned hand's wrist constrained to the source wrist's
/// world positions over its frames. Returns the number of frames with a
/// pinned hand.
fn pin_hands(
    constraints: &mut FrameConstraints,
    rigs: &Rigs<'_>,
    frames: &Transfer,
    pins: &[(LimbId, Range<usize>)],
) -> Result<usize, Error> {
    let n = rigs.m_s.len();
    let mut pinned = std::collections::BTreeSet::new();
    for (arm, range) in pins {
        if arm.is_leg() {
            return Err(Error::missing_part(
                arm.name(),
                format!("hand pin on {}: only arms can be pinned", arm.name()),
            ));
        }
        if range.start >= range.end || range.end > n {
            return Err(Error::FrameRangeOutOfRange {
                what: format!("hand pin of the {}", arm.name()),
                start: range.start,
                end: range.end,
                frames: n,
            });
        }
        let (Some(a_s), Some(a_t)) = (rigs.map_s.limb(*arm), rigs.map_t.limb(*arm)) else {
            return Err(Error::missing_part(
                arm.name(),
                format!(
                    "hand pin: the {} is missing from the source or the target",
                    arm.name()
                ),
            ));
        };
        for f in range.clone() {
            let goal = frames.source_world[f][a_s.lower()];
            constraints.add(
                f,
                Constraint::position(BodyPoint::joint(a_t.lower()), goal)?,
            );
            pinned.insert(f);
        }
    }
    Ok(pinned.len())
}

/// `p` scaled by `ratio` horizontally about `start`, and vertically its
/// height above `from_y` scaled onto `to_y`.
fn scale_about(p: DVec3, start: DVec3, ratio: f64, from_y: f64, to_y: f64) -> DVec3 {
    DVec3::new(
        start.x + ratio * (p.x - start.x),
        to_y + ratio * (p.y - from_y),
        start.z + ratio * (p.z - start.z),
    )
}

/// How far the lowest point of `ankle`'s subtree (joints and End Sites)
/// is below the ankle, world units.
fn foot_drop(sk: &Skeleton, w: &[crate::WorldTransform], ankle: usize) -> f64 {
    let mut lo = w[ankle].position_world.y;
    for (j, wj) in w.iter().enumerate().skip(ankle) {
        if !sk.is_ancestor_or_self(ankle, j) {
            continue;
        }
        lo = lo.min(wj.position_world.y);
        if let Some(e) = sk.joint(j).end_site {
            lo = lo.min((wj.position_world + wj.rotation_world * e).y);
        }
    }
    w[ankle].position_world.y - lo
}

/// Per target joint, `A⁻¹` of the module docs (identity for unmatched
/// joints).
fn rest_corrections(
    sk_s: &Skeleton,
    rest_s: &[DVec3],
    sk_t: &Skeleton,
    rest_t: &[DVec3],
    source_of: &[Option<usize>],
    torso_frames: &[TorsoFrame],
) -> Vec<DQuat> {
    let size = |rest: &[DVec3]| {
        let (lo, hi) = rest.iter().fold(
            (DVec3::splat(f64::INFINITY), DVec3::splat(f64::NEG_INFINITY)),
            |(lo, hi), p| (lo.min(*p), hi.max(*p)),
        );
        (hi - lo).max_element().max(1e-12)
    };
    let (eps_s, eps_t) = (size(rest_s) * 1e-4, size(rest_t) * 1e-4);
    let mut out = vec![DQuat::IDENTITY; sk_t.len()];
    for t in 0..sk_t.len() {
        let inherited = sk_t.parent(t).map_or(DQuat::IDENTITY, |p| out[p]);
        let Some(s) = source_of[t] else {
            out[t] = inherited;
            continue;
        };
        // Per child subtree of `t`, the nearest matched descendant pair
        // with non-degenerate rest bones on both sides (depth-first).
        let mut dirs: Vec<(DVec3, DVec3)> = Vec::new();
        for &c in sk_t.children(t) {
            for td in c..sk_t.len() {
                if !sk_t.is_ancestor_or_self(c, td) {
                    continue;
                }
                let Some(sd) = source_of[td] else { continue };
                if sd == s || !sk_s.is_ancestor_or_self(s, sd) {
                    continue;
                }
                let (ds, dt) = (rest_s[sd] - rest_s[s], rest_t[td] - rest_t[t]);
                if ds.length() > eps_s && dt.length() > eps_t {
                    dirs.push((ds.normalize(), dt.normalize()));
                    break;
                }
            }
        }
        if dirs.is_empty() {
            if let (Some(es), Some(et)) = (sk_s.joint(s).end_site, sk_t.joint(t).end_site) {
                if es.length() > eps_s && et.length() > eps_t {
                    dirs.push((es.normalize(), et.normalize()));
                }
            }
        }
        // `A` with `A·d_s = d_t`: from the two directions of a torso frame
        // where given (the pelvis, the chest), else the shortest arc after
        // the parent's correction (so the twist about the bone follows the
        // parent's), else the parent's correction.
        let a_parent = inherited.inverse();
        let torso = torso_frames.iter().find(|f| f.0 == t);
        let a = match (torso, dirs.first()) {
            (Some((_, [s1, s2], [t1, t2])), _) => frame(*t1, *t2) * frame(*s1, *s2).inverse(),
            (None, Some((ds, dt))) => DQuat::from_rotation_arc(a_parent * *ds, *dt) * a_parent,
            (None, None) => a_parent,
        };
        out[t] = a.normalize().inverse();
    }
    out
}

/// A target joint with two rest directions in the source and in the
/// target (up the torso, then right to left), which set its correction.
type TorsoFrame = (usize, [DVec3; 2], [DVec3; 2]);

/// The torso frames of the pelvis and the chest: up to the head, and from
/// the right hip (shoulder) to the left one, where both rigs have those
/// parts and the directions are not degenerate.
fn torso_frames(
    map_s: &HumanoidMap,
    rest_s: &[DVec3],
    map_t: &HumanoidMap,
    rest_t: &[DVec3],
) -> Vec<TorsoFrame> {
    let mut out = Vec::new();
    let (Some(head_s), Some(head_t)) = (map_s.head(), map_t.head()) else {
        return out;
    };
    let lateral = |map: &HumanoidMap, rest: &[DVec3], legs: bool| {
        let (l, r) = if legs {
            (LimbId::LeftLeg, LimbId::RightLeg)
        } else {
            (LimbId::LeftArm, LimbId::RightArm)
        };
        Some(rest[map.limb(l)?.upper()] - rest[map.limb(r)?.upper()])
    };
    let parts = [
        (Some(map_s.pelvis()), Some(map_t.pelvis()), true),
        (map_s.chest(), map_t.chest(), false),
    ];
    for (js, jt, legs) in parts {
        let (Some(js), Some(jt)) = (js, jt) else {
            continue;
        };
        let (Some(ls), Some(lt)) = (lateral(map_s, rest_s, legs), lateral(map_t, rest_t, legs))
        else {
            continue;
        };
        let (us, ut) = (rest_s[head_s] - rest_s[js], rest_t[head_t] - rest_t[jt]);
        let ok = |u: DVec3, l: DVec3| {
            u.length() > 0.0
                && l.length() > 0.0
                && u.normalize().cross(l.normalize()).length() > 0.3
        };
        if ok(us, ls) && ok(ut, lt) {
            out.push((jt, [us.normalize(), ls], [ut.normalize(), lt]));
        }
    }
    out
}

/// The rotation taking the world axes to the orthonormal frame of unit
/// `d1` and the part of `d2` orthogonal to it.
fn frame(d1: DVec3, d2: DVec3) -> DQuat {
    let e3 = d1.cross(d2).normalize();
    let e2 = e3.cross(d1);
    DQuat::from_mat3(&glam::DMat3::from_cols(d1, e2, e3))
}

/// The matched pairs `(source, target, rule)`, in target order.
fn match_joints(
    sk_s: &Skeleton,
    map_s: &HumanoidMap,
    sk_t: &Skeleton,
    map_t: &HumanoidMap,
    mapping: Option<&JointMapping>,
) -> Result<Vec<(usize, usize, MatchRule)>, Error> {
    let mut source_of: Vec<Option<(usize, MatchRule)>> = vec![None; sk_t.len()];
    let mut used = vec![false; sk_s.len()];
    if let Some(m) = mapping {
        for (s_name, t_name) in m.pairs() {
            let s = sk_s.find(s_name).ok_or_else(|| {
                Error::joint(
                    s_name,
                    format!("joint mapping: the source has no joint '{s_name}'"),
                )
            })?;
            let t = sk_t.find(t_name).ok_or_else(|| {
                Error::joint(
                    t_name,
                    format!(
                        "joint mapping: the target has no joint '{t_name}' (mapped from '{s_name}')"
                    ),
                )
            })?;
            source_of[t] = Some((s, MatchRule::Mapping));
            used[s] = true;
        }
    }
    let mut pairs: Vec<(usize, usize)> = vec![(map_s.pelvis(), map_t.pelvis())];
    for (a, b) in [
        (map_s.neck(), map_t.neck()),
        (map_s.head(), map_t.head()),
        (map_s.chest(), map_t.chest()),
    ] {
        if let (Some(a), Some(b)) = (a, b) {
            pairs.push((a, b));
        }
    }
    for arm in [LimbId::LeftArm, LimbId::RightArm] {
        if let (Some(a), Some(b)) = (map_s.clavicle(arm), map_t.clavicle(arm)) {
            pairs.push((a, b));
        }
    }
    for id in LimbId::ALL {
        if let (Some(a), Some(b)) = (map_s.limb(id), map_t.limb(id)) {
            pairs.extend([
                (a.upper(), b.upper()),
                (a.middle(), b.middle()),
                (a.lower(), b.lower()),
            ]);
            if let (Some(x), Some(y)) = (a.end(), b.end()) {
                pairs.push((x, y));
            }
        }
    }
    let (sp_s, sp_t) = (map_s.spine(), map_t.spine());
    if !sp_s.is_empty() {
        for (k, &t) in sp_t.iter().enumerate() {
            let s = if sp_t.len() == 1 {
                sp_s.len() / 2
            } else {
                (k * (sp_s.len() - 1) + (sp_t.len() - 1) / 2) / (sp_t.len() - 1)
            };
            pairs.push((sp_s[s.min(sp_s.len() - 1)], t));
        }
    }
    for (s, t) in pairs {
        if source_of[t].is_none() && !used[s] {
            source_of[t] = Some((s, MatchRule::Humanoid));
        }
    }
    // Spine joints may share a source joint; mark them used afterwards.
    for (s, _) in source_of.iter().flatten() {
        used[*s] = true;
    }
    for (t, slot) in source_of.iter_mut().enumerate() {
        if slot.is_some() {
            continue;
        }
        if let Some(s) = sk_s.find(&sk_t.joint(t).name) {
            if !used[s] {
                *slot = Some((s, MatchRule::Name));
                used[s] = true;
            }
        }
    }
    let out: Vec<_> = source_of
        .iter()
        .enumerate()
        .filter_map(|(t, m)| m.map(|(s, r)| (s, t, r)))
        .collect();
    if out.is_empty() {
        return Err(Error::Incompatible {
            what: "incompatible skeletons: no target joint matches a source joint by name or humanoid part; give a joint mapping".into(),
        });
    }
    Ok(out)
}

#[cfg(test)]
mod tests {
    #![allow(clippy::unwrap_used)]
    use super::*;
    use crate::example_walk;

    #[test]
    fn parse_scales() {
        let p = PartScales::parse("legs=1.2, arms=0.9,spine=0.8").unwrap();
        assert_eq!(
            (p.legs, p.arms, p.spine, p.all, p.head),
            (1.2, 0.9, 0.8, 1.0, 1.0)
        );
        for bad in [
            "tail=2",
            "legs",
            "legs=x",
            "legs=-1",
            "legs=1,legs=2",
            "all=inf",
        ] {
            let e = PartScales::parse(bad).unwrap_err().to_string();
            assert!(e.contains("scale"), "{bad}: {e}");
        }
    }

    #[test]
    fn mapping_json() {
        let m = JointMapping::from_json_str(r#"{"a": "b", "c": "d"}"#).unwrap();
        assert_eq!(m.pairs().len(), 2);
        for bad in ["[1]", r#"{"a": 1}"#, r#"{"a": "b", "c": "b"}"#, "{"] {
            assert!(JointMapping::from_json_str(bad).is_err(), "{bad}");
        }
    }

    #[test]
    fn example_walk_longer_legs() {
        let clip = example_walk();
        let opts = RetargetOptions::default().fit(FitOptions::default().parallel(false));
        let scales = PartScales::parse("legs=1.2").unwrap();
        let (out, report) = retarget(&clip, &RetargetTarget::Scale(scales), &opts).unwrap();
        assert!(
            report.unmatched_target.is_empty(),
            "{:?}",
            report.unmatched_target
        );
        assert!(
            (report.leg_ratio - 1.2).abs() < 1e-9,
            "{}",
            report.leg_ratio
        );
        assert!(report.contacts > 0);
        let err = report.fit.final_max_error_percent();
        assert!(err < 1.0, "final error {err} % of height");
        assert_eq!(out.motion.len(), clip.motion.len());
    }

    #[test]
    fn scaled_copy_keeps_rotations_before_fit() {
        let clip = example_walk();
        let map = HumanoidMap::detect(&clip.skeleton);
        let sk = PartScales::parse("all=2")
            .unwrap()
            .apply(&clip.skeleton, &map)
            .unwrap();
        let rs = rest_positions(&clip.skeleton);
        let rt = rest_positions(&sk);
        let src: Vec<Option<usize>> = (0..sk.len()).map(Some).collect();
        let torso = torso_frames(&map, &rs, &map, &rt);
        assert_eq!(torso.len(), 2);
        for q in rest_corrections(&clip.skeleton, &rs, &sk, &rt, &src, &torso) {
            assert!(q.angle_between(DQuat::IDENTITY) < 1e-9);
        }
    }
}
