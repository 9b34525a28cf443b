//! Keeping quaternion sequences in one hemisphere.

use glam::DQuat;

/// Makes a sequence of unit quaternions hemisphere-continuous in place:
/// every `q[i]` whose dot product with `q[i-1]` (after that one's own flip)
/// is negative is replaced by `−q[i]`, the same rotation.
///
/// Motion capture stores rotations, and `q` and `−q` are one rotation; but
/// interpolating, filtering or spline-fitting quaternion *components* across
/// a sign change goes through the origin. Run this on every joint's track
/// before any of those (NOTES.md, Sec. 3.1). The first quaternion is left as
/// it is. Returns the number of quaternions flipped.
///
/// Law: afterwards `q[i-1]·q[i] ≥ 0` for every `i`, and every `q[i]` is
/// `±` its input.
pub fn make_hemisphere_continuous(quats: &mut [DQuat]) -> usize {
    let mut flips = 0;
    for i in 1..quats.len() {
        if quats[i - 1].dot(quats[i]) < 0.0 {
            quats[i] = -quats[i];
            flips += 1;
        }
    }
    flips
}

/// `q` or `−q`, whichever lies in the hemisphere of `reference`
/// (`reference·result ≥ 0`).
#[must_use]
#[inline]
pub fn nearest_sign(q: DQuat, reference: DQuat) -> DQuat {
    if reference.dot(q) < 0.0 { -q } else { q }
}
