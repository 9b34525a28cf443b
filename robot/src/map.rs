//! Which robot links stand for which parts of the human body.
//!
//! # Detection
//!
//! From the tree alone, in the robot's zero configuration (joints at the
//! in-range value nearest 0):
//!
//! 1. Every leaf of the tree ends a *chain*: the links from the root to
//!    the deepest link an actuated joint moves on the way to that leaf.
//! 2. **Legs** are the two chains with the lowest ends, each with at least
//!    three joints below the link where they part; the **pelvis** is that
//!    link.
//! 3. **Arms** are, of the other chains with at least three joints below
//!    where they leave the legs' path, the two whose first joints lie
//!    farthest apart sideways; the **torso** is the link where they part.
//! 4. The **head** is the highest link below the torso on no arm (a link
//!    above the torso whose name says `head` first), else the torso.
//! 5. Per limb: the upper point (hip, shoulder) is the link of its first
//!    joint, the lower point (ankle, wrist) the chain's end, and the middle
//!    point (knee, elbow) the joint link nearest the middle of the two.
//! 6. Left and right: a name that says `left`/`right` (or `l_`, `_l`, …)
//!    decides; otherwise the side the chain lies on (+Y is left, as in
//!    REP 103).
//!
//! Nothing assumes a robot's joint names, order or axes. A map can be
//! written to JSON ([`RobotMap::to_json`]), edited and read back
//! ([`RobotMap::from_json`]).

use glam::DVec3;
use serde::{Deserialize, Serialize};

use crate::Error;
use crate::model::{Frame, RobotModel};

/// Three links of a limb (indices into [`RobotModel::links`]).
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub struct Limb {
    /// Hip or shoulder.
    pub upper: usize,
    /// Knee or elbow.
    pub middle: usize,
    /// Ankle (the foot) or wrist (the hand).
    pub lower: usize,
}

/// The robot's body parts (link indices).
#[derive(Clone, Debug, PartialEq, Eq)]
pub struct RobotMap {
    /// The link the legs hang from.
    pub pelvis: usize,
    /// The link the arms hang from.
    pub torso: usize,
    /// The head (the torso where the robot has none).
    pub head: usize,
    /// Left and right leg.
    pub legs: [Limb; 2],
    /// Left and right arm.
    pub arms: [Limb; 2],
}

/// The JSON form of a map: link names.
#[derive(Clone, Debug, Serialize, Deserialize, PartialEq)]
#[serde(deny_unknown_fields)]
struct MapFile {
    pelvis: String,
    torso: String,
    head: String,
    left_leg: LimbFile,
    right_leg: LimbFile,
    left_arm: LimbFile,
    right_arm: LimbFile,
}

#[derive(Clone, Debug, Serialize, Deserialize, PartialEq)]
#[serde(deny_unknown_fields)]
struct LimbFile {
    upper: String,
    middle: String,
    lower: String,
}

/// A chain: its end link and the links from the root to it.
struct Chain {
    end: usize,
    path: Vec<usize>,
}

fn side_from_name(name: &str) -> Option<usize> {
    let n = name.to_ascii_lowercase();
    let left = n.contains("left")
        || n.starts_with("l_")
        || n.contains("_l_")
        || n.ends_with("_l")
        || n.ends_with(".l");
    let right = n.contains("right")
        || n.starts_with("r_")
        || n.contains("_r_")
        || n.ends_with("_r")
        || n.ends_with(".r");
    match (left, right) {
        (true, false) => Some(0),
        (false, true) => Some(1),
        _ => None,
    }
}

impl RobotMap {
    /// Finds the map from the tree (see the module docs).
    ///
    /// # Errors
    /// [`Error::Map`] naming what could not be found.
    pub fn detect(model: &RobotModel) -> Result<RobotMap, Error> {
        let links = model.links();
        let world = model.forward(&Frame::IDENTITY, &model.neutral());
        let pos = |l: usize| world[l].translation;
        // 1. Chains.
        let mut has_child = vec![false; links.len()];
        for l in links {
            if let Some(p) = l.parent {
                has_child[p] = true;
            }
        }
        let mut chains: Vec<Chain> = Vec::new();
        for leaf in (0..links.len()).filter(|&l| !has_child[l]) {
            let mut path = Vec::new();
            let mut k = Some(leaf);
            while let Some(i) = k {
                path.push(i);
                k = links[i].parent;
            }
            path.reverse();
            // Cut after the deepest actuated link.
            let Some(cut) = path.iter().rposition(|&l| links[l].joint.is_some()) else {
                continue;
            };
            path.truncate(cut + 1);
            let end = path[cut];
            if !chains.iter().any(|c| c.end == end) {
                chains.push(Chain { end, path });
            }
        }
        let joints_below = |c: &Chain, from: usize| {
            c.path
                .iter()
                .skip_while(|&&l| l != from)
                .skip(1)
                .filter(|&&l| links[l].joint.is_some())
                .count()
        };
        let parting = |a: &Chain, b: &Chain| -> usize {
            let mut last = a.path[0];
            for (x, y) in a.path.iter().zip(&b.path) {
                if x != y {
                    break;
                }
                last = *x;
            }
            last
        };
        // 2. Legs: the lowest pair of chain ends with 3+ joints each.
        let mut by_height: Vec<usize> = (0..chains.len()).collect();
        by_height.sort_by(|&a, &b| pos(chains[a].end).z.total_cmp(&pos(chains[b].end).z));
        let mut legs: Option<(usize, usize, usize)> = None;
        'outer: for (i, &a) in by_height.iter().enumerate() {
            for &b in &by_height[i + 1..] {
                let p = parting(&chains[a], &chains[b]);
                if joints_below(&chains[a], p) >= 3 && joints_below(&chains[b], p) >= 3 {
                    legs = Some((a, b, p));
                    break 'outer;
                }
            }
        }
        let Some((la, lb, pelvis)) = legs else {
            return Err(Error::Map(
                "no two leg chains (each with three or more joints) below a common link".into(),
            ));
        };
        // 3. Arms.
        let leg_links: Vec<usize> = chains[la]
            .path
            .iter()
            .chain(&chains[lb].path)
            .copied()
            .collect();
        let first_joint_after = |c: &Chain, from: usize| -> Option<usize> {
            c.path
                .iter()
                .skip_while(|&&l| l != from)
                .skip(1)
                .find(|&&l| links[l].joint.is_some())
                .copied()
        };
        let mut best: Option<(f64, usize, usize, usize)> = None;
        for a in 0..chains.len() {
            for b in a + 1..chains.len() {
                if [a, b].iter().any(|&c| c == la || c == lb) {
                    continue;
                }
                let p = parting(&chains[a], &chains[b]);
                if leg_links.contains(&chains[a].end) || leg_links.contains(&chains[b].end) {
                    continue;
                }
                if joints_below(&chains[a], p) < 3 || joints_below(&chains[b], p) < 3 {
                    continue;
                }
                let (Some(sa), Some(sb)) = (
                    first_joint_after(&chains[a], p),
                    first_joint_after(&chains[b], p),
                ) else {
                    continue;
                };
                let apart = (pos(sa).y - pos(sb).y).abs();
                if best.is_none_or(|(d, ..)| apart > d) {
                    best = Some((apart, a, b, p));
                }
            }
        }
        let Some((_, aa, ab, torso)) = best else {
            return Err(Error::Map(
                "no two arm chains (each with three or more joints) besides the legs".into(),
            ));
        };
        let limb = |c: &Chain, from: usize| -> Result<Limb, Error> {
            let joints: Vec<usize> = c
                .path
                .iter()
                .skip_while(|&&l| l != from)
                .skip(1)
                .filter(|&&l| links[l].joint.is_some())
                .copied()
                .collect();
            let (Some(&upper), Some(&lower)) = (joints.first(), joints.last()) else {
                return Err(Error::Map(format!(
                    "the chain to '{}' has no joints",
                    links[c.end].name
                )));
            };
            let (pu, pl) = (pos(upper), pos(lower));
            let middle = joints[1..joints.len() - 1]
                .iter()
                .copied()
                .min_by(|&x, &y| {
                    let d = |l: usize| (pos(l).distance(pu) - pos(l).distance(pl)).abs();
                    d(x).total_cmp(&d(y))
                })
                .unwrap_or(upper);
            Ok(Limb {
                upper,
                middle,
                lower,
            })
        };
        let side = |c: &Chain| -> usize {
            c.path
                .iter()
                .rev()
                .find_map(|&l| side_from_name(&links[l].name))
                .unwrap_or_else(|| usize::from(pos(c.end).y < 0.0))
        };
        let pair = |a: usize, b: usize, from: usize| -> Result<[Limb; 2], Error> {
            let (ca, cb) = (&chains[a], &chains[b]);
            let (mut sa, mut sb) = (side(ca), side(cb));
            if sa == sb {
                // Names did not separate them: the side they lie on.
                sa = usize::from(pos(ca.end).y < pos(cb.end).y);
                sb = 1 - sa;
            }
            let (l, r) = if sa == 0 && sb == 1 {
                (ca, cb)
            } else {
                (cb, ca)
            };
            Ok([limb(l, from)?, limb(r, from)?])
        };
        let legs = pair(la, lb, pelvis)?;
        let arms = pair(aa, ab, torso)?;
        // 4. Head.
        let arm_links: Vec<usize> = chains[aa]
            .path
            .iter()
            .chain(&chains[ab].path)
            .copied()
            .filter(|&l| l != torso && !model.is_ancestor_or_self(l, torso))
            .collect();
        let below_torso: Vec<usize> = (0..links.len())
            .filter(|&l| l != torso && model.is_ancestor_or_self(torso, l))
            .filter(|&l| !arm_links.iter().any(|&a| model.is_ancestor_or_self(a, l)))
            .collect();
        let head = below_torso
            .iter()
            .copied()
            .find(|&l| {
                links[l].name.to_ascii_lowercase().contains("head") && pos(l).z > pos(torso).z
            })
            .or_else(|| {
                below_torso
                    .iter()
                    .copied()
                    .max_by(|&a, &b| pos(a).z.total_cmp(&pos(b).z))
                    .filter(|&l| pos(l).z > pos(torso).z)
            })
            .unwrap_or(torso);
        Ok(RobotMap {
            pelvis,
            torso,
            head,
            legs,
            arms,
        })
    }

    /// The map as JSON (link names).
    #[must_use]
    pub fn to_json(&self, model: &RobotModel) -> String {
        let name = |l: usize| model.links()[l].name.clone();
        let limb = |l: &Limb| LimbFile {
            upper: name(l.upper),
            middle: name(l.middle),
            lower: name(l.lower),
        };
        let f = MapFile {
            pelvis: name(self.pelvis),
            torso: name(self.torso),
            head: name(self.head),
            left_leg: limb(&self.legs[0]),
            right_leg: limb(&self.legs[1]),
            left_arm: limb(&self.arms[0]),
            right_arm: limb(&self.arms[1]),
        };
        serde_json::to_string_pretty(&f).unwrap_or_default()
    }

    /// A map from its JSON form, every link checked against the model.
    ///
    /// # Errors
    /// [`Error::Map`] for JSON that is not a map (naming the line and
    /// column), a link the robot does not have, or a limb whose links are
    /// not one chain (upper above middle above lower).
    pub fn from_json(text: &str, model: &RobotModel) -> Result<RobotMap, Error> {
        let f: MapFile = serde_json::from_str(text).map_err(|e| Error::Map(e.to_string()))?;
        let link = |what: &str, name: &str| {
            model
                .link_index(name)
                .ok_or_else(|| Error::Map(format!("{what}: the robot has no link '{name}'")))
        };
        let limb = |what: &str, l: &LimbFile| -> Result<Limb, Error> {
            let limb = Limb {
                upper: link(&format!("{what}.upper"), &l.upper)?,
                middle: link(&format!("{what}.middle"), &l.middle)?,
                lower: link(&format!("{what}.lower"), &l.lower)?,
            };
            if !(model.is_ancestor_or_self(limb.upper, limb.middle)
                && model.is_ancestor_or_self(limb.middle, limb.lower))
            {
                return Err(Error::Map(format!(
                    "{what}: '{}', '{}' and '{}' are not one chain from upper to lower",
                    l.upper, l.middle, l.lower
                )));
            }
            Ok(limb)
        };
        Ok(RobotMap {
            pelvis: link("pelvis", &f.pelvis)?,
            torso: link("torso", &f.torso)?,
            head: link("head", &f.head)?,
            legs: [
                limb("left_leg", &f.left_leg)?,
                limb("right_leg", &f.right_leg)?,
            ],
            arms: [
                limb("left_arm", &f.left_arm)?,
                limb("right_arm", &f.right_arm)?,
            ],
        })
    }

    /// The points of the map in the zero configuration (world, base at the
    /// origin): for tests and reports.
    #[must_use]
    pub fn rest_positions(&self, model: &RobotModel) -> Vec<(String, DVec3)> {
        let world = model.forward(&Frame::IDENTITY, &model.neutral());
        let mut out = vec![
            ("pelvis".to_string(), world[self.pelvis].translation),
            ("torso".to_string(), world[self.torso].translation),
            ("head".to_string(), world[self.head].translation),
        ];
        for (side, k) in [("left", 0), ("right", 1)] {
            for (what, l) in [("leg", &self.legs[k]), ("arm", &self.arms[k])] {
                for (p, i) in [("upper", l.upper), ("middle", l.middle), ("lower", l.lower)] {
                    out.push((format!("{side}_{what}.{p}"), world[i].translation));
                }
            }
        }
        out
    }
}
