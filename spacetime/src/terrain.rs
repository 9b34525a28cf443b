//! Rough terrain: a bicubic uniform B-spline height field (paper Sec. 6).

use std::path::Path;

use bspline_ml::{cubic_basis, cubic_basis_derivative};
use serde::Serialize;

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
///
/// Serialises (for renderers) as `{"x0", "z0", "spacing", "nx", "nz",
/// "heights"}`, the heights row-major with `nx` along X.
#[derive(Clone, Debug, PartialEq, Serialize)]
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

/// How a grid file of heights ([`Terrain::read_grid_file`]) is placed in
/// the world; lengths in world units.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct GridOptions {
    /// The distance between neighbouring grid samples (the control-point
    /// spacing of the surface).
    pub cell: f64,
    /// A sample's height is `offset + scale · value` (for a PGM, `value`
    /// is the sample divided by the file's maxval, in `[0, 1]`) (1).
    pub scale: f64,
    /// See `scale` (0).
    pub offset: f64,
    /// World position `(x, z)` of the first sample (first column of the
    /// first row) (0, 0).
    pub origin: (f64, f64),
}

impl GridOptions {
    /// Samples `cell` apart, heights as read, the first at the origin.
    #[must_use]
    pub fn new(cell: f64) -> Self {
        Self {
            cell,
            scale: 1.0,
            offset: 0.0,
            origin: (0.0, 0.0),
        }
    }
    /// Sets the height scale.
    #[must_use]
    pub fn scale(mut self, scale: f64) -> Self {
        self.scale = scale;
        self
    }
    /// Sets the height offset.
    #[must_use]
    pub fn offset(mut self, offset: f64) -> Self {
        self.offset = offset;
        self
    }
    /// Sets the world position of the first sample.
    #[must_use]
    pub fn origin(mut self, x: f64, z: f64) -> Self {
        self.origin = (x, z);
        self
    }

    fn validate(&self) -> Result<(), Error> {
        if !(self.cell.is_finite() && self.cell > 0.0) {
            return Err(Error::out_of_range(
                "grid cell size",
                self.cell,
                "a positive length",
            ));
        }
        if !(self.scale.is_finite()
            && self.offset.is_finite()
            && self.origin.0.is_finite()
            && self.origin.1.is_finite())
        {
            return Err(Error::NotFinite {
                what: format!(
                    "grid scale {} / offset {} / origin ({}, {}) must be finite",
                    self.scale, self.offset, self.origin.0, self.origin.1
                ),
            });
        }
        Ok(())
    }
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
    /// An argument error ([`Error::is_argument`]) for a non-positive spacing, an empty grid,
    /// a length mismatch or a non-finite value.
    pub fn new(
        x0: f64,
        z0: f64,
        spacing: f64,
        nx: usize,
        nz: usize,
        heights: Vec<f64>,
    ) -> Result<Self, Error> {
        if !(spacing.is_finite() && spacing > 0.0) {
            return Err(Error::out_of_range(
                "terrain spacing",
                spacing,
                "a positive number",
            ));
        }
        if nx == 0 || nz == 0 || heights.len() != nx * nz {
            return Err(Error::SizeOutOfRange {
                what: "terrain grid".into(),
                width: nx as u64,
                height: nz as u64,
                expected: format!("does not match {} heights", heights.len()),
            });
        }
        if !(x0.is_finite() && z0.is_finite()) {
            return Err(Error::NotFinite {
                what: "terrain origin is not finite".into(),
            });
        }
        if let Some(i) = heights.iter().position(|h| !h.is_finite()) {
            return Err(Error::NotFinite {
                what: format!("terrain height {i} is not finite"),
            });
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
    /// An argument error ([`Error::is_argument`]) for a non-positive spacing, a negative or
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
            return Err(Error::NotFinite {
                what: format!(
                    "terrain amplitude {} / base {} must be finite, amplitude ≥ 0",
                    options.amplitude, options.base
                ),
            });
        }
        if !(s.is_finite() && s > 0.0 && [min_x, max_x, min_z, max_z].iter().all(|v| v.is_finite()))
        {
            return Err(Error::NotFinite {
                what: "terrain extent or spacing is not finite".into(),
            });
        }
        let count = |a: f64, b: f64| (((b - a).max(0.0) / s).ceil() as usize + 5).min(100_000);
        let (nx, nz) = (count(min_x, max_x), count(min_z, max_z));
        if nx.saturating_mul(nz) > 50_000_000 {
            return Err(Error::SizeOutOfRange {
                what: "terrain grid".into(),
                width: nx as u64,
                height: nz as u64,
                expected: "is too large".into(),
            });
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

    /// A terrain from a grid file: a `.pgm` (binary PGM, `P5`, 8- or
    /// 16-bit big-endian samples, maxval ≤ 65535) by its extension, else
    /// CSV text ([`Terrain::from_csv_str`]). Rows run along +Z, columns
    /// along +X; the samples are the surface's control heights (the
    /// B-spline surface approximates them, smoothing the grid).
    ///
    /// # Errors
    /// [`Error::Io`] when the file cannot be read, [`Error::Parse`] (file,
    /// line, column) for malformed content, an argument error ([`Error::is_argument`]) for
    /// bad options.
    pub fn read_grid_file(path: &Path, options: &GridOptions) -> Result<Self, Error> {
        options.validate()?;
        let bytes = std::fs::read(path).map_err(|source| Error::Io {
            path: path.to_path_buf(),
            source,
        })?;
        let name = path.display().to_string();
        let is_pgm = path
            .extension()
            .is_some_and(|e| e.eq_ignore_ascii_case("pgm"))
            || bytes.starts_with(b"P5");
        if is_pgm {
            Self::from_pgm_bytes(&bytes, &name, options)
        } else {
            let text = std::str::from_utf8(&bytes).map_err(|e| {
                let (line, column) = line_column(&bytes, e.valid_up_to());
                Error::Parse {
                    file: name.clone(),
                    line,
                    column,
                    what: "the CSV grid is not UTF-8 text".into(),
                }
            })?;
            Self::from_csv_str(text, &name, options)
        }
    }

    /// A terrain from CSV text: one row of comma-separated heights per
    /// line (along +X), rows along +Z, all rows the same length. Blank
    /// lines and lines starting with `#` are skipped. `file` names the
    /// source in errors.
    ///
    /// # Errors
    /// [`Error::Parse`] naming the line and column of a value that is not
    /// a finite number or of a row of the wrong length; an empty grid.
    pub fn from_csv_str(text: &str, file: &str, options: &GridOptions) -> Result<Self, Error> {
        options.validate()?;
        let parse = |line: usize, column: usize, what: String| Error::Parse {
            file: file.to_string(),
            line,
            column,
            what,
        };
        let mut heights = Vec::new();
        let mut nx = 0;
        let mut nz = 0;
        for (l, row) in text.lines().enumerate() {
            let trimmed = row.trim();
            if trimmed.is_empty() || trimmed.starts_with('#') {
                continue;
            }
            let mut count = 0;
            let mut column = 1;
            for cell in row.split(',') {
                let lead = cell.len() - cell.trim_start().len();
                let v: f64 = cell.trim().parse().map_err(|_| {
                    parse(
                        l + 1,
                        column + lead,
                        format!("'{}' is not a number", cell.trim()),
                    )
                })?;
                if !v.is_finite() {
                    return Err(parse(
                        l + 1,
                        column + lead,
                        format!("height '{}' is not finite", cell.trim()),
                    ));
                }
                heights.push(options.offset + options.scale * v);
                count += 1;
                column += cell.chars().count() + 1;
            }
            if nz == 0 {
                nx = count;
            } else if count != nx {
                return Err(parse(
                    l + 1,
                    1,
                    format!("row has {count} values, the first row has {nx}"),
                ));
            }
            nz += 1;
        }
        if nz == 0 {
            return Err(parse(1, 1, "the grid has no rows".into()));
        }
        Self::new(
            options.origin.0,
            options.origin.1,
            options.cell,
            nx,
            nz,
            heights,
        )
    }

    /// A terrain from a binary PGM image (`P5 width height maxval`, `#`
    /// comments allowed in the header, then `width·height` samples: one
    /// byte each for maxval < 256, else two bytes big-endian). A sample
    /// `s` is the height `offset + scale · s / maxval`; image rows run
    /// along +Z, columns along +X.
    ///
    /// # Errors
    /// [`Error::Parse`] (line, column in the header) for a bad magic,
    /// size or maxval, or truncated pixel data.
    pub fn from_pgm_bytes(bytes: &[u8], file: &str, options: &GridOptions) -> Result<Self, Error> {
        options.validate()?;
        let err = |pos: usize, what: String| {
            let (line, column) = line_column(bytes, pos);
            Error::Parse {
                file: file.to_string(),
                line,
                column,
                what,
            }
        };
        if !bytes.starts_with(b"P5") {
            return Err(err(0, "not a binary PGM: expected the magic 'P5'".into()));
        }
        let mut pos = 2;
        let mut fields = [0u64; 3];
        for (k, name) in ["width", "height", "maxval"].iter().enumerate() {
            // Whitespace and comments.
            loop {
                match bytes.get(pos) {
                    Some(b) if b.is_ascii_whitespace() => pos += 1,
                    Some(b'#') => {
                        while bytes.get(pos).is_some_and(|b| *b != b'\n') {
                            pos += 1;
                        }
                    }
                    _ => break,
                }
            }
            let start = pos;
            while bytes.get(pos).is_some_and(u8::is_ascii_digit) {
                pos += 1;
            }
            let digits = std::str::from_utf8(&bytes[start..pos]).unwrap_or("");
            fields[k] = digits.parse().map_err(|_| {
                err(
                    start,
                    format!("expected the PGM {name} (a positive integer)"),
                )
            })?;
            if fields[k] == 0 {
                return Err(err(start, format!("the PGM {name} is 0")));
            }
            if k == 2 && fields[k] > 65535 {
                return Err(err(
                    start,
                    format!("PGM maxval {} is above 65535", fields[k]),
                ));
            }
        }
        if !bytes.get(pos).is_some_and(u8::is_ascii_whitespace) {
            return Err(err(pos, "expected one whitespace byte after maxval".into()));
        }
        pos += 1;
        let [w, h, maxval] = fields;
        let bytes_per = if maxval < 256 { 1 } else { 2 };
        let count =
            w.checked_mul(h)
                .filter(|c| *c <= 50_000_000)
                .ok_or_else(|| err(0, format!("PGM {w}×{h} is too large")))? as usize;
        let data = &bytes[pos..];
        if data.len() < count * bytes_per {
            return Err(err(
                pos,
                format!(
                    "truncated pixel data: {w}×{h} samples need {} bytes, found {}",
                    count * bytes_per,
                    data.len()
                ),
            ));
        }
        let max = maxval as f64;
        let heights = (0..count)
            .map(|i| {
                let s = if bytes_per == 1 {
                    f64::from(data[i])
                } else {
                    f64::from(u16::from_be_bytes([data[2 * i], data[2 * i + 1]]))
                };
                options.offset + options.scale * s / max
            })
            .collect();
        Self::new(
            options.origin.0,
            options.origin.1,
            options.cell,
            w as usize,
            h as usize,
            heights,
        )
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

    /// The same surface moved by `(dx, dy, dz)` world units.
    ///
    /// # Errors
    /// An argument error ([`Error::is_argument`]) for a non-finite shift.
    pub fn translated(&self, dx: f64, dy: f64, dz: f64) -> Result<Self, Error> {
        Self::new(
            self.x0 + dx,
            self.z0 + dz,
            self.spacing,
            self.nx,
            self.nz,
            self.heights.iter().map(|h| h + dy).collect(),
        )
    }

    /// The centre `(x, z)` of the control grid, world units.
    #[must_use]
    pub fn grid_centre(&self) -> (f64, f64) {
        (
            self.x0 + 0.5 * (self.nx as f64 - 1.0) * self.spacing,
            self.z0 + 0.5 * (self.nz as f64 - 1.0) * self.spacing,
        )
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

/// 1-based line and column of byte `pos` of `bytes`.
fn line_column(bytes: &[u8], pos: usize) -> (usize, usize) {
    let before = &bytes[..pos.min(bytes.len())];
    let line = 1 + before.iter().filter(|b| **b == b'\n').count();
    let column = 1 + before.iter().rev().take_while(|b| **b != b'\n').count();
    (line, column)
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
