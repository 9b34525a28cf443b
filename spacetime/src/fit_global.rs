//! The baseline the paper argues against (Sec. 7; Gleicher 1998 style):
//! one large optimisation over every control point of a single-level
//! displacement spline, with all constraints as the same IK penalties.
//!
//! ```text
//! minimise  G(b) = ½·Σ_c α·|b_c|² + Σ_j Σ_{i at t_j} ω_i·c_i(m0(t_j) ⊕ d(t_j))²
//! d(t)      = Σ_k B_k(u)·b_{⌊u⌋+k−1}      (one uniform cubic B-spline)
//! ```
//!
//! by the same preconditioned conjugate gradients as the IK solver, with
//! the gradient chained from each frame's analytic IK Jacobian through the
//! basis weights. It exists to be measured against [`crate::fit_motion`].

use std::time::Instant;

use bspline_ml::{Domain, KnotSpacing, Knots, UniformSpline, cubic_basis};
use quatmap::Pose;

use crate::fit::FrameConstraints;
use crate::ik::cg::{Cg, CgFunction, CgOptions};
use crate::ik::objective::Objective;
use crate::ik::{IkProblem, Rigidity};
use crate::{Error, Motion, Skeleton};

/// What the baseline did.
#[derive(Clone, Debug, serde::Serialize)]
pub struct GlobalFitReport {
    /// Unknowns of the optimisation (control points × 3·(joints + 1)).
    pub unknowns: usize,
    /// CG iterations run.
    pub iterations: usize,
    /// Wall time, seconds.
    pub seconds: f64,
    /// Max constraint violation at the end, % of height (lengths only).
    pub max_error_percent: f64,
    /// Whether `target_max_error_percent` was reached.
    pub reached_target: bool,
}

/// Fits one displacement spline at `spacing` frames per knot to all
/// constraints at once, stopping when the max length violation is at most
/// `target_max_error_percent` of `height` (checked every 25 iterations) or
/// after `max_iterations` or `max_seconds`.
///
/// # Errors
/// As [`crate::fit_motion`] for bad frames, joints or spacing.
#[allow(clippy::too_many_arguments)]
pub fn fit_motion_global(
    skeleton: &Skeleton,
    motion: &Motion,
    constraints: &FrameConstraints,
    height: f64,
    spacing: f64,
    target_max_error_percent: f64,
    max_iterations: usize,
    max_seconds: f64,
) -> Result<(Motion, GlobalFitReport), Error> {
    let t0 = Instant::now();
    let rigidity = Rigidity::for_skeleton(skeleton);
    let nj = skeleton.len();
    let dim = 3 * (nj + 1);
    let len = motion.len();
    let knots = Knots::new(Domain::frames(len), KnotSpacing::new(spacing)?)?;
    let frames: Vec<usize> = constraints.frames().collect();
    if let Some(&f) = frames.iter().find(|&&f| f >= len) {
        return Err(Error::InvalidArgument(format!(
            "a constraint at frame {f} is outside the clip's frames 0..{len}"
        )));
    }
    let mut objs = Vec::with_capacity(frames.len());
    for &f in &frames {
        let p = IkProblem {
            skeleton,
            reference: motion.pose(f),
            translations: motion.frame_translations(f),
            constraints: constraints.at(f),
            limits: &[],
            rigidity: &rigidity,
            length_scale: height,
        };
        p.validate()?;
        let mut o = Objective::default();
        o.prepare(&p);
        o.reg.iter_mut().for_each(|r| *r = 0.0);
        objs.push(o);
    }
    let reg: Vec<f64> = (0..dim)
        .map(|k| {
            let d = k / 3;
            let a = rigidity.weights()[d].sqrt();
            if d == 0 { a / height } else { a }
        })
        .collect();
    let mut f = GlobalObjective {
        skeleton,
        motion,
        constraints,
        rigidity: &rigidity,
        height,
        knots,
        dim,
        frames: &frames,
        objs,
        reg,
        xj: Vec::new(),
        gj: Vec::new(),
    };
    let mut b = vec![0.0; knots.control_count() * dim];
    let mut cg = Cg::default();
    let mut iterations = 0;
    let mut max_error = f.max_error_percent(&b);
    while max_error > target_max_error_percent
        && iterations < max_iterations
        && t0.elapsed().as_secs_f64() < max_seconds
    {
        let it = cg.minimize(
            &mut f,
            &mut b,
            &CgOptions {
                max_iterations: 25,
                gradient_tolerance: 1e-14,
                relative_tolerance: 1e-14,
            },
        );
        iterations += it;
        max_error = f.max_error_percent(&b);
        if it < 25 {
            break; // converged
        }
    }
    let spline = UniformSpline::from_control(knots, dim, b)?;
    let mut field = vec![0.0; len * dim];
    spline.eval_frames_into(0..len, &mut field);
    let mut poses: Vec<Pose> = motion.poses().to_vec();
    crate::fit::compose(&mut poses, &field, dim, false);
    let out = motion.with_poses(skeleton, poses)?;
    Ok((
        out,
        GlobalFitReport {
            unknowns: knots.control_count() * dim,
            iterations,
            seconds: t0.elapsed().as_secs_f64(),
            max_error_percent: max_error,
            reached_target: max_error <= target_max_error_percent,
        },
    ))
}

struct GlobalObjective<'a> {
    skeleton: &'a Skeleton,
    motion: &'a Motion,
    constraints: &'a FrameConstraints,
    rigidity: &'a Rigidity,
    height: f64,
    knots: Knots,
    dim: usize,
    frames: &'a [usize],
    objs: Vec<Objective>,
    reg: Vec<f64>,
    xj: Vec<f64>,
    gj: Vec<f64>,
}

impl<'a> GlobalObjective<'a> {
    fn problem(&self, f: usize) -> IkProblem<'a> {
        IkProblem {
            skeleton: self.skeleton,
            reference: self.motion.pose(f),
            translations: self.motion.frame_translations(f),
            constraints: self.constraints.at(f),
            limits: &[],
            rigidity: self.rigidity,
            length_scale: self.height,
        }
    }

    /// `x_j`: the active components of `d(t_j)` for frame index `j`.
    fn gather(&mut self, b: &[f64], j: usize) -> ([f64; 4], usize) {
        let (i, u) = self.knots.locate(self.frames[j] as f64);
        let w = cubic_basis(u);
        let obj = &self.objs[j];
        self.xj.clear();
        for &d in &obj.slots {
            for c in 0..3 {
                let k = 3 * d + c;
                let mut v = 0.0;
                for (a, wa) in w.iter().enumerate() {
                    v += wa * b[(i + a) * self.dim + k];
                }
                self.xj.push(v);
            }
        }
        (w, i)
    }

    fn max_error_percent(&mut self, b: &[f64]) -> f64 {
        let mut max = 0.0f64;
        let mut viol = Vec::new();
        for j in 0..self.frames.len() {
            self.gather(b, j);
            let p = self.problem(self.frames[j]);
            let mut obj = std::mem::take(&mut self.objs[j]);
            obj.set_pose(&p, &self.xj);
            obj.violations(&p, &mut viol);
            for (c, v) in p.constraints.iter().zip(&viol) {
                if !matches!(c.kind(), crate::ik::ConstraintKind::Orientation { .. }) {
                    max = max.max(*v);
                }
            }
            self.objs[j] = obj;
        }
        100.0 * max / self.height
    }
}

impl CgFunction for GlobalObjective<'_> {
    fn value_gradient(&mut self, b: &[f64], grad: &mut [f64]) -> f64 {
        let mut g = 0.0;
        for (k, (gk, bk)) in grad.iter_mut().zip(b).enumerate() {
            let r = self.reg[k % self.dim];
            *gk = r * r * bk;
            g += 0.5 * r * r * bk * bk;
        }
        for j in 0..self.frames.len() {
            let (w, i) = self.gather(b, j);
            let p = self.problem(self.frames[j]);
            let mut obj = std::mem::take(&mut self.objs[j]);
            g += obj.evaluate(&p, &self.xj, true);
            self.gj.resize(obj.n(), 0.0);
            obj.gradient(&self.xj, &mut self.gj);
            for (s, &d) in obj.slots.iter().enumerate() {
                for c in 0..3 {
                    let k = 3 * d + c;
                    let gv = self.gj[3 * s + c];
                    for (a, wa) in w.iter().enumerate() {
                        grad[(i + a) * self.dim + k] += wa * gv;
                    }
                }
            }
            self.objs[j] = obj;
        }
        g
    }

    fn inverse_preconditioner(&mut self, out: &mut [f64]) {
        // diag(reg²) + Σ_j w_a²·diag(J_jᵀJ_j) at the last evaluated point.
        for (k, o) in out.iter_mut().enumerate() {
            let r = self.reg[k % self.dim];
            *o = r * r;
        }
        for j in 0..self.frames.len() {
            let (i, u) = self.knots.locate(self.frames[j] as f64);
            let w = cubic_basis(u);
            let obj = &self.objs[j];
            let n = obj.n();
            for row in 0..obj.rows() {
                let jrow = &obj.jac[row * n..(row + 1) * n];
                for (s, &d) in obj.slots.iter().enumerate() {
                    for c in 0..3 {
                        let jv = jrow[3 * s + c];
                        if jv != 0.0 {
                            for (a, wa) in w.iter().enumerate() {
                                out[(i + a) * self.dim + 3 * d + c] += wa * wa * jv * jv;
                            }
                        }
                    }
                }
            }
        }
        for o in out.iter_mut() {
            *o = if *o > 0.0 { 1.0 / *o } else { 1.0 };
        }
    }
}
