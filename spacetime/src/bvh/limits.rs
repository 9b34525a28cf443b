//! What a BVH file may hold: the reader's caps, which the writer keeps to
//! (it refuses a clip whose file the reader would refuse).
//!
//! Each cap is far beyond real captures (a few hundred joints, nesting a
//! few dozen deep, millions of values) and stops a corrupt or hostile
//! file early, with an error naming its line and column, before it costs
//! minutes or gigabytes.

use crate::Skeleton;

/// The largest magnitude of a BVH number (OFFSETs, channel values and the
/// frame time). Larger values are certainly corrupt (no capture is 10¹²
/// units wide, and angles that large have lost every fractional degree),
/// and bounding them keeps forward kinematics finite.
pub const MAX_BVH_VALUE: f64 = 1e12;

/// The shortest frame time, seconds: shorter ones are corrupt, and below
/// about 5.6e-309 s the frame rate `1 / frame_time` is not even finite.
/// The longest is [`MAX_BVH_VALUE`] seconds.
pub const MIN_BVH_FRAME_TIME: f64 = 1e-12;

/// The longest line, in bytes (32 MiB). The longest line of a BVH file is
/// a frame line: a few hundred values for real rigs; a value is at most 28
/// characters with its space, and the 600,000 channels of
/// [`MAX_BVH_JOINTS`] joints of six fit. A longer line is corrupt (a file
/// without line ends) and is refused before it is held in memory.
pub const MAX_BVH_LINE_BYTES: usize = 1 << 25;

/// The deepest nesting of joints: the root is at level 1, its children at
/// level 2, and no joint deeper than level 10,000 (End Sites not counted).
/// Real rigs nest a few dozen deep (a finger's tip under the spine, the
/// arm and the hand).
pub const MAX_BVH_DEPTH: usize = 10_000;

/// The most joints of a hierarchy. Real rigs have tens to a few hundred
/// (a face rig a few hundred more).
pub const MAX_BVH_JOINTS: usize = 100_000;

/// The most values of a clip: frames × the larger of the channel count
/// and the joint count (a joint without channels still holds a rotation
/// per frame), 50,000,000. An hour at 120 frames per second of a 60-joint
/// rig with 180 channels is 78 million; a real take of a few minutes is a
/// few million. The motion held in memory is at most 32 bytes per value
/// (about 1.6 GB at the cap).
pub const MAX_BVH_FRAME_VALUES: usize = 50_000_000;

/// The values per frame that [`MAX_BVH_FRAME_VALUES`] counts: the larger
/// of the skeleton's channel count and its joint count.
#[must_use]
pub(crate) fn values_per_frame(skeleton: &Skeleton) -> usize {
    skeleton.channel_count().max(skeleton.len())
}

/// Why `frames` frames of `per_frame` values are too many for a BVH file
/// ([`MAX_BVH_FRAME_VALUES`]): `"F frames × P values a frame (…) are V"`,
/// or `None` when they fit. `frames` may be any count (a requested
/// resampling), so it is an `f64`.
#[must_use]
pub(crate) fn too_many_values(frames: f64, per_frame: usize) -> Option<String> {
    let values = frames * per_frame as f64;
    (values > MAX_BVH_FRAME_VALUES as f64).then(|| {
        let count = |x: f64| {
            if x < 1e15 {
                format!("{x}")
            } else {
                format!("{x:e}")
            }
        };
        format!(
            "{} frames × {per_frame} values a frame (the larger of the channel and joint \
             counts) are {} values",
            count(frames),
            count(values)
        )
    })
}

/// Whether `t` seconds is a frame time a BVH file holds:
/// [`MIN_BVH_FRAME_TIME`]` ≤ t ≤ `[`MAX_BVH_VALUE`].
#[must_use]
pub(crate) fn is_frame_time(t: f64) -> bool {
    (MIN_BVH_FRAME_TIME..=MAX_BVH_VALUE).contains(&t)
}
