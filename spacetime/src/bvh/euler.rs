//! Euler angles in a joint's own BVH channel order, both ways.
//!
//! A joint whose rotation channels are the axes `a, b, c` in file order
//! has the local rotation `R = R_a(α) · R_b(β) · R_c(γ)` (intrinsic, the
//! first listed channel outermost). [`quat_from_euler`] builds `R`;
//! [`EulerTrack`] decomposes rotations back, frame after frame, choosing
//! among the equivalent angle triples the one nearest the previous frame's
//! so that the written curves are continuous.

use std::f64::consts::PI;

use glam::{DMat3, DQuat};

use crate::angle::{unwrap_near, wrap_pi};

/// `cos β` below this is treated as gimbal lock: only `α ± γ` is
/// determined there, so `α` keeps the previous frame's value (the
/// rotation is still reproduced to about this many radians).
const GIMBAL_COS: f64 = 1e-10;

/// The unit quaternion of a rotation by `angle` radians about axis
/// `axis` (0 = X, 1 = Y, 2 = Z).
#[must_use]
pub(super) fn axis_quat(axis: usize, angle: f64) -> DQuat {
    let (s, c) = (0.5 * angle).sin_cos();
    match axis {
        0 => DQuat::from_xyzw(s, 0.0, 0.0, c),
        1 => DQuat::from_xyzw(0.0, s, 0.0, c),
        _ => DQuat::from_xyzw(0.0, 0.0, s, c),
    }
}

/// `R_a(α) · R_b(β) · …` for `(axis, angle in radians)` pairs in file
/// order.
#[cfg(test)]
#[must_use]
pub(super) fn quat_from_euler(axes_angles: &[(usize, f64)]) -> DQuat {
    axes_angles
        .iter()
        .fold(DQuat::IDENTITY, |q, &(axis, angle)| {
            q * axis_quat(axis, angle)
        })
}

/// The angle `θ` (radians) of the rotation about unit axis `axis` nearest
/// `q` (the maximiser of `|⟨R_axis(θ), q⟩|`, the "twist" of `q`), in
/// `(−2π, 2π]`.
#[must_use]
fn twist_angle(q: DQuat, axis: usize) -> f64 {
    let v = [q.x, q.y, q.z][axis];
    2.0 * v.atan2(q.w)
}

/// Tait–Bryan angles of a rotation matrix for the intrinsic order X, Y, Z:
/// `M = R_x(a) · R_y(b) · R_z(c)`, with `b ∈ [−π/2, π/2]`. At gimbal lock
/// (`cos b ≈ 0`) `a = a_lock`.
///
/// `c` is computed from `a` (not independently), so the triple reproduces
/// `M` accurately even close to the lock, where `a` alone is
/// ill-conditioned.
fn xyz_from_matrix(m: &[[f64; 3]; 3], a_lock: f64) -> [f64; 3] {
    let cb = m[0][0].hypot(m[0][1]);
    let a = if cb < GIMBAL_COS {
        a_lock
    } else {
        (-m[1][2]).atan2(m[2][2])
    };
    let b = m[0][2].atan2(cb);
    let (sa, ca) = a.sin_cos();
    let c = (ca * m[1][0] + sa * m[2][0]).atan2(ca * m[1][1] + sa * m[2][1]);
    [a, b, c]
}

/// The principal decomposition `q = R_i(α)·R_j(β)·R_k(γ)` (middle angle in
/// `[−π/2, π/2]`), as [`EulerTrack::decompose`] at a first frame.
fn principal(q: DQuat, axes: [usize; 3]) -> [f64; 3] {
    EulerTrack {
        axes: axes.to_vec(),
        prev: None,
    }
    .decompose(q, axes)
}

/// A rotation-channel layout of one joint and the angles written for it at
/// the previous frame: decomposes a joint's rotation track into continuous
/// Euler curves in the joint's own channel order.
#[derive(Clone, Debug)]
pub(super) struct EulerTrack {
    /// The axes of the rotation channels, in file order (0 to 3 of them).
    axes: Vec<usize>,
    /// The previous frame's angles (radians), when there was one.
    prev: Option<[f64; 3]>,
}

impl EulerTrack {
    /// A track for rotation channels about `axes` (0 = X, 1 = Y, 2 = Z) in
    /// file order. The axes must be distinct.
    pub(super) fn new(axes: Vec<usize>) -> Self {
        Self { axes, prev: None }
    }

    /// The angles (radians, one per rotation channel, in file order) for
    /// `q`, continuing the previous frame's.
    ///
    /// * 3 channels: the exact decomposition; of the two equivalent
    ///   triples `(α, β, γ)` and `(α + π, π − β, γ + π)`, and of all their
    ///   `2π` shifts, the one nearest the previous frame's angles (the
    ///   principal one, `β ∈ [−π/2, π/2]` and angles in `(−π, π]`, at the
    ///   first frame). At gimbal lock `α` keeps its previous value.
    /// * 2 channels `a, b`: the rotation `R_a(α)·R_b(β)` nearest `q`, by
    ///   alternating exact projections (each step cannot move away from
    ///   `q`), started from the 3-axis decomposition with the missing axis
    ///   last and its angle dropped.
    /// * 1 channel: the twist of `q` about the axis, the nearest rotation
    ///   about it.
    /// * 0 channels: nothing.
    ///
    /// Rotations that the channels cannot represent are therefore written
    /// as the nearest representable one.
    pub(super) fn angles(&mut self, q: DQuat, out: &mut [f64]) {
        let q = q.normalize();
        let mut angles = [0.0; 3];
        match self.axes.len() {
            0 => {}
            1 => angles[0] = twist_angle(q, self.axes[0]),
            2 => {
                let (a, b) = (self.axes[0], self.axes[1]);
                let c = 3 - a - b;
                // Start from the equivalent triple whose dropped third
                // angle is nearer zero (exact when `q` is representable).
                let t = principal(q, [a, b, c]);
                let (mut alpha, mut beta) = if wrap_pi(t[2]).abs() <= PI / 2.0 {
                    (t[0], t[1])
                } else {
                    (t[0] + PI, PI - t[1])
                };
                for _ in 0..64 {
                    let new_beta = twist_angle(axis_quat(a, alpha).conjugate() * q, b);
                    let new_alpha = twist_angle(q * axis_quat(b, new_beta).conjugate(), a);
                    let new_alpha = unwrap_near(new_alpha, alpha);
                    let new_beta = unwrap_near(new_beta, beta);
                    let delta = (new_alpha - alpha).abs() + (new_beta - beta).abs();
                    alpha = new_alpha;
                    beta = new_beta;
                    if delta < 1e-14 {
                        break;
                    }
                }
                angles[0] = alpha;
                angles[1] = beta;
            }
            _ => {
                angles = self.decompose(q, [self.axes[0], self.axes[1], self.axes[2]]);
            }
        }
        let n = self.axes.len().min(3);
        match self.prev {
            Some(p) => {
                for k in 0..n {
                    angles[k] = unwrap_near(angles[k], p[k]);
                }
            }
            None => {
                for a in angles.iter_mut().take(n) {
                    *a = wrap_pi(*a);
                }
            }
        }
        self.prev = Some(angles);
        out[..n].copy_from_slice(&angles[..n]);
    }

    /// The exact decomposition `q = R_i(α)·R_j(β)·R_k(γ)` for distinct axes
    /// `[i, j, k]`, as the triple nearest the previous frame's.
    ///
    /// The matrix is relabelled so the order becomes X, Y, Z. For an odd
    /// permutation the relabelling is a reflection, which reverses every
    /// angle, so the XYZ angles are negated back.
    fn decompose(&self, q: DQuat, axes: [usize; 3]) -> [f64; 3] {
        let [i, j, k] = axes;
        let even = matches!((i, j, k), (0, 1, 2) | (1, 2, 0) | (2, 0, 1));
        let s = if even { 1.0 } else { -1.0 };
        let cols = DMat3::from_quat(q).to_cols_array_2d();
        // Row-major, relabelled: m[r][c] = M[axes[r]][axes[c]].
        let mut m = [[0.0; 3]; 3];
        for (r, row) in m.iter_mut().enumerate() {
            for (c, v) in row.iter_mut().enumerate() {
                *v = cols[axes[c]][axes[r]];
            }
        }
        let a_lock = self.prev.map_or(0.0, |p| s * p[0]);
        let xyz = xyz_from_matrix(&m, a_lock);
        let first = [s * xyz[0], s * xyz[1], s * xyz[2]];
        let Some(p) = self.prev else {
            return first;
        };
        let second = [first[0] + PI, PI - first[1], first[2] + PI];
        let near = |t: [f64; 3]| -> ([f64; 3], f64) {
            let u = [
                unwrap_near(t[0], p[0]),
                unwrap_near(t[1], p[1]),
                unwrap_near(t[2], p[2]),
            ];
            let d = (0..3).map(|x| (u[x] - p[x]).powi(2)).sum();
            (u, d)
        };
        let (u1, d1) = near(first);
        let (u2, d2) = near(second);
        if d2 < d1 { u2 } else { u1 }
    }
}

/// `R_a(α)·R_b(β)·…` applied to `v`, for tests.
#[cfg(test)]
fn rotate(axes_angles: &[(usize, f64)], v: glam::DVec3) -> glam::DVec3 {
    quat_from_euler(axes_angles) * v
}

#[cfg(test)]
mod tests {
    use super::*;
    use glam::DVec3;

    const ORDERS: [[usize; 3]; 6] = [
        [0, 1, 2],
        [0, 2, 1],
        [1, 0, 2],
        [1, 2, 0],
        [2, 0, 1],
        [2, 1, 0],
    ];

    /// A small deterministic generator of angles in `[-lim, lim]`.
    fn angles(seed: u64, n: usize, lim: f64) -> Vec<f64> {
        let mut x = seed.wrapping_mul(0x9E37_79B9_7F4A_7C15) | 1;
        (0..n)
            .map(|_| {
                x ^= x << 13;
                x ^= x >> 7;
                x ^= x << 17;
                ((x >> 11) as f64 / (1u64 << 53) as f64 * 2.0 - 1.0) * lim
            })
            .collect()
    }

    fn quat_dist(a: DQuat, b: DQuat) -> f64 {
        // The chord between the nearer signs: about half the rotation angle.
        (a - b).length().min((a + b).length())
    }

    #[test]
    fn matches_the_matrix_product_for_every_order() {
        // R_a(α)R_b(β)R_c(γ) applied to v equals applying γ, then β, then α.
        let v = DVec3::new(0.3, -1.2, 0.7);
        for order in ORDERS {
            let t = angles(order[0] as u64 * 7 + order[1] as u64, 3, 3.0);
            let aa: Vec<(usize, f64)> = order.iter().copied().zip(t.iter().copied()).collect();
            let mut w = v;
            for &(axis, angle) in aa.iter().rev() {
                let m = match axis {
                    0 => DMat3::from_rotation_x(angle),
                    1 => DMat3::from_rotation_y(angle),
                    _ => DMat3::from_rotation_z(angle),
                };
                w = m * w;
            }
            let got = rotate(&aa, v);
            assert!((got - w).length() < 1e-12, "{order:?}: {got} vs {w}");
        }
    }

    #[test]
    fn round_trips_all_six_orders() {
        for (n, order) in ORDERS.iter().enumerate() {
            let t = angles(n as u64 + 1, 3000, 3.1);
            for abc in t.chunks(3) {
                let aa: Vec<(usize, f64)> =
                    order.iter().copied().zip(abc.iter().copied()).collect();
                let q = quat_from_euler(&aa);
                let mut track = EulerTrack::new(order.to_vec());
                let mut out = [0.0; 3];
                track.angles(q, &mut out);
                let back: Vec<(usize, f64)> = order.iter().copied().zip(out).collect();
                let d = quat_dist(q, quat_from_euler(&back));
                assert!(d < 1e-12, "{order:?} {abc:?} -> {out:?}: distance {d}");
                assert!(
                    out[1].abs() <= PI / 2.0 + 1e-12,
                    "principal middle angle {out:?}"
                );
            }
        }
    }

    #[test]
    fn gimbal_lock_is_reproduced_and_continuous() {
        for order in ORDERS {
            let mut track = EulerTrack::new(order.to_vec());
            let mut prev: Option<[f64; 3]> = None;
            for f in 0..200 {
                let t = f as f64 * 0.01;
                // Middle angle sweeps through exactly ±90°.
                let abc = [0.5 * t, PI / 2.0 + (t - 1.0) * 0.05, -0.3 * t];
                let aa: Vec<(usize, f64)> = order.iter().copied().zip(abc).collect();
                let q = quat_from_euler(&aa);
                let mut out = [0.0; 3];
                track.angles(q, &mut out);
                let back: Vec<(usize, f64)> = order.iter().copied().zip(out).collect();
                let d = quat_dist(q, quat_from_euler(&back));
                assert!(d < 1e-9, "{order:?} frame {f}: distance {d}");
                if let Some(p) = prev {
                    for k in 0..3 {
                        assert!(
                            (out[k] - p[k]).abs() < 0.2,
                            "{order:?} frame {f}: angle {k} jumps {} -> {}",
                            p[k],
                            out[k]
                        );
                    }
                }
                prev = Some(out);
            }
        }
    }

    #[test]
    fn curves_unwrap_past_pi() {
        // A steady spin about the first axis produces an unbounded, smooth curve.
        for order in ORDERS {
            let mut track = EulerTrack::new(order.to_vec());
            let mut out = [0.0; 3];
            for f in 0..400 {
                let a = f as f64 * 0.05;
                let aa = [(order[0], a), (order[1], 0.2), (order[2], -0.1)];
                track.angles(quat_from_euler(&aa), &mut out);
                assert!(
                    (out[0] - a).abs() < 1e-9,
                    "{order:?} frame {f}: {} vs {a}",
                    out[0]
                );
                assert!((out[1] - 0.2).abs() < 1e-9 && (out[2] + 0.1).abs() < 1e-9);
            }
        }
    }

    #[test]
    fn fewer_channels_give_the_nearest_representable_rotation() {
        // Representable rotations are reproduced exactly.
        for (a, b) in [(0, 1), (2, 0), (1, 2), (1, 0)] {
            let mut track = EulerTrack::new(vec![a, b]);
            let q = quat_from_euler(&[(a, 0.7), (b, -1.1)]);
            let mut out = [0.0; 2];
            track.angles(q, &mut out);
            assert!(
                (out[0] - 0.7).abs() < 1e-9 && (out[1] + 1.1).abs() < 1e-9,
                "{out:?}"
            );
        }
        let mut track = EulerTrack::new(vec![1]);
        let mut out = [0.0; 1];
        track.angles(axis_quat(1, 2.5), &mut out);
        assert!((out[0] - 2.5).abs() < 1e-12);
        // A rotation with a small missing component: the answer is no
        // farther from it than the rotation with that component dropped.
        let q = quat_from_euler(&[(2, 0.4), (0, 0.9), (1, 0.1)]);
        let mut track = EulerTrack::new(vec![2, 0]);
        let mut out = [0.0; 2];
        track.angles(q, &mut out);
        let got = quat_from_euler(&[(2, out[0]), (0, out[1])]);
        let dropped = quat_from_euler(&[(2, 0.4), (0, 0.9)]);
        assert!(quat_dist(q, got) <= quat_dist(q, dropped) + 1e-12);
        // And it is a local minimum: nudging either angle does not get closer.
        for (da, db) in [(1e-4, 0.0), (-1e-4, 0.0), (0.0, 1e-4), (0.0, -1e-4)] {
            let nudged = quat_from_euler(&[(2, out[0] + da), (0, out[1] + db)]);
            assert!(quat_dist(q, got) <= quat_dist(q, nudged) + 1e-12);
        }
    }
}
