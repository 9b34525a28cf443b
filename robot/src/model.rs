//! The robot as a figure: the URDF's kinematic tree, its actuated joints
//! with their limits, and forward kinematics.
//!
//! # Conventions (URDF)
//!
//! Metres, radians, +Z up. A joint's `<origin xyz rpy>` places its frame in
//! the parent link's frame, `T_origin = (xyz, R_z(yaw)·R_y(pitch)·R_x(roll))`;
//! the child link's frame is `T_parent · T_origin · M(q)` with
//! `M(q) = rotation by q about axis` (revolute, continuous) or
//! `translation by q along axis` (prismatic), the axis in the joint's (the
//! child's) frame. Fixed joints have `M = I` and are folded into the tree
//! as links without a degree of freedom; a `floating` joint is the base:
//! its child is the root, with a free pose in the world.

use std::path::Path;

use glam::{DQuat, DVec3};

use crate::Error;

/// A rigid transform: `x ↦ rotation·x + translation`.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Frame {
    /// The translation.
    pub translation: DVec3,
    /// The rotation (unit).
    pub rotation: DQuat,
}

impl Frame {
    /// The identity.
    pub const IDENTITY: Frame = Frame {
        translation: DVec3::ZERO,
        rotation: DQuat::IDENTITY,
    };

    /// `self ∘ other`: `other` expressed in `self`'s parent frame.
    #[must_use]
    pub fn mul(&self, other: &Frame) -> Frame {
        Frame {
            translation: self.translation + self.rotation * other.translation,
            rotation: self.rotation * other.rotation,
        }
    }

    /// A point of this frame in its parent's.
    #[must_use]
    pub fn apply(&self, p: DVec3) -> DVec3 {
        self.translation + self.rotation * p
    }
}

/// How an actuated joint moves its link.
#[derive(Clone, Copy, Debug, PartialEq, Eq, serde::Serialize)]
#[serde(rename_all = "snake_case")]
pub enum JointKind {
    /// A rotation about the axis within `[lower, upper]`.
    Revolute,
    /// A rotation about the axis without position limits.
    Continuous,
    /// A translation along the axis within `[lower, upper]`.
    Prismatic,
}

/// One actuated (one-degree-of-freedom) joint.
#[derive(Clone, Debug, PartialEq)]
pub struct Joint {
    /// The URDF name.
    pub name: String,
    /// How it moves.
    pub kind: JointKind,
    /// The link it moves (index into [`RobotModel::links`]).
    pub link: usize,
    /// The unit axis in the link's (the joint's) frame.
    pub axis: DVec3,
    /// Position limits (radians or metres); `±∞` for a continuous joint.
    pub lower: f64,
    /// See `lower`.
    pub upper: f64,
    /// Velocity limit (rad/s or m/s); `∞` where the file gives none.
    pub velocity: f64,
}

/// One link of the tree.
#[derive(Clone, Debug, PartialEq)]
pub struct Link {
    /// The URDF name.
    pub name: String,
    /// The parent link (`None` for the root).
    pub parent: Option<usize>,
    /// The URDF joint that connects it to its parent.
    pub joint_name: Option<String>,
    /// The joint's origin in the parent link's frame.
    pub origin: Frame,
    /// The actuated joint that moves it (index into
    /// [`RobotModel::joints`]), `None` for a fixed joint or the root.
    pub joint: Option<usize>,
    /// The lowest points of its collision shapes (sphere bottoms, box
    /// corners, cylinder and capsule rims), in the link's frame: where the
    /// link touches the ground.
    pub contact_points: Vec<DVec3>,
}

/// A robot: links in depth-first order (every parent before its children,
/// the root first), and its actuated joints in the URDF's order.
#[derive(Clone, Debug, PartialEq)]
pub struct RobotModel {
    name: String,
    links: Vec<Link>,
    joints: Vec<Joint>,
}

const STRING_SOURCE: &str = "<string>";

impl RobotModel {
    /// Reads a URDF file.
    ///
    /// # Errors
    /// [`Error::Io`] when it cannot be read, [`Error::Urdf`] when it is not
    /// URDF, [`Error::Element`] naming the joint or link that is wrong (a
    /// missing link, a loop, two parents, `lower > upper`, a zero axis, a
    /// non-finite number, an unsupported joint type).
    pub fn from_urdf_file(path: impl AsRef<Path>) -> Result<RobotModel, Error> {
        let path = path.as_ref();
        let text = std::fs::read_to_string(path).map_err(|source| Error::Io {
            path: path.to_path_buf(),
            source,
        })?;
        Self::parse(&text, path)
    }

    /// Reads URDF text (errors name the source `<string>`).
    ///
    /// # Errors
    /// As [`RobotModel::from_urdf_file`].
    pub fn from_urdf_str(text: &str) -> Result<RobotModel, Error> {
        Self::parse(text, Path::new(STRING_SOURCE))
    }

    fn parse(text: &str, path: &Path) -> Result<RobotModel, Error> {
        let urdf = urdf_rs::read_from_string(text).map_err(|e| {
            locate_problem(text, path).unwrap_or_else(|| Error::Urdf {
                path: path.to_path_buf(),
                message: e.to_string(),
            })
        })?;
        build(&urdf, path)
    }

    /// The robot's name.
    #[must_use]
    pub fn name(&self) -> &str {
        &self.name
    }

    /// The links, parents before children, the root first.
    #[must_use]
    pub fn links(&self) -> &[Link] {
        &self.links
    }

    /// The actuated joints in the URDF's order (the order of the output
    /// columns).
    #[must_use]
    pub fn joints(&self) -> &[Joint] {
        &self.joints
    }

    /// The link named `name`.
    #[must_use]
    pub fn link_index(&self, name: &str) -> Option<usize> {
        self.links.iter().position(|l| l.name == name)
    }

    /// The actuated joint named `name`.
    #[must_use]
    pub fn joint_index(&self, name: &str) -> Option<usize> {
        self.joints.iter().position(|j| j.name == name)
    }

    /// Whether link `a` is `b` or one of its ancestors.
    #[must_use]
    pub fn is_ancestor_or_self(&self, a: usize, b: usize) -> bool {
        let mut l = Some(b);
        while let Some(i) = l {
            if i == a {
                return true;
            }
            l = self.links[i].parent;
        }
        false
    }

    /// The actuated joints from the root down to link `l` (root first).
    #[must_use]
    pub fn joints_to(&self, l: usize) -> Vec<usize> {
        let mut out = Vec::new();
        let mut k = Some(l);
        while let Some(i) = k {
            if let Some(j) = self.links[i].joint {
                out.push(j);
            }
            k = self.links[i].parent;
        }
        out.reverse();
        out
    }

    /// Forward kinematics: every link's world frame for the base (the
    /// root link's world frame) and joint positions `q` (one per joint,
    /// URDF order), into `out` (resized to the link count).
    ///
    /// # Panics
    /// When `q` has fewer entries than the robot has joints.
    pub fn forward_into(&self, base: &Frame, q: &[f64], out: &mut Vec<Frame>) {
        assert!(q.len() >= self.joints.len(), "one position per joint");
        out.clear();
        for link in &self.links {
            let parent = link.parent.map_or(*base, |p| out[p]);
            out.push(self.link_frame(link, &parent, q));
        }
    }

    /// `link`'s world frame from its parent's and the joint positions.
    fn link_frame(&self, link: &Link, parent: &Frame, q: &[f64]) -> Frame {
        let mut f = parent.mul(&link.origin);
        if let Some(j) = link.joint {
            let joint = &self.joints[j];
            match joint.kind {
                JointKind::Revolute | JointKind::Continuous => {
                    f.rotation *= DQuat::from_axis_angle(joint.axis, q[j]);
                }
                JointKind::Prismatic => {
                    f.translation += f.rotation * (joint.axis * q[j]);
                }
            }
        }
        f
    }

    /// [`RobotModel::forward_into`] for the links `needed` marks only (a
    /// mask closed under parents, one entry per link); the other entries
    /// of `out` are left as they are (resized to the link count with the
    /// identity).
    ///
    /// # Panics
    /// When `q` has fewer entries than the robot has joints or `needed`
    /// fewer than it has links.
    pub fn forward_some_into(
        &self,
        base: &Frame,
        q: &[f64],
        needed: &[bool],
        out: &mut Vec<Frame>,
    ) {
        assert!(q.len() >= self.joints.len(), "one position per joint");
        assert!(needed.len() >= self.links.len(), "one flag per link");
        out.resize(self.links.len(), Frame::IDENTITY);
        for (l, link) in self.links.iter().enumerate() {
            if !needed[l] {
                continue;
            }
            let parent = link.parent.map_or(*base, |p| out[p]);
            out[l] = self.link_frame(link, &parent, q);
        }
    }

    /// [`RobotModel::forward_into`] into a new vector.
    #[must_use]
    pub fn forward(&self, base: &Frame, q: &[f64]) -> Vec<Frame> {
        let mut out = Vec::with_capacity(self.links.len());
        self.forward_into(base, q, &mut out);
        out
    }

    /// Joint positions clamped into their limits.
    pub fn clamp(&self, q: &mut [f64]) {
        for (x, j) in q.iter_mut().zip(&self.joints) {
            *x = x.clamp(j.lower, j.upper);
        }
    }

    /// A joint position in its limits nearest 0 (the zero configuration,
    /// where a joint's range excludes 0 its nearer limit).
    #[must_use]
    pub fn neutral(&self) -> Vec<f64> {
        self.joints
            .iter()
            .map(|j| 0.0_f64.clamp(j.lower, j.upper))
            .collect()
    }
}

/// The attributes URDF gives as numbers (one or several, space separated).
const NUMERIC: [&str; 14] = [
    "xyz", "rpy", "lower", "upper", "effort", "velocity", "radius", "length", "size", "value",
    "ixx", "iyy", "izz", "scale",
];

/// Where `text` is not a URDF urdf-rs could read: an XML error with its
/// line, or the first element with a numeric attribute that is not
/// numbers (element, its name, attribute and line). `None` when neither
/// is found (urdf-rs's own message is used then).
fn locate_problem(text: &str, path: &Path) -> Option<Error> {
    use quick_xml::events::Event;
    let line_of = |pos: u64| text[..(pos as usize).min(text.len())].matches('\n').count() + 1;
    let mut reader = quick_xml::Reader::from_str(text);
    let mut seen_robot = false;
    // The open elements, with their names: a <limit> is named by its joint.
    let mut stack: Vec<(String, Option<String>)> = Vec::new();
    loop {
        let event = match reader.read_event() {
            Ok(e) => e,
            Err(e) => {
                return Some(Error::Urdf {
                    path: path.to_path_buf(),
                    message: format!(
                        "line {}: not well-formed XML: {e}",
                        line_of(reader.error_position())
                    ),
                });
            }
        };
        let (e, opens) = match event {
            Event::Eof => break,
            Event::Start(e) => (e, true),
            Event::Empty(e) => (e, false),
            Event::End(_) => {
                stack.pop();
                continue;
            }
            _ => continue,
        };
        let tag = String::from_utf8_lossy(e.name().as_ref()).into_owned();
        seen_robot |= tag == "robot";
        let line = line_of(reader.buffer_position());
        let mut name = None;
        let mut bad = None;
        for a in e.attributes().flatten() {
            let key = String::from_utf8_lossy(a.key.as_ref()).into_owned();
            let value = a
                .unescape_value()
                .map(|v| v.into_owned())
                .unwrap_or_default();
            if key == "name" {
                name = Some(value);
            } else if NUMERIC.contains(&key.as_str())
                && bad.is_none()
                && value.split_whitespace().any(|x| x.parse::<f64>().is_err())
            {
                bad = Some((key, value));
            }
        }
        if let Some((key, value)) = bad {
            let owner = stack
                .iter()
                .rev()
                .find_map(|(t, n)| n.as_ref().map(|n| format!(" of {t} '{n}'")))
                .unwrap_or_default();
            let element = match name {
                Some(n) => format!("line {line}: {tag} '{n}'"),
                None => format!("line {line}: <{tag}>{owner}"),
            };
            return Some(Error::element(
                path,
                element,
                format!("{key}=\"{value}\" is not a number"),
            ));
        }
        if opens {
            stack.push((tag, name));
        }
    }
    (!seen_robot).then(|| Error::Urdf {
        path: path.to_path_buf(),
        message: "no <robot> element".into(),
    })
}

/// `R_z(yaw)·R_y(pitch)·R_x(roll)`, URDF's fixed-axis roll-pitch-yaw.
#[must_use]
pub fn rpy_rotation(rpy: [f64; 3]) -> DQuat {
    DQuat::from_rotation_z(rpy[2]) * DQuat::from_rotation_y(rpy[1]) * DQuat::from_rotation_x(rpy[0])
}

fn finite3(v: [f64; 3], path: &Path, element: &str, what: &str) -> Result<DVec3, Error> {
    if v.iter().all(|x| x.is_finite()) {
        Ok(DVec3::from_array(v))
    } else {
        Err(Error::element(
            path,
            element,
            format!("{what} {v:?} is not three finite numbers"),
        ))
    }
}

fn pose_frame(p: &urdf_rs::Pose, path: &Path, element: &str) -> Result<Frame, Error> {
    let t = finite3(p.xyz.0, path, element, "origin xyz")?;
    let r = finite3(p.rpy.0, path, element, "origin rpy")?;
    Ok(Frame {
        translation: t,
        rotation: rpy_rotation(r.to_array()).normalize(),
    })
}

/// The lowest points of a collision shape, in its link's frame.
fn contact_points(c: &urdf_rs::Collision, path: &Path, element: &str) -> Result<Vec<DVec3>, Error> {
    let f = pose_frame(&c.origin, path, element)?;
    // Points of the shape in its own frame whose lowest ones (in the
    // link's frame, the robot standing in its zero configuration) touch.
    let local: Vec<DVec3> = match &c.geometry {
        urdf_rs::Geometry::Sphere { radius } => {
            let down = f.rotation.inverse() * DVec3::NEG_Z;
            vec![down * *radius]
        }
        urdf_rs::Geometry::Box { size } => {
            let h = DVec3::from_array(size.0) * 0.5;
            let mut v = Vec::with_capacity(8);
            for sx in [-1.0, 1.0] {
                for sy in [-1.0, 1.0] {
                    for sz in [-1.0, 1.0] {
                        v.push(DVec3::new(sx * h.x, sy * h.y, sz * h.z));
                    }
                }
            }
            v
        }
        urdf_rs::Geometry::Cylinder { radius, length }
        | urdf_rs::Geometry::Capsule { radius, length } => {
            let mut v = Vec::with_capacity(16);
            for k in 0..8 {
                let a = k as f64 * std::f64::consts::FRAC_PI_4;
                for z in [-0.5 * length, 0.5 * length] {
                    v.push(DVec3::new(radius * a.cos(), radius * a.sin(), z));
                }
            }
            v
        }
        urdf_rs::Geometry::Mesh { .. } => Vec::new(),
    };
    if local.iter().any(|p| !p.is_finite()) {
        return Err(Error::element(
            path,
            element,
            "a collision shape has a non-finite size",
        ));
    }
    if local.is_empty() {
        return Ok(local);
    }
    let pts: Vec<DVec3> = local.iter().map(|&p| f.apply(p)).collect();
    let zmin = pts.iter().map(|p| p.z).fold(f64::INFINITY, f64::min);
    Ok(pts.into_iter().filter(|p| p.z <= zmin + 1e-6).collect())
}

fn build(urdf: &urdf_rs::Robot, path: &Path) -> Result<RobotModel, Error> {
    let n = urdf.links.len();
    if n == 0 {
        return Err(Error::element(path, "robot", "has no <link>"));
    }
    let mut index = std::collections::HashMap::with_capacity(n);
    for (i, l) in urdf.links.iter().enumerate() {
        if index.insert(l.name.as_str(), i).is_some() {
            return Err(Error::element(
                path,
                format!("link '{}'", l.name),
                "is defined twice",
            ));
        }
    }
    // Per link its parent joint (URDF order), checking every joint.
    let mut parent_joint: Vec<Option<usize>> = vec![None; n];
    let mut floating_child: Option<usize> = None;
    let mut joint_names = std::collections::HashSet::new();
    for (k, j) in urdf.joints.iter().enumerate() {
        let element = format!("joint '{}'", j.name);
        if !joint_names.insert(j.name.as_str()) {
            return Err(Error::element(path, element, "is defined twice"));
        }
        let Some(&child) = index.get(j.child.link.as_str()) else {
            return Err(Error::element(
                path,
                element,
                format!("its child link '{}' is not defined", j.child.link),
            ));
        };
        let parent = index.get(j.parent.link.as_str()).copied();
        if j.joint_type == urdf_rs::JointType::Floating {
            // The base: its parent may be a world link (defined or not).
            if floating_child.replace(child).is_some() {
                return Err(Error::element(path, element, "a second floating joint"));
            }
            continue;
        }
        let Some(parent) = parent else {
            return Err(Error::element(
                path,
                element,
                format!("its parent link '{}' is not defined", j.parent.link),
            ));
        };
        if parent == child {
            return Err(Error::element(path, element, "connects a link to itself"));
        }
        if let Some(other) = parent_joint[child].replace(k) {
            return Err(Error::element(
                path,
                format!("link '{}'", j.child.link),
                format!(
                    "has two parent joints, '{}' and '{}' (a URDF is a tree)",
                    urdf.joints[other].name, j.name
                ),
            ));
        }
    }
    // The root: the floating joint's child, else the one link without a
    // parent joint. A world link with only the floating joint is dropped.
    let orphans: Vec<usize> = (0..n)
        .filter(|&i| parent_joint[i].is_none() && Some(i) != floating_child)
        .filter(|&i| {
            // A world link that only holds the floating base.
            floating_child.is_none()
                || urdf.joints.iter().any(|j| {
                    j.joint_type != urdf_rs::JointType::Floating
                        && (j.parent.link == urdf.links[i].name)
                })
        })
        .collect();
    let root = match (floating_child, orphans.as_slice()) {
        (Some(c), []) if parent_joint[c].is_none() => c,
        (None, [r]) => *r,
        (_, []) => {
            return Err(Error::element(
                path,
                "robot",
                "every link has a parent joint: the joints form a loop",
            ));
        }
        (_, many) => {
            let names: Vec<&str> = many.iter().map(|&i| urdf.links[i].name.as_str()).collect();
            return Err(Error::element(
                path,
                "robot",
                format!(
                    "more than one link has no parent joint ({}): the tree must have one root",
                    names.join(", ")
                ),
            ));
        }
    };
    // Breadth-first from the root: parents before children.
    let mut children: Vec<Vec<usize>> = vec![Vec::new(); n];
    for (k, j) in urdf.joints.iter().enumerate() {
        if j.joint_type == urdf_rs::JointType::Floating {
            continue;
        }
        if let (Some(&p), Some(&c)) = (
            index.get(j.parent.link.as_str()),
            index.get(j.child.link.as_str()),
        ) {
            children[p].push(k);
            let _ = c;
        }
    }
    // Depth first from the root (children in the file's order): parents
    // before children, each subtree contiguous, as BVH nests them.
    let mut order = Vec::with_capacity(n);
    let mut new_index: Vec<Option<usize>> = vec![None; n];
    let mut stack = vec![root];
    while let Some(p) = stack.pop() {
        if new_index[p].is_some() {
            // Reached twice: only a loop does that (two parents are refused above).
            return Err(Error::element(
                path,
                format!("link '{}'", urdf.links[p].name),
                "closes a loop in the tree",
            ));
        }
        new_index[p] = Some(order.len());
        order.push(p);
        for &k in children[p].iter().rev() {
            stack.push(index[urdf.joints[k].child.link.as_str()]);
        }
    }
    if let Some(lost) = (0..n).find(|&i| {
        new_index[i].is_none()
            && Some(i) != floating_child
            && !(floating_child.is_some() && parent_joint[i].is_none())
    }) {
        return Err(Error::element(
            path,
            format!("link '{}'", urdf.links[lost].name),
            "is not connected to the root: the joints form a loop or a second tree",
        ));
    }
    // Actuated joints in URDF order.
    let mut joints = Vec::new();
    let mut link_joint: Vec<Option<usize>> = vec![None; n];
    for (k, j) in urdf.joints.iter().enumerate() {
        let element = format!("joint '{}'", j.name);
        let kind = match j.joint_type {
            urdf_rs::JointType::Revolute => JointKind::Revolute,
            urdf_rs::JointType::Continuous => JointKind::Continuous,
            urdf_rs::JointType::Prismatic => JointKind::Prismatic,
            urdf_rs::JointType::Fixed | urdf_rs::JointType::Floating => continue,
            urdf_rs::JointType::Planar | urdf_rs::JointType::Spherical => {
                return Err(Error::element(
                    path,
                    element,
                    "type planar/spherical is not supported (one-axis joints only)",
                ));
            }
        };
        let axis = finite3(j.axis.xyz.0, path, &element, "axis")?;
        if axis.length() < 1e-9 {
            return Err(Error::element(path, element, "axis is zero"));
        }
        let l = &j.limit;
        for (what, v) in [
            ("lower", l.lower),
            ("upper", l.upper),
            ("velocity", l.velocity),
        ] {
            if !v.is_finite() {
                return Err(Error::element(
                    path,
                    element,
                    format!("limit {what}={v} is not a finite number"),
                ));
            }
        }
        let (lower, upper) = if kind == JointKind::Continuous {
            (f64::NEG_INFINITY, f64::INFINITY)
        } else {
            if l.lower > l.upper {
                return Err(Error::element(
                    path,
                    element,
                    format!("limit lower={} is above upper={}", l.lower, l.upper),
                ));
            }
            if l.lower == 0.0 && l.upper == 0.0 && l.velocity == 0.0 {
                return Err(Error::element(
                    path,
                    element,
                    "has no <limit lower upper velocity> (a revolute or prismatic joint needs one)",
                ));
            }
            (l.lower, l.upper)
        };
        if l.velocity < 0.0 {
            return Err(Error::element(
                path,
                element,
                format!("limit velocity={} is negative", l.velocity),
            ));
        }
        let c = index[j.child.link.as_str()];
        link_joint[c] = Some(joints.len());
        joints.push(Joint {
            name: j.name.clone(),
            kind,
            link: 0, // set below
            axis: axis.normalize(),
            lower,
            upper,
            velocity: if l.velocity > 0.0 {
                l.velocity
            } else {
                f64::INFINITY
            },
        });
        let _ = k;
    }
    let mut links = Vec::with_capacity(order.len());
    for &old in &order {
        let ul = &urdf.links[old];
        let element = format!("link '{}'", ul.name);
        let (parent, joint_name, origin) = match parent_joint[old] {
            Some(k) if old != root => {
                let j = &urdf.joints[k];
                let p = index[j.parent.link.as_str()];
                (
                    new_index[p],
                    Some(j.name.clone()),
                    pose_frame(&j.origin, path, &format!("joint '{}'", j.name))?,
                )
            }
            _ => (None, None, Frame::IDENTITY),
        };
        let mut contact = Vec::new();
        for c in &ul.collision {
            contact.extend(contact_points(c, path, &element)?);
        }
        if let Some(j) = link_joint[old] {
            joints[j].link = links.len();
        }
        links.push(Link {
            name: ul.name.clone(),
            parent,
            joint_name,
            origin,
            joint: link_joint[old],
            contact_points: contact,
        });
    }
    Ok(RobotModel {
        name: urdf.name.clone(),
        links,
        joints,
    })
}

#[cfg(test)]
mod tests {
    #![allow(clippy::unwrap_used)]
    use super::*;

    const ARM: &str = r#"<robot name="arm">
      <link name="base"/>
      <link name="upper"/>
      <link name="lower"/>
      <link name="tool"/>
      <joint name="shoulder" type="revolute">
        <origin xyz="0 0 1" rpy="0 0 0"/>
        <parent link="base"/><child link="upper"/>
        <axis xyz="0 1 0"/>
        <limit lower="-1" upper="1" effort="1" velocity="2"/>
      </joint>
      <joint name="elbow" type="revolute">
        <origin xyz="0 0 -0.5" rpy="0 0 1.5707963267948966"/>
        <parent link="upper"/><child link="lower"/>
        <axis xyz="1 0 0"/>
        <limit lower="0" upper="2" effort="1" velocity="3"/>
      </joint>
      <joint name="tool_mount" type="fixed">
        <origin xyz="0 0 -0.5"/>
        <parent link="lower"/><child link="tool"/>
      </joint>
    </robot>"#;

    #[test]
    fn forward_kinematics_follows_the_urdf_conventions() {
        let m = RobotModel::from_urdf_str(ARM).unwrap();
        assert_eq!(m.joints().len(), 2);
        assert_eq!(m.links()[0].name, "base");
        let tool = m.link_index("tool").unwrap();
        let f = m.forward(&Frame::IDENTITY, &[0.0, 0.0]);
        assert!(f[tool].translation.distance(DVec3::new(0.0, 0.0, 0.0)) < 1e-12);
        // Shoulder pitch by a quarter turn about +Y swings the arm from -Z to -X.
        let f = m.forward(&Frame::IDENTITY, &[std::f64::consts::FRAC_PI_2, 0.0]);
        assert!(
            f[tool].translation.distance(DVec3::new(-1.0, 0.0, 1.0)) < 1e-12,
            "{}",
            f[tool].translation
        );
        // The elbow's axis is X in a frame turned 90° about Z: world Y.
        let f = m.forward(&Frame::IDENTITY, &[0.0, std::f64::consts::FRAC_PI_2]);
        assert!(
            f[tool].translation.distance(DVec3::new(-0.5, 0.0, 0.5)) < 1e-12,
            "{}",
            f[tool].translation
        );
        assert_eq!(m.joints_to(tool), vec![0, 1]);
    }

    fn err(text: &str) -> String {
        RobotModel::from_urdf_str(text).unwrap_err().to_string()
    }

    #[test]
    fn bad_descriptions_name_the_element() {
        let e = err(&ARM.replace(r#"<parent link="upper"/>"#, r#"<parent link="nowhere"/>"#));
        assert!(
            e.contains("joint 'elbow'") && e.contains("'nowhere'"),
            "{e}"
        );
        let e = err(&ARM.replace(r#"lower="0" upper="2""#, r#"lower="2" upper="0""#));
        assert!(e.contains("joint 'elbow'") && e.contains("above"), "{e}");
        let e = err(&ARM.replace(r#"<axis xyz="1 0 0"/>"#, r#"<axis xyz="0 0 0"/>"#));
        assert!(e.contains("joint 'elbow'") && e.contains("axis"), "{e}");
        let e = err("this is not xml");
        assert!(e.contains("not a readable URDF"), "{e}");
        let e = err(&ARM.replace(r#"lower="-1""#, r#"lower="abc""#));
        assert!(
            e.contains("line 10: <limit> of joint 'shoulder'") && e.contains("lower=\"abc\""),
            "{e}"
        );
        let e = err(&ARM.replace("<link name=\"lower\"/>", "<link name=\"lower\">"));
        assert!(e.contains("not well-formed") && e.contains("line"), "{e}");
        // A loop: the base becomes the tool's child.
        let looped = ARM.replace(
            "</robot>",
            r#"<joint name="back" type="fixed"><parent link="tool"/><child link="base"/></joint></robot>"#,
        );
        let e = err(&looped);
        assert!(e.contains("loop"), "{e}");
        let e = err(&ARM.replace(r#"<link name="tool"/>"#, ""));
        assert!(
            e.contains("joint 'tool_mount'") && e.contains("'tool'"),
            "{e}"
        );
    }
}
