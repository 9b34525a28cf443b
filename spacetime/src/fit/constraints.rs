//! What the edited motion must meet, frame by frame.

use std::collections::BTreeMap;

use std::sync::Arc;

use crate::Error;
use crate::ik::Constraint;

use super::ground::GroundFinish;

/// Constraints keyed by frame: what the edited motion must meet.
///
/// An interval constraint (a foot planted from frame `a` to `b`) is one
/// constraint per frame of the interval ([`FrameConstraints::add_interval`]).
/// Every change to a frame's constraints gives that frame a new *stamp*,
/// which lets [`IncrementalFitter`](super::IncrementalFitter) reuse the IK answers of untouched
/// frames.
#[derive(Clone, Debug, Default)]
pub struct FrameConstraints {
    by_frame: BTreeMap<usize, (u64, Vec<Constraint>)>,
    /// The feet the fit lifts onto the ground after its levels (the foot
    /// holds set it; [`super::ground`]).
    ground_finish: Option<Arc<GroundFinish>>,
}

/// Stamps are unique across every `FrameConstraints` of the process.
fn next_stamp() -> u64 {
    static NEXT: std::sync::atomic::AtomicU64 = std::sync::atomic::AtomicU64::new(1);
    NEXT.fetch_add(1, std::sync::atomic::Ordering::Relaxed)
}

impl FrameConstraints {
    /// No constraints.
    #[must_use]
    pub fn new() -> Self {
        Self::default()
    }

    /// Adds `c` at `frame`.
    pub fn add(&mut self, frame: usize, c: Constraint) {
        let e = self.by_frame.entry(frame).or_default();
        e.0 = next_stamp();
        e.1.push(c);
    }

    /// Adds one constraint per frame of `frames` (end exclusive), made by
    /// `make(frame)`.
    ///
    /// # Errors
    /// The first error `make` returns.
    pub fn add_interval(
        &mut self,
        frames: std::ops::Range<usize>,
        mut make: impl FnMut(usize) -> Result<Constraint, Error>,
    ) -> Result<(), Error> {
        for f in frames {
            self.add(f, make(f)?);
        }
        Ok(())
    }

    /// Removes every constraint at `frame`.
    pub fn clear_frame(&mut self, frame: usize) {
        self.by_frame.remove(&frame);
    }

    /// Replaces the constraints at `frame` (none: the frame is
    /// unconstrained).
    pub fn set_frame(&mut self, frame: usize, constraints: Vec<Constraint>) {
        if constraints.is_empty() {
            self.by_frame.remove(&frame);
        } else {
            self.by_frame.insert(frame, (next_stamp(), constraints));
        }
    }

    /// The constrained frames, ascending.
    pub fn frames(&self) -> impl Iterator<Item = usize> + '_ {
        self.by_frame.keys().copied()
    }

    /// The constraints at `frame` (empty when none).
    #[must_use]
    pub fn at(&self, frame: usize) -> &[Constraint] {
        self.by_frame.get(&frame).map_or(&[], |e| e.1.as_slice())
    }

    /// The stamp of `frame`'s constraints: it changes whenever they do
    /// (0 for an unconstrained frame).
    #[must_use]
    pub fn stamp(&self, frame: usize) -> u64 {
        self.by_frame.get(&frame).map_or(0, |e| e.0)
    }

    /// The number of constrained frames.
    #[must_use]
    pub fn frame_count(&self) -> usize {
        self.by_frame.len()
    }

    /// The total number of constraints.
    #[must_use]
    pub fn len(&self) -> usize {
        self.by_frame.values().map(|e| e.1.len()).sum()
    }

    /// Whether there is no constraint.
    #[must_use]
    pub fn is_empty(&self) -> bool {
        self.by_frame.is_empty()
    }

    /// The feet to lift onto the ground after the levels, if any.
    pub(crate) fn ground_finish(&self) -> Option<&GroundFinish> {
        self.ground_finish.as_deref()
    }

    /// Sets the feet to lift onto the ground after the levels.
    pub(crate) fn set_ground_finish(&mut self, finish: GroundFinish) {
        self.ground_finish = Some(Arc::new(finish));
    }

    /// Iterates `(frame, constraints)` ascending.
    pub fn iter(&self) -> impl Iterator<Item = (usize, &[Constraint])> + '_ {
        self.by_frame.iter().map(|(f, e)| (*f, e.1.as_slice()))
    }
}
