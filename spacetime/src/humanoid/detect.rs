//! Detection: the parts of a humanoid found from joint names and the
//! tree structure.

use glam::DVec3;

use crate::{Error, Skeleton};

use super::map::PartRule;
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

/// How a limb was found: from its named middle joint or its named lower
/// joint (see [`HumanoidMap`]'s detection rules).
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub(super) enum LimbFrom {
    Middle,
    Lower,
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

    pub(super) fn detect_limb(&self, id: LimbId) -> Option<(Limb, LimbFrom)> {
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
            .find_map(|&m| self.limb_from_middle(id, m).map(|l| (l, LimbFrom::Middle)))
            .or_else(|| {
                by_depth
                    .iter()
                    .filter(|&&i| self.is(i, side, lower_names))
                    .find_map(|&w| self.limb_from_lower(id, w).map(|l| (l, LimbFrom::Lower)))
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

    /// The rules that found limb `id`'s joints, one per joint of the chain.
    fn limb_rules(&self, id: LimbId, limb: &Limb, from: Option<LimbFrom>) -> Vec<PartRule> {
        let roles = if id.is_leg() {
            ["hip", "knee", "ankle", "toe"]
        } else {
            ["shoulder", "elbow", "wrist", "hand"]
        };
        let part = |k: usize| format!("{}.{}", id.name(), roles[k]);
        let named = |j: usize| format!("name '{}'", self.names[j].base);
        let mut out = Vec::new();
        let Some(from) = from else {
            for (k, j) in limb.joints().into_iter().enumerate() {
                out.push(PartRule::new(part(k), j, "the --humanoid map file"));
            }
            return out;
        };
        let side = Some(id.side());
        let (lower_names, end_groups) = if id.is_leg() {
            (LEG_LOWER, LEG_END)
        } else {
            (ARM_LOWER, ARM_END)
        };
        let end_named = |e: usize| end_groups.iter().any(|g| self.is(e, side, g));
        match from {
            LimbFrom::Middle => {
                out.push(PartRule::new(
                    part(0),
                    limb.upper,
                    format!("structure: the parent of the {}", roles[1]),
                ));
                out.push(PartRule::new(part(1), limb.middle, named(limb.middle)));
                let lower = if self.is(limb.lower, side, lower_names) {
                    named(limb.lower)
                } else {
                    format!("structure: the next joint along from the {}", roles[1])
                };
                out.push(PartRule::new(part(2), limb.lower, lower));
            }
            LimbFrom::Lower => {
                out.push(PartRule::new(
                    part(0),
                    limb.upper,
                    format!("structure: the parent of the {}", roles[1]),
                ));
                out.push(PartRule::new(
                    part(1),
                    limb.middle,
                    format!("structure: the parent of the {}", roles[2]),
                ));
                out.push(PartRule::new(part(2), limb.lower, named(limb.lower)));
            }
        }
        if let Some(e) = limb.end {
            let rule = if end_named(e) {
                named(e)
            } else {
                format!("structure: the {}'s only child", roles[2])
            };
            out.push(PartRule::new(part(3), e, rule));
        }
        out
    }

    /// The joint farthest (in the rest pose) from `from` down the subtree
    /// of its child `child`, and the path to it from `child`.
    fn farthest_below(&self, from: usize, child: usize) -> (f64, Vec<usize>) {
        let (mut best, mut best_d) = (child, self.dist(child, from));
        let mut stack = vec![child];
        while let Some(j) = stack.pop() {
            let d = self.dist(j, from);
            if d > best_d {
                (best, best_d) = (j, d);
            }
            stack.extend(self.skeleton.children(j));
        }
        let mut path = vec![best];
        let mut cur = best;
        while cur != child {
            match self.skeleton.parent(cur) {
                Some(p) => {
                    path.push(p);
                    cur = p;
                }
                None => break,
            }
        }
        path.reverse();
        (best_d, path)
    }

    /// Head and neck by structure, for rigs that name neither (Rigify's
    /// `spine.004`–`spine.006`): of the chest's children that lead to no
    /// limb, the one whose subtree reaches farthest; the head is the
    /// farthest joint of that subtree and the neck the chest's child on the
    /// way there (when it is not the head itself).
    fn head_by_structure(
        &self,
        chest: usize,
        limbs: &[Option<Limb>; 4],
    ) -> Option<(usize, Option<usize>)> {
        let uppers: Vec<usize> = limbs.iter().flatten().map(|l| l.upper).collect();
        let eps = self.eps;
        self.skeleton
            .children(chest)
            .iter()
            .copied()
            .filter(|&c| {
                !uppers
                    .iter()
                    .any(|&u| self.skeleton.is_ancestor_or_self(c, u))
            })
            .map(|c| self.farthest_below(chest, c))
            .filter(|(d, _)| *d > eps)
            .max_by(|a, b| a.0.total_cmp(&b.0))
            .and_then(|(_, path)| {
                let head = *path.last()?;
                let neck = (path.len() > 1).then(|| path[0]);
                Some((head, neck))
            })
    }

    pub(super) fn run(&self, o: &HumanoidNames) -> Result<HumanoidMap, Error> {
        let mut limbs = [None; 4];
        let mut from: [Option<LimbFrom>; 4] = [None; 4];
        for id in LimbId::ALL {
            limbs[id.index()] = match o.limb(id) {
                Some(names) => Some(self.limb_override(names)?),
                None => self.detect_limb(id).map(|(l, f)| {
                    from[id.index()] = Some(f);
                    l
                }),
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
        let mut rules = Vec::new();
        let leg = |id: LimbId| limbs[id.index()].map(|l: Limb| l.upper);
        let by_depth_named = |bases: &[&str]| {
            (0..self.skeleton.len())
                .filter(|&i| self.is(i, None, bases))
                .min_by_key(|&i| self.depth(i))
        };
        let given = "the --humanoid map file";
        let pelvis = match &o.pelvis {
            Some(name) => {
                let p = self.lookup(name)?;
                rules.push(PartRule::new("pelvis", p, given));
                p
            }
            None => {
                let (p, rule) = match (leg(LimbId::LeftLeg), leg(LimbId::RightLeg)) {
                    (Some(a), Some(b)) => (
                        self.lca(a, b),
                        "structure: the lowest common ancestor of the hips".to_owned(),
                    ),
                    _ => match by_depth_named(PELVIS) {
                        Some(p) => (p, format!("name '{}'", self.names[p].base)),
                        None => (0, "structure: the root".to_owned()),
                    },
                };
                rules.push(PartRule::new("pelvis", p, rule));
                p
            }
        };
        let chest = match (limbs[0], limbs[1]) {
            (Some(a), Some(b)) => Some(self.lca(a.upper, b.upper)),
            _ => None,
        };
        // Clavicles: the joint between the chest and each shoulder ball
        // joint (the chest's child on the way), by structure.
        let mut clavicles = [None; 2];
        for (k, id) in [LimbId::LeftArm, LimbId::RightArm].into_iter().enumerate() {
            let name = if k == 0 {
                &o.left_clavicle
            } else {
                &o.right_clavicle
            };
            if let Some(name) = name {
                clavicles[k] = Some(self.lookup(name)?);
                continue;
            }
            let (Some(c), Some(l)) = (chest, limbs[id.index()]) else {
                continue;
            };
            let mut cur = l.upper;
            let mut below_chest = None;
            while let Some(p) = self.skeleton.parent(cur) {
                if p == c {
                    below_chest = Some(cur);
                    break;
                }
                cur = p;
            }
            clavicles[k] = below_chest.filter(|&j| j != l.upper);
        }
        let mut head = match &o.head {
            Some(name) => Some(self.lookup(name)?),
            None => by_depth_named(HEAD),
        };
        let mut head_rule = match (&o.head, head) {
            (Some(_), _) => given.to_owned(),
            (None, Some(h)) => format!("name '{}'", self.names[h].base),
            _ => String::new(),
        };
        let mut neck_by_structure = None;
        if head.is_none() {
            if let Some((h, n)) = chest.and_then(|c| self.head_by_structure(c, &limbs)) {
                head = Some(h);
                head_rule = "structure: the farthest joint above the chest off the arms".into();
                neck_by_structure = n;
            }
        }
        let neck = match &o.neck {
            Some(name) => Some(self.lookup(name)?),
            None => head
                .and_then(|h| {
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
                })
                .or(neck_by_structure),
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
        let spine_rule = if o.spine.is_some() {
            given.to_owned()
        } else {
            "structure: between the pelvis and the neck (or head)".to_owned()
        };
        for (k, &j) in spine.iter().enumerate() {
            rules.push(PartRule::new(format!("spine.{k}"), j, spine_rule.clone()));
        }
        if let Some(c) = chest {
            rules.push(PartRule::new(
                "chest",
                c,
                "structure: the lowest common ancestor of the shoulders",
            ));
        }
        if let Some(n) = neck {
            let rule = if o.neck.is_some() {
                given.to_owned()
            } else if Some(n) == neck_by_structure && !self.is(n, None, NECK) {
                "structure: the chest's child toward the head".to_owned()
            } else {
                format!("name '{}'", self.names[n].base)
            };
            rules.push(PartRule::new("neck", n, rule));
        }
        if let Some(h) = head {
            rules.push(PartRule::new("head", h, head_rule));
        }
        for (k, c) in clavicles.iter().enumerate() {
            if let Some(c) = *c {
                let given_here = if k == 0 {
                    o.left_clavicle.is_some()
                } else {
                    o.right_clavicle.is_some()
                };
                let rule = if given_here {
                    given
                } else {
                    "structure: between the chest and the shoulder"
                };
                let part = if k == 0 {
                    "left_arm.clavicle"
                } else {
                    "right_arm.clavicle"
                };
                rules.push(PartRule::new(part, c, rule));
            }
        }
        for id in LimbId::ALL {
            if let Some(l) = &limbs[id.index()] {
                rules.extend(self.limb_rules(id, l, from[id.index()]));
            }
        }
        Ok(HumanoidMap {
            pelvis,
            spine,
            neck,
            head,
            chest,
            clavicles,
            limbs,
            rules,
        })
    }
}
