//! The hybrid solver's options and the hinge axes a clip's bent limbs show.

use glam::DVec3;

use crate::ik::NumericalOptions;
use crate::{HumanoidMap, LimbId, Motion, Skeleton};

/// How the hybrid solver treats the joints between the pelvis and the
/// limbs.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Default)]
pub enum SpineMode {
    /// Every ancestor joint of a constrained limb (spine, clavicles, hip
    /// joints) is its own 3-DOF unknown.
    #[default]
    Free,
    /// The spine is one 3-DOF unknown applied to every spine joint; the
    /// other ancestors of closed-form limbs (clavicles, hip joints) keep
    /// their reference rotations. With the root this gives at most
    /// 6 + 3 + 4 = 13 unknowns (the paper's figure). Joints that a
    /// numerical constraint depends on stay free.
    Shared,
}

/// Options of [`HybridSolver`](super::HybridSolver); defaults in parentheses.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct HybridOptions {
    /// How spine joints are parametrised ([`SpineMode::Free`]).
    pub spine: SpineMode,
    /// Levenberg–Marquardt iteration limit (100).
    pub max_iterations: usize,
    /// Stop when an iteration lowers `g` by less than this fraction of
    /// `g` (1e-10).
    pub relative_tolerance: f64,
    /// Stop when the gradient's largest component is below this (1e-12).
    pub gradient_tolerance: f64,
    /// A constraint counts as met when its violation is below this
    /// fraction of the length scale (1e-5; radians for orientations).
    pub reached_tolerance: f64,
    /// Answer without iterating when the closed-form limbs meet every
    /// constraint with the reference torso, inside every joint limit
    /// (true). When false the torso
    /// is always optimised too, which lowers the objective further.
    pub skip_iterations_when_reached: bool,
    /// Per limb (in [`LimbId::ALL`] order), a hinge axis in the upper
    /// segment's frame for a reference limb that is straight (`None`: the
    /// axis of the elbow's own rotation). Its sign says which way the limb
    /// bends: by a positive turn about it, so that the bend's plane normal
    /// `(E − S) × (W − E)` points along it, as
    /// [`hinge_axes_from_motion`] measures it. Without one, a straight
    /// reference limb whose middle joint has no rotation of its own
    /// (a knee at 0°) cannot be solved in closed form.
    pub fallback_hinge_axes: [Option<DVec3>; 4],
    /// Options of the numerical solver used when no limb can be solved
    /// in closed form.
    pub numerical: NumericalOptions,
    /// When the closed-form limbs cannot meet the goals with the reference
    /// torso, hand the whole problem to the numerical solver instead of
    /// iterating over the reduced unknowns (false). On the `ik` benchmark
    /// (`cargo bench -p spacetime --bench ik`: four limbs, 31 joints) the
    /// numerical solver takes about half the hybrid's time per frame at
    /// about the same iteration count, so the fitter and the editor
    /// prefer this.
    pub iterate_numerically: bool,
    /// Start each limb at the better (on Eq. 6) of its reference swivel and
    /// the swivel that puts the elbow nearest the reference elbow (on);
    /// off, at the reference swivel alone, one limb solve instead of two
    /// plus the elbow-nearest swivel. On the real terrain walk the fits
    /// with and without it agree to 1e-3 percentage points of error per
    /// level and 0.0017 rad per joint (the test
    /// `the_fit_needs_no_elbow_candidate_on_the_terrain_walk` in
    /// `tests/tests/ik_hybrid_real.rs` prints both), so the fitter's IK
    /// ([`crate::FitOptions::default_ik`]) turns it off.
    pub elbow_candidate: bool,
    /// Stop the iterations over the reduced unknowns at the first iterate
    /// that meets every constraint (off; see
    /// [`NumericalOptions::stop_when_reached`], which governs the
    /// numerical solves).
    pub stop_when_reached: bool,
}

impl Default for HybridOptions {
    fn default() -> Self {
        Self {
            spine: SpineMode::default(),
            max_iterations: 100,
            relative_tolerance: 1e-10,
            gradient_tolerance: 1e-12,
            reached_tolerance: 1e-5,
            skip_iterations_when_reached: true,
            fallback_hinge_axes: [None; 4],
            numerical: NumericalOptions::default(),
            iterate_numerically: false,
            elbow_candidate: true,
            stop_when_reached: false,
        }
    }
}

impl HybridOptions {
    /// Sets the spine mode.
    #[must_use]
    pub fn spine(mut self, spine: SpineMode) -> Self {
        self.spine = spine;
        self
    }

    /// Sets whether problems that need the torso to move go to the
    /// numerical solver.
    #[must_use]
    pub fn iterate_numerically(mut self, on: bool) -> Self {
        self.iterate_numerically = on;
        self
    }

    /// Sets whether to stop at the first iterate that meets every
    /// constraint, here and in the numerical solves.
    #[must_use]
    pub fn stop_when_reached(mut self, on: bool) -> Self {
        self.stop_when_reached = on;
        self.numerical.stop_when_reached = on;
        self
    }

    /// Sets whether limbs also start at the swivel nearest the reference
    /// elbow ([`HybridOptions::elbow_candidate`]).
    #[must_use]
    pub fn elbow_candidate(mut self, on: bool) -> Self {
        self.elbow_candidate = on;
        self
    }

    /// Sets whether a reachable problem is answered without iterating.
    #[must_use]
    pub fn skip_iterations_when_reached(mut self, skip: bool) -> Self {
        self.skip_iterations_when_reached = skip;
        self
    }

    /// Sets the hinge axes for straight reference limbs (see
    /// [`HybridOptions::fallback_hinge_axes`]).
    #[must_use]
    pub fn fallback_hinge_axes(mut self, axes: [Option<DVec3>; 4]) -> Self {
        self.fallback_hinge_axes = axes;
        self
    }

    /// Fills the fallback hinge axes not already set from `axes`.
    #[must_use]
    pub fn or_fallback_hinge_axes(mut self, axes: [Option<DVec3>; 4]) -> Self {
        for (a, m) in self.fallback_hinge_axes.iter_mut().zip(axes) {
            if a.is_none() {
                *a = m;
            }
        }
        self
    }

    /// Fills the fallback hinge axes not already set with those that
    /// `motion` shows ([`hinge_axes_from_motion`]).
    #[must_use]
    pub fn with_hinge_axes_of(
        self,
        skeleton: &Skeleton,
        motion: &Motion,
        map: &HumanoidMap,
    ) -> Self {
        if self.fallback_hinge_axes.iter().all(Option::is_some) {
            return self;
        }
        self.or_fallback_hinge_axes(hinge_axes_from_motion(skeleton, motion, map))
    }
}

/// A limb counts as bent, for [`hinge_axes_from_motion`], when the sine of
/// the angle between its bones exceeds this (about 6°).
pub(super) const BENT_SINE: f64 = 0.1;

/// Per limb of `map` (in [`LimbId::ALL`] order), the hinge axis that the
/// limb's bends in `motion` show, in the upper segment's frame: the mean
/// of the unit bend-plane normals `n = (E − S) × (W − E)` (the axis
/// [`limb_ik::LimbBuilder::from_reference_pose`] takes for a bent limb, here
/// turned into the upper joint's frame, `R_upper⁻¹·n/|n|`) over the frames
/// where the limb is bent (the sine of the angle between its bones above
/// 0.1), normalised. A hinge bends one way, so these normals agree; the
/// mean is `None` when no frame bends the limb or the normals disagree
/// (their mean shorter than 0.5), and for limbs the map lacks.
///
/// A knee or elbow at exactly 0° gives the limb solver no axis of its own;
/// this is the one to use there ([`HybridOptions::fallback_hinge_axes`]).
#[must_use]
pub fn hinge_axes_from_motion(
    skeleton: &Skeleton,
    motion: &Motion,
    map: &HumanoidMap,
) -> [Option<DVec3>; 4] {
    let nj = skeleton.len();
    let translated = skeleton.translated_joints();
    // Each limb's joints from its middle joint down to its lower one (the
    // upper joint is `middle`'s parent): the bend is measured in the
    // upper joint's frame, so only these joints' local transforms matter.
    let paths: [Option<Vec<usize>>; 4] = LimbId::ALL.map(|id| {
        let l = map.limb(id)?;
        let (upper, middle, lower) = (l.upper(), l.middle(), l.lower());
        if upper >= nj || middle >= nj || lower >= nj || skeleton.parent(middle) != Some(upper) {
            return None;
        }
        let mut path = vec![lower];
        let mut j = skeleton.parent(lower)?;
        while j != upper {
            path.push(j);
            j = skeleton.parent(j)?;
        }
        path.reverse();
        // The chain upper → lower runs through the middle joint.
        (path[0] == middle).then_some(path)
    });
    let mut sums = [DVec3::ZERO; 4];
    let mut counts = [0usize; 4];
    for f in 0..motion.len() {
        let (pose, tr) = (motion.pose(f), motion.frame_translations(f));
        if pose.len() != nj || tr.len() != translated.len() {
            return [None; 4];
        }
        let local = |j: usize| match translated.binary_search(&j) {
            Ok(k) => tr[k],
            Err(_) => skeleton.joint(j).offset,
        };
        for (k, path) in paths.iter().enumerate() {
            let Some(path) = path else { continue };
            // Forward kinematics in the upper joint's frame.
            let u = local(path[0]);
            let (mut p, mut r) = (u, pose.rotations[path[0]]);
            for &j in &path[1..] {
                p += r * local(j);
                r *= pose.rotations[j];
            }
            let l = p - u;
            let n = u.cross(l);
            let (ul, ll, nl) = (u.length(), l.length(), n.length());
            if nl > BENT_SINE * ul * ll && nl.is_finite() {
                sums[k] += n / nl;
                counts[k] += 1;
            }
        }
    }
    std::array::from_fn(|k| {
        let mean = sums[k] / counts[k].max(1) as f64;
        (counts[k] > 0 && mean.length() > 0.5).then(|| mean.normalize())
    })
}
