//! B-spline refinement (subdivision) and merging a multilevel hierarchy.

use crate::{Error, Knots, Multilevel, UniformSpline};

impl UniformSpline {
    /// The same function on the knots with half the spacing
    /// ([`Knots::refined`]), by the cubic subdivision masks:
    ///
    /// ```text
    /// b'_{2j}   = (b_{j−1} + 6 b_j + b_{j+1}) / 8
    /// b'_{2j+1} = (b_j + b_{j+1}) / 2
    /// ```
    ///
    /// Exact on the knot range (up to rounding). `None` if the spacing
    /// cannot be halved.
    #[must_use]
    pub fn refined(&self) -> Option<Self> {
        let fine = self.knots().refined()?;
        let mut control = Vec::new();
        subdivide(
            self.control(),
            self.knots().intervals(),
            self.dim(),
            &mut control,
        );
        Some(Self::from_parts(fine, self.dim(), control))
    }

    /// This function on `target`, which must be this spline's knots refined
    /// zero or more times.
    ///
    /// # Errors
    ///
    /// [`Error::KnotsDoNotNest`] if `target` is not such a refinement.
    pub fn refine_to(&self, target: &Knots) -> Result<Self, Error> {
        let mut out = self.clone();
        while out.knots() != target {
            if out.knots().spacing() <= target.spacing() {
                return Err(Error::KnotsDoNotNest {
                    reason: "target is not a refinement of these knots",
                });
            }
            out = out.refined().ok_or(Error::KnotsDoNotNest {
                reason: "spacing cannot be halved further",
            })?;
        }
        Ok(out)
    }
}

impl Multilevel {
    /// Merges the levels into one equivalent spline at the finest spacing:
    /// refine the running sum to the next level's knots, add that level, and
    /// so on. Agrees with [`eval`](Self::eval) on the knot range up to
    /// rounding. With no levels, the zero spline on the coarsest knots.
    #[must_use]
    pub fn to_spline(&self) -> UniformSpline {
        let mut levels = self.levels().iter();
        let Some(first) = levels.next() else {
            return UniformSpline::from_parts(
                *self.coarsest_knots(),
                self.dim(),
                vec![0.0; self.coarsest_knots().control_count() * self.dim()],
            );
        };
        let d = self.dim();
        let mut sum = first.control().to_vec();
        let mut fine = Vec::new();
        let mut intervals = first.knots().intervals();
        let mut knots = *first.knots();
        for level in levels {
            subdivide(&sum, intervals, d, &mut fine);
            std::mem::swap(&mut sum, &mut fine);
            for (s, c) in sum.iter_mut().zip(level.control()) {
                *s += c;
            }
            intervals = level.knots().intervals();
            knots = *level.knots();
        }
        UniformSpline::from_parts(knots, d, sum)
    }
}

/// Subdivides `n + 3` control rows of width `d` into `2n + 3` rows.
fn subdivide(coarse: &[f64], n: usize, d: usize, fine: &mut Vec<f64>) {
    fine.clear();
    fine.resize((2 * n + 3) * d, 0.0);
    let row = |r: usize| &coarse[r * d..(r + 1) * d];
    for (r, out) in fine.chunks_exact_mut(d).enumerate() {
        let m = r / 2;
        if r % 2 == 0 {
            for ((o, a), b) in out.iter_mut().zip(row(m)).zip(row(m + 1)) {
                *o = 0.5 * (a + b);
            }
        } else {
            for (((o, a), b), c) in out.iter_mut().zip(row(m)).zip(row(m + 1)).zip(row(m + 2)) {
                *o = 0.125 * (a + 6.0 * b + c);
            }
        }
    }
}

#[cfg(test)]
mod tests {
    use crate::{Domain, Error, KnotSpacing, Knots, UniformSpline};

    #[test]
    fn refined_spline_is_the_same_function() {
        let knots = Knots::new(
            Domain::new(1.5, 20.0).unwrap(),
            KnotSpacing::new(3.0).unwrap(),
        )
        .unwrap();
        let control: Vec<f64> = (0..knots.control_count() * 2)
            .map(|k| ((k * 7919) % 13) as f64 - 6.0)
            .collect();
        let s = UniformSpline::from_control(knots, 2, control).unwrap();
        let r = s.refined().unwrap();
        assert_eq!(r.knots().intervals(), 2 * s.knots().intervals());
        for k in 0..=400 {
            let t = 1.5 + k as f64 * (s.knots().knot_end() - 1.5) / 400.0;
            let (a, b) = (s.eval(t), r.eval(t));
            for c in 0..2 {
                assert!(
                    (a[c] - b[c]).abs() < 1e-12,
                    "t {t} c {c}: {} vs {}",
                    a[c],
                    b[c]
                );
            }
        }
        let rr = s.refine_to(r.refined().unwrap().knots()).unwrap();
        assert_eq!(rr.knots().intervals(), 4 * s.knots().intervals());
        assert!(matches!(
            r.refine_to(s.knots()),
            Err(Error::KnotsDoNotNest { .. })
        ));
    }
}
