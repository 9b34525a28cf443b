//! One frame's IK problem and the solvers' common result type.

use glam::{DQuat, DVec3};
use quatmap::Pose;

use super::{Constraint, ConstraintKind, JointLimit, Rigidity};
use crate::{Error, Skeleton};

/// One frame's inverse-kinematics problem: find the pose `m = m0 ⊕ x`
/// nearest the reference `m0` (in the rigidity metric) that meets the
/// constraints, by minimising Eq. 6:
///
/// ```text
/// g(x) = ½·Σ α_i·|x_i|² + Σ_eq ω_i·c_i(x)² + Σ_ineq ω_i·min(c_i(x), 0)²
/// ```
///
/// Lengths in `c_i` (positions, heights) are divided by `length_scale`
/// (the character's height), so weights do not depend on the clip's
/// units; orientations are in radians.
#[derive(Clone, Copy, Debug)]
pub struct IkProblem<'a> {
    /// The figure.
    pub skeleton: &'a Skeleton,
    /// The reference pose `m0` (the current pose at this frame).
    pub reference: &'a Pose,
    /// Per-frame translations of the skeleton's translated joints (see
    /// [`Skeleton::translated_joints`]); empty for most rigs.
    pub translations: &'a [DVec3],
    /// The constraints.
    pub constraints: &'a [Constraint],
    /// Joint limits.
    pub limits: &'a [JointLimit],
    /// The rigidity `α` (length `skeleton.len() + 1`).
    pub rigidity: &'a Rigidity,
    /// The character's height, in the clip's units (> 0).
    pub length_scale: f64,
}

impl IkProblem<'_> {
    /// Writes into `out` everything the solvers' set-up reads besides
    /// numbers that change from frame to frame: the skeleton's parents,
    /// each constraint's kind, joint and whether its point is offset from
    /// the joint, each limit's joint and row count. Two problems with the
    /// same key have the same active joints, slots and residual rows, so
    /// a solver may keep that set-up from one to the next.
    pub(crate) fn structure_key(&self, out: &mut Vec<usize>) {
        out.clear();
        self.each_structure_key(true, |k| {
            out.push(k);
            true
        });
    }

    /// Whether `key` is this problem's [`IkProblem::structure_key`],
    /// compared as it is produced (nothing written).
    pub(crate) fn has_structure_key(&self, key: &[usize]) -> bool {
        // The skeleton's part first, as a plain slice comparison.
        let sk = self.skeleton;
        let n = sk.len();
        if key.len() < n + 1 || key[0] != n || sk.parent_indices() != &key[1..=n] {
            return false;
        }
        let mut i = n + 1;
        self.each_structure_key(false, |k| {
            let same = key.get(i) == Some(&k);
            i += 1;
            same
        }) && i == key.len()
    }

    /// Feeds the structure key to `f` number by number while `f` returns
    /// true (without its skeleton part, the joint count and parents, unless
    /// `skeleton`); returns whether it got to the end.
    fn each_structure_key(&self, skeleton: bool, mut f: impl FnMut(usize) -> bool) -> bool {
        let sk = self.skeleton;
        if skeleton {
            if !f(sk.len()) {
                return false;
            }
            // The same numbers `has_structure_key` compares as a slice.
            for &p in sk.parent_indices() {
                if !f(p) {
                    return false;
                }
            }
        }
        if !f(self.constraints.len()) {
            return false;
        }
        for c in self.constraints {
            let (tag, offset) = match c.kind() {
                ConstraintKind::Position { point, .. } => (0, point.offset_local != DVec3::ZERO),
                ConstraintKind::Orientation { .. } => (1, false),
                ConstraintKind::AbovePlane { point, .. } => (2, point.offset_local != DVec3::ZERO),
                ConstraintKind::AboveSurface { point, .. } => {
                    (3, point.offset_local != DVec3::ZERO)
                }
                ConstraintKind::BelowHeight { point, .. } => (4, point.offset_local != DVec3::ZERO),
            };
            if !(f(tag) && f(usize::from(offset)) && f(c.joint())) {
                return false;
            }
        }
        if !f(self.limits.len()) {
            return false;
        }
        self.limits.iter().all(|l| f(l.joint()) && f(l.rows()))
    }

    /// Checks the problem against its skeleton.
    ///
    /// # Errors
    /// An argument error ([`Error::is_argument`]) naming the constraint or limit whose
    /// joint is out of range, a reference pose or translations of the
    /// wrong size or non-finite, rigidity of the wrong length, or a
    /// non-positive length scale.
    pub fn validate(&self) -> Result<(), Error> {
        let n = self.skeleton.len();
        let mismatch = |what: String| Err(Error::Incompatible { what });
        if self.reference.len() != n || !self.reference.is_finite() {
            return mismatch(format!(
                "reference pose has {} rotations (skeleton has {n} joints) or non-finite values",
                self.reference.len()
            ));
        }
        if self.translations.len() != self.skeleton.translated_joints().len()
            || !self.translations.iter().all(|t| t.is_finite())
        {
            return mismatch("translations do not match the skeleton's translated joints".into());
        }
        if self.rigidity.weights().len() != n + 1 {
            return mismatch(format!(
                "rigidity has {} weights, the skeleton needs {}",
                self.rigidity.weights().len(),
                n + 1
            ));
        }
        if !(self.length_scale.is_finite() && self.length_scale > 0.0) {
            return Err(Error::out_of_range(
                "length scale",
                self.length_scale,
                "a positive number",
            ));
        }
        for (i, c) in self.constraints.iter().enumerate() {
            if c.joint() >= n {
                return Err(Error::joint(
                    c.joint().to_string(),
                    format!(
                        "constraint {i} names joint {} but the skeleton has {n} joints",
                        c.joint()
                    ),
                ));
            }
        }
        for (i, l) in self.limits.iter().enumerate() {
            if l.joint() >= n {
                return Err(Error::joint(
                    l.joint().to_string(),
                    format!(
                        "joint limit {i} names joint {} but the skeleton has {n} joints",
                        l.joint()
                    ),
                ));
            }
        }
        Ok(())
    }
}

/// How a solve ended.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum IkStatus {
    /// Converged and every constraint is met within the tolerance.
    Reached,
    /// Converged, but some constraint is not met (unreachable or
    /// conflicting goals): the least-penalty compromise.
    Compromise,
    /// The iteration limit was hit first.
    NotConverged,
}

/// The answer of an IK solve. Solvers write into one they are given, so a
/// caller that solves many frames allocates nothing per frame.
#[derive(Clone, Debug)]
pub struct IkSolution {
    /// The solved pose `m0 ⊕ x`.
    pub pose: Pose,
    /// Per constraint, its violation: the distance to the target (world
    /// units) for positions, the angle (radians) for orientations, the
    /// depth of penetration (world units) for inequalities, 0 when met.
    pub residuals: Vec<f64>,
    /// The value of Eq. 6 at the answer.
    pub objective: f64,
    /// Iterations taken (0 when no iteration was needed).
    pub iterations: usize,
    /// How the solve ended.
    pub status: IkStatus,
}

impl IkSolution {
    /// An empty solution to be filled by a solver.
    #[must_use]
    pub fn new() -> Self {
        Self {
            pose: Pose::identity(0),
            residuals: Vec::new(),
            objective: 0.0,
            iterations: 0,
            status: IkStatus::Reached,
        }
    }

    /// The largest residual, or 0 without constraints.
    #[must_use]
    pub fn max_residual(&self) -> f64 {
        self.residuals.iter().copied().fold(0.0, f64::max)
    }
}

impl Default for IkSolution {
    fn default() -> Self {
        Self::new()
    }
}

/// The scale a constraint's violation is measured against when deciding
/// whether it is met: the problem's length scale, or 1 (radians) for an
/// orientation.
pub(crate) fn met_scale(c: &Constraint, problem: &IkProblem<'_>) -> f64 {
    match c.kind() {
        ConstraintKind::Orientation { .. } => 1.0,
        _ => problem.length_scale,
    }
}

/// Whether every violation in `residuals` (one per constraint of
/// `problem`) is at most `tol` times its [`met_scale`].
pub(crate) fn all_met(problem: &IkProblem<'_>, residuals: &[f64], tol: f64) -> bool {
    problem
        .constraints
        .iter()
        .zip(residuals)
        .all(|(c, &r)| r <= tol * met_scale(c, problem))
}

/// Each constraint's violation for a posed figure (see
/// [`IkSolution::residuals`]), given world positions/rotations.
pub(crate) fn constraint_violation(
    c: &Constraint,
    point_world: impl Fn(usize, DVec3) -> DVec3,
    rotation_world: impl Fn(usize) -> DQuat,
) -> f64 {
    match c.kind() {
        ConstraintKind::Position {
            point,
            target_world,
        } => (point_world(point.joint, point.offset_local) - *target_world).length(),
        ConstraintKind::Orientation {
            joint,
            target_world,
        } => quatmap::log(target_world.conjugate() * rotation_world(*joint)).length(),
        ConstraintKind::AbovePlane {
            point,
            normal,
            distance,
        } => (distance - normal.dot(point_world(point.joint, point.offset_local))).max(0.0),
        ConstraintKind::AboveSurface { point, surface } => {
            let p = point_world(point.joint, point.offset_local);
            (surface.height(p.x, p.z) - p.y).max(0.0)
        }
        ConstraintKind::BelowHeight { point, max_height } => {
            (point_world(point.joint, point.offset_local).y - max_height).max(0.0)
        }
    }
}
