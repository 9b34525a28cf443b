//! A motion: one pose per frame at a fixed frame time.

use glam::DVec3;
use quatmap::{Pose, make_hemisphere_continuous};

use crate::bvh::{
    MAX_BVH_FRAME_VALUES, MAX_BVH_VALUE, MIN_BVH_FRAME_TIME, is_frame_time, too_many_values,
    values_per_frame,
};
use crate::{Error, Skeleton};

/// A motion of a [`Skeleton`]: one [`Pose`] per frame, frames
/// `frame_time` seconds apart.
///
/// Every joint's quaternion track is hemisphere-continuous
/// (`q[f-1]·q[f] ≥ 0`), so interpolating and fitting never cross between
/// `q` and `−q`. Joints listed in [`Skeleton::translated_joints`] also
/// carry a per-frame local translation (BVH position channels on a
/// non-root joint), stored frame-major in [`Motion::translations`].
///
/// Validated on construction: at least one frame, a finite positive frame
/// time, poses of the skeleton's joint count with finite values, unit
/// quaternions (within 1e-6; they are renormalised).
#[derive(Clone, Debug, PartialEq)]
pub struct Motion {
    frame_time: f64,
    poses: Vec<Pose>,
    translations: Vec<DVec3>,
    translations_per_frame: usize,
}

impl Motion {
    /// A motion from poses (and, for rigs with translated non-root joints,
    /// `translations`: `poses.len() × skeleton.translated_joints().len()`
    /// local translations, frame-major).
    ///
    /// # Errors
    /// [`Error::InvalidMotion`] naming the first bad frame.
    pub fn new(
        skeleton: &Skeleton,
        frame_time: f64,
        mut poses: Vec<Pose>,
        translations: Vec<DVec3>,
    ) -> Result<Self, Error> {
        if !(frame_time.is_finite() && frame_time > 0.0) {
            return Err(Error::InvalidMotion {
                frame: 0,
                what: format!("frame time {frame_time} is not a positive number of seconds"),
            });
        }
        if poses.is_empty() {
            return Err(Error::InvalidMotion {
                frame: 0,
                what: "a motion needs at least one frame".into(),
            });
        }
        let k = skeleton.translated_joints().len();
        if translations.len() != poses.len() * k {
            return Err(Error::InvalidMotion {
                frame: 0,
                what: format!(
                    "{} translations given, {} frames × {k} translated joints need {}",
                    translations.len(),
                    poses.len(),
                    poses.len() * k
                ),
            });
        }
        for (f, p) in poses.iter_mut().enumerate() {
            if p.len() != skeleton.len() {
                return Err(Error::InvalidMotion {
                    frame: f,
                    what: format!(
                        "pose has {} rotations, skeleton {} joints",
                        p.len(),
                        skeleton.len()
                    ),
                });
            }
            let n = p.len();
            check_pose(skeleton, f, p, 0..n)?;
        }
        if let Some(f) = translations.iter().position(|t| !t.is_finite()) {
            return Err(Error::InvalidMotion {
                frame: f / k.max(1),
                what: "non-finite joint translation".into(),
            });
        }
        let mut m = Self {
            frame_time,
            poses,
            translations,
            translations_per_frame: k,
        };
        m.make_hemisphere_continuous();
        Ok(m)
    }

    fn make_hemisphere_continuous(&mut self) {
        let n = self.poses[0].len();
        self.make_joints_hemisphere_continuous(0..n);
    }

    /// [`Motion::make_hemisphere_continuous`] for the tracks of `joints`.
    fn make_joints_hemisphere_continuous(&mut self, joints: impl Iterator<Item = usize>) {
        let mut track = Vec::with_capacity(self.poses.len());
        for j in joints {
            track.clear();
            track.extend(self.poses.iter().map(|p| p.rotations[j]));
            if make_hemisphere_continuous(&mut track) > 0 {
                for (p, q) in self.poses.iter_mut().zip(&track) {
                    p.rotations[j] = *q;
                }
            }
        }
    }

    /// Seconds between frames.
    #[must_use]
    pub fn frame_time(&self) -> f64 {
        self.frame_time
    }

    /// Frames per second, `1 / frame_time`.
    #[must_use]
    pub fn fps(&self) -> f64 {
        1.0 / self.frame_time
    }

    /// The number of frames (at least 1).
    #[must_use]
    pub fn len(&self) -> usize {
        self.poses.len()
    }

    /// Always `false`: a motion has at least one frame.
    #[must_use]
    pub fn is_empty(&self) -> bool {
        false
    }

    /// The duration in seconds, `(frames − 1) · frame_time`.
    #[must_use]
    pub fn duration(&self) -> f64 {
        (self.poses.len() - 1) as f64 * self.frame_time
    }

    /// All poses.
    #[must_use]
    pub fn poses(&self) -> &[Pose] {
        &self.poses
    }

    /// The pose of frame `f`.
    ///
    /// # Panics
    /// If `f >= self.len()`.
    #[must_use]
    pub fn pose(&self, f: usize) -> &Pose {
        &self.poses[f]
    }

    /// All per-frame translations of translated joints, frame-major.
    #[must_use]
    pub fn translations(&self) -> &[DVec3] {
        &self.translations
    }

    /// The translations of the translated joints at frame `f` (empty for
    /// rigs without any).
    #[must_use]
    pub fn frame_translations(&self, f: usize) -> &[DVec3] {
        let k = self.translations_per_frame;
        &self.translations[f * k..(f + 1) * k]
    }

    /// Replaces every pose, keeping the translations and frame time, and
    /// restores hemisphere continuity. For editors that produce new poses.
    ///
    /// # Errors
    /// As [`Motion::new`], when the poses do not fit the skeleton.
    ///
    /// The same motion as [`Motion::new`] would build from these poses. Only
    /// the joints whose quaternion track differs from this motion's at some
    /// frame are checked, renormalised and made hemisphere-continuous: the
    /// others are this motion's tracks, which already are (an edit usually
    /// moves a few joints of many).
    pub fn with_poses(&self, skeleton: &Skeleton, mut poses: Vec<Pose>) -> Result<Motion, Error> {
        if poses.len() != self.len() {
            return Err(Error::InvalidMotion {
                frame: 0,
                what: format!("{} poses given for {} frames", poses.len(), self.len()),
            });
        }
        let nj = skeleton.len();
        if self.poses[0].len() != nj || poses.iter().any(|p| p.len() != nj) {
            // Not this motion's joints: the full check names what is wrong.
            return Motion::new(skeleton, self.frame_time, poses, self.translations.clone());
        }
        // Bitwise the same rotation is unchanged (NaN never is).
        let mut changed = vec![false; nj];
        for (p, q) in poses.iter().zip(&self.poses) {
            for ((c, a), b) in changed.iter_mut().zip(&p.rotations).zip(&q.rotations) {
                *c |= a != b;
            }
        }
        let moved: Vec<usize> = (0..nj).filter(|&j| changed[j]).collect();
        for (f, p) in poses.iter_mut().enumerate() {
            check_pose(skeleton, f, p, moved.iter().copied())?;
        }
        let mut m = Self {
            frame_time: self.frame_time,
            poses,
            translations: self.translations.clone(),
            translations_per_frame: self.translations_per_frame,
        };
        m.make_joints_hemisphere_continuous(moved.into_iter());
        Ok(m)
    }

    /// The pose at the fractional frame `t` (clamped to `[0, len − 1]`):
    /// root position interpolated linearly, joint rotations by slerp
    /// between the neighbouring frames.
    #[must_use]
    pub fn sample(&self, t: f64) -> Pose {
        let (f0, f1, u) = self.bracket(t);
        let (a, b) = (&self.poses[f0], &self.poses[f1]);
        if u == 0.0 || f0 == f1 {
            return a.clone();
        }
        Pose::new(
            a.root_position.lerp(b.root_position, u),
            a.rotations
                .iter()
                .zip(&b.rotations)
                .map(|(qa, qb)| qa.slerp(*qb, u).normalize())
                .collect(),
        )
    }

    /// The translations of the translated joints at fractional frame `t`,
    /// interpolated linearly (clamped like [`Motion::sample`]).
    #[must_use]
    pub fn sample_translations(&self, t: f64) -> Vec<DVec3> {
        if self.translations_per_frame == 0 {
            return Vec::new();
        }
        let (f0, f1, u) = self.bracket(t);
        self.frame_translations(f0)
            .iter()
            .zip(self.frame_translations(f1))
            .map(|(a, b)| a.lerp(*b, u))
            .collect()
    }

    /// The frames around fractional frame `t` (clamped to the clip, NaN
    /// as 0) and the weight of the second.
    fn bracket(&self, t: f64) -> (usize, usize, f64) {
        let last = self.poses.len() - 1;
        let t = if t.is_nan() {
            0.0
        } else {
            t.clamp(0.0, last as f64)
        };
        let f0 = (t.floor() as usize).min(last);
        (f0, (f0 + 1).min(last), t - f0 as f64)
    }

    /// Frames `range` (end exclusive) as a new motion.
    ///
    /// # Errors
    /// An argument error ([`Error::is_argument`]) when the range is empty or outside the
    /// motion.
    pub fn slice(&self, range: std::ops::Range<usize>) -> Result<Motion, Error> {
        if range.start >= range.end || range.end > self.len() {
            return Err(Error::FrameRangeOutOfRange {
                what: "frame range".into(),
                start: range.start,
                end: range.end,
                frames: self.len(),
            });
        }
        let k = self.translations_per_frame;
        Ok(Motion {
            frame_time: self.frame_time,
            poses: self.poses[range.clone()].to_vec(),
            translations: self.translations[range.start * k..range.end * k].to_vec(),
            translations_per_frame: k,
        })
    }

    /// The motion resampled to `fps` frames per second over the same
    /// duration (the last frame is the last source frame or earlier).
    ///
    /// # Errors
    /// An argument error ([`Error::is_argument`]) when `fps` is not a
    /// positive finite number, when its frame time `1 / fps` is outside what
    /// a BVH file holds ([`crate::MIN_BVH_FRAME_TIME`] to
    /// [`crate::MAX_BVH_VALUE`] seconds), or when the result would hold
    /// more than [`crate::MAX_BVH_FRAME_VALUES`] joint rotations (frames ×
    /// joints; [`Clip::resample`] also counts the channels). Checked before
    /// anything is allocated.
    pub fn resample(&self, fps: f64) -> Result<Motion, Error> {
        let (new_dt, frames) = self.resampled_frames(fps, self.poses[0].len())?;
        let scale = new_dt / self.frame_time;
        let mut poses = Vec::with_capacity(frames);
        let mut translations = Vec::with_capacity(frames * self.translations_per_frame);
        for f in 0..frames {
            let t = f as f64 * scale;
            poses.push(self.sample(t));
            translations.extend(self.sample_translations(t));
        }
        let mut m = Motion {
            frame_time: new_dt,
            poses,
            translations,
            translations_per_frame: self.translations_per_frame,
        };
        m.make_hemisphere_continuous();
        Ok(m)
    }
}

impl Motion {
    /// The frame time and frame count of resampling to `fps` with
    /// `per_frame` values a frame, checked against what a BVH file holds.
    fn resampled_frames(&self, fps: f64, per_frame: usize) -> Result<(f64, usize), Error> {
        if !(fps.is_finite() && fps > 0.0) {
            return Err(Error::out_of_range("fps", fps, "a positive number"));
        }
        let new_dt = 1.0 / fps;
        if !is_frame_time(new_dt) {
            return Err(Error::out_of_range(
                "fps",
                fps,
                format!(
                    "a rate whose frame time 1/fps is within the {MIN_BVH_FRAME_TIME:e} to \
                     {MAX_BVH_VALUE:e} s a BVH file holds (about 1e-12 to 1e12 frames per \
                     second)"
                ),
            ));
        }
        let frames = (self.duration() / new_dt + 1e-9).floor() + 1.0;
        if let Some(why) = too_many_values(frames, per_frame) {
            return Err(Error::out_of_range(
                "fps",
                fps,
                format!(
                    "a rate that keeps the clip within the {MAX_BVH_FRAME_VALUES} values \
                     (50 million) a BVH file holds: {fps} fps gives {why}"
                ),
            ));
        }
        // Below MAX_BVH_FRAME_VALUES, so the cast is exact.
        Ok((new_dt, frames as usize))
    }
}

/// A skeleton with a motion of it: what a BVH file holds.
#[derive(Clone, Debug, PartialEq)]
pub struct Clip {
    /// The figure.
    pub skeleton: Skeleton,
    /// Its motion.
    pub motion: Motion,
}

impl Clip {
    /// The clip with its motion resampled to `fps` frames per second
    /// ([`Motion::resample`]), refused before anything is allocated when
    /// frames × the larger of the channel and joint counts would exceed
    /// [`crate::MAX_BVH_FRAME_VALUES`] (what a BVH file holds).
    ///
    /// # Errors
    /// As [`Motion::resample`], counting the channels too.
    pub fn resample(&self, fps: f64) -> Result<Clip, Error> {
        self.motion
            .resampled_frames(fps, values_per_frame(&self.skeleton))?;
        Ok(Clip {
            skeleton: self.skeleton.clone(),
            motion: self.motion.resample(fps)?,
        })
    }
}

/// Checks frame `f`'s pose at the rotations of `joints`: a finite root
/// and finite rotations first, then unit quaternions (within 1e-6),
/// renormalised, an already-unit quaternion left bit for bit (an edit that
/// does not touch a frame must not change it).
fn check_pose(
    skeleton: &Skeleton,
    f: usize,
    p: &mut Pose,
    joints: impl Iterator<Item = usize> + Clone,
) -> Result<(), Error> {
    if !(p.root_position.is_finite() && joints.clone().all(|j| p.rotations[j].is_finite())) {
        return Err(Error::InvalidMotion {
            frame: f,
            what: "non-finite value in pose".into(),
        });
    }
    for j in joints {
        let q = &mut p.rotations[j];
        let n = q.length();
        if (n - 1.0).abs() > 1e-6 {
            return Err(Error::InvalidMotion {
                frame: f,
                what: format!(
                    "joint '{}' rotation is not a unit quaternion (norm {n})",
                    skeleton.joint(j).name
                ),
            });
        }
        if (n - 1.0).abs() > 4.0 * f64::EPSILON {
            *q /= n;
        }
    }
    Ok(())
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::example::example_walk;
    use glam::DQuat;

    fn same_pose(a: &Pose, b: &Pose, tol: f64) -> bool {
        quatmap::pose_distance(a, b) <= tol
    }

    #[test]
    fn sample_at_integer_frames_is_the_frame_and_between_is_slerp() {
        let clip = example_walk();
        let m = &clip.motion;
        for f in [0, 1, 17, m.len() - 1] {
            assert_eq!(&m.sample(f as f64), m.pose(f));
        }
        let (a, b) = (m.pose(10), m.pose(11));
        let mid = m.sample(10.5);
        assert!((mid.root_position - (a.root_position + b.root_position) * 0.5).length() < 1e-12);
        for ((qa, qb), qm) in a.rotations.iter().zip(&b.rotations).zip(&mid.rotations) {
            // The midpoint of a slerp is equally far from both ends.
            let da = quatmap::log(qa.conjugate() * *qm).length();
            let db = quatmap::log(qb.conjugate() * *qm).length();
            assert!((da - db).abs() < 1e-9, "{da} vs {db}");
        }
        // Clamped outside the clip.
        assert_eq!(&m.sample(-3.0), m.pose(0));
        assert_eq!(&m.sample(1e9), m.pose(m.len() - 1));
        assert_eq!(&m.sample(f64::NAN), m.pose(0));
    }

    #[test]
    fn slice_keeps_frames_and_rejects_bad_ranges() {
        let clip = example_walk();
        let m = &clip.motion;
        let s = m.slice(5..25).unwrap();
        assert_eq!(s.len(), 20);
        assert_eq!(s.pose(0), m.pose(5));
        assert_eq!(s.pose(19), m.pose(24));
        assert_eq!(s.frame_time(), m.frame_time());
        let reversed = std::ops::Range { start: 10, end: 5 };
        for bad in [3..3, reversed, 0..m.len() + 1] {
            let e = m.slice(bad.clone()).unwrap_err().to_string();
            assert!(e.contains(&format!("{}..{}", bad.start, bad.end)), "{e}");
        }
    }

    #[test]
    fn resample_to_a_divisor_rate_picks_frames_and_same_rate_is_identity() {
        let clip = example_walk();
        let m = &clip.motion; // 60 fps
        let same = m.resample(m.fps()).unwrap();
        assert_eq!(same.len(), m.len());
        for f in 0..m.len() {
            assert!(same_pose(same.pose(f), m.pose(f), 1e-12), "frame {f}");
        }
        let half = m.resample(m.fps() / 2.0).unwrap();
        assert!((half.frame_time() - 2.0 * m.frame_time()).abs() < 1e-15);
        assert_eq!(half.len(), (m.len() - 1) / 2 + 1);
        for f in 0..half.len() {
            assert!(same_pose(half.pose(f), m.pose(2 * f), 1e-9), "frame {f}");
        }
        // Upsampling puts the old frames on every other new frame.
        let double = m.resample(2.0 * m.fps()).unwrap();
        assert_eq!(double.len(), 2 * (m.len() - 1) + 1);
        for f in 0..m.len() {
            assert!(same_pose(double.pose(2 * f), m.pose(f), 1e-9), "frame {f}");
        }
        for bad in [0.0, -30.0, f64::NAN, f64::INFINITY, 1e9] {
            assert!(m.resample(bad).is_err(), "{bad}");
        }
    }

    #[test]
    fn new_validates_and_makes_tracks_hemisphere_continuous() {
        let clip = example_walk();
        let sk = &clip.skeleton;
        let mut poses: Vec<Pose> = clip.motion.poses()[..4].to_vec();
        poses[2].rotations[3] = -poses[2].rotations[3];
        let m = Motion::new(sk, 1.0 / 30.0, poses.clone(), vec![]).unwrap();
        for f in 1..m.len() {
            for j in 0..sk.len() {
                assert!(m.pose(f - 1).rotations[j].dot(m.pose(f).rotations[j]) >= 0.0);
            }
        }
        assert!(Motion::new(sk, 0.0, poses.clone(), vec![]).is_err());
        assert!(Motion::new(sk, 1.0 / 30.0, vec![], vec![]).is_err());
        let mut bad = poses.clone();
        bad[1].rotations[2] = DQuat::from_xyzw(0.0, 0.0, 0.0, 2.0);
        let e = Motion::new(sk, 1.0 / 30.0, bad, vec![])
            .unwrap_err()
            .to_string();
        assert!(
            e.contains("frame 1") && e.contains("unit quaternion"),
            "{e}"
        );
        let mut bad = poses.clone();
        bad[3].root_position.x = f64::NAN;
        assert!(
            Motion::new(sk, 1.0 / 30.0, bad, vec![])
                .unwrap_err()
                .to_string()
                .contains("frame 3")
        );
        let mut bad = poses;
        bad[0].rotations.pop();
        assert!(Motion::new(sk, 1.0 / 30.0, bad, vec![]).is_err());
    }

    #[test]
    fn with_poses_checks_only_the_changed_tracks_and_builds_what_new_builds() {
        let clip = example_walk();
        let (sk, m) = (&clip.skeleton, &clip.motion);
        let n = m.len();
        let full =
            |poses: Vec<Pose>| Motion::new(sk, m.frame_time(), poses, m.translations().to_vec());
        // Joint 3 moved at some frames (one of them to −q, one slightly off
        // unit), joint 5 flipped from frame 10 on, the root moved.
        let mut poses = m.poses().to_vec();
        let turn = DQuat::from_rotation_x(0.3);
        for p in &mut poses[4..9] {
            p.rotations[3] = turn * p.rotations[3];
        }
        poses[6].rotations[3] = -poses[6].rotations[3];
        poses[7].rotations[3] *= 1.0 + 1e-9;
        for p in &mut poses[10..] {
            p.rotations[5] = -p.rotations[5];
        }
        poses[2].root_position.y += 0.5;
        let edited = m.with_poses(sk, poses.clone()).unwrap();
        assert_eq!(edited, full(poses.clone()).unwrap());
        assert_ne!(edited.pose(6).rotations[3], poses[6].rotations[3]);
        assert_eq!(edited.pose(12).rotations[5], m.pose(12).rotations[5]);
        // Unchanged poses give the same motion back, bit for bit.
        assert_eq!(m.with_poses(sk, m.poses().to_vec()).unwrap(), *m);
        // Bad values in a changed track, and bad shapes, are errors naming
        // the frame, as from `Motion::new`.
        for (f, j, q) in [
            (7, 3, DQuat::from_xyzw(0.0, 0.0, 0.0, 2.0)),
            (n - 1, 8, DQuat::from_xyzw(f64::NAN, 0.0, 0.0, 1.0)),
        ] {
            let mut bad = poses.clone();
            bad[f].rotations[j] = q;
            let e = m.with_poses(sk, bad.clone()).unwrap_err().to_string();
            assert_eq!(e, full(bad).unwrap_err().to_string());
            assert!(e.contains(&format!("frame {f}")), "{e}");
        }
        let mut bad = poses.clone();
        bad[9].root_position.z = f64::INFINITY;
        assert!(
            m.with_poses(sk, bad)
                .unwrap_err()
                .to_string()
                .contains("frame 9")
        );
        let mut bad = poses.clone();
        bad[1].rotations.pop();
        assert_eq!(
            m.with_poses(sk, bad.clone()).unwrap_err().to_string(),
            full(bad).unwrap_err().to_string()
        );
        assert!(m.with_poses(sk, poses[1..].to_vec()).is_err());
    }
}
