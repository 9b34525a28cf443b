//! The articulated figure: joints in depth-first order with parent
//! indices, rest offsets and the BVH channel layout.

use glam::DVec3;

use crate::Error;

/// One channel of a BVH joint: a translation or rotation about a parent-
/// frame axis. Rotation channels are in degrees in BVH files.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Hash)]
pub enum Channel {
    /// Translation along X.
    Xposition,
    /// Translation along Y.
    Yposition,
    /// Translation along Z.
    Zposition,
    /// Rotation about X.
    Xrotation,
    /// Rotation about Y.
    Yrotation,
    /// Rotation about Z.
    Zrotation,
}

impl Channel {
    /// The BVH keyword (`"Xposition"`, …).
    #[must_use]
    pub fn name(self) -> &'static str {
        match self {
            Channel::Xposition => "Xposition",
            Channel::Yposition => "Yposition",
            Channel::Zposition => "Zposition",
            Channel::Xrotation => "Xrotation",
            Channel::Yrotation => "Yrotation",
            Channel::Zrotation => "Zrotation",
        }
    }

    /// Parses a BVH channel keyword, case-insensitively (some exporters
    /// write `XPOSITION` or `xrotation`).
    #[must_use]
    pub fn from_name(s: &str) -> Option<Channel> {
        const ALL: [Channel; 6] = [
            Channel::Xposition,
            Channel::Yposition,
            Channel::Zposition,
            Channel::Xrotation,
            Channel::Yrotation,
            Channel::Zrotation,
        ];
        ALL.into_iter().find(|c| c.name().eq_ignore_ascii_case(s))
    }

    /// Whether this is a rotation channel.
    #[must_use]
    pub fn is_rotation(self) -> bool {
        matches!(
            self,
            Channel::Xrotation | Channel::Yrotation | Channel::Zrotation
        )
    }

    /// The axis index, 0 = X, 1 = Y, 2 = Z.
    #[must_use]
    pub fn axis(self) -> usize {
        match self {
            Channel::Xposition | Channel::Xrotation => 0,
            Channel::Yposition | Channel::Yrotation => 1,
            Channel::Zposition | Channel::Zrotation => 2,
        }
    }
}

/// One joint of a [`Skeleton`].
#[derive(Clone, Debug, PartialEq)]
pub struct Joint {
    /// The joint's name, unique in its skeleton.
    pub name: String,
    /// The parent joint's index, `None` for the root (index 0). Always
    /// smaller than this joint's own index.
    pub parent: Option<usize>,
    /// The joint's position in its parent's frame in the rest pose, in the
    /// clip's length units. For the root, its rest position in world
    /// coordinates.
    pub offset: DVec3,
    /// The BVH channels of this joint, in file order.
    pub channels: Vec<Channel>,
    /// The `End Site` offset in this joint's frame, when it has one (the
    /// tip of a toe, hand or head).
    pub end_site: Option<DVec3>,
}

impl Joint {
    /// Whether the joint has at least one position channel.
    #[must_use]
    pub fn has_position_channels(&self) -> bool {
        self.channels.iter().any(|c| !c.is_rotation())
    }

    /// The rotation channels, in file order.
    pub fn rotation_channels(&self) -> impl Iterator<Item = Channel> + '_ {
        self.channels.iter().copied().filter(|c| c.is_rotation())
    }
}

/// The longest joint name accepted, in bytes. Real rigs name joints in a
/// few dozen characters (`mixamorig:LeftHandThumb1`); a longer name is a
/// corrupt file (a CR-only file reads as one line, and its first joint's
/// name as the rest of the file).
pub const MAX_JOINT_NAME_BYTES: usize = 256;

/// An articulated figure: a tree of joints stored flat in depth-first
/// order (every parent before its children, the root at index 0), the
/// layout of a BVH `HIERARCHY` section.
///
/// Validated on construction, so code that walks it never re-checks: at
/// least one joint; `parent[i] < i`; unique, non-empty names of at most
/// [`MAX_JOINT_NAME_BYTES`] bytes without control characters (a tab is
/// allowed); finite offsets; no channel listed twice in a joint.
///
/// Each joint's depth and its place in a depth-first walk are computed
/// once, so [`Skeleton::depth`] and [`Skeleton::is_ancestor_or_self`] take
/// constant time however deep the tree is.
#[derive(Clone, Debug, PartialEq)]
pub struct Skeleton {
    joints: Vec<Joint>,
    children: Vec<Vec<usize>>,
    /// Each joint's parent index, `usize::MAX` for the root (a plain slice
    /// for comparisons).
    parents: Vec<usize>,
    /// Each joint's depth: 0 for the root, its parent's plus one.
    depths: Vec<usize>,
    /// The joints in depth-first order, children in index order (the
    /// identity for a skeleton read from BVH).
    dfs_order: Vec<usize>,
    /// Each joint's position in `dfs_order`.
    dfs_index: Vec<usize>,
    /// The number of joints in each joint's subtree, itself included: its
    /// subtree is `dfs_order[dfs_index[i]..dfs_index[i] + subtree_len[i]]`.
    subtree_len: Vec<usize>,
    /// Non-root joints with position channels, in joint order.
    translated: Vec<usize>,
    /// The joint indices sorted by name, for [`Skeleton::find`].
    by_name: Vec<usize>,
}

/// Whether `c` is a control character that has no place in a joint name
/// (C0 except the tab, DEL, C1): printed, it could move a terminal's
/// cursor or start an escape sequence.
pub(crate) fn is_control(c: char) -> bool {
    c != '\t' && c.is_control()
}

impl Skeleton {
    /// A skeleton from joints in depth-first order.
    ///
    /// # Errors
    /// [`Error::InvalidSkeleton`] naming the joint when the order, a name,
    /// an offset or a channel list is invalid.
    pub fn new(joints: Vec<Joint>) -> Result<Self, Error> {
        let bad = |joint: &str, what: String| Error::InvalidSkeleton {
            joint: joint.to_owned(),
            what,
        };
        if joints.is_empty() {
            return Err(bad("", "a skeleton needs at least one joint".into()));
        }
        let mut names = std::collections::HashSet::new();
        for (i, j) in joints.iter().enumerate() {
            if j.name.trim().is_empty() {
                return Err(bad(&j.name, format!("joint {i} has an empty name")));
            }
            if j.name.len() > MAX_JOINT_NAME_BYTES {
                return Err(bad(
                    &j.name,
                    format!(
                        "the name of joint {i} is {} bytes long; names are at most {MAX_JOINT_NAME_BYTES}",
                        j.name.len()
                    ),
                ));
            }
            if let Some(c) = j.name.chars().find(|&c| is_control(c)) {
                return Err(bad(
                    &j.name,
                    format!(
                        "the name of joint {i} holds the control character {}",
                        c.escape_unicode()
                    ),
                ));
            }
            if !names.insert(j.name.as_str()) {
                return Err(bad(&j.name, "the name is used by two joints".into()));
            }
            match (i, j.parent) {
                (0, None) => {}
                (0, Some(_)) => return Err(bad(&j.name, "the root (joint 0) has a parent".into())),
                (_, None) => return Err(bad(&j.name, "a second root".into())),
                (_, Some(p)) if p >= i => {
                    return Err(bad(
                        &j.name,
                        format!("parent index {p} is not before the joint's own index {i}"),
                    ));
                }
                _ => {}
            }
            if !j.offset.is_finite() || !j.end_site.is_none_or(|e| e.is_finite()) {
                return Err(bad(&j.name, "non-finite OFFSET".into()));
            }
            for (k, c) in j.channels.iter().enumerate() {
                if j.channels[..k].contains(c) {
                    return Err(bad(&j.name, format!("channel {} listed twice", c.name())));
                }
            }
        }
        let mut children = vec![Vec::new(); joints.len()];
        for (i, j) in joints.iter().enumerate() {
            if let Some(p) = j.parent {
                children[p].push(i);
            }
        }
        let translated = (1..joints.len())
            .filter(|&i| joints[i].has_position_channels())
            .collect();
        let parents = joints
            .iter()
            .map(|j| j.parent.unwrap_or(usize::MAX))
            .collect();
        // Parents come before their children: depths in one forward pass,
        // subtree sizes in one backward pass.
        let n = joints.len();
        let mut depths = vec![0; n];
        let mut subtree_len = vec![1; n];
        for (i, j) in joints.iter().enumerate().skip(1) {
            if let Some(p) = j.parent {
                depths[i] = depths[p] + 1;
            }
        }
        for i in (1..n).rev() {
            if let Some(p) = joints[i].parent {
                subtree_len[p] += subtree_len[i];
            }
        }
        let mut dfs_order = Vec::with_capacity(n);
        let mut stack = vec![0];
        while let Some(i) = stack.pop() {
            dfs_order.push(i);
            stack.extend(children[i].iter().rev());
        }
        let mut dfs_index = vec![0; n];
        for (k, &i) in dfs_order.iter().enumerate() {
            dfs_index[i] = k;
        }
        let mut by_name: Vec<usize> = (0..joints.len()).collect();
        by_name.sort_unstable_by(|&a, &b| joints[a].name.cmp(&joints[b].name));
        Ok(Self {
            joints,
            children,
            parents,
            depths,
            dfs_order,
            dfs_index,
            subtree_len,
            translated,
            by_name,
        })
    }

    /// The joints, in depth-first order.
    #[must_use]
    pub fn joints(&self) -> &[Joint] {
        &self.joints
    }

    /// The number of joints.
    #[must_use]
    pub fn len(&self) -> usize {
        self.joints.len()
    }

    /// Always `false`: a skeleton has at least its root.
    #[must_use]
    pub fn is_empty(&self) -> bool {
        false
    }

    /// Joint `i`.
    ///
    /// # Panics
    /// If `i >= self.len()`.
    #[must_use]
    pub fn joint(&self, i: usize) -> &Joint {
        &self.joints[i]
    }

    /// The parent of joint `i`, `None` for the root.
    #[must_use]
    pub fn parent(&self, i: usize) -> Option<usize> {
        self.joints[i].parent
    }

    /// Every joint's parent index in joint order, `usize::MAX` for the
    /// root.
    pub(crate) fn parent_indices(&self) -> &[usize] {
        &self.parents
    }

    /// The children of joint `i`, in order.
    #[must_use]
    pub fn children(&self, i: usize) -> &[usize] {
        &self.children[i]
    }

    /// The index of the joint named `name` (exact match; a binary search,
    /// so matching two rigs joint by joint stays O(n log n)).
    #[must_use]
    pub fn find(&self, name: &str) -> Option<usize> {
        self.by_name
            .binary_search_by(|&i| self.joints[i].name.as_str().cmp(name))
            .ok()
            .map(|k| self.by_name[k])
    }

    /// The non-root joints that have position channels (their per-frame
    /// translation replaces the OFFSET), in joint order.
    #[must_use]
    pub fn translated_joints(&self) -> &[usize] {
        &self.translated
    }

    /// Unique names of the skeleton's points, as `spacetime positions`
    /// (and the Python package's `positions`) name their columns: each
    /// joint by its own name, and (with `end_sites`) each End Site right
    /// after its joint as `<joint>_end`, or `<joint>_end~k` with the
    /// smallest `k ≥ 2` that no joint or End Site has (a rig may have a
    /// joint of that name). `(name, joint index, is the End Site)`.
    #[must_use]
    pub fn point_names(&self, end_sites: bool) -> Vec<(String, usize, bool)> {
        let mut used: std::collections::HashSet<String> =
            self.joints.iter().map(|j| j.name.clone()).collect();
        let mut names = Vec::new();
        for (i, j) in self.joints.iter().enumerate() {
            names.push((j.name.clone(), i, false));
            if j.end_site.is_some() && end_sites {
                let base = format!("{}_end", j.name);
                let mut name = base.clone();
                let mut k = 2;
                while used.contains(&name) {
                    name = format!("{base}~{k}");
                    k += 1;
                }
                used.insert(name.clone());
                names.push((name, i, true));
            }
        }
        names
    }

    /// The total number of channels of one frame line.
    #[must_use]
    pub fn channel_count(&self) -> usize {
        self.joints.iter().map(|j| j.channels.len()).sum()
    }

    /// The rest pose: the root at its OFFSET, every rotation the identity,
    /// and the rest translations (OFFSETs) of the
    /// [translated joints](Skeleton::translated_joints), ready for
    /// [`crate::forward_kinematics`].
    #[must_use]
    pub fn rest_pose(&self) -> (quatmap::Pose, Vec<DVec3>) {
        let mut pose = quatmap::Pose::identity(self.len());
        pose.root_position = self.joints[0].offset;
        let translations = self
            .translated
            .iter()
            .map(|&i| self.joints[i].offset)
            .collect();
        (pose, translations)
    }

    /// Whether `a` is `b` or one of its ancestors. Constant time: `b` is
    /// in `a`'s subtree, a contiguous run of the depth-first order.
    ///
    /// # Panics
    /// If `a` or `b` is not below `self.len()`.
    #[must_use]
    pub fn is_ancestor_or_self(&self, a: usize, b: usize) -> bool {
        let (ka, kb) = (self.dfs_index[a], self.dfs_index[b]);
        ka <= kb && kb < ka + self.subtree_len[a]
    }

    /// The joints in depth-first order, children in index order: the
    /// order a BVH file lists them (the identity for a skeleton read from
    /// one).
    #[must_use]
    pub fn depth_first_order(&self) -> &[usize] {
        &self.dfs_order
    }

    /// The depth of joint `i`: 0 for the root, its parent's plus one
    /// (precomputed, constant time).
    ///
    /// # Panics
    /// If `i >= self.len()`.
    #[must_use]
    pub fn depth(&self, i: usize) -> usize {
        self.depths[i]
    }

    /// The depth of the deepest joint (0 for a lone root).
    #[must_use]
    pub fn max_depth(&self) -> usize {
        self.depths.iter().copied().max().unwrap_or(0)
    }

    /// A copy with every offset (and End Site) multiplied by `s`.
    #[must_use]
    pub fn scaled(&self, s: f64) -> Skeleton {
        let mut out = self.clone();
        for j in &mut out.joints {
            j.offset *= s;
            j.end_site = j.end_site.map(|e| e * s);
        }
        out
    }

    /// Replaces joint `i`'s rest offset (for retargeting and morphing).
    ///
    /// # Errors
    /// [`Error::InvalidSkeleton`] when the offset is not finite.
    pub fn set_offset(&mut self, i: usize, offset: DVec3) -> Result<(), Error> {
        if !offset.is_finite() {
            return Err(Error::InvalidSkeleton {
                joint: self.joints[i].name.clone(),
                what: "non-finite OFFSET".into(),
            });
        }
        self.joints[i].offset = offset;
        Ok(())
    }
}

#[cfg(test)]
mod point_name_tests {
    #![allow(clippy::unwrap_used)]
    use super::*;

    #[test]
    fn point_names_are_unique() {
        let joint = |name: &str, parent: Option<usize>| Joint {
            name: name.into(),
            parent,
            offset: DVec3::Y,
            channels: vec![Channel::Zrotation],
            end_site: Some(DVec3::Y),
        };
        let sk = Skeleton::new(vec![
            joint("Head", None),
            joint("Head_end", Some(0)),
            joint("Head_end~2", Some(1)),
        ])
        .unwrap();
        let names: Vec<String> = sk.point_names(true).into_iter().map(|c| c.0).collect();
        assert_eq!(
            names,
            [
                "Head",
                "Head_end~3",
                "Head_end",
                "Head_end_end",
                "Head_end~2",
                "Head_end~2_end"
            ]
        );
        let joints_only: Vec<String> = sk.point_names(false).into_iter().map(|c| c.0).collect();
        assert_eq!(joints_only, ["Head", "Head_end", "Head_end~2"]);
    }
}
