//! The map's types: the four limbs and the joints of each part.

use glam::DVec3;
use serde::{Deserialize, Serialize};

use crate::{Error, Skeleton, forward_kinematics};

use super::detect::Detector;
use super::names::{HumanoidNames, Side};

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

    pub(super) fn side(self) -> Side {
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
    pub(super) upper: usize,
    pub(super) middle: usize,
    pub(super) lower: usize,
    pub(super) end: Option<usize>,
}

impl Limb {
    /// A limb from joint indices of `skeleton`.
    ///
    /// # Errors
    /// An argument error ([`Error::is_argument`]) when an index is out of range, the joints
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

    pub(super) fn new_in(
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
                return Err(Error::joint(
                    i.to_string(),
                    format!("limb joint index {i} is outside the skeleton's {n} joints"),
                ));
            }
        }
        let mut chain = vec![upper, middle, lower];
        chain.extend(end);
        for w in chain.windows(2) {
            if w[0] == w[1] || !skeleton.is_ancestor_or_self(w[0], w[1]) {
                return Err(Error::joint(
                    name(w[0]),
                    format!(
                        "limb joint '{}' is not an ancestor of '{}'",
                        name(w[0]),
                        name(w[1])
                    ),
                ));
            }
        }
        let eps = length_epsilon(rest);
        for (a, b) in [(upper, middle), (middle, lower)] {
            if rest[a].distance(rest[b]) <= eps {
                return Err(Error::joint(
                    name(b),
                    format!(
                        "limb bone '{}'–'{}' has zero length in the rest pose",
                        name(a),
                        name(b)
                    ),
                ));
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
///
/// Two maps are equal when they map the same joints to the same parts,
/// whatever rules found them ([`HumanoidMap::rules`]).
#[derive(Clone, Debug)]
pub struct HumanoidMap {
    pub(super) pelvis: usize,
    pub(super) spine: Vec<usize>,
    pub(super) neck: Option<usize>,
    pub(super) head: Option<usize>,
    pub(super) chest: Option<usize>,
    /// Left, right: the joint between the chest and the shoulder ball joint.
    pub(super) clavicles: [Option<usize>; 2],
    pub(super) limbs: [Option<Limb>; 4],
    pub(super) rules: Vec<PartRule>,
}

/// Which rule found one joint of a [`HumanoidMap`]: the part it plays and
/// how it was found (a name, the tree structure, or the override file).
#[derive(Clone, Debug, PartialEq, Eq, Serialize)]
pub struct PartRule {
    /// The part: `pelvis`, `spine.0`, `chest`, `neck`, `head`,
    /// `left_arm.clavicle`, `left_arm.shoulder`, `left_arm.elbow`,
    /// `left_arm.wrist`, `left_arm.hand`, `left_leg.hip`, `left_leg.knee`,
    /// `left_leg.ankle`, `left_leg.toe`, and the same on the right.
    pub part: String,
    /// The joint's index.
    pub joint: usize,
    /// How it was found, for people: `name 'forearm'`, `structure: the
    /// parent of the elbow`, `the --humanoid map file`, ….
    pub rule: String,
}

impl PartRule {
    pub(super) fn new(part: impl Into<String>, joint: usize, rule: impl Into<String>) -> Self {
        Self {
            part: part.into(),
            joint,
            rule: rule.into(),
        }
    }
}

impl PartialEq for HumanoidMap {
    fn eq(&self, o: &Self) -> bool {
        (
            self.pelvis,
            &self.spine,
            self.neck,
            self.head,
            self.chest,
            self.clavicles,
            self.limbs,
        ) == (
            o.pelvis,
            &o.spine,
            o.neck,
            o.head,
            o.chest,
            o.clavicles,
            o.limbs,
        )
    }
}

impl Eq for HumanoidMap {}

impl Serialize for HumanoidMap {
    fn serialize<S: serde::Serializer>(&self, s: S) -> Result<S::Ok, S::Error> {
        use serde::ser::SerializeStruct;
        let mut st = s.serialize_struct("HumanoidMap", 13)?;
        st.serialize_field("pelvis", &self.pelvis)?;
        st.serialize_field("spine", &self.spine)?;
        st.serialize_field("neck", &self.neck)?;
        st.serialize_field("head", &self.head)?;
        st.serialize_field("chest", &self.chest)?;
        st.serialize_field("left_clavicle", &self.clavicles[0])?;
        st.serialize_field("right_clavicle", &self.clavicles[1])?;
        st.serialize_field("left_arm", &self.limbs[0])?;
        st.serialize_field("right_arm", &self.limbs[1])?;
        st.serialize_field("left_leg", &self.limbs[2])?;
        st.serialize_field("right_leg", &self.limbs[3])?;
        st.serialize_field("missing", &self.missing())?;
        st.serialize_field("rules", &self.rules)?;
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
                clavicles: [None; 2],
                limbs: [None; 4],
                rules: Vec::new(),
            })
    }

    /// Detects the map with the parts named in `overrides` taken from
    /// there instead (derived parts such as the pelvis and spine follow
    /// the overridden limbs unless overridden themselves).
    ///
    /// # Errors
    /// An argument error ([`Error::is_argument`]) when an override names a joint the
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
        if o.left_clavicle.is_some() {
            merged.left_clavicle.clone_from(&o.left_clavicle);
        }
        if o.right_clavicle.is_some() {
            merged.right_clavicle.clone_from(&o.right_clavicle);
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

    /// The clavicle of `arm` (`LimbId::LeftArm` or `RightArm`): the joint
    /// between the chest and the shoulder ball joint (`LeftShoulder` in
    /// the CMU MotionBuilder and Mixamo rigs, `lCollar`, `shoulder.L`), when
    /// the rig has one. `None` for a leg.
    #[must_use]
    pub fn clavicle(&self, arm: LimbId) -> Option<usize> {
        match arm {
            LimbId::LeftArm => self.clavicles[0],
            LimbId::RightArm => self.clavicles[1],
            _ => None,
        }
    }

    /// How each mapped joint was found, pelvis first, then spine, chest,
    /// neck, head, clavicles and the limbs' joints.
    #[must_use]
    pub fn rules(&self) -> &[PartRule] {
        &self.rules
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

    /// [`HumanoidMap::missing`] in words for messages: `"left leg, head"`,
    /// or `"nothing"`.
    #[must_use]
    pub fn missing_in_words(&self) -> String {
        let m = self.missing();
        if m.is_empty() {
            "nothing".into()
        } else {
            m.join(", ")
        }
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
            left_clavicle: self.clavicles[0].map(n),
            right_clavicle: self.clavicles[1].map(n),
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
pub(super) fn length_epsilon(rest: &[DVec3]) -> f64 {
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
