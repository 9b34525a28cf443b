//! Detection: the parts of a humanoid found from joint names and the
//! tree structure.

use glam::DVec3;

use crate::{Error, Skeleton};

use super::map::{length_epsilon, rest_positions};
use super::names::{HumanoidNames, ParsedName, Side, parse_name};
use super::{HumanoidMap, Limb, LimbId};

pub(super) const ARM_MIDDLE: &[&str] = &["forearm", "lowerarm", "lowarm", "loarm", "elbow"];
pub(super) const ARM_LOWER: &[&str] = &["hand", "wrist"];
pub(super) const LEG_MIDDLE: &[&str] =
    &["leg", "lowerleg", "lowleg", "loleg", "knee", "shin", "calf"];
pub(super) const LEG_LOWER: &[&str] = &["foot", "ankle"];
/// End names in order of preference.
pub(super) const ARM_END: &[&[&str]] = &[
    &["hand"],
    &["mid", "middle", "handmiddle"],
    &["fingers", "finger"],
    &["handindex", "index"],
];
pub(super) const LEG_END: &[&[&str]] = &[&["toebase", "toe", "toes"], &["ball"]];
pub(super) const HEAD: &[&str] = &["head"];
pub(super) const NECK: &[&str] = &["neck", "lowerneck", "upperneck"];
pub(super) const PELVIS: &[&str] = &["hips", "hip", "pelvis"];

pub(super) struct Detector<'a> {
    pub(super) skeleton: &'a Skeleton,
    pub(super) rest: Vec<DVec3>,
    pub(super) names: Vec<ParsedName>,
    pub(super) eps: f64,
}

impl<'a> Detector<'a> {
    pub(super) fn new(skeleton: &'a Skeleton) -> Self {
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

    pub(super) fn lookup(&self, name: &str) -> Result<usize, Error> {
        self.skeleton.find(name).ok_or_else(|| {
            Error::joint(
                name,
                format!(
                    "humanoid map override names joint '{name}', which the skeleton does not have"
                ),
            )
        })
    }

    pub(super) fn is(&self, i: usize, side: Option<Side>, bases: &[&str]) -> bool {
        let p = &self.names[i];
        p.side == side && bases.contains(&p.base.as_str())
    }

    pub(super) fn dist(&self, a: usize, b: usize) -> f64 {
        self.rest[a].distance(self.rest[b])
    }

    /// The joint's depth (precomputed by the skeleton: sorting by it
    /// costs no walk to the root per comparison).
    pub(super) fn depth(&self, i: usize) -> usize {
        self.skeleton.depth(i)
    }

    /// Descendants of `i` (exclusive) in breadth-first order, up to
    /// `max_depth` levels below it.
    pub(super) fn descendants(&self, i: usize, max_depth: usize) -> Vec<usize> {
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

    pub(super) fn lca(&self, a: usize, b: usize) -> usize {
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
    pub(super) fn named_descendant(
        &self,
        from: usize,
        side: Option<Side>,
        bases: &[&str],
    ) -> Option<usize> {
        self.descendants(from, 4)
            .into_iter()
            .find(|&d| self.is(d, side, bases) && self.dist(d, from) > self.eps)
    }

    /// The structural continuation of a chain below `from`: follow the
    /// only (or first) child until a joint at a non-zero distance.
    pub(super) fn next_along(&self, from: usize) -> Option<usize> {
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

    pub(super) fn limb_from_middle(&self, id: LimbId, middle: usize) -> Option<Limb> {
        let side = Some(id.side());
        let upper = self.skeleton.parent(middle)?;
        let lower_names = if id.is_leg() { LEG_LOWER } else { ARM_LOWER };
        let lower = self
            .named_descendant(middle, side, lower_names)
            .or_else(|| self.next_along(middle))?;
        let end = self.end_of(id, lower);
        Limb::new_in(self.skeleton, &self.rest, upper, middle, lower, end).ok()
    }

    pub(super) fn limb_from_lower(&self, id: LimbId, lower: usize) -> Option<Limb> {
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

    pub(super) fn end_of(&self, id: LimbId, lower: usize) -> Option<usize> {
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

    pub(super) fn detect_limb(&self, id: LimbId) -> Option<Limb> {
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

    pub(super) fn limb_override(&self, names: &[String]) -> Result<Limb, Error> {
        if !(3..=4).contains(&names.len()) {
            return Err(Error::out_of_range(
                "the joints of a limb override",
                names.len() as f64,
                "3 or 4 (upper, middle, lower[, end])",
            ));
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

    pub(super) fn run(&self, o: &HumanoidNames) -> Result<HumanoidMap, Error> {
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
                        return Err(Error::joint(
                            self.skeleton.joint(w[0]).name.clone(),
                            format!(
                                "spine joint '{}' is not an ancestor of '{}'",
                                self.skeleton.joint(w[0]).name,
                                self.skeleton.joint(w[1]).name
                            ),
                        ));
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
