//! Poses, displacements, and the operators `⊕` and `⊖` on them
//! (paper Sec. 3.1, Eq. 3 and 5).

use glam::{DQuat, DVec3};

use crate::{exp, log};

/// A pose of an articulated figure: `m = (p, q1, …, qn)`.
///
/// `root_position` is `p`, the root's position in world coordinates;
/// `rotations[0]` is `q1`, the root's orientation (local to world), and
/// `rotations[i]` the local rotation of joint `i` relative to its parent.
/// Rotations are unit quaternions in glam's Hamilton convention (`q * v`
/// rotates `v`; `a * b` applies `b` first).
///
/// There is deliberately no `Pose + Pose`: poses are points of a curved
/// space, not vectors. Differences of poses are [`Displacement`]s
/// (`m ⊖ m0`), and a displacement is applied with `m ⊕ d`.
/// The default is the empty pose (no rotations), a buffer to fill.
#[derive(Debug, PartialEq, Default)]
pub struct Pose {
    /// Root position `p`, in world units.
    pub root_position: DVec3,
    /// `q1` (the root orientation) then one local rotation per joint.
    pub rotations: Vec<DQuat>,
}

impl Clone for Pose {
    fn clone(&self) -> Self {
        Self {
            root_position: self.root_position,
            rotations: self.rotations.clone(),
        }
    }

    /// Reuses `self`'s rotation buffer (no allocation when it is large
    /// enough), so copying poses into a kept `Vec<Pose>` allocates nothing.
    fn clone_from(&mut self, source: &Self) {
        self.root_position = source.root_position;
        self.rotations.clone_from(&source.rotations);
    }
}

/// A displacement `d = (v0, v1, …, vn)`, all `vi ∈ R³`: `v0` is a root
/// translation in world units, `v1 … vn` rotation vectors (radians), each in
/// its joint's local frame (applied on the right).
///
/// Displacements are vectors of the tangent space at one pose, so a spline
/// may combine displacements of one level linearly. Displacements of
/// *different* levels must not be summed: `exp(v1)·exp(v2) ≠ exp(v1 + v2)`
/// (the paper's "very frequent mistake"); compose the levels with repeated
/// `⊕` instead. For that reason `Displacement` implements no `Add`.
/// The default is the empty displacement, a buffer to fill.
#[derive(Clone, Debug, PartialEq, Default)]
pub struct Displacement {
    /// `[v0, v1, …, vn]`; `vectors.len()` is one more than the number of
    /// rotations of the poses it applies to.
    pub vectors: Vec<DVec3>,
}

impl Pose {
    /// A pose from its parts.
    #[must_use]
    pub fn new(root_position: DVec3, rotations: Vec<DQuat>) -> Self {
        Self {
            root_position,
            rotations,
        }
    }

    /// The pose with the root at the origin and every rotation the
    /// identity, for `n` rotations (root orientation included).
    #[must_use]
    pub fn identity(n: usize) -> Self {
        Self::new(DVec3::ZERO, vec![DQuat::IDENTITY; n])
    }

    /// The number of rotations `n` (root orientation included).
    #[must_use]
    pub fn len(&self) -> usize {
        self.rotations.len()
    }

    /// Whether the pose has no rotation at all (not even a root).
    #[must_use]
    pub fn is_empty(&self) -> bool {
        self.rotations.is_empty()
    }

    /// Whether the root position and every rotation component are finite.
    #[must_use]
    pub fn is_finite(&self) -> bool {
        self.root_position.is_finite() && self.rotations.iter().all(|q| q.is_finite())
    }

    /// `m ⊕ d = (p + v0, q1·exp(v1), …, qn·exp(vn))`.
    ///
    /// Each rotation vector is applied on the right, in its joint's local
    /// frame. Law: `(m ⊕ d) ⊖ m = d` for `|vi| < π`.
    ///
    /// # Panics
    /// If `d.vectors.len() != self.len() + 1`.
    #[must_use]
    pub fn oplus(&self, d: &Displacement) -> Pose {
        let mut out = self.clone();
        out.oplus_assign(d);
        out
    }

    /// In-place `m ← m ⊕ d` (no allocation).
    ///
    /// # Panics
    /// If `d.vectors.len() != self.len() + 1`.
    pub fn oplus_assign(&mut self, d: &Displacement) {
        assert_eq!(
            d.vectors.len(),
            self.rotations.len() + 1,
            "displacement has {} vectors, pose needs {} (1 + rotations)",
            d.vectors.len(),
            self.rotations.len() + 1
        );
        self.root_position += d.vectors[0];
        for (q, v) in self.rotations.iter_mut().zip(&d.vectors[1..]) {
            *q = (*q * exp(*v)).normalize();
        }
    }

    /// In-place `m ← m ⊕ d` for `d` given by its `3·(n+1)` numbers in the
    /// layout of [`Displacement::write_flat`] (no allocation: the motion
    /// fitter's rows). A zero rotation vector leaves its quaternion as it
    /// is, bit for bit (`exp(0) = 1`, so only the renormalisation is
    /// skipped); the root translation is always added.
    ///
    /// # Panics
    /// If `flat.len() != 3 * (self.len() + 1)`.
    pub fn oplus_assign_flat(&mut self, flat: &[f64]) {
        assert_eq!(
            flat.len(),
            3 * (self.rotations.len() + 1),
            "flat displacement has {} numbers, pose needs {} (3 per vector)",
            flat.len(),
            3 * (self.rotations.len() + 1)
        );
        self.root_position += DVec3::new(flat[0], flat[1], flat[2]);
        for (i, v) in flat[3..].chunks_exact(3).enumerate() {
            self.turn(i, DVec3::new(v[0], v[1], v[2]));
        }
    }

    /// In-place `m ← m ⊕ d` for the displacement `d` that is `v` at vector
    /// `i` and zero elsewhere: the root moved by `v` (`i = 0`), or joint
    /// `i − 1` turned, `q ← q·exp(v)` (a zero `v` leaves `q`'s bits as
    /// they are). Applying every non-zero vector of a displacement this
    /// way, in any order, is `m ⊕ d`: each vector acts on its own
    /// component.
    ///
    /// # Panics
    /// If `i > self.len()`.
    pub fn oplus_assign_at(&mut self, i: usize, v: DVec3) {
        if i == 0 {
            self.root_position += v;
        } else {
            self.turn(i - 1, v);
        }
    }

    /// `rotations[j] ← rotations[j]·exp(v)`, renormalised; untouched for
    /// `v = 0`.
    fn turn(&mut self, j: usize, v: DVec3) {
        if v != DVec3::ZERO {
            let q = &mut self.rotations[j];
            *q = (*q * exp(v)).normalize();
        }
    }

    /// `m ⊖ m0 = (p − p0, log(q0_1⁻¹·q1), …, log(q0_n⁻¹·qn))`, the
    /// displacement that carries `m0` to `self`.
    ///
    /// Law: `m0 ⊕ (m ⊖ m0) = m`, rotation by rotation up to the sign of the
    /// quaternion. Each `log` lands in the ball `|v| ≤ π`.
    ///
    /// # Panics
    /// If the two poses have different numbers of rotations.
    #[must_use]
    pub fn ominus(&self, m0: &Pose) -> Displacement {
        let mut d = Displacement::zero(self.len());
        self.ominus_into(m0, &mut d);
        d
    }

    /// `out ← self ⊖ m0`, reusing `out`'s storage.
    ///
    /// # Panics
    /// If the two poses have different numbers of rotations.
    pub fn ominus_into(&self, m0: &Pose, out: &mut Displacement) {
        assert_eq!(
            self.rotations.len(),
            m0.rotations.len(),
            "poses have {} and {} rotations",
            self.rotations.len(),
            m0.rotations.len()
        );
        out.vectors.clear();
        out.vectors.push(self.root_position - m0.root_position);
        out.vectors.extend(
            self.rotations
                .iter()
                .zip(&m0.rotations)
                // An unchanged joint is 0 (what the log gives, sooner).
                .map(|(q, q0)| {
                    if q == q0 {
                        DVec3::ZERO
                    } else {
                        log(q0.conjugate() * *q)
                    }
                }),
        );
    }
}

impl Displacement {
    /// A displacement from its vectors `[v0, v1, …, vn]`.
    #[must_use]
    pub fn new(vectors: Vec<DVec3>) -> Self {
        Self { vectors }
    }

    /// The zero displacement for poses of `n` rotations (`n + 1` vectors).
    #[must_use]
    pub fn zero(n: usize) -> Self {
        Self::new(vec![DVec3::ZERO; n + 1])
    }

    /// Builds a displacement from `3·(n+1)` numbers laid out
    /// `[v0.x, v0.y, v0.z, v1.x, …]`, the layout of [`Self::write_flat`].
    ///
    /// # Panics
    /// If `flat.len()` is not a multiple of 3.
    #[must_use]
    pub fn from_flat(flat: &[f64]) -> Self {
        assert!(
            flat.len() % 3 == 0,
            "flat length {} not a multiple of 3",
            flat.len()
        );
        Self::new(
            flat.chunks_exact(3)
                .map(|c| DVec3::new(c[0], c[1], c[2]))
                .collect(),
        )
    }

    /// Overwrites `self` with the numbers of `flat` (see [`Self::from_flat`]),
    /// reusing storage.
    ///
    /// # Panics
    /// If `flat.len()` is not a multiple of 3.
    pub fn read_flat(&mut self, flat: &[f64]) {
        assert!(
            flat.len() % 3 == 0,
            "flat length {} not a multiple of 3",
            flat.len()
        );
        self.vectors.clear();
        self.vectors
            .extend(flat.chunks_exact(3).map(|c| DVec3::new(c[0], c[1], c[2])));
    }

    /// Writes the `3·(n+1)` numbers `[v0.x, v0.y, v0.z, v1.x, …]` into `out`.
    ///
    /// # Panics
    /// If `out.len() != 3 * self.vectors.len()`.
    pub fn write_flat(&self, out: &mut [f64]) {
        assert_eq!(out.len(), 3 * self.vectors.len(), "flat buffer length");
        for (c, v) in out.chunks_exact_mut(3).zip(&self.vectors) {
            c.copy_from_slice(&v.to_array());
        }
    }

    /// The `3·(n+1)` numbers of [`Self::write_flat`], in a new vector.
    #[must_use]
    pub fn to_flat(&self) -> Vec<f64> {
        let mut out = vec![0.0; 3 * self.vectors.len()];
        self.write_flat(&mut out);
        out
    }

    /// Whether every component is finite.
    #[must_use]
    pub fn is_finite(&self) -> bool {
        self.vectors.iter().all(|v| v.is_finite())
    }

    /// The largest rotation angle `max_{i≥1} |vi|` (radians); 0 when there is
    /// no rotation.
    #[must_use]
    pub fn max_angle(&self) -> f64 {
        self.vectors
            .iter()
            .skip(1)
            .map(|v| v.length())
            .fold(0.0, f64::max)
    }

    /// Every vector scaled by `s` (a point on the same one-parameter path:
    /// `m ⊕ (s·d)`).
    #[must_use]
    pub fn scaled(&self, s: f64) -> Displacement {
        Self::new(self.vectors.iter().map(|v| *v * s).collect())
    }
}

impl core::ops::Add<&Displacement> for &Pose {
    type Output = Pose;
    /// `m + d` is `m ⊕ d` ([`Pose::oplus`]).
    fn add(self, d: &Displacement) -> Pose {
        self.oplus(d)
    }
}

impl core::ops::Sub<&Pose> for &Pose {
    type Output = Displacement;
    /// `m - m0` is `m ⊖ m0` ([`Pose::ominus`]).
    fn sub(self, m0: &Pose) -> Displacement {
        self.ominus(m0)
    }
}

/// Rotation-by-rotation equality of two poses up to quaternion sign:
/// the largest of `|p − p0|` and the rotation angles `|log(q0⁻¹·q)|`.
///
/// Returns `f64::INFINITY` when the poses have different numbers of
/// rotations.
#[must_use]
pub fn pose_distance(a: &Pose, b: &Pose) -> f64 {
    if a.len() != b.len() {
        return f64::INFINITY;
    }
    let mut d = (a.root_position - b.root_position).length();
    for (qa, qb) in a.rotations.iter().zip(&b.rotations) {
        d = d.max(log(qb.conjugate() * *qa).length());
    }
    d
}
