//! Rough terrain: a bicubic uniform B-spline height field (paper Sec. 6).

use bspline_ml::{cubic_basis, cubic_basis_derivative};

use crate::Error;
use crate::ik::HeightField;

/// A height field `y = h(x, z)`: a bicubic uniform B-spline surface over a
/// grid of control heights spaced `spacing` world units apart, the grid's
/// control point `(0, 0)` at `(x0, z0)` (so control point `(i, k)` sits
/// at `(x0 + i·s, z0 + k·s)`).
///
/// ```text
/// h(x, z) = Σ_a Σ_b B_a(u) · B_b(v) · c[i + a − 1][k + b − 1]
/// i = ⌊(x − x0)/s⌋, u = (x − x0)/s − i   (likewise k, v along z)
/// ```
///
/// Outside the grid the border control heights repeat, so the surface is
/// defined (and smooth) everywhere. [`HeightField::gradient`] is the
/// exact derivative.
#[derive(Clone, Debug, PartialEq)]
pub struct Terrain {
    x0: f64,
    z0: f64,
    spacing: f64,
    nx: usize,
    nz: usize,
    heights: Vec<f64>,
}

/// Options of [`Terrain::random`]; lengths in world units.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct TerrainOptions {
    /// The control-point spacing (the paper: 80 % of the character
    /// height).
    pub spacing: f64,
    /// Control heights are drawn uniformly from `[base − amplitude, base +
    /// amplitude]`.
    pub amplitude: f64,
    /// The mean ground height.
    pub base: f64,
    /// The random seed (same seed, same terrain).
    pub seed: u64,
}

impl TerrainOptions {
    /// The paper's spacing (80 % of `height`) with control heights within
    /// ±`amplitude_fraction`·`height` of `base`.
    #[must_use]
    pub fn for_height(height: f64, amplitude_fraction: f64, base: f64, seed: u64) -> Self {
        Self {
            spacing: 0.8 * height,
            amplitude: amplitude_fraction * height,
            base,
            seed,
        }
    }
}

impl Terrain {
    /// A terrain from control heights, row-major with `nx` along X and `nz`
    /// along Z (`heights[k·nx + i]` at `(x0 + i·s, z0 + k·s)`).
    ///
    /// # Errors
    /// [`Error::InvalidArgument`] for a non-positive spacing, an empty grid,
    /// a length mismatch or a non-finite value.
    pub fn new(
        x0: f64,
        z0: f64,
        spacing: f64,
        nx: usize,
        nz: usize,
        heights: Vec<f64>,
    ) -> Result<Self, Error> {
        let bad = |s: String| Err(Error::InvalidArgument(s));
        if !(spacing.is_finite() && spacing > 0.0) {
            return bad(format!("terrain spacing {spacing} is not positive"));
        }
        if nx == 0 || nz == 0 || heights.len() != nx * nz {
            return bad(format!(
                "terrain grid {nx}×{nz} does not match {} heights",
                heights.len()
            ));
        }
        if !(x0.is_finite() && z0.is_finite()) {
            return bad("terrain origin is not finite".into());
        }
        if let Some(i) = heights.iter().position(|h| !h.is_finite()) {
            return bad(format!("terrain height {i} is not finite"));
        }
        Ok(Self {
            x0,
            z0,
            spacing,
            nx,
            nz,
            heights,
        })
    }

    /// A seeded random terrain covering the rectangle `[min_x, max_x] ×
    /// [min_z, max_z]` (with two control points of margin on every side).
    ///
    /// # Errors
    /// [`Error::InvalidArgument`] for a non-positive spacing, a negative or
    /// non-finite amplitude, or a non-finite rectangle.
    pub fn random(
        min_x: f64,
        max_x: f64,
        min_z: f64,
        max_z: f64,
        options: &TerrainOptions,
    ) -> Result<Self, Error> {
        let s = options.spacing;
        if !(options.amplitude.is_finite() && options.amplitude >= 0.0 && options.base.is_finite())
        {
            return Err(Error::InvalidArgument(format!(
                "terrain amplitude {} / base {} must be finite, amplitude ≥ 0",
                options.amplitude, options.base
            )));
        }
        if !(s.is_finite() && s > 0.0 && [min_x, max_x, min_z, max_z].iter().all(|v| v.is_finite()))
        {
            return Err(Error::InvalidArgument(
                "terrain extent or spacing is not finite".into(),
            ));
        }
        let count = |a: f64, b: f64| (((b - a).max(0.0) / s).ceil() as usize + 5).min(100_000);
        let (nx, nz) = (count(min_x, max_x), count(min_z, max_z));
        if nx.saturating_mul(nz) > 50_000_000 {
            return Err(Error::InvalidArgument(format!(
                "terrain grid {nx}×{nz} is too large"
            )));
        }
        let mut state = options.seed ^ 0x9E37_79B9_7F4A_7C15;
        let mut next = || {
            // splitmix64
            state = state.wrapping_add(0x9E37_79B9_7F4A_7C15);
            let mut z = state;
            z = (z ^ (z >> 30)).wrapping_mul(0xBF58_476D_1CE4_E5B9);
            z = (z ^ (z >> 27)).wrapping_mul(0x94D0_49BB_1331_11EB);
            z ^= z >> 31;
            (z >> 11) as f64 / (1u64 << 53) as f64 * 2.0 - 1.0
        };
        let heights = (0..nx * nz)
            .map(|_| options.base + options.amplitude * next())
            .collect();
        Self::new(min_x - 2.0 * s, min_z - 2.0 * s, s, nx, nz, heights)
    }

    /// A flat terrain at `height` (for tests and as a neutral default).
    #[must_use]
    pub fn flat(height: f64) -> Self {
        Self {
            x0: 0.0,
            z0: 0.0,
            spacing: 1.0,
            nx: 1,
            nz: 1,
            heights: vec![if height.is_finite() { height } else { 0.0 }],
        }
    }

    /// Control-point spacing, world units.
    #[must_use]
    pub fn spacing(&self) -> f64 {
        self.spacing
    }

    /// Grid size `(nx, nz)`.
    #[must_use]
    pub fn grid_size(&self) -> (usize, usize) {
        (self.nx, self.nz)
    }

    /// The grid origin `(x0, z0)`.
    #[must_use]
    pub fn origin(&self) -> (f64, f64) {
        (self.x0, self.z0)
    }

    /// The control heights, row-major (`nx` along X).
    #[must_use]
    pub fn control_heights(&self) -> &[f64] {
        &self.heights
    }

    fn control(&self, i: i64, k: i64) -> f64 {
        let i = i.clamp(0, self.nx as i64 - 1) as usize;
        let k = k.clamp(0, self.nz as i64 - 1) as usize;
        self.heights[k * self.nx + i]
    }

    /// `(h, ∂h/∂x, ∂h/∂z)` at `(x, z)`.
    #[must_use]
    pub fn evaluate(&self, x: f64, z: f64) -> (f64, f64, f64) {
        let u = ((x - self.x0) / self.spacing).clamp(-1e9, 1e9);
        let v = ((z - self.z0) / self.spacing).clamp(-1e9, 1e9);
        if !(u.is_finite() && v.is_finite()) {
            return (self.heights[0], 0.0, 0.0);
        }
        let (i, k) = (u.floor(), v.floor());
        let (fu, fv) = (u - i, v - k);
        let (i, k) = (i as i64, k as i64);
        let (bu, bv) = (cubic_basis(fu), cubic_basis(fv));
        let (du, dv) = (cubic_basis_derivative(fu), cubic_basis_derivative(fv));
        let (mut h, mut hx, mut hz) = (0.0, 0.0, 0.0);
        for b in 0..4 {
            for a in 0..4 {
                let c = self.control(i + a as i64 - 1, k + b as i64 - 1);
                h += bu[a] * bv[b] * c;
                hx += du[a] * bv[b] * c;
                hz += bu[a] * dv[b] * c;
            }
        }
        (h, hx / self.spacing, hz / self.spacing)
    }
}

impl HeightField for Terrain {
    fn height(&self, x: f64, z: f64) -> f64 {
        self.evaluate(x, z).0
    }
    fn gradient(&self, x: f64, z: f64) -> (f64, f64) {
        let (_, hx, hz) = self.evaluate(x, z);
        (hx, hz)
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn gradient_is_the_derivative_of_height() {
        let t = Terrain::random(
            -3.0,
            5.0,
            -2.0,
            2.0,
            &TerrainOptions::for_height(1.7, 0.2, 0.0, 7),
        )
        .unwrap();
        for i in 0..200 {
            let x = -4.0 + 0.047 * f64::from(i);
            let z = -2.5 + 0.023 * f64::from(i);
            let h = 1e-6;
            let fx = (t.height(x + h, z) - t.height(x - h, z)) / (2.0 * h);
            let fz = (t.height(x, z + h) - t.height(x, z - h)) / (2.0 * h);
            let (gx, gz) = t.gradient(x, z);
            assert!(
                (fx - gx).abs() < 1e-6 && (fz - gz).abs() < 1e-6,
                "({x},{z}): fd ({fx},{fz}) vs ({gx},{gz})"
            );
        }
    }

    #[test]
    fn seeded_and_bounded() {
        let o = TerrainOptions::for_height(1.7, 0.2, 0.5, 3);
        let a = Terrain::random(0.0, 10.0, -1.0, 1.0, &o).unwrap();
        let b = Terrain::random(0.0, 10.0, -1.0, 1.0, &o).unwrap();
        assert_eq!(a, b);
        let c = Terrain::random(0.0, 10.0, -1.0, 1.0, &TerrainOptions { seed: 4, ..o }).unwrap();
        assert_ne!(a, c);
        // A convex combination of control heights stays within their range.
        for i in 0..500 {
            let y = a.height(0.02 * f64::from(i), 0.3);
            assert!(
                (0.5 - 0.34 - 1e-12..=0.5 + 0.34 + 1e-12).contains(&y),
                "{y}"
            );
        }
        assert!(
            Terrain::random(0.0, 1.0, 0.0, 1.0, &TerrainOptions { spacing: 0.0, ..o }).is_err()
        );
        assert!(Terrain::random(0.0, 1.0, 0.0, f64::NAN, &o).is_err());
        assert!(Terrain::new(0.0, 0.0, 1.0, 2, 2, vec![0.0, 1.0, f64::INFINITY, 0.0]).is_err());
    }

    #[test]
    fn flat_is_flat() {
        let t = Terrain::flat(2.5);
        let (h, hx, hz) = t.evaluate(123.0, -4.0);
        assert!((h - 2.5).abs() < 1e-14 && hx.abs() < 1e-14 && hz.abs() < 1e-14);
    }
}
