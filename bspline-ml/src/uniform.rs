//! The uniform cubic B-spline with flat, dimension-`d` control points.

use std::ops::Range;

use crate::{Error, Knots, cubic_basis};

/// A uniform cubic B-spline over [`Knots`] whose values are vectors of
/// `dim` numbers, stored flat.
///
/// With `i = ⌊u⌋` and `u = (t − t0)/s` (Lee & Shin 1999, Sec. 3.2):
///
/// ```text
/// f(t) = Σ_{k=0..3} B_k(u − i) · b_{i+k−1}
/// ```
///
/// Control point `b_j` (`j = −1 ..= n + 1`) is row `j + 1` of
/// [`control`](Self::control), a `&[f64]` of `(n + 3) · dim` numbers. `t` is
/// clamped to the knot range `[t0, t0 + n·s]` (constant extension beyond
/// it); the last interval is closed.
///
/// This is the allocation-free form for high-dimensional values (a motion
/// displacement has `3 · (joints + 1)` components per frame): every
/// component shares the basis weights, so evaluation computes them once.
/// Component `c` of the result depends only on component `c` of the control
/// points, bit for bit.
#[derive(Debug, Clone, PartialEq)]
pub struct UniformSpline {
    knots: Knots,
    dim: usize,
    control: Vec<f64>,
}

impl UniformSpline {
    /// The zero function on `knots`, with values of dimension `dim`.
    ///
    /// # Errors
    ///
    /// [`Error::ZeroDimension`] if `dim == 0`.
    pub fn zero(knots: Knots, dim: usize) -> Result<Self, Error> {
        if dim == 0 {
            return Err(Error::ZeroDimension);
        }
        let control = vec![0.0; knots.control_count() * dim];
        Ok(Self {
            knots,
            dim,
            control,
        })
    }

    /// A spline from given control points, `n + 3` rows of `dim` numbers
    /// (`b_{−1}` first).
    ///
    /// # Errors
    ///
    /// [`Error::ZeroDimension`], [`Error::ControlLength`] if the buffer does
    /// not hold `(n + 3) · dim` numbers, [`Error::NonFiniteValue`] (with the
    /// control-point row as `index`) for a non-finite number.
    pub fn from_control(knots: Knots, dim: usize, control: Vec<f64>) -> Result<Self, Error> {
        if dim == 0 {
            return Err(Error::ZeroDimension);
        }
        let expected = knots.control_count() * dim;
        if control.len() != expected {
            return Err(Error::ControlLength {
                expected,
                got: control.len(),
            });
        }
        if let Some(k) = control.iter().position(|c| !c.is_finite()) {
            return Err(Error::NonFiniteValue {
                index: k / dim,
                component: k % dim,
                value: control[k],
            });
        }
        Ok(Self {
            knots,
            dim,
            control,
        })
    }

    /// Crate-internal constructor for already-validated parts.
    pub(crate) fn from_parts(knots: Knots, dim: usize, control: Vec<f64>) -> Self {
        debug_assert_eq!(control.len(), knots.control_count() * dim);
        Self {
            knots,
            dim,
            control,
        }
    }

    /// The knot grid.
    #[must_use]
    #[inline]
    pub fn knots(&self) -> &Knots {
        &self.knots
    }

    /// The value dimension (row stride of the flat buffers).
    #[must_use]
    #[inline]
    pub fn dim(&self) -> usize {
        self.dim
    }

    /// All control points, row `j + 1` holding `b_j`.
    #[must_use]
    #[inline]
    pub fn control(&self) -> &[f64] {
        &self.control
    }

    /// Control point `b_{row − 1}`, or `None` past the last row.
    #[must_use]
    pub fn control_point(&self, row: usize) -> Option<&[f64]> {
        self.control.get(row * self.dim..(row + 1) * self.dim)
    }

    pub(crate) fn control_mut(&mut self) -> &mut Vec<f64> {
        &mut self.control
    }

    /// Writes `f(t)` into `out`. A NaN `t` gives NaN components.
    ///
    /// # Panics
    ///
    /// If `out.len() != self.dim()`.
    #[inline]
    pub fn eval_into(&self, t: f64, out: &mut [f64]) {
        assert_eq!(
            out.len(),
            self.dim,
            "output length must equal the dimension"
        );
        let (i, u) = self.knots.locate(t);
        let w = cubic_basis(u);
        combine(&self.control, self.dim, i, &w, out, Mode::Set);
    }

    /// Adds `f(t)` to `out`.
    ///
    /// # Panics
    ///
    /// If `out.len() != self.dim()`.
    #[inline]
    pub fn add_eval_into(&self, t: f64, out: &mut [f64]) {
        assert_eq!(
            out.len(),
            self.dim,
            "output length must equal the dimension"
        );
        let (i, u) = self.knots.locate(t);
        let w = cubic_basis(u);
        combine(&self.control, self.dim, i, &w, out, Mode::Add);
    }

    /// `f(t)` as a new vector.
    #[must_use]
    pub fn eval(&self, t: f64) -> Vec<f64> {
        let mut out = vec![0.0; self.dim];
        self.eval_into(t, &mut out);
        out
    }

    /// Writes `f(frame)` for every integer frame of `frames` into `out`, row
    /// `frame − frames.start` holding that frame's value.
    ///
    /// # Panics
    ///
    /// If `out.len() != frames.len() · self.dim()`.
    pub fn eval_frames_into(&self, frames: Range<usize>, out: &mut [f64]) {
        self.frames_impl(frames, out, Mode::Set);
    }

    /// Adds `f(frame)` for every integer frame of `frames` to `out` (layout
    /// as in [`eval_frames_into`](Self::eval_frames_into)).
    ///
    /// # Panics
    ///
    /// If `out.len() != frames.len() · self.dim()`.
    pub fn add_eval_frames_into(&self, frames: Range<usize>, out: &mut [f64]) {
        self.frames_impl(frames, out, Mode::Add);
    }

    fn frames_impl(&self, frames: Range<usize>, out: &mut [f64], mode: Mode) {
        let d = self.dim;
        assert_eq!(
            out.len(),
            frames.len() * d,
            "output length must be frames × dimension"
        );
        for (frame, row) in frames.zip(out.chunks_exact_mut(d)) {
            let (i, u) = self.knots.locate(frame as f64);
            let w = cubic_basis(u);
            combine(&self.control, d, i, &w, row, mode);
        }
    }
}

#[derive(Clone, Copy)]
pub(crate) enum Mode {
    Set,
    Add,
    Subtract,
}

/// `out (=|+=|-=) Σ_k w_k · row(i + k)` over flat control rows of width `d`.
#[inline(always)]
pub(crate) fn combine(
    control: &[f64],
    d: usize,
    i: usize,
    w: &[f64; 4],
    out: &mut [f64],
    mode: Mode,
) {
    let rows = &control[i * d..(i + 4) * d];
    let (b0, rest) = rows.split_at(d);
    let (b1, rest) = rest.split_at(d);
    let (b2, b3) = rest.split_at(d);
    let [w0, w1, w2, w3] = *w;
    let out = &mut out[..d];
    let it = out.iter_mut().zip(b0).zip(b1).zip(b2).zip(b3);
    match mode {
        Mode::Set => {
            for ((((o, a), b), c), e) in it {
                *o = w0 * a + w1 * b + w2 * c + w3 * e;
            }
        }
        Mode::Add => {
            for ((((o, a), b), c), e) in it {
                *o += w0 * a + w1 * b + w2 * c + w3 * e;
            }
        }
        Mode::Subtract => {
            for ((((o, a), b), c), e) in it {
                *o -= w0 * a + w1 * b + w2 * c + w3 * e;
            }
        }
    }
}
