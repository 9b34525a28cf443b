//! Step 1 of a level: IK at every constrained frame from the level's
//! reference poses, and the frames' constraint errors there.

use quatmap::{Displacement, Pose};
use rayon::prelude::*;

use crate::fk::{WorldTransform, forward_kinematics_subset_into};
use crate::ik::{
    Constraint, ConstraintKind, HybridSolver, IkProblem, IkSolution, JointLimit, NumericalSolver,
    Rigidity,
};
use crate::{Error, HumanoidMap, Motion, Skeleton};

use super::report::FrameErrors;
use super::{FitOptions, FrameConstraints, IkBackend};

/// Everything about a fit that stays the same from level to level: the
/// figure, the input motion (its per-frame translations), the constraints
/// and limits, the IK set-up.
pub(super) struct FitProblem<'a> {
    pub(super) skeleton: &'a Skeleton,
    pub(super) motion: &'a Motion,
    pub(super) constraints: &'a FrameConstraints,
    pub(super) limits: &'a [JointLimit],
    pub(super) rigidity: &'a Rigidity,
    /// The character height errors and IK residuals are measured against.
    pub(super) height: f64,
    /// The joints any constraint reads ([`constrained_joints`]): forward
    /// kinematics for the errors covers only these.
    pub(super) error_joints: &'a [usize],
    /// The hybrid IK's humanoid map (`None` for the numerical backend).
    pub(super) map: Option<&'a HumanoidMap>,
    /// The IK backend with its fallback hinge axes filled in.
    pub(super) ik: IkBackend,
    pub(super) options: &'a FitOptions,
}

/// What the IK calls of a level did, summed over its frames.
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq)]
pub(super) struct IkWork {
    /// IK iterations.
    pub(super) iterations: usize,
    /// Frames whose IK iterated (not answered in closed form).
    pub(super) iterated_frames: usize,
    /// The most unknowns of any frame.
    pub(super) max_unknowns: usize,
}

impl IkWork {
    fn plus(self, other: IkWork) -> IkWork {
        IkWork {
            iterations: self.iterations + other.iterations,
            iterated_frames: self.iterated_frames + other.iterated_frames,
            max_unknowns: self.max_unknowns.max(other.max_unknowns),
        }
    }
}

/// One level's IK answers at the constrained frames, and the buffers to
/// solve a subset of them.
#[derive(Debug, Default)]
pub(super) struct Answers {
    /// Row `j` (`dim` wide): frame `j`'s `d^{t_j} = m^{t_j} ⊖ m_{k−1}(t_j)`.
    pub(super) rows: Vec<f64>,
    /// Per constrained frame, its errors at the level's reference pose.
    pub(super) input_errors: Vec<FrameErrors>,
    /// The constrained frames (indices) that need IK at this level.
    pub(super) todo: Vec<usize>,
    dim: usize,
    todo_frames: Vec<usize>,
    todo_rows: Vec<f64>,
    todo_errors: Vec<FrameErrors>,
}

impl Answers {
    /// Room for `frames` answers of `dim` numbers each.
    pub(super) fn new(frames: usize, dim: usize) -> Self {
        Answers {
            rows: vec![0.0; frames * dim],
            dim,
            ..Answers::default()
        }
    }

    /// The width of a row: `3·(joints + 1)`.
    pub(super) fn dim(&self) -> usize {
        self.dim
    }

    /// Room for `frames` answers: the rows resized (a level that solves a
    /// subset of the constrained frames has fewer).
    pub(super) fn reshape(&mut self, frames: usize) {
        self.rows.resize(frames * self.dim, 0.0);
    }

    /// Starts a level of `frames` constrained frames: nothing to solve yet,
    /// every error zero.
    pub(super) fn begin(&mut self, frames: usize) {
        self.todo.clear();
        self.input_errors.clear();
        self.input_errors.resize(frames, FrameErrors::default());
    }

    /// IK at the frames of [`Answers::todo`] (indices into `frames`), from
    /// `poses`: their rows and input errors overwritten.
    pub(super) fn solve(
        &mut self,
        p: &FitProblem<'_>,
        poses: &[Pose],
        frames: &[usize],
    ) -> Result<IkWork, Error> {
        if self.todo.len() == frames.len() {
            // Every frame (`todo` is then 0..n): straight into the rows.
            return solve_frames(p, poses, frames, &mut self.rows, &mut self.input_errors);
        }
        let dim = self.dim;
        self.todo_frames.clear();
        self.todo_frames
            .extend(self.todo.iter().map(|&j| frames[j]));
        self.todo_rows.resize(self.todo.len() * dim, 0.0);
        self.todo_errors
            .resize(self.todo.len(), FrameErrors::default());
        let work = solve_frames(
            p,
            poses,
            &self.todo_frames,
            &mut self.todo_rows,
            &mut self.todo_errors,
        )?;
        for (k, &j) in self.todo.iter().enumerate() {
            self.rows[j * dim..(j + 1) * dim]
                .copy_from_slice(&self.todo_rows[k * dim..(k + 1) * dim]);
            self.input_errors[j] = self.todo_errors[k];
        }
        Ok(work)
    }
}

/// One worker's IK solver, answer, displacement and scratch.
struct Worker {
    solver: FrameSolver,
    solution: IkSolution,
    displacement: Displacement,
    /// Forward kinematics of the constrained joints.
    world: Vec<WorldTransform>,
    /// A frame's constraints with the eased ones turned into goals.
    eased: Vec<Constraint>,
}

/// One worker's IK solver.
enum FrameSolver {
    Numerical(Box<NumericalSolver>),
    Hybrid(Box<HybridSolver>),
}

impl Worker {
    fn new(ik: IkBackend) -> Self {
        let solver = match ik {
            IkBackend::Numerical(o) => FrameSolver::Numerical(Box::new(NumericalSolver::new(o))),
            IkBackend::Hybrid(o) => {
                let mut s = HybridSolver::new(o);
                // The rows come from `closed_form_displacement` then.
                s.closed_form_without_pose(true);
                FrameSolver::Hybrid(Box::new(s))
            }
        };
        Worker {
            solver,
            solution: IkSolution::new(),
            displacement: Displacement::default(),
            world: Vec::new(),
            eased: Vec::new(),
        }
    }

    /// IK at frame `f` from `poses[f]`: `row ← m^{f} ⊖ m(f)`, `error` the
    /// frame's constraint errors at `m(f)`.
    fn solve(
        &mut self,
        p: &FitProblem<'_>,
        poses: &[Pose],
        f: usize,
        row: &mut [f64],
        error: &mut FrameErrors,
    ) -> Result<IkWork, Error> {
        let given = p.constraints.at(f);
        // Eased constraints (`Constraint::with_ease`) go to the IK as goals
        // eased from the reference pose's points.
        let constraints = if given.iter().any(|c| c.ease() < 1.0) {
            forward_kinematics_subset_into(
                p.skeleton,
                &poses[f],
                p.motion.frame_translations(f),
                p.error_joints,
                &mut self.world,
            );
            let world = &self.world;
            self.eased.clear();
            self.eased
                .extend(given.iter().map(|c| eased_goal(c, world)));
            &self.eased[..]
        } else {
            given
        };
        let problem = IkProblem {
            skeleton: p.skeleton,
            reference: &poses[f],
            translations: p.motion.frame_translations(f),
            constraints,
            limits: p.limits,
            rigidity: p.rigidity,
            length_scale: p.height,
        };
        // The fit's constraints, limits and rigidity were validated once
        // (`validate`) and every pose it builds is finite (inputs are, and
        // each level's map is fitted only to finite answers), so the
        // solvers skip the per-problem check.
        // The frame's errors before the level, from the solver's forward
        // kinematics of the reference pose where it kept them (the same
        // numbers `frame_errors` computes), else from a pass of its own.
        let (sol, d) = (&mut self.solution, &mut self.displacement);
        let mut reference_world = None;
        let unknowns = match (&mut self.solver, p.map) {
            (FrameSolver::Hybrid(s), Some(map)) => {
                s.solve_validated(&problem, map, sol);
                // Answered in closed form: the solver has the displacement
                // (the same numbers `ominus_into` would compute).
                if !s.closed_form_displacement(row) {
                    sol.pose.ominus_into(&poses[f], d);
                    d.write_flat(row);
                }
                reference_world = s.reference_world();
                s.unknowns()
            }
            (FrameSolver::Hybrid(_), None) => {
                // The fit always detects a map for the hybrid backend.
                return Err(Error::Internal(
                    "the hybrid IK backend needs a humanoid map",
                ));
            }
            (FrameSolver::Numerical(s), _) => {
                s.solve_validated(&problem, sol);
                sol.pose.ominus_into(&poses[f], d);
                d.write_flat(row);
                s.unknowns()
            }
        };
        *error = match reference_world {
            Some(w) => FrameErrors::in_world(given, w),
            None => frame_errors(p, poses, f, &mut self.world),
        };
        Ok(IkWork {
            iterations: sol.iterations,
            iterated_frames: usize::from(sol.iterations > 0),
            max_unknowns: unknowns,
        })
    }
}

/// `c` as the IK meets it at a frame whose constrained joints are at
/// `world`: itself in full, or (eased) its goal eased from where the
/// reference pose has its point ([`Constraint::eased_from`]).
fn eased_goal(c: &Constraint, world: &[WorldTransform]) -> Constraint {
    if c.ease() >= 1.0 {
        return c.clone();
    }
    let (p, r) = match c.kind() {
        ConstraintKind::Position { point, .. } => {
            let w = world[point.joint];
            (
                w.position_world + w.rotation_world * point.offset_local,
                w.rotation_world,
            )
        }
        _ => {
            let w = world[c.joint()];
            (w.position_world, w.rotation_world)
        }
    };
    c.eased_from(p, r)
}

/// IK at each of `frames` from `poses`: row `i` of `rows` (`3·(joints +
/// 1)` wide) gets `m^{t_i} ⊖ m(t_i)` and `errors[i]` the frame's
/// constraint errors at `m(t_i)`. On all cores with
/// [`FitOptions::parallel`], with the same numbers as a serial run.
pub(super) fn solve_frames(
    p: &FitProblem<'_>,
    poses: &[Pose],
    frames: &[usize],
    rows: &mut [f64],
    errors: &mut [FrameErrors],
) -> Result<IkWork, Error> {
    let dim = 3 * (p.skeleton.len() + 1);
    let one = |w: &mut Worker, ((&f, row), error): ((&usize, &mut [f64]), &mut FrameErrors)| {
        w.solve(p, poses, f, row, error)
    };
    if p.options.parallel {
        frames
            .par_iter()
            .zip(rows.par_chunks_mut(dim))
            .zip(errors.par_iter_mut())
            .map_init(|| Worker::new(p.ik), one)
            .try_reduce(IkWork::default, |a, b| Ok(a.plus(b)))
    } else {
        let mut worker = Worker::new(p.ik);
        let mut total = IkWork::default();
        for item in frames
            .iter()
            .zip(rows.chunks_mut(dim))
            .zip(errors.iter_mut())
        {
            total = total.plus(one(&mut worker, item)?);
        }
        Ok(total)
    }
}

/// The constraint errors of each of `frames` at `poses`, in order, except
/// where `reuse(j, frame)` gives a frame's errors (a cached fit's, for an
/// unchanged frame).
pub(super) fn errors_at(
    p: &FitProblem<'_>,
    poses: &[Pose],
    frames: &[usize],
    reuse: impl Fn(usize, usize) -> Option<FrameErrors> + Sync,
) -> Vec<FrameErrors> {
    let one = |world: &mut Vec<WorldTransform>, (j, &f): (usize, &usize)| {
        reuse(j, f).unwrap_or_else(|| frame_errors(p, poses, f, world))
    };
    if p.options.parallel {
        frames
            .par_iter()
            .enumerate()
            .map_init(Vec::new, one)
            .collect()
    } else {
        let mut world = Vec::new();
        frames
            .iter()
            .enumerate()
            .map(|x| one(&mut world, x))
            .collect()
    }
}

/// The joints any constraint of `constraints` reads: the constrained
/// joints and their ancestors, ascending.
pub(super) fn constrained_joints(
    skeleton: &Skeleton,
    constraints: &FrameConstraints,
) -> Vec<usize> {
    let mut mark = vec![false; skeleton.len()];
    for f in constraints.frames() {
        for c in constraints.at(f) {
            crate::fk::mark_chain(skeleton, c.joint(), &mut mark);
        }
    }
    (0..skeleton.len()).filter(|&j| mark[j]).collect()
}

/// The constraint errors of frame `f` at `poses[f]`; forward kinematics
/// runs over the problem's error joints only.
fn frame_errors(
    p: &FitProblem<'_>,
    poses: &[Pose],
    f: usize,
    world: &mut Vec<WorldTransform>,
) -> FrameErrors {
    forward_kinematics_subset_into(
        p.skeleton,
        &poses[f],
        p.motion.frame_translations(f),
        p.error_joints,
        world,
    );
    FrameErrors::in_world(p.constraints.at(f), world)
}
