//! The value type a spline maps parameters to.

use glam::DVec3;

/// A value a B-spline can take: a vector of `f64` components.
///
/// The spline only needs the vector-space operations — a zero, addition and
/// scaling — plus access to the components, which the fits use to process
/// every component with the same weights in one pass (Eq. 2's weights do
/// not depend on the value).
///
/// # Laws
///
/// For all values `x`, `y` of the same shape and scalars `a`, `b`:
///
/// - `x.zero_like()` has the shape of `x` and all components `0.0`;
/// - `x.add_scaled(&y, a)` sets component `i` to `x[i] + a · y[i]`
///   (computed as `x[i] + a * y[i]` without fused multiply-add, so results are
///   bitwise equal to the flat-slice API);
/// - `x.scale(a)` sets component `i` to `a · x[i]`;
/// - `components` and `components_mut` expose the same numbers, with a
///   length that never changes.
///
/// Implemented for `f64`, [`DVec3`], `[f64; N]` and `Vec<f64>` (the
/// dynamically sized vector, whose shape is its length). For many values of
/// one large dimension, such as a motion displacement of `3 · (joints + 1)`
/// numbers per frame, prefer the flat API of [`UniformSpline`](crate::UniformSpline)
/// (values as rows of one `&[f64]`), which never allocates per value.
pub trait SplineValue: Clone {
    /// The zero of the same shape as `self`.
    #[must_use]
    fn zero_like(&self) -> Self;
    /// `self += s · rhs`, component-wise. `rhs` has the shape of `self`.
    fn add_scaled(&mut self, rhs: &Self, s: f64);
    /// `self *= s`, component-wise.
    fn scale(&mut self, s: f64);
    /// The components, in order.
    fn components(&self) -> &[f64];
    /// The components, mutably.
    fn components_mut(&mut self) -> &mut [f64];
}

impl SplineValue for f64 {
    #[inline]
    fn zero_like(&self) -> Self {
        0.0
    }
    #[inline]
    fn add_scaled(&mut self, rhs: &Self, s: f64) {
        *self += s * rhs;
    }
    #[inline]
    fn scale(&mut self, s: f64) {
        *self *= s;
    }
    #[inline]
    fn components(&self) -> &[f64] {
        std::slice::from_ref(self)
    }
    #[inline]
    fn components_mut(&mut self) -> &mut [f64] {
        std::slice::from_mut(self)
    }
}

impl SplineValue for DVec3 {
    #[inline]
    fn zero_like(&self) -> Self {
        DVec3::ZERO
    }
    #[inline]
    fn add_scaled(&mut self, rhs: &Self, s: f64) {
        // Component-wise and without fused multiply-add, to match the flat path.
        self.x += s * rhs.x;
        self.y += s * rhs.y;
        self.z += s * rhs.z;
    }
    #[inline]
    fn scale(&mut self, s: f64) {
        *self *= s;
    }
    #[inline]
    fn components(&self) -> &[f64] {
        self.as_ref()
    }
    #[inline]
    fn components_mut(&mut self) -> &mut [f64] {
        self.as_mut()
    }
}

impl<const N: usize> SplineValue for [f64; N] {
    #[inline]
    fn zero_like(&self) -> Self {
        [0.0; N]
    }
    #[inline]
    fn add_scaled(&mut self, rhs: &Self, s: f64) {
        for (a, b) in self.iter_mut().zip(rhs) {
            *a += s * b;
        }
    }
    #[inline]
    fn scale(&mut self, s: f64) {
        for a in self.iter_mut() {
            *a *= s;
        }
    }
    #[inline]
    fn components(&self) -> &[f64] {
        self
    }
    #[inline]
    fn components_mut(&mut self) -> &mut [f64] {
        self
    }
}

/// The dynamically sized vector: its shape is its length.
///
/// `add_scaled` with a `rhs` of another length is a logic error; it touches
/// only the common prefix (debug builds assert).
impl SplineValue for Vec<f64> {
    fn zero_like(&self) -> Self {
        vec![0.0; self.len()]
    }
    #[inline]
    fn add_scaled(&mut self, rhs: &Self, s: f64) {
        debug_assert_eq!(self.len(), rhs.len(), "value shapes differ");
        for (a, b) in self.iter_mut().zip(rhs) {
            *a += s * b;
        }
    }
    #[inline]
    fn scale(&mut self, s: f64) {
        for a in self.iter_mut() {
            *a *= s;
        }
    }
    #[inline]
    fn components(&self) -> &[f64] {
        self
    }
    #[inline]
    fn components_mut(&mut self) -> &mut [f64] {
        self
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use proptest::prelude::*;

    fn check_laws<V: SplineValue + std::fmt::Debug>(x: V, y: V, a: f64) {
        let z = x.zero_like();
        assert_eq!(z.components().len(), x.components().len());
        assert!(z.components().iter().all(|&c| c == 0.0));
        let mut s = x.clone();
        s.add_scaled(&y, a);
        for ((si, xi), yi) in s
            .components()
            .iter()
            .zip(x.components())
            .zip(y.components())
        {
            assert_eq!(*si, xi + a * yi);
        }
        let mut m = x.clone();
        m.scale(a);
        for (mi, xi) in m.components().iter().zip(x.components()) {
            assert_eq!(*mi, a * xi);
        }
    }

    proptest! {
        #[test]
        fn laws_hold(x in prop::array::uniform4(-1e3f64..1e3), y in prop::array::uniform4(-1e3f64..1e3), a in -10.0f64..10.0) {
            check_laws(x[0], y[0], a);
            check_laws(DVec3::new(x[0], x[1], x[2]), DVec3::new(y[0], y[1], y[2]), a);
            check_laws(x, y, a);
            check_laws(x.to_vec(), y.to_vec(), a);
        }
    }
}
