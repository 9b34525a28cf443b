//! The uniform cubic B-spline over a generic [`SplineValue`].

use crate::{Error, Knots, SplineValue, UniformSpline, cubic_basis};

/// A uniform cubic B-spline whose control points are values of type `V`
/// (`f64`, [`glam::DVec3`], `[f64; N]`, `Vec<f64>`, …).
///
/// Same function as [`UniformSpline`] (which it is converted from and to),
/// with values instead of flat rows: convenient for low-dimensional data.
/// Evaluation uses only the trait's zero, add and scale.
#[derive(Debug, Clone, PartialEq)]
pub struct Spline<V> {
    knots: Knots,
    control: Vec<V>,
    zero: V,
}

impl<V: SplineValue> Spline<V> {
    /// Fits `knots` to the points `(params[i], values[i])` by Eq. 2 (see
    /// [`UniformSpline::fit_with`]). `zero` gives the value shape (its
    /// components are ignored): `0.0`, `DVec3::ZERO`, `vec![0.0; d]`…; it
    /// is needed because a fit to no data is the zero function.
    ///
    /// # Errors
    ///
    /// [`Error::DimensionMismatch`] if a value's shape differs from `zero`'s,
    /// and the errors of [`UniformSpline::fit_with`].
    pub fn fit(knots: Knots, params: &[f64], values: &[V], zero: &V) -> Result<Self, Error> {
        let dim = zero.components().len();
        let mut flat = Vec::with_capacity(values.len() * dim);
        for (index, v) in values.iter().enumerate() {
            let c = v.components();
            if c.len() != dim {
                return Err(Error::DimensionMismatch {
                    index,
                    expected: dim,
                    got: c.len(),
                });
            }
            flat.extend_from_slice(c);
        }
        let flat = UniformSpline::fit(knots, dim, params, &flat)?;
        Self::from_uniform(&flat, zero)
    }

    /// The spline with the control points of `spline` as values shaped like
    /// `zero`.
    ///
    /// # Errors
    ///
    /// [`Error::DimensionMismatch`] if `zero` does not have `spline.dim()`
    /// components.
    pub fn from_uniform(spline: &UniformSpline, zero: &V) -> Result<Self, Error> {
        let zero = zero.zero_like();
        let dim = zero.components().len();
        if dim != spline.dim() {
            return Err(Error::DimensionMismatch {
                index: 0,
                expected: spline.dim(),
                got: dim,
            });
        }
        let control = spline
            .control()
            .chunks_exact(dim)
            .map(|row| {
                let mut v = zero.clone();
                v.components_mut().copy_from_slice(row);
                v
            })
            .collect();
        Ok(Self {
            knots: *spline.knots(),
            control,
            zero,
        })
    }

    /// The flat form.
    #[must_use]
    pub fn to_uniform(&self) -> UniformSpline {
        let dim = self.zero.components().len();
        let flat = self
            .control
            .iter()
            .flat_map(|v| v.components().iter().copied())
            .collect();
        UniformSpline::from_parts(self.knots, dim, flat)
    }

    /// The knot grid.
    #[must_use]
    pub fn knots(&self) -> &Knots {
        &self.knots
    }

    /// The control points `b_{−1} … b_{n+1}`.
    #[must_use]
    pub fn control_points(&self) -> &[V] {
        &self.control
    }

    /// `f(t) = Σ_k B_k(u − i) · b_{i+k−1}`, `t` in frames clamped to the
    /// knot range.
    #[must_use]
    pub fn eval(&self, t: f64) -> V {
        let (i, u) = self.knots.locate(t);
        let w = cubic_basis(u);
        let mut out = self.zero.clone();
        for (b, &wk) in self.control[i..i + 4].iter().zip(&w) {
            out.add_scaled(b, wk);
        }
        out
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::{Domain, KnotSpacing};
    use glam::DVec3;

    #[test]
    fn typed_matches_flat() {
        let knots = Knots::new(
            Domain::new(0.0, 30.0).unwrap(),
            KnotSpacing::new(4.0).unwrap(),
        )
        .unwrap();
        let params: [f64; 7] = [0.0, 2.5, 7.0, 7.0, 15.25, 29.0, 30.0];
        let values: Vec<DVec3> = params
            .iter()
            .map(|&t| DVec3::new(t.sin(), t * 0.1, -t))
            .collect();
        let typed = Spline::fit(knots, &params, &values, &DVec3::ZERO).unwrap();
        let flat_values: Vec<f64> = values.iter().flat_map(|v| v.to_array()).collect();
        let flat = UniformSpline::fit(knots, 3, &params, &flat_values).unwrap();
        assert_eq!(typed.to_uniform(), flat);
        for k in 0..=300 {
            let t = k as f64 * 0.1;
            assert_eq!(
                typed.eval(t).to_array().as_slice(),
                flat.eval(t).as_slice(),
                "t {t}"
            );
        }
        let scalar = Spline::fit(knots, &params, &params, &0.0).unwrap();
        let vec = Spline::fit(
            knots,
            &params,
            &values
                .iter()
                .map(|v| v.to_array().to_vec())
                .collect::<Vec<_>>(),
            &vec![0.0; 3],
        )
        .unwrap();
        assert_eq!(vec.eval(3.3), flat.eval(3.3));
        let arr = Spline::fit(
            knots,
            &params,
            &values.iter().map(|v| v.to_array()).collect::<Vec<_>>(),
            &[0.0; 3],
        )
        .unwrap();
        assert_eq!(arr.eval(3.3).to_vec(), flat.eval(3.3));
        assert!(scalar.eval(12.0).is_finite());
        assert!(matches!(
            Spline::fit(
                knots,
                &[1.0, 2.0],
                &[vec![0.0; 3], vec![0.0; 2]],
                &vec![0.0; 3]
            ),
            Err(Error::DimensionMismatch {
                index: 1,
                expected: 3,
                got: 2
            })
        ));
    }
}
