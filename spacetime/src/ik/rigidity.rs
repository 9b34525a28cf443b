//! Per-parameter rigidity, the diagonal `M` of Eq. 6 (the paper's `α_i`).

use crate::{Error, Skeleton};

/// The rigidity weights `α_i`: `α[0]` for the root translation (measured
/// in units of the character's height), `α[1 + i]` for joint `i`'s
/// rotation vector (radians). Larger is stiffer; `f(x) = ½·Σ α_i·|v_i|²`.
#[derive(Clone, Debug, PartialEq)]
pub struct Rigidity {
    alpha: Vec<f64>,
}

impl Rigidity {
    /// The same weight for every parameter.
    ///
    /// # Errors
    /// An argument error ([`Error::is_argument`]) unless `alpha` is positive and finite.
    pub fn uniform(joints: usize, alpha: f64) -> Result<Self, Error> {
        check(alpha, 0)?;
        Ok(Self {
            alpha: vec![alpha; joints + 1],
        })
    }

    /// The default for a skeleton: joints that carry more of the body are
    /// stiffer, so the root translation and the spine give way less than
    /// the limbs. Joint `i` gets `α = 1 + 3·dᵢ/n`, `dᵢ` its number of
    /// descendants out of `n` joints (the pelvis about 4, the chest about
    /// 2.5, a wrist about 1); the root translation gets 4.
    #[must_use]
    pub fn for_skeleton(skeleton: &Skeleton) -> Self {
        let n = skeleton.len();
        let mut desc = vec![0usize; n];
        for i in (1..n).rev() {
            if let Some(p) = skeleton.parent(i) {
                desc[p] += desc[i] + 1;
            }
        }
        let mut alpha = Vec::with_capacity(n + 1);
        alpha.push(4.0);
        alpha.extend(desc.iter().map(|&d| 1.0 + 3.0 * d as f64 / n as f64));
        Self { alpha }
    }

    /// Overrides the weight of parameter `index` (0 = root translation,
    /// `1 + i` = joint `i`).
    ///
    /// # Errors
    /// An argument error ([`Error::is_argument`]) for an index out of range or a weight
    /// that is not positive and finite.
    pub fn set(&mut self, index: usize, alpha: f64) -> Result<(), Error> {
        check(alpha, index)?;
        let n = self.alpha.len();
        let slot = self.alpha.get_mut(index).ok_or_else(|| {
            Error::out_of_range(
                "rigidity index",
                index as f64,
                format!("an index in 0..{n}"),
            )
        })?;
        *slot = alpha;
        Ok(())
    }

    /// All weights.
    #[must_use]
    pub fn weights(&self) -> &[f64] {
        &self.alpha
    }
}

fn check(alpha: f64, index: usize) -> Result<(), Error> {
    if alpha.is_finite() && alpha > 0.0 {
        Ok(())
    } else {
        Err(Error::out_of_range(
            format!("rigidity of parameter {index}"),
            alpha,
            "a positive number",
        ))
    }
}
