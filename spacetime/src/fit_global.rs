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

/// The single optimisation's spline and when it stops.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct GlobalFitOptions {
    /// Frames per knot of the one spline (below ¼ it is fitted at ¼).
    pub spacing: f64,
    /// Stop once the max length violation is at most this % of the height
    /// (checked every 5 iterations).
    pub target_max_error_percent: f64,
    /// Stop after this many conjugate-gradient iterations.
    pub max_iterations: usize,
    /// Stop after this many seconds.
    pub max_seconds: f64,
}

/// Fits one displacement spline at `options.spacing` frames per knot to
/// all constraints at once, stopping when the max length violation is at
/// most `target_max_error_percent` of `height` (checked every 5 iterations
/// of one conjugate-gradient run) or after `max_iterations` or
/// `max_seconds`. Spacings below ¼ frame per knot are fitted at ¼, as
/// [`crate::fit_motion`]'s levels are.
///
/// # Errors
/// As [`crate::fit_motion`] for bad frames, joints or spacing.
pub fn fit_motion_global(
    skeleton: &Skeleton,
    motion: &Motion,
    constraints: &FrameConstraints,
    height: f64,
    options: &GlobalFitOptions,
) -> Result<(Motion, GlobalFitReport), Error> {
    let GlobalFitOptions {
        spacing,
        target_max_error_percent,
        max_iterations,
        max_seconds,
    } = *options;
    let t0 = Instant::now();
    let rigidity = Rigidity::for_skeleton(skeleton);
    let nj = skeleton.len();
    let dim = 3 * (nj + 1);
    let len = motion.len();
    // As the fitter's levels: never finer than ¼ frame per knot (finer
    // only adds knots; 1e-6 frames per knot asked for billions).
    let spacing = KnotSpacing::new(spacing)?
        .frames()
        .max(crate::fit::FINEST_SPACING);
    let knots = Knots::new(Domain::frames(len), KnotSpacing::new(spacing)?)?;
    let frames: Vec<usize> = constraints.frames().collect();
    if let Some(&f) = frames.iter().find(|&&f| f >= len) {
        return Err(Error::FrameOutOfRange {
            what: "a constraint".into(),
            frame: f,
            frames: len,
        });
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
        o.zero_regularisation();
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
        stop: None,
    };
    let mut b = vec![0.0; knots.control_count() * dim];
    let mut cg = Cg::default();
    let mut iterations = 0;
    let mut max_error = f.max_error_percent(&b);
    if max_error > target_max_error_percent {
        // One CG run (restarts every n iterations, as CG does), checked
        // against the target every `CHECK_EVERY` iterations.
        f.stop = Some(StopRule {
            target: target_max_error_percent,
            started: t0,
            max_seconds,
        });
        iterations = cg.minimize(
            &mut f,
            &mut b,
            &CgOptions {
                max_iterations,
                gradient_tolerance: 1e-14,
                relative_tolerance: 1e-14,
            },
        );
        max_error = f.max_error_percent(&b);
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
    stop: Option<StopRule>,
}

/// Iterations between checks of the max error against the target (each
/// check is one forward-kinematics pass over the constrained frames, a
/// few percent of an iteration).
const CHECK_EVERY: usize = 5;

/// When the baseline stops: the max error at the target, or out of time.
struct StopRule {
    target: f64,
    started: Instant,
    max_seconds: f64,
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
                if c.ease() >= 1.0
                    && !matches!(c.kind(), crate::ik::ConstraintKind::Orientation { .. })
                {
                    max = max.max(*v);
                }
            }
            self.objs[j] = obj;
        }
        100.0 * max / self.height
    }
}

impl CgFunction for GlobalObjective<'_> {
    fn should_stop(&mut self, b: &[f64], iteration: usize) -> bool {
        let Some(rule) = &self.stop else {
            return false;
        };
        if rule.started.elapsed().as_secs_f64() >= rule.max_seconds {
            return true;
        }
        if iteration % CHECK_EVERY != 0 {
            return false;
        }
        let target = rule.target;
        self.max_error_percent(b) <= target
    }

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

#[cfg(test)]
mod tests {
    #![allow(clippy::unwrap_used)] // tests may unwrap: a failure is the report

    use glam::DVec3;

    use super::*;
    use crate::ik::{BodyPoint, Constraint};
    use crate::{HumanoidMap, LimbId, character_height, example_walk, forward_kinematics};

    /// Both feet held 3 % of the height above where they are, frames
    /// 100..160 of the built-in walk.
    fn raised_feet() -> (crate::Clip, FrameConstraints, f64) {
        let clip = example_walk();
        let (sk, m) = (&clip.skeleton, &clip.motion);
        let map = HumanoidMap::detect(sk);
        let h = character_height(sk, Some(m));
        let mut fc = FrameConstraints::new();
        for f in 100..160 {
            let w = forward_kinematics(sk, m.pose(f), m.frame_translations(f));
            for id in [LimbId::LeftLeg, LimbId::RightLeg] {
                let j = map.limb(id).unwrap().lower();
                let target = w[j].position_world + DVec3::Y * 0.03 * h;
                fc.add(
                    f,
                    Constraint::position(BodyPoint::joint(j), target).unwrap(),
                );
            }
        }
        (clip, fc, h)
    }

    /// The max length violation of `motion` against `fc`, % of `h`, by
    /// forward kinematics of the output (not the optimiser's own check).
    fn max_error(clip: &crate::Clip, motion: &Motion, fc: &FrameConstraints, h: f64) -> f64 {
        let mut max = 0.0f64;
        for (f, cs) in fc.iter() {
            let w =
                forward_kinematics(&clip.skeleton, motion.pose(f), motion.frame_translations(f));
            for c in cs {
                if let crate::ik::ConstraintKind::Position {
                    point,
                    target_world,
                } = c.kind()
                {
                    let p = w[point.joint].position_world
                        + w[point.joint].rotation_world * point.offset_local;
                    max = max.max((p - *target_world).length());
                }
            }
        }
        100.0 * max / h
    }

    /// The baseline stops at the first check (every 5 iterations) where
    /// the output's error, measured independently, is at the target; an
    /// unreachable target runs to the iteration limit and says so.
    fn stop(
        spacing: f64,
        target_max_error_percent: f64,
        max_iterations: usize,
        max_seconds: f64,
    ) -> GlobalFitOptions {
        GlobalFitOptions {
            spacing,
            target_max_error_percent,
            max_iterations,
            max_seconds,
        }
    }

    #[test]
    fn baseline_stops_at_the_target_and_reports_misses() {
        let (clip, fc, h) = raised_feet();
        let m = &clip.motion;
        let start = max_error(&clip, m, &fc, h);
        assert!(start > 2.9, "start error {start} %");
        let target = 0.2;
        let (out, r) =
            fit_motion_global(&clip.skeleton, m, &fc, h, &stop(2.0, target, 10_000, 60.0)).unwrap();
        let e = max_error(&clip, &out, &fc, h);
        assert!(r.reached_target, "{r:?}");
        assert!(
            e <= target && (e - r.max_error_percent).abs() < 1e-9,
            "{e} vs {r:?}"
        );
        assert!(r.iterations > 0 && r.iterations % CHECK_EVERY == 0, "{r:?}");
        // A looser target is met sooner, and the error there is above the
        // tight one's.
        let (loose_out, loose) =
            fit_motion_global(&clip.skeleton, m, &fc, h, &stop(2.0, 1.0, 10_000, 60.0)).unwrap();
        assert!(loose.iterations < r.iterations, "{loose:?} vs {r:?}");
        assert!(max_error(&clip, &loose_out, &fc, h) > e);
        // Out of iterations before an unreachable target.
        let (_, miss) =
            fit_motion_global(&clip.skeleton, m, &fc, h, &stop(2.0, 0.0, 7, 60.0)).unwrap();
        assert!(!miss.reached_target && miss.iterations == 7, "{miss:?}");
        assert!(miss.max_error_percent > 0.0 && miss.max_error_percent < start);
        // A spacing of 1e-6 frames per knot is fitted at ¼ (it used to
        // ask for billions of control points and abort).
        let dim = 3 * (clip.skeleton.len() + 1);
        let (_, tiny) =
            fit_motion_global(&clip.skeleton, m, &fc, h, &stop(1e-6, 10.0, 1, 60.0)).unwrap();
        let quarter = Knots::new(Domain::frames(m.len()), KnotSpacing::new(0.25).unwrap()).unwrap();
        assert_eq!(tiny.unknowns, quarter.control_count() * dim);
        for bad in [0.0, -1.0, f64::NAN] {
            assert!(fit_motion_global(&clip.skeleton, m, &fc, h, &stop(bad, 1.0, 1, 1.0)).is_err());
        }
    }
}
