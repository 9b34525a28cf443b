//! Per-frame inverse kinematics of the robot: the base pose and joint
//! positions nearest a reference that meet weighted point and orientation
//! goals, inside the joints' position limits.
//!
//! # Method
//!
//! Unknowns `x = (δb, δω, δq)`: the base translation, a world-frame
//! rotation increment of the base (`R_b ← exp(δω)·R_b`) and the joint
//! positions. Each goal on a point `p` of link `L` adds the residual
//! `√w_p (p* − p)` and, with an orientation, `√w_r log(R*·R_Lᵀ)`; the
//! prior adds `√μ (q_ref − q)` and `√μ_b` times the base's offset from
//! the reference. Their Jacobians are analytic: for an actuated joint `j`
//! above `L` with world axis `a_j` through `o_j`, `∂p/∂q_j = a_j × (p − o_j)`
//! (revolute) or `a_j` (prismatic), `∂p/∂δb = I`, `∂p/∂δω = −[p − b]×`,
//! and the orientation's `a_j` (revolute), `I` (for `δω`). Levenberg–
//! Marquardt steps solve `(JᵀJ + λ·diag(JᵀJ) + λ·I) δx = Jᵀr`; a step that
//! does not lower the objective is retried with a larger `λ`. After every
//! step the joints are clamped into `[lower, upper]`, so every answer is
//! inside the limits. The solver keeps its matrices between calls: a
//! solve allocates nothing.

use glam::{DQuat, DVec3};
use nalgebra::{DMatrix, DVector};

use crate::model::{Frame, JointKind, RobotModel};

/// A goal on one point of a link.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Goal {
    /// The link.
    pub link: usize,
    /// The point in the link's frame.
    pub offset: DVec3,
    /// Where the point should be (world), with its weight.
    pub position: Option<(DVec3, f64)>,
    /// The link's world rotation, with its weight.
    pub rotation: Option<(DQuat, f64)>,
    /// The point kept at or above this height (world Z), with its weight:
    /// a one-sided goal, `w·min(0, z − floor)²`.
    pub floor: Option<(f64, f64)>,
    /// Part of a foot hold (a planted point or a flat foot): for the
    /// callers' bookkeeping, the solver treats all goals alike.
    pub hold: bool,
}

impl Goal {
    /// A goal on `link`'s point `offset` with nothing asked yet.
    #[must_use]
    pub fn on(link: usize, offset: DVec3) -> Goal {
        Goal {
            link,
            offset,
            position: None,
            rotation: None,
            floor: None,
            hold: false,
        }
    }

    /// Marked as part of a foot hold.
    #[must_use]
    pub fn held(mut self) -> Goal {
        self.hold = true;
        self
    }

    /// The point at `p` with weight `w`.
    #[must_use]
    pub fn at(mut self, p: DVec3, w: f64) -> Goal {
        self.position = Some((p, w));
        self
    }

    /// The link turned to `r` with weight `w`.
    #[must_use]
    pub fn turned(mut self, r: DQuat, w: f64) -> Goal {
        self.rotation = Some((r, w));
        self
    }

    /// The point at or above `z` with weight `w`.
    #[must_use]
    pub fn above(mut self, z: f64, w: f64) -> Goal {
        self.floor = Some((z, w));
        self
    }
}

/// Options of the solver.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct IkOptions {
    /// Levenberg–Marquardt iterations at most (12).
    pub max_iterations: usize,
    /// Weight `μ` of the joints' pull to the reference (1e-3).
    pub joint_prior: f64,
    /// Weight of the base's pull to the reference (1e-4).
    pub base_prior: f64,
    /// Stop when a step moves no unknown by more than this (1e-5: a
    /// hundredth of a millimetre or of a milliradian).
    pub step_tolerance: f64,
}

impl Default for IkOptions {
    fn default() -> Self {
        Self {
            max_iterations: 12,
            joint_prior: 1e-3,
            base_prior: 1e-4,
            step_tolerance: 1e-5,
        }
    }
}

/// A robot pose: base frame and joint positions.
#[derive(Clone, Debug, PartialEq)]
pub struct RobotPose {
    /// The root link's world frame.
    pub base: Frame,
    /// Joint positions, URDF order.
    pub q: Vec<f64>,
}

/// The solver with its reusable memory.
#[derive(Clone, Debug)]
pub struct Solver {
    options: IkOptions,
    /// Per link, the actuated joints above it (root first).
    chains: Vec<Vec<usize>>,
    frames: Vec<Frame>,
    /// Per link, whether the current goals need its frame (a goal's link
    /// or an ancestor of one).
    needed: Vec<bool>,
    jtj: DMatrix<f64>,
    packed: Vec<f64>,
    packed_rhs: Vec<f64>,
    free: Vec<usize>,
    rhs: DVector<f64>,
    delta: DVector<f64>,
    row: DVector<f64>,
    fixed: Vec<bool>,
    /// Unknowns [`Solver::solve_some`] keeps (empty: none).
    held: Vec<bool>,
    trial: RobotPose,
}

impl RobotPose {
    const EMPTY: RobotPose = RobotPose {
        base: Frame::IDENTITY,
        q: Vec::new(),
    };
}

impl Solver {
    /// A solver for `model`.
    #[must_use]
    pub fn new(model: &RobotModel, options: IkOptions) -> Solver {
        let n = 6 + model.joints().len();
        Solver {
            options,
            chains: (0..model.links().len())
                .map(|l| model.joints_to(l))
                .collect(),
            frames: Vec::with_capacity(model.links().len()),
            needed: Vec::with_capacity(model.links().len()),
            jtj: DMatrix::zeros(n, n),
            packed: Vec::with_capacity(n * n),
            packed_rhs: Vec::with_capacity(n),
            free: Vec::with_capacity(n),
            rhs: DVector::zeros(n),
            delta: DVector::zeros(n),
            row: DVector::zeros(n),
            fixed: Vec::with_capacity(n),
            held: Vec::with_capacity(n),
            trial: RobotPose {
                base: Frame::IDENTITY,
                q: model.neutral(),
            },
        }
    }

    /// Sets the iteration cap of the next solves.
    pub fn set_max_iterations(&mut self, n: usize) {
        self.options.max_iterations = n;
    }

    /// Sets the weight of the joints' pull to the reference
    /// ([`IkOptions::joint_prior`]).
    pub fn set_joint_prior(&mut self, mu: f64) {
        self.options.joint_prior = mu;
    }

    /// The objective at `pose` (frames computed into `self.frames`).
    fn cost(
        &mut self,
        model: &RobotModel,
        pose: &RobotPose,
        reference: &RobotPose,
        goals: &[Goal],
    ) -> f64 {
        model.forward_some_into(&pose.base, &pose.q, &self.needed, &mut self.frames);
        let mut c = 0.0;
        for g in goals {
            let f = self.frames[g.link];
            if let Some((p, w)) = g.position {
                c += w * (p - f.apply(g.offset)).length_squared();
            }
            if let Some((r, w)) = g.rotation {
                c += w * quatmap::log(r * f.rotation.conjugate()).length_squared();
            }
            if let Some((z, w)) = g.floor {
                let d = (f.apply(g.offset).z - z).min(0.0);
                c += w * d * d;
            }
        }
        let o = &self.options;
        for (q, q0) in pose.q.iter().zip(&reference.q) {
            c += o.joint_prior * (q - q0) * (q - q0);
        }
        c += o.base_prior
            * ((pose.base.translation - reference.base.translation).length_squared()
                + quatmap::log(pose.base.rotation * reference.base.rotation.conjugate())
                    .length_squared());
        c
    }

    /// Row `axis` of the Jacobian of point `p` of `link` into `self.row`
    /// (the base at `b`).
    fn position_row(
        &mut self,
        model: &RobotModel,
        chain: &[usize],
        p: DVec3,
        b: DVec3,
        axis: usize,
    ) {
        let joints = model.joints();
        let e = DVec3::AXES[axis];
        self.row.fill(0.0);
        // Base translation and rotation: ∂p/∂δω_k·e = (e_k × (p − b))·e = ((p − b) × e)_k.
        self.row[axis] = 1.0;
        let dw = (p - b).cross(e);
        self.row[3] = dw.x;
        self.row[4] = dw.y;
        self.row[5] = dw.z;
        for &j in chain {
            let jl = self.frames[joints[j].link];
            let a = jl.rotation * joints[j].axis;
            let d = match joints[j].kind {
                JointKind::Revolute | JointKind::Continuous => a.cross(p - jl.translation),
                JointKind::Prismatic => a,
            };
            self.row[6 + j] = d.dot(e);
        }
    }

    /// Builds `JᵀJ` (its upper triangle) and `Jᵀr` at `pose` (frames
    /// already computed).
    fn normal_equations(
        &mut self,
        model: &RobotModel,
        pose: &RobotPose,
        reference: &RobotPose,
        goals: &[Goal],
    ) {
        let n = self.rhs.len();
        self.jtj.fill(0.0);
        self.rhs.fill(0.0);
        let chains = std::mem::take(&mut self.chains);
        let joints = model.joints();
        let b = pose.base.translation;
        for g in goals {
            let f = self.frames[g.link];
            let p = f.apply(g.offset);
            let chain = &chains[g.link];
            if let Some((target, w)) = g.position {
                let r = target - p;
                for axis in 0..3 {
                    self.position_row(model, chain, p, b, axis);
                    accumulate(&mut self.jtj, &mut self.rhs, &self.row, chain, w, r[axis]);
                }
            }
            if let Some((z, w)) = g.floor
                && p.z < z
            {
                self.position_row(model, chain, p, b, 2);
                accumulate(&mut self.jtj, &mut self.rhs, &self.row, chain, w, z - p.z);
            }
            if let Some((target, w)) = g.rotation {
                let r = quatmap::log(target * f.rotation.conjugate());
                for axis in 0..3 {
                    let e = DVec3::AXES[axis];
                    self.row.fill(0.0);
                    self.row[3 + axis] = 1.0;
                    for &j in chain {
                        if matches!(joints[j].kind, JointKind::Prismatic) {
                            continue;
                        }
                        let a = self.frames[joints[j].link].rotation * joints[j].axis;
                        self.row[6 + j] = a.dot(e);
                    }
                    accumulate(&mut self.jtj, &mut self.rhs, &self.row, chain, w, r.dot(e));
                }
            }
        }
        self.chains = chains;
        let o = self.options;
        for i in 6..n {
            self.jtj[(i, i)] += o.joint_prior;
            self.rhs[i] += o.joint_prior * (reference.q[i - 6] - pose.q[i - 6]);
        }
        let db = reference.base.translation - pose.base.translation;
        let dr = quatmap::log(reference.base.rotation * pose.base.rotation.conjugate());
        for k in 0..3 {
            self.jtj[(k, k)] += o.base_prior;
            self.jtj[(3 + k, 3 + k)] += o.base_prior;
            self.rhs[k] += o.base_prior * db[k];
            self.rhs[3 + k] += o.base_prior * dr[k];
        }
    }

    /// Solves for the pose nearest `reference` meeting `goals`, starting at
    /// `pose` (updated in place). Returns the final objective.
    pub fn solve(
        &mut self,
        model: &RobotModel,
        pose: &mut RobotPose,
        reference: &RobotPose,
        goals: &[Goal],
    ) -> f64 {
        self.held.clear();
        self.solve_inner(model, pose, reference, goals)
    }

    /// [`Solver::solve`] over some unknowns only: `free[i]` for the base's
    /// six (translation, rotation) and then each joint; the others keep
    /// their values.
    ///
    /// # Panics
    /// When `free` does not have `6 + joints` entries.
    pub fn solve_some(
        &mut self,
        model: &RobotModel,
        pose: &mut RobotPose,
        reference: &RobotPose,
        goals: &[Goal],
        free: &[bool],
    ) -> f64 {
        assert_eq!(free.len(), 6 + model.joints().len(), "one flag per unknown");
        self.held.clear();
        self.held.extend(free.iter().map(|f| !f));
        self.solve_inner(model, pose, reference, goals)
    }

    fn solve_inner(
        &mut self,
        model: &RobotModel,
        pose: &mut RobotPose,
        reference: &RobotPose,
        goals: &[Goal],
    ) -> f64 {
        model.clamp(&mut pose.q);
        // Only the goals' links and their ancestors are needed.
        self.needed.clear();
        self.needed.resize(model.links().len(), false);
        for g in goals {
            let mut l = Some(g.link);
            while let Some(i) = l {
                if self.needed[i] {
                    break;
                }
                self.needed[i] = true;
                l = model.links()[i].parent;
            }
        }
        let mut cost = self.cost(model, pose, reference, goals);
        let mut lambda = 1e-3;
        for _ in 0..self.options.max_iterations {
            model.forward_some_into(&pose.base, &pose.q, &self.needed, &mut self.frames);
            self.normal_equations(model, pose, reference, goals);
            let mut improved = false;
            for _ in 0..6 {
                if !self.step(model, &pose.q, lambda) {
                    lambda *= 10.0;
                    continue;
                }
                let d = &self.delta;
                self.trial.base.translation = pose.base.translation + DVec3::new(d[0], d[1], d[2]);
                self.trial.base.rotation =
                    (quatmap::exp(DVec3::new(d[3], d[4], d[5])) * pose.base.rotation).normalize();
                self.trial.q.clear();
                self.trial
                    .q
                    .extend(pose.q.iter().zip(d.iter().skip(6)).map(|(q, d)| q + d));
                model.clamp(&mut self.trial.q);
                let step = d.amax();
                let trial = std::mem::replace(&mut self.trial, RobotPose::EMPTY);
                let c = self.cost(model, &trial, reference, goals);
                self.trial = trial;
                if c < cost {
                    std::mem::swap(pose, &mut self.trial);
                    cost = c;
                    lambda = (lambda * 0.3).max(1e-9);
                    improved = true;
                    if step < self.options.step_tolerance {
                        return cost;
                    }
                    break;
                }
                lambda *= 10.0;
            }
            if !improved {
                break;
            }
        }
        cost
    }
}

impl Solver {
    /// `δ = (JᵀJ + λ·diag(JᵀJ) + 10⁻⁶λ·I)⁻¹ Jᵀr` into `self.delta`, in the
    /// solver's own memory; `false` when the matrix is not positive
    /// definite.
    ///
    /// Joints at a limit that the step would push beyond it are held
    /// there and the step solved again without them (an active set), so a
    /// clamped joint does not spoil the others' step.
    fn step(&mut self, model: &RobotModel, q: &[f64], lambda: f64) -> bool {
        let n = self.rhs.len();
        self.fixed.clear();
        if self.held.len() == n {
            self.fixed.extend_from_slice(&self.held);
        } else {
            self.fixed.resize(n, false);
        }
        for _ in 0..3 {
            // The free unknowns' system, packed: (JᵀJ + λ·diag + 10⁻⁶λ·I).
            self.free.clear();
            self.free.extend((0..n).filter(|&i| !self.fixed[i]));
            let k = self.free.len();
            self.packed.clear();
            self.packed.resize(k * k, 0.0);
            self.packed_rhs.clear();
            // `JᵀJ` holds its upper triangle (column i has rows ≤ i), which
            // is the lower triangle the factorisation reads, transposed.
            let a = self.jtj.as_slice();
            for (r, &i) in self.free.iter().enumerate() {
                let col = &a[i * n..i * n + n];
                let row = &mut self.packed[r * k..r * k + r + 1];
                for (x, &j) in row.iter_mut().zip(&self.free) {
                    *x = col[j];
                }
                row[r] = col[i] * (1.0 + lambda) + lambda * 1e-6;
                self.packed_rhs.push(self.rhs[i]);
            }
            if !cholesky_solve(&mut self.packed, k, &mut self.packed_rhs) {
                return false;
            }
            self.delta.fill(0.0);
            for (r, &i) in self.free.iter().enumerate() {
                self.delta[i] = self.packed_rhs[r];
            }
            if !self.delta.iter().all(|x| x.is_finite()) {
                return false;
            }
            let mut more = false;
            for (j, joint) in model.joints().iter().enumerate() {
                let i = 6 + j;
                let d = self.delta[i];
                let at_low = q[j] <= joint.lower && d < 0.0;
                let at_high = q[j] >= joint.upper && d > 0.0;
                if !self.fixed[i] && (at_low || at_high) {
                    self.fixed[i] = true;
                    more = true;
                }
            }
            if !more {
                break;
            }
        }
        true
    }
}

/// Solves `A x = b` for a symmetric positive definite `A` (`k × k`, row
/// major, only its lower triangle read) in place: `A` becomes its
/// Cholesky factor `L` (`A = L·Lᵀ`), `b` becomes `x`. `false` when `A` is
/// not positive definite. Written out rather than nalgebra's so that the
/// system can shrink to the free unknowns without reallocating.
fn cholesky_solve(a: &mut [f64], k: usize, b: &mut [f64]) -> bool {
    // Four running sums: the loop pipelines (a single f64 sum is a chain
    // of dependent additions).
    let dot = |x: &[f64], y: &[f64]| {
        let mut acc = [0.0f64; 4];
        let (xc, yc) = (x.chunks_exact(4), y.chunks_exact(4));
        let tail: f64 = xc
            .remainder()
            .iter()
            .zip(yc.remainder())
            .map(|(p, q)| p * q)
            .sum();
        for (a, b) in xc.zip(yc) {
            for l in 0..4 {
                acc[l] += a[l] * b[l];
            }
        }
        (acc[0] + acc[1]) + (acc[2] + acc[3]) + tail
    };
    for j in 0..k {
        let (head, tail) = a.split_at_mut(j * k + k);
        let row_j = &mut head[j * k..];
        let d = row_j[j] - dot(&row_j[..j], &row_j[..j]);
        if !(d > 0.0 && d.is_finite()) {
            return false;
        }
        let d = d.sqrt();
        row_j[j] = d;
        let lj = &row_j[..j];
        for row_i in tail.chunks_exact_mut(k) {
            row_i[j] = (row_i[j] - dot(&row_i[..j], lj)) / d;
        }
    }
    // L y = b, then Lᵀ x = y.
    for i in 0..k {
        let row = &a[i * k..i * k + k];
        b[i] = (b[i] - dot(&row[..i], &b[..i])) / row[i];
    }
    for i in (0..k).rev() {
        let mut s = b[i];
        for p in i + 1..k {
            s -= a[p * k + i] * b[p];
        }
        b[i] = s / a[i * k + i];
    }
    true
}

/// Adds `w·rowᵀrow` and `w·row·r` to the normal equations, over the base
/// columns and `chain`'s joints (the row's other entries are zero).
fn accumulate(
    jtj: &mut DMatrix<f64>,
    rhs: &mut DVector<f64>,
    row: &DVector<f64>,
    chain: &[usize],
    w: f64,
    r: f64,
) {
    // The row's entries on its columns (the base's six and the chain's
    // joints), then the lower triangle of the rank-one update (the upper
    // one is mirrored once the equations are built).
    let mut cols = [0usize; 6 + MAX_CHAIN];
    let mut vals = [0.0f64; 6 + MAX_CHAIN];
    let mut k = 0;
    for c in (0..6).chain(chain.iter().map(|j| 6 + j)) {
        let v = row[c];
        if v != 0.0 && k < cols.len() {
            cols[k] = c;
            vals[k] = w * v;
            k += 1;
        }
    }
    let n = jtj.nrows();
    let a = jtj.as_mut_slice();
    for i in 0..k {
        let (ci, vi) = (cols[i], vals[i]);
        rhs[ci] += vi * r;
        let vi = vi / w;
        for j in 0..=i {
            let (cj, vj) = (cols[j], vals[j]);
            // Entry (lo, hi) of the upper triangle, column-major (column
            // hi, row lo): a chain's joints need not be in increasing order.
            let (hi, lo) = if ci >= cj { (ci, cj) } else { (cj, ci) };
            a[hi * n + lo] += vi * vj;
        }
    }
}

/// The most joints above one link that a goal's row can touch.
const MAX_CHAIN: usize = 64;

#[cfg(test)]
mod tests {
    #![allow(clippy::unwrap_used)]
    use super::*;

    const LEG: &str = r#"<robot name="leg">
      <link name="hip"/><link name="thigh"/><link name="shin"/><link name="foot"/>
      <joint name="hip_pitch" type="revolute"><origin xyz="0 0 0"/><parent link="hip"/><child link="thigh"/>
        <axis xyz="0 1 0"/><limit lower="-2" upper="2" effort="1" velocity="10"/></joint>
      <joint name="knee" type="revolute"><origin xyz="0 0 -0.4"/><parent link="thigh"/><child link="shin"/>
        <axis xyz="0 1 0"/><limit lower="0" upper="2.5" effort="1" velocity="10"/></joint>
      <joint name="ankle" type="revolute"><origin xyz="0 0 -0.4"/><parent link="shin"/><child link="foot"/>
        <axis xyz="0 1 0"/><limit lower="-1" upper="1" effort="1" velocity="10"/></joint>
    </robot>"#;

    #[test]
    fn reaches_a_reachable_goal_and_respects_limits() {
        let m = RobotModel::from_urdf_str(LEG).unwrap();
        let mut solver = Solver::new(&m, IkOptions::default());
        let reference = RobotPose {
            base: Frame::IDENTITY,
            q: m.neutral(),
        };
        // A fixed base: strong base prior through the goal on the hip.
        let target = DVec3::new(0.2, 0.0, -0.6);
        let goals = [
            Goal {
                link: 0,
                offset: DVec3::ZERO,
                position: Some((DVec3::ZERO, 1e4)),
                rotation: Some((DQuat::IDENTITY, 1e4)),
                floor: None,
                hold: false,
            },
            Goal {
                link: 3,
                offset: DVec3::ZERO,
                position: Some((target, 100.0)),
                rotation: None,
                floor: None,
                hold: false,
            },
        ];
        // From a knee bent the way it can bend (a straight knee at its
        // limit is a local minimum of any reach below the hip).
        let mut pose = reference.clone();
        pose.q[1] = 0.3;
        solver.solve(&m, &mut pose, &reference, &goals);
        let f = m.forward(&pose.base, &pose.q);
        assert!(
            f[3].translation.distance(target) < 1e-3,
            "{}",
            f[3].translation
        );
        // The knee bends the allowed way only.
        assert!(pose.q[1] >= 0.0 && pose.q[1] <= 2.5);
        // Out of reach above the hip: limits still hold.
        let goals2 = [
            goals[0],
            Goal {
                position: Some((DVec3::new(0.0, 0.0, 0.9), 100.0)),
                ..goals[1]
            },
        ];
        let mut pose = reference.clone();
        solver.solve(&m, &mut pose, &reference, &goals2);
        for (q, j) in pose.q.iter().zip(m.joints()) {
            assert!(*q >= j.lower && *q <= j.upper, "{} {q}", j.name);
        }
    }
}
