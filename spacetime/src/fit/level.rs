//! Steps 2–4 of a level: the displacement map `d_k` fitted to the IK
//! answers (Eq. 2) and composed onto the motion, `m_k = m_{k−1} ⊕ d_k`,
//! through quatmap's `⊕` on flat rows.

use bspline_ml::{FitScratch, Knots, UniformSpline};
use glam::DVec3;
use quatmap::Pose;
use rayon::prelude::*;

use crate::Error;

/// `m(t) ← m(t) ⊕ d(t)` at every frame, `d` given as flat rows
/// ([`Pose::oplus_assign_flat`]).
pub(crate) fn compose(poses: &mut [Pose], field: &[f64], dim: usize, parallel: bool) {
    each_frame(poses, field, dim, parallel, Pose::oplus_assign_flat);
}

/// `apply(pose, row)` for every frame's pose and its `width`-wide row of
/// `field`, on all cores when `parallel`.
fn each_frame(
    poses: &mut [Pose],
    field: &[f64],
    width: usize,
    parallel: bool,
    apply: impl Fn(&mut Pose, &[f64]) + Sync,
) {
    if parallel {
        poses
            .par_iter_mut()
            .zip(field.par_chunks(width))
            .for_each(|(p, r)| apply(p, r));
    } else {
        for (p, r) in poses.iter_mut().zip(field.chunks(width)) {
            apply(p, r);
        }
    }
}

/// Buffers of [`fit_and_compose`] (and of the incremental refit), kept
/// across levels.
#[derive(Debug, Default)]
pub(super) struct LevelScratch {
    /// Eq. 2's normal-equation scratch.
    pub(super) fit: FitScratch,
    /// The displacement columns some IK answer moves.
    cols: Vec<usize>,
    /// The rows cut down to them.
    compact: Vec<f64>,
    /// The map at every frame.
    field: Vec<f64>,
}

/// The data of Eq. 2 at one level: per constrained frame `j`, its frame
/// `params[j]` and its IK answer `d^{t_j}`, row `j` of `rows` (`dim`
/// wide: the root translation, then each joint's rotation vector).
#[derive(Clone, Copy, Debug)]
pub(super) struct Samples<'a> {
    pub(super) params: &'a [f64],
    pub(super) rows: &'a [f64],
    pub(super) dim: usize,
}

/// One level's displacement map `d_k` fitted (Eq. 2) to the IK answers
/// and composed onto every pose, `m_k(t) = m_{k−1}(t) ⊕ d_k(t)`.
/// Eq. 2 and the map's evaluation are linear and column by column: a
/// column no answer moves (a joint no frame's solve turned) has a zero
/// map, so only the moved columns are fitted, evaluated and composed, bit
/// for bit the numbers of the full width. Returns the full-width map when
/// `want_map` (else it may return `None`).
pub(super) fn fit_and_compose(
    knots: Knots,
    samples: Samples<'_>,
    poses: &mut [Pose],
    buf: &mut LevelScratch,
    parallel: bool,
    want_map: bool,
) -> Result<Option<UniformSpline>, Error> {
    let Samples { params, rows, dim } = samples;
    let len = poses.len();
    let LevelScratch {
        fit: scratch,
        cols,
        compact,
        field,
    } = buf;
    cols.clear();
    cols.resize(dim, 0);
    for r in rows.chunks_exact(dim) {
        for (m, &v) in cols.iter_mut().zip(r) {
            *m |= usize::from(v != 0.0);
        }
    }
    let mut k = 0;
    for c in 0..dim {
        if cols[c] != 0 {
            cols[k] = c;
            k += 1;
        }
    }
    cols.truncate(k);
    if k == 0 {
        // No frame moved (every constraint already met).
        return Ok(Some(UniformSpline::zero(knots, dim)?));
    }
    if 4 * k >= 3 * dim {
        let sp = UniformSpline::fit_with(knots, dim, params, rows, scratch)?;
        field.resize(len * dim, 0.0);
        sp.eval_frames_into(0..len, field);
        compose(poses, field, dim, parallel);
        return Ok(Some(sp));
    }
    compact.clear();
    for r in rows.chunks_exact(dim) {
        compact.extend(cols.iter().map(|&c| r[c]));
    }
    let sc = UniformSpline::fit_with(knots, k, params, compact, scratch)?;
    field.resize(len * k, 0.0);
    sc.eval_frames_into(0..len, &mut field[..len * k]);
    compose_columns(poses, &field[..len * k], cols, parallel);
    if !want_map {
        return Ok(None);
    }
    // The full map, for the cache and the report.
    let mut control = vec![0.0; knots.control_count() * dim];
    for (full, part) in control
        .chunks_exact_mut(dim)
        .zip(sc.control().chunks_exact(k))
    {
        for (&c, &v) in cols.iter().zip(part) {
            full[c] = v;
        }
    }
    Ok(Some(UniformSpline::from_control(knots, dim, control)?))
}

/// [`compose`] for a field of only the columns `cols` (ascending, at
/// least one) of the full rows (the others zero): only the root and the
/// joints with a moved column are composed ([`Pose::oplus_assign_at`],
/// the same numbers as [`Pose::oplus_assign_flat`] of the full row).
fn compose_columns(poses: &mut [Pose], field: &[f64], cols: &[usize], parallel: bool) {
    const NONE: usize = usize::MAX;
    let k = cols.len();
    // Per moved joint (0 the root translation, 1 + j joint j): its three
    // components' places in a field row (`NONE` for a zero component).
    // The root is always there: `oplus_assign_flat` adds its zeros too (which
    // turn a −0 coordinate into +0).
    let mut groups: Vec<(usize, [usize; 3])> = vec![(0, [NONE; 3])];
    for (i, &c) in cols.iter().enumerate() {
        let g = c / 3;
        if groups.last().is_none_or(|&(h, _)| h != g) {
            groups.push((g, [NONE; 3]));
        }
        if let Some(last) = groups.last_mut() {
            last.1[c % 3] = i;
        }
    }
    each_frame(poses, field, k, parallel, |pose, part| {
        for &(g, at) in &groups {
            let v = DVec3::from_array(at.map(|i| if i == NONE { 0.0 } else { part[i] }));
            pose.oplus_assign_at(g, v);
        }
    });
}

#[cfg(test)]
mod tests {
    #![allow(clippy::unwrap_used)] // tests may unwrap: a failure is the report

    use bspline_ml::{Domain, KnotSpacing};

    use super::*;

    /// Fitting, evaluating and composing only the moved columns gives the
    /// poses and the map of the full-width fit, bit for bit (including
    /// columns that hold only −0 and a −0 root coordinate), and the full
    /// width when most columns move or none; the map is built only when
    /// asked for.
    #[test]
    fn fitting_only_the_moved_columns_changes_no_bit() {
        let clip = crate::example_walk();
        let m = &clip.motion;
        let len = m.len();
        let dim = 3 * (clip.skeleton.len() + 1);
        let knots = Knots::new(Domain::frames(len), KnotSpacing::new(4.0).unwrap()).unwrap();
        let frames: Vec<usize> = (0..len).step_by(3).collect();
        let params: Vec<f64> = frames.iter().map(|&f| f as f64).collect();
        let few = vec![0usize, 1, 2, 4, 9, 10, 11, dim - 1];
        let most: Vec<usize> = (0..dim).filter(|c| c % 7 != 0).collect();
        for moved in [few, most, Vec::new()] {
            let mut rows = vec![0.0; frames.len() * dim];
            for (i, r) in rows.chunks_exact_mut(dim).enumerate() {
                for (n, &c) in moved.iter().enumerate() {
                    r[c] = 0.02 * ((i * 7 + n * 3) as f64).sin();
                }
                r[7] = -0.0;
            }
            let mut scratch = FitScratch::new();
            let full = UniformSpline::fit_with(knots, dim, &params, &rows, &mut scratch).unwrap();
            let samples = Samples {
                params: &params,
                rows: &rows,
                dim,
            };
            let mut field = vec![0.0; len * dim];
            full.eval_frames_into(0..len, &mut field);
            // A −0 root coordinate (+0 after composing its zero).
            let mut input = m.poses().to_vec();
            input[5].root_position.x = -0.0;
            let mut expected = input.clone();
            if !moved.is_empty() {
                // (With nothing moved the poses are left as they are.)
                compose(&mut expected, &field, dim, false);
            }
            for (parallel, want_map) in [(false, true), (true, true), (false, false)] {
                let mut poses = input.clone();
                let mut buf = LevelScratch::default();
                let sp = fit_and_compose(knots, samples, &mut poses, &mut buf, parallel, want_map)
                    .unwrap();
                assert_eq!(buf.cols.len(), moved.len());
                let bits = |c: &[f64]| c.iter().map(|v| v.to_bits()).collect::<Vec<_>>();
                assert_eq!(
                    sp.is_some(),
                    want_map || moved.is_empty() || 4 * moved.len() >= 3 * dim
                );
                if let Some(sp) = sp {
                    assert_eq!(
                        bits(sp.control()),
                        bits(full.control()),
                        "{} moved",
                        moved.len()
                    );
                }
                for (f, (a, b)) in poses.iter().zip(&expected).enumerate() {
                    assert_eq!(
                        a.root_position.to_array().map(f64::to_bits),
                        b.root_position.to_array().map(f64::to_bits),
                        "frame {f}"
                    );
                    for (qa, qb) in a.rotations.iter().zip(&b.rotations) {
                        assert_eq!(
                            qa.to_array().map(f64::to_bits),
                            qb.to_array().map(f64::to_bits),
                            "frame {f}"
                        );
                    }
                }
            }
        }
    }
}
