//! The humanoid map: which joints of a skeleton are the pelvis, spine,
//! neck, head and the four limbs, found from joint names of the common
//! conventions and checked against the tree structure.

use glam::DVec3;
use serde::{Deserialize, Serialize};

use crate::{Error, Skeleton, forward_kinematics};

/// One of the four limbs of a humanoid.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Hash, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum LimbId {
    /// The left arm: shoulder ball joint, elbow, wrist, hand.
    LeftArm,
    /// The right arm.
    RightArm,
    /// The left leg: hip ball joint, knee, ankle, toe.
    LeftLeg,
    /// The right leg.
    RightLeg,
}

impl LimbId {
    /// The four limbs, arms first.
    pub const ALL: [LimbId; 4] = [
        LimbId::LeftArm,
        LimbId::RightArm,
        LimbId::LeftLeg,
        LimbId::RightLeg,
    ];

    /// The snake-case name, also the key in the JSON override format:
    /// `"left_arm"`, `"right_arm"`, `"left_leg"`, `"right_leg"`.
    #[must_use]
    pub fn name(self) -> &'static str {
        match self {
            LimbId::LeftArm => "left_arm",
            LimbId::RightArm => "right_arm",
            LimbId::LeftLeg => "left_leg",
            LimbId::RightLeg => "right_leg",
        }
    }

    /// Whether this is a leg.
    #[must_use]
    pub fn is_leg(self) -> bool {
        matches!(self, LimbId::LeftLeg | LimbId::RightLeg)
    }

    /// Whether this is a left limb.
    #[must_use]
    pub fn is_left(self) -> bool {
        matches!(self, LimbId::LeftArm | LimbId::LeftLeg)
    }

    /// The same limb on the other side.
    #[must_use]
    pub fn mirrored(self) -> LimbId {
        match self {
            LimbId::LeftArm => LimbId::RightArm,
            LimbId::RightArm => LimbId::LeftArm,
            LimbId::LeftLeg => LimbId::RightLeg,
            LimbId::RightLeg => LimbId::LeftLeg,
        }
    }

    pub(crate) fn index(self) -> usize {
        match self {
            LimbId::LeftArm => 0,
            LimbId::RightArm => 1,
            LimbId::LeftLeg => 2,
            LimbId::RightLeg => 3,
        }
    }

    fn side(self) -> Side {
        if self.is_left() {
            Side::Left
        } else {
            Side::Right
        }
    }
}

/// A limb chain of joint indices: `upper` (shoulder or hip ball joint),
/// `middle` (elbow or knee), `lower` (wrist or ankle) and optionally `end`
/// (hand or toe joint).
///
/// Validated on construction: each joint is a strict descendant of the
/// previous one, and the rest-pose distances upper–middle and
/// middle–lower are non-zero, so the two bones of the limb have length.
/// `end` is `None` where the rig has no hand or toe joint; the lower
/// joint's End Site, when it has one, is then the limb's tip.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Serialize)]
pub struct Limb {
    upper: usize,
    middle: usize,
    lower: usize,
    end: Option<usize>,
}

impl Limb {
    /// A limb from joint indices of `skeleton`.
    ///
    /// # Errors
    /// [`Error::InvalidArgument`] when an index is out of range, the joints
    /// do not form an ancestor chain, or a bone of the limb has zero length
    /// in the rest pose.
    pub fn new(
        skeleton: &Skeleton,
        upper: usize,
        middle: usize,
        lower: usize,
        end: Option<usize>,
    ) -> Result<Limb, Error> {
        let rest = rest_positions(skeleton);
        Limb::new_in(skeleton, &rest, upper, middle, lower, end)
    }

    fn new_in(
        skeleton: &Skeleton,
        rest: &[DVec3],
        upper: usize,
        middle: usize,
        lower: usize,
        end: Option<usize>,
    ) -> Result<Limb, Error> {
        let n = skeleton.len();
        let name = |i: usize| skeleton.joint(i).name.clone();
        for i in [upper, middle, lower].into_iter().chain(end) {
            if i >= n {
                return Err(Error::InvalidArgument(format!(
                    "limb joint index {i} is outside the skeleton's {n} joints"
                )));
            }
        }
        let mut chain = vec![upper, middle, lower];
        chain.extend(end);
        for w in chain.windows(2) {
            if w[0] == w[1] || !skeleton.is_ancestor_or_self(w[0], w[1]) {
                return Err(Error::InvalidArgument(format!(
                    "limb joint '{}' is not an ancestor of '{}'",
                    name(w[0]),
                    name(w[1])
                )));
            }
        }
        let eps = length_epsilon(rest);
        for (a, b) in [(upper, middle), (middle, lower)] {
            if rest[a].distance(rest[b]) <= eps {
                return Err(Error::InvalidArgument(format!(
                    "limb bone '{}'–'{}' has zero length in the rest pose",
                    name(a),
                    name(b)
                )));
            }
        }
        Ok(Limb {
            upper,
            middle,
            lower,
            end,
        })
    }

    /// The shoulder or hip ball joint.
    #[must_use]
    pub fn upper(&self) -> usize {
        self.upper
    }

    /// The elbow or knee.
    #[must_use]
    pub fn middle(&self) -> usize {
        self.middle
    }

    /// The wrist or ankle.
    #[must_use]
    pub fn lower(&self) -> usize {
        self.lower
    }

    /// The hand or toe joint, when the rig has one.
    #[must_use]
    pub fn end(&self) -> Option<usize> {
        self.end
    }

    /// The chain's joints in order: upper, middle, lower, then end.
    #[must_use]
    pub fn joints(&self) -> Vec<usize> {
        let mut v = vec![self.upper, self.middle, self.lower];
        v.extend(self.end);
        v
    }
}

/// The joint names of a humanoid map: the JSON override format, and the
/// form [`HumanoidMap::names`] reports a detected map in.
///
/// Every key is optional; a key that is present replaces what detection
/// finds for that part, and an unknown key is an error. Limbs list three
/// or four joint names: upper (shoulder or hip ball joint), middle (elbow
/// or knee), lower (wrist or ankle) and optionally end (hand or toe).
///
/// ```json
/// {
///   "pelvis": "Hips",
///   "spine": ["LowerBack", "Spine", "Spine1"],
///   "neck": "Neck",
///   "head": "Head",
///   "left_arm": ["LeftArm", "LeftForeArm", "LeftHand", "LeftHandIndex1"],
///   "right_arm": ["RightArm", "RightForeArm", "RightHand"],
///   "left_leg": ["LeftUpLeg", "LeftLeg", "LeftFoot", "LeftToeBase"],
///   "right_leg": ["RightUpLeg", "RightLeg", "RightFoot", "RightToeBase"]
/// }
/// ```
///
/// Names match joints exactly (case-sensitively). The spine lists joints
/// from the pelvis up, each an ancestor of the next.
#[derive(Clone, Debug, Default, PartialEq, Eq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct HumanoidNames {
    /// The pelvis (usually the root or its child).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub pelvis: Option<String>,
    /// The spine joints from the pelvis (exclusive) to the neck (exclusive).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub spine: Option<Vec<String>>,
    /// The lowest neck joint.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub neck: Option<String>,
    /// The head.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub head: Option<String>,
    /// Shoulder, elbow, wrist\[, hand\].
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub left_arm: Option<Vec<String>>,
    /// Shoulder, elbow, wrist\[, hand\].
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub right_arm: Option<Vec<String>>,
    /// Hip, knee, ankle\[, toe\].
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub left_leg: Option<Vec<String>>,
    /// Hip, knee, ankle\[, toe\].
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub right_leg: Option<Vec<String>>,
}

impl HumanoidNames {
    /// Parses the JSON override format.
    ///
    /// # Errors
    /// [`Error::Parse`] (file `<input>`) with the line and column of the
    /// first JSON error, including unknown keys.
    pub fn from_json_str(json: &str) -> Result<HumanoidNames, Error> {
        serde_json::from_str(json).map_err(|e| Error::Parse {
            file: "<input>".into(),
            line: e.line(),
            column: e.column(),
            what: format!("humanoid map override: {e}"),
        })
    }

    /// The names as pretty-printed JSON in the override format.
    #[must_use]
    pub fn to_json_string(&self) -> String {
        // Serialising plain strings and vectors cannot fail.
        serde_json::to_string_pretty(self).unwrap_or_default()
    }

    fn limb(&self, id: LimbId) -> Option<&Vec<String>> {
        match id {
            LimbId::LeftArm => self.left_arm.as_ref(),
            LimbId::RightArm => self.right_arm.as_ref(),
            LimbId::LeftLeg => self.left_leg.as_ref(),
            LimbId::RightLeg => self.right_leg.as_ref(),
        }
    }

    fn limb_mut(&mut self, id: LimbId) -> &mut Option<Vec<String>> {
        match id {
            LimbId::LeftArm => &mut self.left_arm,
            LimbId::RightArm => &mut self.right_arm,
            LimbId::LeftLeg => &mut self.left_leg,
            LimbId::RightLeg => &mut self.right_leg,
        }
    }
}

/// Which joints of a skeleton are the parts of a humanoid, as joint
/// indices.
///
/// # How detection works
///
/// Each joint name is split into tokens (at `_ . - :` and spaces, at
/// camel-case boundaries and at digits; a `prefix:` such as `mixamorig:`
/// is dropped). A side is read from a leading or trailing `left`/`l` or
/// `right`/`r` token (`LeftUpLeg`, `UpperLeg_L`, `lThigh`, `l_knee`,
/// `lhand`), and the remaining tokens, lower-cased and joined, give the
/// joint's *base name* (`upleg`, `forearm`, `toebase`, …).
///
/// A limb is found from its **middle** joint (elbow: `forearm`,
/// `lowerarm`, `elbow`; knee: `leg`, `lowerleg`, `knee`, `shin`, `calf`),
/// the least ambiguous name of the chain. The upper joint (the shoulder or
/// hip ball joint) is then *by structure* the middle joint's parent — the
/// joint whose rotation swings the upper bone — so it does not matter that
/// `LeftShoulder` is the clavicle in the CMU MotionBuilder rig but the ball
/// joint in the 3ds Max and boxing rigs. The lower joint (wrist or ankle) is
/// the nearest descendant named `hand`/`wrist` or `foot`/`ankle` at a
/// non-zero distance, and the end (hand or toe) the nearest descendant of
/// that with an end name (`hand`, `mid…`, `fingers`, `index`, or `toe…`)
/// at a non-zero distance. Zero-length joints (`OFFSET 0 0 0`, such as
/// `LHipJoint` or `LeftFingerBase`) can therefore never be an elbow, knee,
/// wrist or ankle. When no middle joint is named, the limb is found from
/// its lower joint instead (its parent is the middle joint, the middle's
/// parent the upper one).
///
/// The pelvis is the lowest common ancestor of the two hips (or a joint
/// named `hips`/`hip`/`pelvis`, or the root); the head is the shallowest
/// joint named `head`; the neck the shallowest `neck`/`lowerneck`
/// ancestor of the head; the spine the joints strictly between the pelvis
/// and the neck (or head); the chest the lowest common ancestor of the two
/// shoulders.
///
/// A rig where a part cannot be found is still a valid skeleton: the map
/// lists what is missing ([`HumanoidMap::missing`]). Rigs whose names match
/// none of the conventions can name their joints in a JSON override file
/// ([`HumanoidNames`]).
///
/// Serialises (for `spacetime info --json`) as joint indices plus the
/// `missing` list; [`HumanoidMap::names`] gives the same map as joint
/// names in the override format.
#[derive(Clone, Debug, PartialEq, Eq)]
pub struct HumanoidMap {
    pelvis: usize,
    spine: Vec<usize>,
    neck: Option<usize>,
    head: Option<usize>,
    chest: Option<usize>,
    limbs: [Option<Limb>; 4],
}

impl Serialize for HumanoidMap {
    fn serialize<S: serde::Serializer>(&self, s: S) -> Result<S::Ok, S::Error> {
        use serde::ser::SerializeStruct;
        let mut st = s.serialize_struct("HumanoidMap", 10)?;
        st.serialize_field("pelvis", &self.pelvis)?;
        st.serialize_field("spine", &self.spine)?;
        st.serialize_field("neck", &self.neck)?;
        st.serialize_field("head", &self.head)?;
        st.serialize_field("chest", &self.chest)?;
        st.serialize_field("left_arm", &self.limbs[0])?;
        st.serialize_field("right_arm", &self.limbs[1])?;
        st.serialize_field("left_leg", &self.limbs[2])?;
        st.serialize_field("right_leg", &self.limbs[3])?;
        st.serialize_field("missing", &self.missing())?;
        st.end()
    }
}

impl HumanoidMap {
    /// Detects the humanoid parts of `skeleton` from joint names and the
    /// tree. Never fails: parts that cannot be found are `None` and listed
    /// by [`HumanoidMap::missing`].
    #[must_use]
    pub fn detect(skeleton: &Skeleton) -> HumanoidMap {
        Detector::new(skeleton)
            .run(&HumanoidNames::default())
            // With no overrides, no step can fail.
            .unwrap_or_else(|_| HumanoidMap {
                pelvis: 0,
                spine: Vec::new(),
                neck: None,
                head: None,
                chest: None,
                limbs: [None; 4],
            })
    }

    /// Detects the map with the parts named in `overrides` taken from
    /// there instead (derived parts such as the pelvis and spine follow
    /// the overridden limbs unless overridden themselves).
    ///
    /// # Errors
    /// [`Error::InvalidArgument`] when an override names a joint the
    /// skeleton does not have, a limb lists other than 3 or 4 joints, or
    /// the named joints do not form a valid chain (see [`Limb::new`]).
    pub fn detect_with(
        skeleton: &Skeleton,
        overrides: &HumanoidNames,
    ) -> Result<HumanoidMap, Error> {
        Detector::new(skeleton).run(overrides)
    }

    /// Detection with overrides parsed from the JSON override format
    /// ([`HumanoidNames`]).
    ///
    /// # Errors
    /// [`Error::Parse`] for malformed JSON, else as
    /// [`HumanoidMap::detect_with`].
    pub fn from_json_str(skeleton: &Skeleton, json: &str) -> Result<HumanoidMap, Error> {
        HumanoidMap::detect_with(skeleton, &HumanoidNames::from_json_str(json)?)
    }

    /// This map with the parts named in `overrides` replaced, keeping the
    /// other parts as they are.
    ///
    /// # Errors
    /// As [`HumanoidMap::detect_with`].
    pub fn with_overrides(
        &self,
        skeleton: &Skeleton,
        overrides: &HumanoidNames,
    ) -> Result<HumanoidMap, Error> {
        let mut merged = self.names(skeleton);
        let o = overrides;
        if o.pelvis.is_some() {
            merged.pelvis.clone_from(&o.pelvis);
            // A new pelvis changes the spine unless that is given too.
            merged.spine = None;
        }
        if o.spine.is_some() {
            merged.spine.clone_from(&o.spine);
        }
        if o.neck.is_some() {
            merged.neck.clone_from(&o.neck);
            if overrides.spine.is_none() {
                merged.spine = None;
            }
        }
        for id in LimbId::ALL {
            if let Some(l) = o.limb(id) {
                *merged.limb_mut(id) = Some(l.clone());
            }
        }
        if o.head.is_some() {
            merged.head.clone_from(&o.head);
        }
        HumanoidMap::detect_with(skeleton, &merged)
    }

    /// The pelvis joint.
    #[must_use]
    pub fn pelvis(&self) -> usize {
        self.pelvis
    }

    /// The spine joints from the pelvis (exclusive) up to the neck
    /// (exclusive), or to the head where there is no neck joint.
    #[must_use]
    pub fn spine(&self) -> &[usize] {
        &self.spine
    }

    /// The lowest neck joint.
    #[must_use]
    pub fn neck(&self) -> Option<usize> {
        self.neck
    }

    /// The head joint.
    #[must_use]
    pub fn head(&self) -> Option<usize> {
        self.head
    }

    /// The chest: the lowest common ancestor of the two shoulder joints,
    /// where both arms are found.
    #[must_use]
    pub fn chest(&self) -> Option<usize> {
        self.chest
    }

    /// The limb `id`, when found.
    #[must_use]
    pub fn limb(&self, id: LimbId) -> Option<&Limb> {
        self.limbs[id.index()].as_ref()
    }

    /// The parts that were not found, by name: any of `"head"`, `"neck"`,
    /// `"spine"` (no joint between pelvis and neck or head), and the limb
    /// names of [`LimbId::name`]. Empty for a complete humanoid.
    #[must_use]
    pub fn missing(&self) -> Vec<&'static str> {
        let mut m = Vec::new();
        if self.head.is_none() {
            m.push("head");
        }
        if self.neck.is_none() {
            m.push("neck");
        }
        if self.spine.is_empty() {
            m.push("spine");
        }
        for id in LimbId::ALL {
            if self.limb(id).is_none() {
                m.push(id.name());
            }
        }
        m
    }

    /// Whether the head and all four limbs were found (the parts editing
    /// needs; a missing neck joint or an empty spine do not count).
    #[must_use]
    pub fn has_head_and_limbs(&self) -> bool {
        self.head.is_some() && self.limbs.iter().all(Option::is_some)
    }

    /// The map as joint names, in the JSON override format.
    ///
    /// # Panics
    /// If the map was detected on another skeleton with fewer joints.
    #[must_use]
    pub fn names(&self, skeleton: &Skeleton) -> HumanoidNames {
        let n = |i: usize| skeleton.joint(i).name.clone();
        let mut out = HumanoidNames {
            pelvis: Some(n(self.pelvis)),
            spine: Some(self.spine.iter().map(|&i| n(i)).collect()),
            neck: self.neck.map(n),
            head: self.head.map(n),
            ..HumanoidNames::default()
        };
        for id in LimbId::ALL {
            *out.limb_mut(id) = self
                .limb(id)
                .map(|l| l.joints().into_iter().map(n).collect());
        }
        out
    }
}

/// The rest-pose world positions of every joint (root at its OFFSET,
/// identity rotations).
pub(crate) fn rest_positions(skeleton: &Skeleton) -> Vec<DVec3> {
    let (pose, translations) = skeleton.rest_pose();
    forward_kinematics(skeleton, &pose, &translations)
        .into_iter()
        .map(|w| w.position_world)
        .collect()
}

/// Distances at or below this count as zero: 1e-6 of the rest pose's size
/// (or 1e-9 absolute for a degenerate one).
fn length_epsilon(rest: &[DVec3]) -> f64 {
    let (mut lo, mut hi) = (DVec3::splat(f64::INFINITY), DVec3::splat(f64::NEG_INFINITY));
    for p in rest {
        lo = lo.min(*p);
        hi = hi.max(*p);
    }
    let size = (hi - lo).max_element();
    if size.is_finite() && size > 0.0 {
        size * 1e-6
    } else {
        1e-9
    }
}

#[derive(Clone, Copy, Debug, PartialEq, Eq)]
enum Side {
    Left,
    Right,
}

/// A joint name split into an optional side and a base name.
#[derive(Clone, Debug, PartialEq, Eq)]
struct ParsedName {
    side: Option<Side>,
    base: String,
}

/// Splits a name into lower-case alphabetic tokens: at separators, at
/// camel-case boundaries and around digits (digits are dropped).
fn tokens(name: &str) -> Vec<String> {
    let name = name.rsplit(':').next().unwrap_or(name);
    let chars: Vec<char> = name.chars().collect();
    let mut out: Vec<String> = Vec::new();
    let mut cur = String::new();
    for (k, &c) in chars.iter().enumerate() {
        if !c.is_alphabetic() {
            if !cur.is_empty() {
                out.push(std::mem::take(&mut cur));
            }
            continue;
        }
        let prev = if k > 0 { Some(chars[k - 1]) } else { None };
        let next = chars.get(k + 1).copied();
        let boundary = c.is_uppercase()
            && prev.is_some_and(|p| {
                p.is_lowercase() || (p.is_uppercase() && next.is_some_and(char::is_lowercase))
            });
        if boundary && !cur.is_empty() {
            out.push(std::mem::take(&mut cur));
        }
        cur.extend(c.to_lowercase());
    }
    if !cur.is_empty() {
        out.push(cur);
    }
    out
}

fn side_of(token: &str) -> Option<Side> {
    match token {
        "left" | "l" => Some(Side::Left),
        "right" | "r" => Some(Side::Right),
        _ => None,
    }
}

/// Every base name a limb or trunk role can have.
const KNOWN_BASES: &[&str] = &[
    "arm",
    "upperarm",
    "uparm",
    "shoulder",
    "shldr",
    "humerus",
    "forearm",
    "lowerarm",
    "lowarm",
    "loarm",
    "elbow",
    "hand",
    "wrist",
    "fingers",
    "finger",
    "fingerbase",
    "handindex",
    "index",
    "mid",
    "middle",
    "handmiddle",
    "upleg",
    "upperleg",
    "thigh",
    "hip",
    "femur",
    "leg",
    "lowerleg",
    "lowleg",
    "loleg",
    "knee",
    "shin",
    "calf",
    "foot",
    "ankle",
    "toe",
    "toes",
    "toebase",
    "ball",
    "collar",
    "clavicle",
    "buttock",
];

fn parse_name(name: &str) -> ParsedName {
    let mut t = tokens(name);
    let mut side = None;
    if t.len() > 1 {
        if let Some(s) = side_of(&t[0]) {
            side = Some(s);
            t.remove(0);
        } else if let Some(s) = t.last().and_then(|l| side_of(l)) {
            side = Some(s);
            t.pop();
        }
    } else if let Some(only) = t.first() {
        // "lhand", "rfoot", "leftknee": a side glued to a known base name.
        for (prefix, s) in [
            ("left", Side::Left),
            ("right", Side::Right),
            ("l", Side::Left),
            ("r", Side::Right),
        ] {
            if let Some(rest) = only.strip_prefix(prefix) {
                if KNOWN_BASES.contains(&rest) {
                    side = Some(s);
                    t = vec![rest.to_owned()];
                    break;
                }
            }
        }
    }
    ParsedName {
        side,
        base: t.concat(),
    }
}

const ARM_MIDDLE: &[&str] = &["forearm", "lowerarm", "lowarm", "loarm", "elbow"];
const ARM_LOWER: &[&str] = &["hand", "wrist"];
const LEG_MIDDLE: &[&str] = &["leg", "lowerleg", "lowleg", "loleg", "knee", "shin", "calf"];
const LEG_LOWER: &[&str] = &["foot", "ankle"];
/// End names in order of preference.
const ARM_END: &[&[&str]] = &[
    &["hand"],
    &["mid", "middle", "handmiddle"],
    &["fingers", "finger"],
    &["handindex", "index"],
];
const LEG_END: &[&[&str]] = &[&["toebase", "toe", "toes"], &["ball"]];
const HEAD: &[&str] = &["head"];
const NECK: &[&str] = &["neck", "lowerneck", "upperneck"];
const PELVIS: &[&str] = &["hips", "hip", "pelvis"];

struct Detector<'a> {
    skeleton: &'a Skeleton,
    rest: Vec<DVec3>,
    names: Vec<ParsedName>,
    eps: f64,
}

impl<'a> Detector<'a> {
    fn new(skeleton: &'a Skeleton) -> Self {
        let rest = rest_positions(skeleton);
        let eps = length_epsilon(&rest);
        let names = skeleton
            .joints()
            .iter()
            .map(|j| parse_name(&j.name))
            .collect();
        Self {
            skeleton,
            rest,
            names,
            eps,
        }
    }

    fn lookup(&self, name: &str) -> Result<usize, Error> {
        self.skeleton.find(name).ok_or_else(|| {
            Error::InvalidArgument(format!(
                "humanoid map override names joint '{name}', which the skeleton does not have"
            ))
        })
    }

    fn is(&self, i: usize, side: Option<Side>, bases: &[&str]) -> bool {
        let p = &self.names[i];
        p.side == side && bases.contains(&p.base.as_str())
    }

    fn dist(&self, a: usize, b: usize) -> f64 {
        self.rest[a].distance(self.rest[b])
    }

    fn depth(&self, mut i: usize) -> usize {
        let mut d = 0;
        while let Some(p) = self.skeleton.parent(i) {
            d += 1;
            i = p;
        }
        d
    }

    /// Descendants of `i` (exclusive) in breadth-first order, up to
    /// `max_depth` levels below it.
    fn descendants(&self, i: usize, max_depth: usize) -> Vec<usize> {
        let mut out = Vec::new();
        let mut level = vec![i];
        for _ in 0..max_depth {
            let next: Vec<usize> = level
                .iter()
                .flat_map(|&j| self.skeleton.children(j).iter().copied())
                .collect();
            if next.is_empty() {
                break;
            }
            out.extend(&next);
            level = next;
        }
        out
    }

    fn lca(&self, a: usize, b: usize) -> usize {
        let mut a = a;
        loop {
            if self.skeleton.is_ancestor_or_self(a, b) {
                return a;
            }
            match self.skeleton.parent(a) {
                Some(p) => a = p,
                None => return 0,
            }
        }
    }

    /// The first descendant of `from` (within a few levels) whose base is
    /// in `bases` and which lies at a non-zero distance from `from`.
    fn named_descendant(&self, from: usize, side: Option<Side>, bases: &[&str]) -> Option<usize> {
        self.descendants(from, 4)
            .into_iter()
            .find(|&d| self.is(d, side, bases) && self.dist(d, from) > self.eps)
    }

    /// The structural continuation of a chain below `from`: follow the
    /// only (or first) child until a joint at a non-zero distance.
    fn next_along(&self, from: usize) -> Option<usize> {
        let mut cur = from;
        for _ in 0..4 {
            let c = *self.skeleton.children(cur).first()?;
            if self.dist(c, from) > self.eps {
                return Some(c);
            }
            cur = c;
        }
        None
    }

    fn limb_from_middle(&self, id: LimbId, middle: usize) -> Option<Limb> {
        let side = Some(id.side());
        let upper = self.skeleton.parent(middle)?;
        let lower_names = if id.is_leg() { LEG_LOWER } else { ARM_LOWER };
        let lower = self
            .named_descendant(middle, side, lower_names)
            .or_else(|| self.next_along(middle))?;
        let end = self.end_of(id, lower);
        Limb::new_in(self.skeleton, &self.rest, upper, middle, lower, end).ok()
    }

    fn limb_from_lower(&self, id: LimbId, lower: usize) -> Option<Limb> {
        let mut lower = lower;
        // A zero-length joint coincides with its parent: the real joint is
        // the parent.
        while self.skeleton.joint(lower).offset.length() <= self.eps {
            lower = self.skeleton.parent(lower)?;
        }
        let middle = self.skeleton.parent(lower)?;
        let upper = self.skeleton.parent(middle)?;
        let end = self.end_of(id, lower);
        Limb::new_in(self.skeleton, &self.rest, upper, middle, lower, end).ok()
    }

    fn end_of(&self, id: LimbId, lower: usize) -> Option<usize> {
        let side = Some(id.side());
        let groups = if id.is_leg() { LEG_END } else { ARM_END };
        for g in groups {
            // A wrist-named lower joint may be followed by a hand joint; a
            // hand-named one is not its own end.
            if let Some(e) = self.named_descendant(lower, side, g) {
                return Some(e);
            }
        }
        if id.is_leg() {
            // An unnamed single toe joint.
            let kids = self.skeleton.children(lower);
            if kids.len() == 1 && self.dist(kids[0], lower) > self.eps {
                return Some(kids[0]);
            }
        }
        None
    }

    fn detect_limb(&self, id: LimbId) -> Option<Limb> {
        let side = Some(id.side());
        let (middle_names, lower_names) = if id.is_leg() {
            (LEG_MIDDLE, LEG_LOWER)
        } else {
            (ARM_MIDDLE, ARM_LOWER)
        };
        let n = self.skeleton.len();
        let mut by_depth: Vec<usize> = (0..n).collect();
        by_depth.sort_by_key(|&i| self.depth(i));
        by_depth
            .iter()
            .filter(|&&i| self.is(i, side, middle_names))
            .find_map(|&m| self.limb_from_middle(id, m))
            .or_else(|| {
                by_depth
                    .iter()
                    .filter(|&&i| self.is(i, side, lower_names))
                    .find_map(|&w| self.limb_from_lower(id, w))
            })
    }

    fn limb_override(&self, names: &[String]) -> Result<Limb, Error> {
        if !(3..=4).contains(&names.len()) {
            return Err(Error::InvalidArgument(format!(
                "a limb override lists {} joints; it needs 3 or 4 (upper, middle, lower[, end])",
                names.len()
            )));
        }
        let ix: Vec<usize> = names
            .iter()
            .map(|s| self.lookup(s))
            .collect::<Result<_, _>>()?;
        Limb::new_in(
            self.skeleton,
            &self.rest,
            ix[0],
            ix[1],
            ix[2],
            ix.get(3).copied(),
        )
    }

    fn run(&self, o: &HumanoidNames) -> Result<HumanoidMap, Error> {
        let mut limbs = [None; 4];
        for id in LimbId::ALL {
            limbs[id.index()] = match o.limb(id) {
                Some(names) => Some(self.limb_override(names)?),
                None => self.detect_limb(id),
            };
        }
        // A limb must branch off the trunk: drop a detected one whose upper
        // joint is also an ancestor of the opposite limb (a mismatch).
        for id in LimbId::ALL {
            if o.limb(id).is_some() {
                continue;
            }
            if let (Some(a), Some(b)) = (limbs[id.index()], limbs[id.mirrored().index()]) {
                if self.skeleton.is_ancestor_or_self(a.upper, b.upper) {
                    limbs[id.index()] = None;
                }
            }
        }
        let leg = |id: LimbId| limbs[id.index()].map(|l: Limb| l.upper);
        let by_depth_named = |bases: &[&str]| {
            (0..self.skeleton.len())
                .filter(|&i| self.is(i, None, bases))
                .min_by_key(|&i| self.depth(i))
        };
        let pelvis = match &o.pelvis {
            Some(name) => self.lookup(name)?,
            None => match (leg(LimbId::LeftLeg), leg(LimbId::RightLeg)) {
                (Some(a), Some(b)) => self.lca(a, b),
                _ => by_depth_named(PELVIS).unwrap_or(0),
            },
        };
        let head = match &o.head {
            Some(name) => Some(self.lookup(name)?),
            None => by_depth_named(HEAD),
        };
        let neck = match &o.neck {
            Some(name) => Some(self.lookup(name)?),
            None => head.and_then(|h| {
                let mut best = None;
                let mut cur = self.skeleton.parent(h);
                while let Some(c) = cur {
                    if c == pelvis {
                        break;
                    }
                    if self.is(c, None, NECK) {
                        best = Some(c);
                    }
                    cur = self.skeleton.parent(c);
                }
                best
            }),
        };
        let spine = match &o.spine {
            Some(names) => {
                let ix: Vec<usize> = names
                    .iter()
                    .map(|s| self.lookup(s))
                    .collect::<Result<_, _>>()?;
                for w in ix.windows(2) {
                    if w[0] == w[1] || !self.skeleton.is_ancestor_or_self(w[0], w[1]) {
                        return Err(Error::InvalidArgument(format!(
                            "spine joint '{}' is not an ancestor of '{}'",
                            self.skeleton.joint(w[0]).name,
                            self.skeleton.joint(w[1]).name
                        )));
                    }
                }
                ix
            }
            None => match neck.or(head) {
                Some(top) if top != pelvis && self.skeleton.is_ancestor_or_self(pelvis, top) => {
                    let mut v = Vec::new();
                    let mut cur = self.skeleton.parent(top);
                    while let Some(c) = cur {
                        if c == pelvis {
                            break;
                        }
                        v.push(c);
                        cur = self.skeleton.parent(c);
                    }
                    v.reverse();
                    v
                }
                _ => Vec::new(),
            },
        };
        let chest = match (limbs[0], limbs[1]) {
            (Some(a), Some(b)) => Some(self.lca(a.upper, b.upper)),
            _ => None,
        };
        Ok(HumanoidMap {
            pelvis,
            spine,
            neck,
            head,
            chest,
            limbs,
        })
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::{Channel, Joint};

    fn joint(name: &str, parent: Option<usize>, offset: [f64; 3]) -> Joint {
        Joint {
            name: name.into(),
            parent,
            offset: DVec3::from(offset),
            channels: vec![Channel::Zrotation, Channel::Xrotation, Channel::Yrotation],
            end_site: None,
        }
    }

    /// A skeleton from (name, parent name, offset) rows in depth-first order.
    fn build(rows: &[(&str, &str, [f64; 3])]) -> Skeleton {
        let mut joints: Vec<Joint> = Vec::new();
        for (name, parent, off) in rows {
            let p = joints.iter().position(|j| j.name == *parent);
            joints.push(joint(name, p, *off));
        }
        Skeleton::new(joints).unwrap()
    }

    fn names_of(s: &Skeleton, m: &HumanoidMap, id: LimbId) -> Vec<String> {
        m.limb(id)
            .map(|l| {
                l.joints()
                    .into_iter()
                    .map(|i| s.joint(i).name.clone())
                    .collect()
            })
            .unwrap_or_default()
    }

    #[test]
    fn tokens_split_common_styles() {
        assert_eq!(tokens("LeftUpLeg"), ["left", "up", "leg"]);
        assert_eq!(tokens("mixamorig:LeftForeArm"), ["left", "fore", "arm"]);
        assert_eq!(tokens("UpperLeg_L"), ["upper", "leg", "l"]);
        assert_eq!(tokens("LHipJoint"), ["l", "hip", "joint"]);
        assert_eq!(tokens("lThigh"), ["l", "thigh"]);
        assert_eq!(tokens("LeftHandIndex1"), ["left", "hand", "index"]);
        assert_eq!(tokens("joint_Root"), ["joint", "root"]);
    }

    #[test]
    fn names_parse_to_side_and_base() {
        let p = |s: &str| {
            let n = parse_name(s);
            (n.side, n.base)
        };
        assert_eq!(p("LeftUpLeg"), (Some(Side::Left), "upleg".into()));
        assert_eq!(p("RightForeArm"), (Some(Side::Right), "forearm".into()));
        assert_eq!(p("Toes_L"), (Some(Side::Left), "toes".into()));
        assert_eq!(p("lShldr"), (Some(Side::Left), "shldr".into()));
        assert_eq!(p("rButtock"), (Some(Side::Right), "buttock".into()));
        assert_eq!(p("lhand"), (Some(Side::Left), "hand".into()));
        assert_eq!(p("lowerback"), (None, "lowerback".into()));
        assert_eq!(p("l_knee"), (Some(Side::Left), "knee".into()));
        assert_eq!(p("mixamorig:RightLeg"), (Some(Side::Right), "leg".into()));
        assert_eq!(p("Neck1"), (None, "neck".into()));
        assert_eq!(p("hip"), (None, "hip".into()));
    }

    /// The CMU MotionBuilder layout: `LeftShoulder` is a zero-length
    /// clavicle and `LeftArm` the ball joint.
    fn cmu_mb() -> Skeleton {
        build(&[
            ("Hips", "", [0.0, 0.0, 0.0]),
            ("LHipJoint", "Hips", [0.0, 0.0, 0.0]),
            ("LeftUpLeg", "LHipJoint", [1.6, -1.8, 0.6]),
            ("LeftLeg", "LeftUpLeg", [2.6, -7.1, 0.0]),
            ("LeftFoot", "LeftLeg", [2.5, -6.8, 0.0]),
            ("LeftToeBase", "LeftFoot", [0.2, -0.5, 2.1]),
            ("RHipJoint", "Hips", [0.0, 0.0, 0.0]),
            ("RightUpLeg", "RHipJoint", [-1.6, -1.8, 0.6]),
            ("RightLeg", "RightUpLeg", [-2.6, -7.1, 0.0]),
            ("RightFoot", "RightLeg", [-2.5, -6.8, 0.0]),
            ("RightToeBase", "RightFoot", [-0.2, -0.5, 2.1]),
            ("LowerBack", "Hips", [0.0, 0.0, 0.0]),
            ("Spine", "LowerBack", [0.0, 2.0, 0.0]),
            ("Spine1", "Spine", [0.0, 2.0, 0.0]),
            ("Neck", "Spine1", [0.0, 0.0, 0.0]),
            ("Neck1", "Neck", [0.0, 1.5, 0.0]),
            ("Head", "Neck1", [0.0, 1.5, 0.0]),
            ("LeftShoulder", "Spine1", [0.0, 0.0, 0.0]),
            ("LeftArm", "LeftShoulder", [3.5, 0.9, 0.0]),
            ("LeftForeArm", "LeftArm", [4.9, 0.0, 0.0]),
            ("LeftHand", "LeftForeArm", [3.4, 0.0, 0.0]),
            ("LeftFingerBase", "LeftHand", [0.0, 0.0, 0.0]),
            ("LeftHandIndex1", "LeftFingerBase", [0.5, 0.0, 0.0]),
            ("LThumb", "LeftHand", [0.0, 0.0, 0.0]),
            ("RightShoulder", "Spine1", [0.0, 0.0, 0.0]),
            ("RightArm", "RightShoulder", [-3.5, 0.8, 0.0]),
            ("RightForeArm", "RightArm", [-5.0, 0.0, 0.0]),
            ("RightHand", "RightForeArm", [-3.4, 0.0, 0.0]),
        ])
    }

    #[test]
    fn cmu_mb_layout() {
        let s = cmu_mb();
        let m = HumanoidMap::detect(&s);
        assert_eq!(
            names_of(&s, &m, LimbId::LeftArm),
            ["LeftArm", "LeftForeArm", "LeftHand", "LeftHandIndex1"]
        );
        assert_eq!(
            names_of(&s, &m, LimbId::RightArm),
            ["RightArm", "RightForeArm", "RightHand"]
        );
        assert_eq!(
            names_of(&s, &m, LimbId::LeftLeg),
            ["LeftUpLeg", "LeftLeg", "LeftFoot", "LeftToeBase"]
        );
        assert_eq!(s.joint(m.pelvis()).name, "Hips");
        assert_eq!(m.head().map(|h| s.joint(h).name.as_str()), Some("Head"));
        assert_eq!(m.neck().map(|h| s.joint(h).name.as_str()), Some("Neck"));
        let spine: Vec<&str> = m
            .spine()
            .iter()
            .map(|&i| s.joint(i).name.as_str())
            .collect();
        assert_eq!(spine, ["LowerBack", "Spine", "Spine1"]);
        assert_eq!(m.chest().map(|h| s.joint(h).name.as_str()), Some("Spine1"));
        assert!(m.missing().is_empty(), "{:?}", m.missing());
    }

    /// The 3ds Max / boxing layout: `LeftShoulder` is the ball joint.
    #[test]
    fn max_layout() {
        let s = build(&[
            ("Hips", "", [0.0, 0.0, 0.0]),
            ("LHipJoint", "Hips", [0.0, 0.0, 0.0]),
            ("LeftHip", "LHipJoint", [1.2, -1.6, 0.7]),
            ("LeftKnee", "LeftHip", [2.5, -6.9, 0.0]),
            ("LeftAnkle", "LeftKnee", [2.4, -6.5, 0.0]),
            ("LeftToe", "LeftAnkle", [0.1, -0.4, 2.2]),
            ("lowerback", "Hips", [0.0, 0.0, 0.0]),
            ("Chest", "lowerback", [0.0, 2.0, 0.0]),
            ("Chest2", "Chest", [0.0, 2.0, 0.0]),
            ("lowerneck", "Chest2", [0.0, 0.0, 0.0]),
            ("Neck", "lowerneck", [0.0, 1.6, 0.1]),
            ("Head", "Neck", [0.0, 1.6, 0.0]),
            ("LeftCollar", "Chest2", [0.0, 0.0, 0.0]),
            ("LeftShoulder", "LeftCollar", [3.0, 1.5, 0.0]),
            ("LeftElbow", "LeftShoulder", [0.0, -4.3, 0.0]),
            ("LeftWrist", "LeftElbow", [0.0, -3.3, 0.0]),
            ("lhand", "LeftWrist", [0.0, 0.0, 0.0]),
            ("LFingers", "lhand", [0.0, -0.7, 0.0]),
        ]);
        let m = HumanoidMap::detect(&s);
        assert_eq!(
            names_of(&s, &m, LimbId::LeftArm),
            ["LeftShoulder", "LeftElbow", "LeftWrist", "LFingers"]
        );
        assert_eq!(
            names_of(&s, &m, LimbId::LeftLeg),
            ["LeftHip", "LeftKnee", "LeftAnkle", "LeftToe"]
        );
        assert_eq!(
            m.neck().map(|h| s.joint(h).name.as_str()),
            Some("lowerneck")
        );
        assert_eq!(m.missing(), ["right_arm", "right_leg"]);
        assert!(!m.has_head_and_limbs());
    }

    #[test]
    fn daz_and_bandai_layouts() {
        let daz = build(&[
            ("hip", "", [0.0, 0.0, 0.0]),
            ("abdomen", "hip", [0.0, 20.0, 0.0]),
            ("chest", "abdomen", [0.0, 12.0, 0.0]),
            ("neck", "chest", [0.0, 22.0, 0.0]),
            ("head", "neck", [0.0, 7.0, 0.0]),
            ("lCollar", "chest", [2.7, 19.0, 0.0]),
            ("lShldr", "lCollar", [8.8, -2.0, 0.0]),
            ("lForeArm", "lShldr", [28.0, 0.0, 0.0]),
            ("lHand", "lForeArm", [22.0, 0.0, 0.0]),
            ("lThumb1", "lHand", [1.0, 0.0, 3.0]),
            ("lMid1", "lHand", [4.0, 0.0, 0.0]),
            ("lButtock", "hip", [8.8, 4.4, 1.0]),
            ("lThigh", "lButtock", [0.0, -1.7, -2.0]),
            ("lShin", "lThigh", [0.0, -37.0, 0.0]),
            ("lFoot", "lShin", [0.0, -45.0, 0.0]),
        ]);
        let m = HumanoidMap::detect(&daz);
        assert_eq!(
            names_of(&daz, &m, LimbId::LeftArm),
            ["lShldr", "lForeArm", "lHand", "lMid1"]
        );
        assert_eq!(
            names_of(&daz, &m, LimbId::LeftLeg),
            ["lThigh", "lShin", "lFoot"]
        );
        let spine: Vec<&str> = m
            .spine()
            .iter()
            .map(|&i| daz.joint(i).name.as_str())
            .collect();
        assert_eq!(spine, ["abdomen", "chest"]);

        let bandai = build(&[
            ("joint_Root", "", [0.0, 0.0, 0.0]),
            ("Hips", "joint_Root", [0.0, 93.0, 0.0]),
            ("Spine", "Hips", [15.0, 0.0, 0.0]),
            ("Chest", "Spine", [9.0, 0.0, 0.0]),
            ("Neck", "Chest", [16.0, 0.0, 0.0]),
            ("Head", "Neck", [6.0, 0.0, 0.0]),
            ("Shoulder_R", "Chest", [13.0, 0.0, -5.0]),
            ("UpperArm_R", "Shoulder_R", [-5.0, 0.0, 0.0]),
            ("LowerArm_R", "UpperArm_R", [-24.0, 0.0, 0.0]),
            ("Hand_R", "LowerArm_R", [-22.0, 0.0, 0.0]),
            ("UpperLeg_R", "Hips", [-2.0, 6.5, 0.0]),
            ("LowerLeg_R", "UpperLeg_R", [-39.0, 0.0, 0.0]),
            ("Foot_R", "LowerLeg_R", [-41.0, 0.0, 0.0]),
            ("Toes_R", "Foot_R", [-11.0, 0.0, 0.0]),
        ]);
        let m = HumanoidMap::detect(&bandai);
        assert_eq!(
            names_of(&bandai, &m, LimbId::RightArm),
            ["UpperArm_R", "LowerArm_R", "Hand_R"]
        );
        assert_eq!(
            names_of(&bandai, &m, LimbId::RightLeg),
            ["UpperLeg_R", "LowerLeg_R", "Foot_R", "Toes_R"]
        );
        assert_eq!(bandai.joint(m.pelvis()).name, "Hips");
    }

    #[test]
    fn zero_length_middle_is_rejected() {
        // "LeftForeArm" at the elbow's place has zero length: no arm.
        let s = build(&[
            ("Hips", "", [0.0, 0.0, 0.0]),
            ("LeftArm", "Hips", [3.0, 0.0, 0.0]),
            ("LeftForeArm", "LeftArm", [0.0, 0.0, 0.0]),
            ("LeftHand", "LeftForeArm", [0.0, 0.0, 0.0]),
        ]);
        let m = HumanoidMap::detect(&s);
        assert!(m.limb(LimbId::LeftArm).is_none());
        assert!(m.missing().contains(&"left_arm"));
    }

    #[test]
    fn overrides_from_json() {
        let s = build(&[
            ("root", "", [0.0, 0.0, 0.0]),
            ("a", "root", [3.0, 0.0, 0.0]),
            ("b", "a", [0.0, -4.0, 0.0]),
            ("c", "b", [0.0, -4.0, 0.0]),
            ("top", "root", [0.0, 5.0, 0.0]),
        ]);
        let m = HumanoidMap::detect(&s);
        assert!(m.limb(LimbId::LeftLeg).is_none());
        let json = r#"{ "left_leg": ["a", "b", "c"], "head": "top" }"#;
        let m = HumanoidMap::from_json_str(&s, json).unwrap();
        let l = m.limb(LimbId::LeftLeg).unwrap();
        assert_eq!((l.upper(), l.middle(), l.lower(), l.end()), (1, 2, 3, None));
        assert_eq!(m.head(), Some(4));
        // The reported names round-trip through the override format.
        let names = m.names(&s);
        let back = HumanoidNames::from_json_str(&names.to_json_string()).unwrap();
        assert_eq!(back, names);
        assert_eq!(HumanoidMap::detect_with(&s, &back).unwrap(), m);
        // Unknown joints, keys, wrong chains and bad JSON are errors.
        assert!(HumanoidMap::from_json_str(&s, r#"{"left_leg": ["a", "b", "zz"]}"#).is_err());
        assert!(HumanoidMap::from_json_str(&s, r#"{"left_leg": ["c", "b", "a"]}"#).is_err());
        assert!(HumanoidMap::from_json_str(&s, r#"{"left_leg": ["a", "b"]}"#).is_err());
        assert!(matches!(
            HumanoidMap::from_json_str(&s, r#"{"tail": "a"}"#),
            Err(Error::Parse { .. })
        ));
        let with = HumanoidMap::detect(&s)
            .with_overrides(&s, &HumanoidNames::from_json_str(json).unwrap())
            .unwrap();
        assert_eq!(with, m);
    }

    #[test]
    fn serialises_indices_and_missing() {
        let s = cmu_mb();
        let m = HumanoidMap::detect(&s);
        let v: serde_json::Value = serde_json::to_value(&m).unwrap();
        assert_eq!(v["pelvis"], 0);
        assert_eq!(v["left_leg"]["middle"], 3);
        assert_eq!(v["missing"], serde_json::json!([]));
    }

    #[test]
    fn single_joint_rig_is_valid_but_empty() {
        let s = build(&[("only", "", [0.0, 0.0, 0.0])]);
        let m = HumanoidMap::detect(&s);
        assert_eq!(m.pelvis(), 0);
        assert_eq!(m.missing().len(), 7);
    }
}
