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
//! Marquardt steps solve `(JᵀJ + λ·diag(JᵀJ) + 10⁻⁶λ·I) δx = Jᵀr` (a
//! Cholesky factorisation inside each row's envelope, the unknowns in an
//! order that keeps the factor as sparse as the tree: [`Solver`]); a step that
//! does not lower the objective is retried with a larger `λ`. After every
//! step the joints are clamped into `[lower, upper]` (or narrower bounds
//! the caller sets, [`Solver::set_bounds`]), so every answer is inside
//! the limits. The solver keeps its matrices between calls: a
//! solve allocates nothing.

use glam::{DQuat, DVec3};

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
///
/// The unknowns are eliminated in a fixed order: every joint before the
/// joints above it, a subtree's joints together, and the base's six last.
/// A goal couples only the joints on one path to the root and the base,
/// so in that order `JᵀJ`'s Cholesky factor has no entries outside each
/// row's envelope (its first nonzero column to the diagonal) and the
/// factorisation works inside the envelopes only: a limb's rows are as
/// short as the limb.
#[derive(Clone, Debug)]
pub struct Solver {
    options: IkOptions,
    /// Per link, the unknowns a goal on it moves (the base's six and the
    /// actuated joints above it), in elimination order.
    columns: Vec<Vec<usize>>,
    /// The same columns' places (ascending).
    places: Vec<Vec<usize>>,
    /// Each unknown's place in the elimination order.
    place: Vec<usize>,
    /// The unknown at each place.
    unknown: Vec<usize>,
    frames: Vec<Frame>,
    /// Per link, whether the current goals need its frame (a goal's link
    /// or an ancestor of one).
    needed: Vec<bool>,
    /// `JᵀJ`'s lower triangle, row major over places (`n × n`).
    jtj: Vec<f64>,
    /// `Jᵀr` over places.
    rhs: Vec<f64>,
    /// A goal's point and orientation Jacobian columns, per column of
    /// its link.
    jp: Vec<DVec3>,
    jr: Vec<DVec3>,
    /// The damped system of the free unknowns, its right-hand side and
    /// each row's first nonzero column.
    packed: Vec<f64>,
    packed_rhs: Vec<f64>,
    first: Vec<usize>,
    /// The free unknowns' places, ascending.
    free: Vec<usize>,
    /// The step, per unknown.
    delta: Vec<f64>,
    fixed: Vec<bool>,
    /// Unknowns [`Solver::solve_some`] keeps (empty: none).
    held: Vec<bool>,
    /// Per joint the bounds the solves keep it in (empty: its position
    /// limits; [`Solver::set_bounds`]).
    bounds: Vec<(f64, f64)>,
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
        let joints = model.joints();
        let n = 6 + joints.len();
        let chains: Vec<Vec<usize>> = (0..model.links().len())
            .map(|l| model.joints_to(l))
            .collect();
        // Sorted by their root-first paths, the joints come in depth-first
        // order (a joint before its subtree, each subtree together);
        // reversed, every joint follows the joints below it.
        let mut order: Vec<usize> = (0..joints.len()).collect();
        order.sort_by(|&x, &y| chains[joints[y].link].cmp(&chains[joints[x].link]));
        let mut unknown: Vec<usize> = order.iter().map(|j| 6 + j).collect();
        unknown.extend(0..6);
        let mut place = vec![0; n];
        for (p, &u) in unknown.iter().enumerate() {
            place[u] = p;
        }
        let columns = chains
            .iter()
            .map(|chain| {
                let mut c: Vec<usize> = (0..6).chain(chain.iter().map(|j| 6 + j)).collect();
                c.sort_by_key(|&u| place[u]);
                c
            })
            .collect::<Vec<Vec<usize>>>();
        let places = columns
            .iter()
            .map(|c| c.iter().map(|&u| place[u]).collect())
            .collect();
        Solver {
            options,
            columns,
            places,
            place,
            unknown,
            frames: Vec::with_capacity(model.links().len()),
            needed: Vec::with_capacity(model.links().len()),
            jtj: vec![0.0; n * n],
            rhs: vec![0.0; n],
            jp: vec![DVec3::ZERO; n],
            jr: vec![DVec3::ZERO; n],
            packed: vec![0.0; n * n],
            packed_rhs: Vec::with_capacity(n),
            first: Vec::with_capacity(n),
            free: Vec::with_capacity(n),
            delta: vec![0.0; n],
            fixed: Vec::with_capacity(n),
            held: Vec::with_capacity(n),
            bounds: Vec::with_capacity(joints.len()),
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

    /// Keeps the joints of the next solves inside `bounds` (per joint
    /// `(lower, upper)`, each inside the joint's position limits: a box
    /// the caller narrows, to its velocity limits about the neighbouring
    /// frames, say) instead of their position limits; an empty slice
    /// restores the position limits.
    pub fn set_bounds(&mut self, bounds: &[(f64, f64)]) {
        self.bounds.clear();
        self.bounds.extend_from_slice(bounds);
    }

    /// Clamps `q` into the bounds of the solves.
    fn clamp(&self, model: &RobotModel, q: &mut [f64]) {
        model.clamp(q);
        for (x, &(lo, hi)) in q.iter_mut().zip(&self.bounds) {
            *x = x.clamp(lo, hi);
        }
    }

    /// Joint `j`'s bounds in the solves.
    fn bound(&self, model: &RobotModel, j: usize) -> (f64, f64) {
        self.bounds.get(j).copied().unwrap_or_else(|| {
            let joint = &model.joints()[j];
            (joint.lower, joint.upper)
        })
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

    /// Builds `JᵀJ` (its lower triangle, over places) and `Jᵀr` at
    /// `pose` (frames already computed).
    ///
    /// Per goal, the Jacobian columns of its point `p` and its link's
    /// orientation for each unknown `u` the goal moves: `∂p/∂δb_k = e_k`,
    /// `∂p/∂δω_k = e_k × (p − b)`, `∂p/∂q_j = a_j × (p − o_j)` (revolute;
    /// `a_j` prismatic), and `∂R/∂δω_k = e_k`, `∂R/∂q_j = a_j` (revolute).
    /// Each pair of columns then adds `w_p·J_p,u·J_p,v + w_f·(J_p,u)_z·(J_p,v)_z
    /// + w_r·J_r,u·J_r,v` to `JᵀJ` (position, active floor, orientation).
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
        let joints = model.joints();
        let b = pose.base.translation;
        for g in goals {
            let f = self.frames[g.link];
            let p = f.apply(g.offset);
            let (wp, rp) = g.position.map_or((0.0, DVec3::ZERO), |(t, w)| (w, t - p));
            let (wf, rf) = match g.floor {
                Some((z, w)) if p.z < z => (w, z - p.z),
                _ => (0.0, 0.0),
            };
            let (wr, rr) = g.rotation.map_or((0.0, DVec3::ZERO), |(t, w)| {
                (w, quatmap::log(t * f.rotation.conjugate()))
            });
            if wp == 0.0 && wf == 0.0 && wr == 0.0 {
                // A floor the point is above (most of them): no rows.
                continue;
            }
            let columns = &self.columns[g.link];
            for (k, &u) in columns.iter().enumerate() {
                let (jp, jr) = match u {
                    0..3 => (DVec3::AXES[u], DVec3::ZERO),
                    3..6 => (DVec3::AXES[u - 3].cross(p - b), DVec3::AXES[u - 3]),
                    _ => {
                        let joint = &joints[u - 6];
                        let jl = self.frames[joint.link];
                        let a = jl.rotation * joint.axis;
                        match joint.kind {
                            JointKind::Revolute | JointKind::Continuous => {
                                (a.cross(p - jl.translation), a)
                            }
                            JointKind::Prismatic => (a, DVec3::ZERO),
                        }
                    }
                };
                self.jp[k] = jp;
                self.jr[k] = jr;
            }
            let places = &self.places[g.link];
            let k = places.len();
            let (jp, jr) = (&self.jp[..k], &self.jr[..k]);
            for (i, &pi) in places.iter().enumerate() {
                self.rhs[pi] += wp * jp[i].dot(rp) + wf * jp[i].z * rf + wr * jr[i].dot(rr);
            }
            // The common goals, a point or an orientation alone, on loops
            // of their own.
            let jtj = &mut self.jtj;
            match (wp != 0.0, wf != 0.0, wr != 0.0) {
                (true, false, false) => add_pairs(jtj, n, places, |i, j| wp * jp[i].dot(jp[j])),
                (false, false, true) => add_pairs(jtj, n, places, |i, j| wr * jr[i].dot(jr[j])),
                _ => add_pairs(jtj, n, places, |i, j| {
                    wp * jp[i].dot(jp[j]) + wf * jp[i].z * jp[j].z + wr * jr[i].dot(jr[j])
                }),
            }
        }
        let o = self.options;
        for (j, (q, q0)) in pose.q.iter().zip(&reference.q).enumerate() {
            let p = self.place[6 + j];
            self.jtj[p * n + p] += o.joint_prior;
            self.rhs[p] += o.joint_prior * (q0 - q);
        }
        let db = reference.base.translation - pose.base.translation;
        let dr = quatmap::log(reference.base.rotation * pose.base.rotation.conjugate());
        for k in 0..3 {
            for (u, d) in [(k, db[k]), (3 + k, dr[k])] {
                let p = self.place[u];
                self.jtj[p * n + p] += o.base_prior;
                self.rhs[p] += o.base_prior * d;
            }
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
        self.clamp(model, &mut pose.q);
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
            // `self.frames` are `pose`'s: the last cost computed was the
            // start's or the accepted trial's.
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
                let mut q = std::mem::take(&mut self.trial.q);
                self.clamp(model, &mut q);
                self.trial.q = q;
                let step = d.iter().fold(0.0f64, |m, x| m.max(x.abs()));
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
            // The free unknowns' system, packed in elimination order.
            self.free.clear();
            self.free
                .extend((0..n).filter(|&p| !self.fixed[self.unknown[p]]));
            let k = self.free.len();
            self.packed_rhs.clear();
            self.first.clear();
            for (r, &i) in self.free.iter().enumerate() {
                let from = &self.jtj[i * n..i * n + n];
                let row = &mut self.packed[r * k..r * k + r + 1];
                for (x, &j) in row.iter_mut().zip(&self.free) {
                    *x = from[j];
                }
                row[r] = from[i] * (1.0 + lambda) + lambda * 1e-6;
                self.first
                    .push(row.iter().position(|&x| x != 0.0).unwrap_or(r));
                self.packed_rhs.push(self.rhs[i]);
            }
            if !envelope_cholesky_solve(&mut self.packed, k, &self.first, &mut self.packed_rhs) {
                return false;
            }
            self.delta.fill(0.0);
            for (r, &i) in self.free.iter().enumerate() {
                self.delta[self.unknown[i]] = self.packed_rhs[r];
            }
            if !self.delta.iter().all(|x| x.is_finite()) {
                return false;
            }
            let mut more = false;
            for (j, &x) in q.iter().enumerate().take(model.joints().len()) {
                let i = 6 + j;
                let d = self.delta[i];
                let (lower, upper) = self.bound(model, j);
                let at_low = x <= lower && d < 0.0;
                let at_high = x >= upper && d > 0.0;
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

/// Adds `term(i, j)` to `JᵀJ` (lower triangle, row major `n × n`) at
/// places `places[i]`, `places[j]` for every `j ≤ i` (`places`
/// ascending, so the entry is in the lower triangle).
fn add_pairs(jtj: &mut [f64], n: usize, places: &[usize], term: impl Fn(usize, usize) -> f64) {
    for (i, &pi) in places.iter().enumerate() {
        let row = &mut jtj[pi * n..pi * n + n];
        for (j, &pj) in places[..=i].iter().enumerate() {
            row[pj] += term(i, j);
        }
    }
}

/// `x·y` with four running sums (a single f64 sum is a chain of
/// dependent additions; four pipeline).
fn dot(x: &[f64], y: &[f64]) -> f64 {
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
}

/// Solves `A x = b` for a symmetric positive definite `A` (`k × k`, row
/// major, only its lower triangle read) in place, inside the rows'
/// envelopes: `first[i]` is row `i`'s first nonzero column, and the
/// Cholesky factor `L` (`A = L·Lᵀ`) has no entries left of it either, so
///
/// `L_ij = (A_ij − Σ_{m = max(first_i, first_j)}^{j−1} L_im·L_jm) / L_jj`
///
/// for `first_i ≤ j < i`, and `L_ii` the same with a square root. `A`
/// becomes `L` (inside the envelopes), `b` becomes `x`; `false` when `A`
/// is not positive definite. Written out rather than a library's so that
/// the system can shrink to the free unknowns without reallocating, and
/// skip what the envelopes leave out.
fn envelope_cholesky_solve(a: &mut [f64], k: usize, first: &[usize], b: &mut [f64]) -> bool {
    for i in 0..k {
        let fi = first[i];
        let (done, rest) = a.split_at_mut(i * k);
        let row_i = &mut rest[..k];
        for j in fi..i {
            let row_j = &done[j * k..j * k + k];
            let s = fi.max(first[j]);
            row_i[j] = (row_i[j] - dot(&row_i[s..j], &row_j[s..j])) / row_j[j];
        }
        let d = row_i[i] - dot(&row_i[fi..i], &row_i[fi..i]);
        if !(d > 0.0 && d.is_finite()) {
            return false;
        }
        row_i[i] = d.sqrt();
    }
    // L y = b, then Lᵀ x = y (column by column, each row's envelope).
    for i in 0..k {
        let row = &a[i * k..i * k + k];
        let fi = first[i];
        b[i] = (b[i] - dot(&row[fi..i], &b[fi..i])) / row[i];
    }
    for i in (0..k).rev() {
        let row = &a[i * k..i * k + k];
        b[i] /= row[i];
        let x = b[i];
        for (bc, l) in b[first[i]..i].iter_mut().zip(&row[first[i]..i]) {
            *bc -= l * x;
        }
    }
    true
}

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

    /// A pelvis with two three-joint legs and a waist joint carrying two
    /// two-joint arms, one of them ending in a prismatic joint.
    const TREE: &str = r#"<robot name="tree">
      <link name="pelvis"/><link name="torso"/>
      <link name="l1"/><link name="l2"/><link name="l3"/>
      <link name="r1"/><link name="r2"/><link name="r3"/>
      <link name="a1"/><link name="a2"/><link name="b1"/><link name="b2"/>
      <joint name="waist" type="revolute"><origin xyz="0 0 0.2" rpy="0.1 0 0"/><parent link="pelvis"/><child link="torso"/>
        <axis xyz="0 0 1"/><limit lower="-2" upper="2" effort="1" velocity="10"/></joint>
      <joint name="l_hip" type="revolute"><origin xyz="0 0.1 0"/><parent link="pelvis"/><child link="l1"/>
        <axis xyz="1 0 0"/><limit lower="-2" upper="2" effort="1" velocity="10"/></joint>
      <joint name="l_knee" type="revolute"><origin xyz="0 0 -0.4" rpy="0 0.2 0"/><parent link="l1"/><child link="l2"/>
        <axis xyz="0 1 0"/><limit lower="-2" upper="2" effort="1" velocity="10"/></joint>
      <joint name="l_ankle" type="revolute"><origin xyz="0 0 -0.4"/><parent link="l2"/><child link="l3"/>
        <axis xyz="0 0.6 0.8"/><limit lower="-2" upper="2" effort="1" velocity="10"/></joint>
      <joint name="r_hip" type="revolute"><origin xyz="0 -0.1 0"/><parent link="pelvis"/><child link="r1"/>
        <axis xyz="1 0 0"/><limit lower="-2" upper="2" effort="1" velocity="10"/></joint>
      <joint name="r_knee" type="revolute"><origin xyz="0 0 -0.4"/><parent link="r1"/><child link="r2"/>
        <axis xyz="0 1 0"/><limit lower="-2" upper="2" effort="1" velocity="10"/></joint>
      <joint name="r_ankle" type="revolute"><origin xyz="0 0 -0.4"/><parent link="r2"/><child link="r3"/>
        <axis xyz="0 1 0"/><limit lower="-2" upper="2" effort="1" velocity="10"/></joint>
      <joint name="a_shoulder" type="revolute"><origin xyz="0 0.2 0.3"/><parent link="torso"/><child link="a1"/>
        <axis xyz="0 1 0"/><limit lower="-2" upper="2" effort="1" velocity="10"/></joint>
      <joint name="a_elbow" type="revolute"><origin xyz="0 0 -0.3"/><parent link="a1"/><child link="a2"/>
        <axis xyz="0 1 0"/><limit lower="-2" upper="2" effort="1" velocity="10"/></joint>
      <joint name="b_shoulder" type="revolute"><origin xyz="0 -0.2 0.3"/><parent link="torso"/><child link="b1"/>
        <axis xyz="1 0 0"/><limit lower="-2" upper="2" effort="1" velocity="10"/></joint>
      <joint name="b_slide" type="prismatic"><origin xyz="0 0 -0.3"/><parent link="b1"/><child link="b2"/>
        <axis xyz="0 0 1"/><limit lower="-0.2" upper="0.2" effort="1" velocity="1"/></joint>
    </robot>"#;

    fn link(m: &RobotModel, name: &str) -> usize {
        m.links().iter().position(|l| l.name == name).unwrap()
    }

    /// The pose with the base moved by `d` along unknown `u`.
    fn moved(pose: &RobotPose, u: usize, d: f64) -> RobotPose {
        let mut p = pose.clone();
        match u {
            0..3 => p.base.translation += d * DVec3::AXES[u],
            3..6 => p.base.rotation = quatmap::exp(d * DVec3::AXES[u - 3]) * p.base.rotation,
            _ => p.q[u - 6] += d,
        }
        p
    }

    #[test]
    fn every_joint_is_eliminated_before_the_joints_above_it_and_the_base_last() {
        let m = RobotModel::from_urdf_str(TREE).unwrap();
        let s = Solver::new(&m, IkOptions::default());
        let n = 6 + m.joints().len();
        for u in 0..6 {
            assert!(s.place[u] >= n - 6, "base unknown {u} at {}", s.place[u]);
        }
        for (j, joint) in m.joints().iter().enumerate() {
            for a in m.joints_to(joint.link) {
                if a != j {
                    assert!(
                        s.place[6 + a] > s.place[6 + j],
                        "{} before {}",
                        m.joints()[a].name,
                        joint.name
                    );
                }
            }
        }
        // Each subtree's joints are together: the left leg's three places
        // are consecutive.
        let mut leg: Vec<usize> = m
            .joints_to(link(&m, "l3"))
            .iter()
            .map(|&j| s.place[6 + j])
            .collect();
        leg.sort_unstable();
        assert_eq!(leg[2] - leg[0], 2);
    }

    #[test]
    fn the_normal_equations_match_a_numerical_jacobian() {
        let m = RobotModel::from_urdf_str(TREE).unwrap();
        let options = IkOptions::default();
        let mut s = Solver::new(&m, options);
        let n = 6 + m.joints().len();
        let pose = RobotPose {
            base: Frame {
                translation: DVec3::new(0.1, -0.2, 0.9),
                rotation: DQuat::from_euler(glam::EulerRot::ZYX, 0.3, -0.2, 0.1),
            },
            q: vec![0.2, -0.3, 0.5, 0.1, 0.4, -0.6, 0.2, 0.7, -0.4, 0.3, 0.05],
        };
        let reference = RobotPose {
            base: Frame::IDENTITY,
            q: vec![0.0; m.joints().len()],
        };
        let rot = DQuat::from_rotation_x(0.4);
        let goals = [
            Goal::on(link(&m, "l3"), DVec3::new(0.1, 0.0, -0.05))
                .at(DVec3::new(0.3, 0.2, 0.0), 7.0),
            // A floor the point is under, and one it is above.
            Goal::on(link(&m, "r3"), DVec3::new(0.1, 0.0, -0.05)).above(5.0, 30.0),
            Goal::on(link(&m, "r3"), DVec3::ZERO).above(-5.0, 30.0),
            Goal::on(link(&m, "a2"), DVec3::ZERO).turned(rot, 3.0),
            Goal::on(link(&m, "b2"), DVec3::new(0.0, 0.0, -0.1))
                .at(DVec3::new(0.2, -0.4, 1.0), 2.0)
                .turned(rot.conjugate(), 0.5)
                .above(3.0, 11.0),
            Goal::on(link(&m, "torso"), DVec3::ZERO).turned(DQuat::IDENTITY, 1.0),
        ];
        s.needed.clear();
        s.needed.resize(m.links().len(), true);
        s.cost(&m, &pose, &reference, &goals);
        s.normal_equations(&m, &pose, &reference, &goals);
        // Numerically: per goal, the point's and the rotation's derivative
        // along every unknown, by central differences.
        let h = 1e-6;
        let mut jtj = vec![vec![0.0; n]; n];
        let mut rhs = vec![0.0; n];
        let at = |p: &RobotPose| m.forward(&p.base, &p.q);
        let frames = at(&pose);
        for g in &goals {
            let f = frames[g.link];
            let point = f.apply(g.offset);
            let d: Vec<(DVec3, DVec3)> = (0..n)
                .map(|u| {
                    let (a, b) = (at(&moved(&pose, u, h)), at(&moved(&pose, u, -h)));
                    let dp = (a[g.link].apply(g.offset) - b[g.link].apply(g.offset)) / (2.0 * h);
                    let dr = (quatmap::log(a[g.link].rotation * f.rotation.conjugate())
                        - quatmap::log(b[g.link].rotation * f.rotation.conjugate()))
                        / (2.0 * h);
                    (dp, dr)
                })
                .collect();
            for u in 0..n {
                if let Some((t, w)) = g.position {
                    rhs[u] += w * d[u].0.dot(t - point);
                }
                if let Some((z, w)) = g.floor
                    && point.z < z
                {
                    rhs[u] += w * d[u].0.z * (z - point.z);
                }
                if let Some((t, w)) = g.rotation {
                    rhs[u] += w * d[u].1.dot(quatmap::log(t * f.rotation.conjugate()));
                }
                for v in 0..n {
                    let mut x = 0.0;
                    if let Some((_, w)) = g.position {
                        x += w * d[u].0.dot(d[v].0);
                    }
                    if let Some((z, w)) = g.floor
                        && point.z < z
                    {
                        x += w * d[u].0.z * d[v].0.z;
                    }
                    if let Some((_, w)) = g.rotation {
                        x += w * d[u].1.dot(d[v].1);
                    }
                    jtj[u][v] += x;
                }
            }
        }
        for u in 0..n {
            let mu = if u < 6 {
                options.base_prior
            } else {
                options.joint_prior
            };
            jtj[u][u] += mu;
            rhs[u] += mu
                * match u {
                    0..3 => reference.base.translation[u] - pose.base.translation[u],
                    3..6 => quatmap::log(reference.base.rotation * pose.base.rotation.conjugate())
                        [u - 3],
                    _ => reference.q[u - 6] - pose.q[u - 6],
                };
        }
        for u in 0..n {
            let pu = s.place[u];
            assert!(
                (s.rhs[pu] - rhs[u]).abs() < 1e-6,
                "Jᵀr[{u}]: {} against {}",
                s.rhs[pu],
                rhs[u]
            );
            for (v, &want) in jtj[u].iter().enumerate() {
                let pv = s.place[v];
                let (hi, lo) = (pu.max(pv), pu.min(pv));
                let got = s.jtj[hi * n + lo];
                assert!(
                    (got - want).abs() < 1e-6,
                    "JᵀJ[{u},{v}]: {got} against {want}"
                );
            }
        }
    }

    /// A deterministic stream of numbers in `[-1, 1)`.
    fn numbers(mut seed: u64) -> impl FnMut() -> f64 {
        move || {
            seed = seed
                .wrapping_mul(6364136223846793005)
                .wrapping_add(1442695040888963407);
            (seed >> 11) as f64 / (1u64 << 52) as f64 - 1.0
        }
    }

    #[test]
    fn the_envelope_cholesky_solves_what_a_dense_one_does() {
        for seed in 0..50 {
            let mut r = numbers(seed);
            let k = 1 + (seed as usize % 17);
            // A factor with random row envelopes, and A = L·Lᵀ.
            let first: Vec<usize> = (0..k)
                .map(|i| ((r() + 1.0) * 0.5 * (i + 1) as f64) as usize % (i + 1))
                .collect();
            let mut l = vec![0.0; k * k];
            for i in 0..k {
                for j in first[i]..i {
                    l[i * k + j] = r();
                }
                l[i * k + i] = 1.0 + r().abs();
            }
            let mut a = vec![0.0; k * k];
            for i in 0..k {
                for j in 0..=i {
                    a[i * k + j] = (0..=j).map(|m| l[i * k + m] * l[j * k + m]).sum();
                }
            }
            let x: Vec<f64> = (0..k).map(|_| r()).collect();
            let b: Vec<f64> = (0..k)
                .map(|i| (0..k).map(|j| a[i.max(j) * k + i.min(j)] * x[j]).sum())
                .collect();
            let first_of_a: Vec<usize> = (0..k)
                .map(|i| (0..=i).find(|&j| a[i * k + j] != 0.0).unwrap_or(i))
                .collect();
            let mut f = a.clone();
            let mut y = b.clone();
            assert!(
                envelope_cholesky_solve(&mut f, k, &first_of_a, &mut y),
                "seed {seed}"
            );
            for i in 0..k {
                assert!(
                    (y[i] - x[i]).abs() < 1e-8,
                    "seed {seed}, x[{i}] = {} against {}",
                    y[i],
                    x[i]
                );
            }
        }
        // Not positive definite: refused.
        let mut a = vec![1.0, 0.0, 2.0, 1.0];
        let mut b = vec![1.0, 1.0];
        assert!(!envelope_cholesky_solve(&mut a, 2, &[0, 0], &mut b));
    }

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
        // Bounds narrower than the limits (a velocity box) hold too: the
        // reachable goal, with the knee kept in [0.2, 0.4], is missed (it
        // needs the knee near 1.3) but no joint leaves its box, and the
        // limits come back once the bounds are cleared.
        let bounds = [(-2.0, 2.0), (0.2, 0.4), (-0.1, 0.1)];
        solver.set_bounds(&bounds);
        let mut pose = reference.clone();
        pose.q[1] = 0.3;
        solver.solve(&m, &mut pose, &reference, &goals);
        for (q, (lo, hi)) in pose.q.iter().zip(bounds) {
            assert!(*q >= lo && *q <= hi, "{q} outside [{lo}, {hi}]");
        }
        let f = m.forward(&pose.base, &pose.q);
        assert!(f[3].translation.distance(target) > 1e-2);
        solver.set_bounds(&[]);
        let mut pose = reference.clone();
        pose.q[1] = 0.3;
        solver.solve(&m, &mut pose, &reference, &goals);
        let f = m.forward(&pose.base, &pose.q);
        assert!(f[3].translation.distance(target) < 1e-3);
    }
}
