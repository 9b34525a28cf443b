//! Joint names: the JSON override format, and how a joint name is read
//! (tokens, side, base name).

use serde::{Deserialize, Serialize};

use crate::Error;

use super::LimbId;

/// The joint names of a humanoid map: the JSON override format, and the
/// form [`HumanoidMap::names`](super::HumanoidMap::names) reports a detected map in.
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
///   "left_clavicle": "LeftShoulder",
///   "right_clavicle": "RightShoulder",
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
    /// The left clavicle (between the chest and the left shoulder).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub left_clavicle: Option<String>,
    /// The right clavicle.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub right_clavicle: Option<String>,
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

    pub(super) fn limb(&self, id: LimbId) -> Option<&Vec<String>> {
        match id {
            LimbId::LeftArm => self.left_arm.as_ref(),
            LimbId::RightArm => self.right_arm.as_ref(),
            LimbId::LeftLeg => self.left_leg.as_ref(),
            LimbId::RightLeg => self.right_leg.as_ref(),
        }
    }

    pub(super) fn limb_mut(&mut self, id: LimbId) -> &mut Option<Vec<String>> {
        match id {
            LimbId::LeftArm => &mut self.left_arm,
            LimbId::RightArm => &mut self.right_arm,
            LimbId::LeftLeg => &mut self.left_leg,
            LimbId::RightLeg => &mut self.right_leg,
        }
    }
}

#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub(super) enum Side {
    Left,
    Right,
}

/// A joint name split into an optional side and a base name.
#[derive(Clone, Debug, PartialEq, Eq)]
pub(super) struct ParsedName {
    pub(super) side: Option<Side>,
    pub(super) base: String,
}

/// Splits a name into lower-case alphabetic tokens: at separators, at
/// camel-case boundaries and around digits (digits are dropped).
pub(super) fn tokens(name: &str) -> Vec<String> {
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

pub(super) fn side_of(token: &str) -> Option<Side> {
    match token {
        "left" | "l" => Some(Side::Left),
        "right" | "r" => Some(Side::Right),
        _ => None,
    }
}

/// Every base name a limb or trunk role can have.
pub(super) const KNOWN_BASES: &[&str] = &[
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

/// Prefixes of Blender/Rigify bone layers (`DEF-upper_arm.L`,
/// `ORG-spine`, `MCH-…`), dropped before the name is read.
const LAYER_PREFIXES: &[&str] = &["def", "org", "mch"];

pub(super) fn parse_name(name: &str) -> ParsedName {
    let mut t = tokens(name);
    if t.len() > 1 && LAYER_PREFIXES.contains(&t[0].as_str()) {
        t.remove(0);
    }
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
