//! Foot contacts: the frame intervals in which each foot is planted,
//! found from the heights and speeds of the heel and toe in world
//! coordinates (forward kinematics), with thresholds scaled by the
//! character's height and the frame rate.

use std::ops::Range;

use glam::{DQuat, DVec3};
use serde::Serialize;

use crate::{
    Error, HumanoidMap, LimbId, Motion, Skeleton, WorldTransform, character_height, end_site_world,
    forward_kinematics_into,
};

/// Thresholds of contact detection. Lengths are fractions of the
/// character's height `H`, speeds `H` per second and durations seconds,
/// so the defaults work at any scale and frame rate.
///
/// ```
/// use spacetime::ContactOptions;
/// let o = ContactOptions::default().height_tolerance(0.04).min_duration(0.1);
/// assert_eq!(o.height_tolerance, 0.04);
/// ```
#[derive(Clone, Copy, Debug, PartialEq, Serialize)]
pub struct ContactOptions {
    /// A point is planted below this height above its ground, as a
    /// fraction of `H`. Default 0.035 (6 cm for a 1.7 m figure).
    pub height_tolerance: f64,
    /// …and below this speed, in `H` per second. Default 0.2 (0.34 m/s
    /// for a 1.7 m figure, so a foot gliding on the floor is not planted;
    /// walking is about 0.8 `H`/s, a swinging foot
    /// up to 3 `H`/s).
    pub speed_tolerance: f64,
    /// A planted point stays planted until height or speed exceeds this
    /// factor times its tolerance. Default 1.5.
    pub hysteresis: f64,
    /// The percentile of a point's heights taken as its ground height, in
    /// percent. Default 5.
    pub ground_percentile: f64,
    /// Gaps shorter than this (seconds) between planted intervals are
    /// closed. Default 0.1.
    pub max_gap: f64,
    /// Planted intervals shorter than this (seconds) are dropped. Default
    /// 0.05.
    pub min_duration: f64,
    /// The width of the moving average applied to positions before
    /// measuring heights and speeds, in seconds. Default 0.03 (5 frames at
    /// 120 fps, none at 30 fps, where a running stance lasts only 3–5
    /// frames).
    pub smoothing: f64,
}

impl Default for ContactOptions {
    fn default() -> Self {
        Self {
            height_tolerance: 0.035,
            speed_tolerance: 0.2,
            hysteresis: 1.5,
            ground_percentile: 5.0,
            max_gap: 0.1,
            min_duration: 0.05,
            smoothing: 0.03,
        }
    }
}

impl ContactOptions {
    /// Sets [`ContactOptions::height_tolerance`].
    #[must_use]
    pub fn height_tolerance(mut self, v: f64) -> Self {
        self.height_tolerance = v;
        self
    }

    /// Sets [`ContactOptions::speed_tolerance`].
    #[must_use]
    pub fn speed_tolerance(mut self, v: f64) -> Self {
        self.speed_tolerance = v;
        self
    }

    /// Sets [`ContactOptions::hysteresis`].
    #[must_use]
    pub fn hysteresis(mut self, v: f64) -> Self {
        self.hysteresis = v;
        self
    }

    /// Sets [`ContactOptions::ground_percentile`].
    #[must_use]
    pub fn ground_percentile(mut self, v: f64) -> Self {
        self.ground_percentile = v;
        self
    }

    /// Sets [`ContactOptions::max_gap`].
    #[must_use]
    pub fn max_gap(mut self, v: f64) -> Self {
        self.max_gap = v;
        self
    }

    /// Sets [`ContactOptions::min_duration`].
    #[must_use]
    pub fn min_duration(mut self, v: f64) -> Self {
        self.min_duration = v;
        self
    }

    /// Sets [`ContactOptions::smoothing`].
    #[must_use]
    pub fn smoothing(mut self, v: f64) -> Self {
        self.smoothing = v;
        self
    }

    fn validate(&self) -> Result<(), Error> {
        let checks = [
            (
                "height_tolerance",
                self.height_tolerance,
                self.height_tolerance > 0.0,
            ),
            (
                "speed_tolerance",
                self.speed_tolerance,
                self.speed_tolerance > 0.0,
            ),
            ("hysteresis", self.hysteresis, self.hysteresis >= 1.0),
            (
                "ground_percentile",
                self.ground_percentile,
                (0.0..=100.0).contains(&self.ground_percentile),
            ),
            ("max_gap", self.max_gap, self.max_gap >= 0.0),
            ("min_duration", self.min_duration, self.min_duration >= 0.0),
            ("smoothing", self.smoothing, self.smoothing >= 0.0),
        ];
        for (name, v, ok) in checks {
            if !(v.is_finite() && ok) {
                return Err(Error::InvalidArgument(format!(
                    "contact option {name} = {v} is out of range"
                )));
            }
        }
        Ok(())
    }
}

/// A foot.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Hash, Serialize)]
#[serde(rename_all = "snake_case")]
pub enum Foot {
    /// The left foot.
    Left,
    /// The right foot.
    Right,
}

impl Foot {
    /// Both feet, left first.
    pub const BOTH: [Foot; 2] = [Foot::Left, Foot::Right];

    /// `"left"` or `"right"`.
    #[must_use]
    pub fn name(self) -> &'static str {
        match self {
            Foot::Left => "left",
            Foot::Right => "right",
        }
    }

    /// The other foot.
    #[must_use]
    pub fn other(self) -> Foot {
        match self {
            Foot::Left => Foot::Right,
            Foot::Right => Foot::Left,
        }
    }

    /// The leg this foot ends.
    #[must_use]
    pub fn leg(self) -> LimbId {
        match self {
            Foot::Left => LimbId::LeftLeg,
            Foot::Right => LimbId::RightLeg,
        }
    }
}

/// Which point of a foot serves as its toe.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Serialize)]
#[serde(rename_all = "snake_case")]
pub enum ToePoint {
    /// The toe joint (index).
    Joint(usize),
    /// The End Site of the ankle joint (index of the ankle).
    EndSite(usize),
}

/// The contacts of one foot. Intervals are sorted, disjoint frame ranges,
/// inclusive start and exclusive end.
#[derive(Clone, Debug, PartialEq, Serialize)]
pub struct FootContacts {
    /// The ankle joint, the foot's heel point.
    pub heel_joint: usize,
    /// The foot's toe point, `None` where the rig has neither a toe joint
    /// nor an End Site on the ankle.
    pub toe: Option<ToePoint>,
    /// Frames where the heel (ankle) is planted.
    pub heel: Vec<Range<usize>>,
    /// Frames where the toe is planted (empty without a toe point).
    pub toe_intervals: Vec<Range<usize>>,
    /// Frames where the foot is planted: heel or toe.
    pub foot: Vec<Range<usize>>,
}

/// Foot contacts of both feet of a clip, with the quantities they were
/// found from.
#[derive(Clone, Debug, PartialEq, Serialize)]
pub struct Contacts {
    /// The left foot.
    pub left: FootContacts,
    /// The right foot.
    pub right: FootContacts,
    /// The character height `H` the thresholds were scaled by.
    pub height: f64,
    /// The estimated ground height of the heel (ankle joint) points, in
    /// world units.
    pub ground_heel: f64,
    /// The estimated ground height of the toe points (`ground_heel` where
    /// there are none).
    pub ground_toe: f64,
    /// The number of frames of the motion.
    pub frames: usize,
}

impl Contacts {
    /// The contacts of `foot`.
    #[must_use]
    pub fn foot(&self, foot: Foot) -> &FootContacts {
        match foot {
            Foot::Left => &self.left,
            Foot::Right => &self.right,
        }
    }

    /// Whether `foot` is planted at frame `f`.
    #[must_use]
    pub fn is_planted(&self, foot: Foot, f: usize) -> bool {
        self.foot(foot).foot.iter().any(|r| r.contains(&f))
    }

    /// The places where the feet do not alternate: `(foot, i)` where
    /// between the start of `foot`'s contact `i` (inclusive) and that of
    /// its contact `i + 1` (exclusive) no contact of the other foot
    /// starts. Empty for a walk or run in which left and right contacts
    /// alternate (double-support overlaps are fine).
    #[must_use]
    pub fn alternation_faults(&self) -> Vec<(Foot, usize)> {
        let mut out = Vec::new();
        for foot in Foot::BOTH {
            let own = &self.foot(foot).foot;
            let other = &self.foot(foot.other()).foot;
            for (i, w) in own.windows(2).enumerate() {
                let between = other
                    .iter()
                    .any(|r| r.start >= w[0].start && r.start < w[1].start);
                if !between {
                    out.push((foot, i));
                }
            }
        }
        out
    }
}

/// Detects the foot contacts of `motion`. The character height is measured
/// with [`character_height`](crate::character_height)`(skeleton, Some(motion))`.
///
/// # Method
///
/// 1. **Points.** Per foot, the *heel* is the ankle joint (the leg's lower
///    joint) and the *toe* is the leg's toe joint, or where the rig has
///    none the ankle's End Site. A rig with neither has only a heel.
/// 2. **Smoothing.** World positions are smoothed by a centred moving
///    average of [`ContactOptions::smoothing`] seconds, and speeds taken by
///    central differences of the smoothed positions (units per second).
/// 3. **Ground.** The ground height of each point kind is a low percentile
///    ([`ContactOptions::ground_percentile`]) of that point's heights over
///    both feet and all frames, so it is estimated per clip and the ankle's
///    height above the sole cancels out.
/// 4. **Thresholds with hysteresis.** A point becomes planted where its
///    height above its ground is below `height_tolerance · H` and its speed
///    below `speed_tolerance · H` per second (`H` the
///    [`character_height`](crate::character_height)); it stays planted
///    while both are below `hysteresis` times those values.
/// 5. **Clean-up.** Gaps shorter than [`ContactOptions::max_gap`] between
///    two planted intervals are closed, then intervals shorter than
///    [`ContactOptions::min_duration`] are dropped. The foot is planted
///    where its heel or its toe is (the union, cleaned up the same way).
///
/// Intervals are frame ranges `start..end`: **inclusive start, exclusive
/// end**, in frames of the motion given.
///
/// # Errors
/// [`Error::InvalidArgument`] when an option is out of range or `map`
/// lacks a leg.
///
/// # Panics
/// If `motion` is not a motion of `skeleton` (pose length differs).
pub fn detect_contacts(
    skeleton: &Skeleton,
    motion: &Motion,
    map: &HumanoidMap,
    options: &ContactOptions,
) -> Result<Contacts, Error> {
    detect_contacts_with_height(
        skeleton,
        motion,
        map,
        character_height(skeleton, Some(motion)),
        options,
    )
}

/// [`detect_contacts`] with the character height `height` given (in the
/// clip's units), for callers that measured it once.
///
/// # Errors
/// As [`detect_contacts`], and when `height` is not a positive number.
///
/// # Panics
/// If `motion` is not a motion of `skeleton`.
pub fn detect_contacts_with_height(
    skeleton: &Skeleton,
    motion: &Motion,
    map: &HumanoidMap,
    height: f64,
    options: &ContactOptions,
) -> Result<Contacts, Error> {
    options.validate()?;
    if !(height.is_finite() && height > 0.0) {
        return Err(Error::InvalidArgument(format!(
            "character height {height} is not a positive number"
        )));
    }
    let legs = [Foot::Left, Foot::Right].map(|f| map.limb(f.leg()).copied());
    let (Some(left_leg), Some(right_leg)) = (legs[0], legs[1]) else {
        return Err(Error::InvalidArgument(format!(
            "contact detection needs both legs; the humanoid map misses {:?}",
            map.missing()
        )));
    };
    let feet = [left_leg, right_leg].map(|leg| {
        let heel = leg.lower();
        let toe = match leg.end() {
            Some(t) => Some(ToePoint::Joint(t)),
            None => skeleton
                .joint(heel)
                .end_site
                .map(|_| ToePoint::EndSite(heel)),
        };
        (heel, toe)
    });

    // World positions of the four points at every frame.
    let n = motion.len();
    let mut world: Vec<WorldTransform> = Vec::with_capacity(skeleton.len());
    let mut heel_pos = [Vec::with_capacity(n), Vec::with_capacity(n)];
    let mut toe_pos = [Vec::with_capacity(n), Vec::with_capacity(n)];
    for f in 0..n {
        forward_kinematics_into(
            skeleton,
            motion.pose(f),
            motion.frame_translations(f),
            &mut world,
        );
        for (k, (heel, toe)) in feet.iter().enumerate() {
            heel_pos[k].push(world[*heel].position_world);
            if let Some(t) = toe {
                let p = match *t {
                    ToePoint::Joint(j) => world[j].position_world,
                    ToePoint::EndSite(j) => {
                        end_site_world(skeleton, &world, j).unwrap_or(world[j].position_world)
                    }
                };
                toe_pos[k].push(p);
            }
        }
    }
    let fps = motion.fps();
    let half = (options.smoothing * fps / 2.0).round() as usize;
    let smooth = |v: &Vec<DVec3>| moving_average(v, half);
    let heel_pos = heel_pos.map(|v| smooth(&v));
    let toe_pos = toe_pos.map(|v| smooth(&v));

    let ground = |tracks: &[Vec<DVec3>; 2]| {
        let mut ys: Vec<f64> = tracks.iter().flatten().map(|p| p.y).collect();
        percentile(&mut ys, options.ground_percentile)
    };
    let ground_heel = ground(&heel_pos).unwrap_or(0.0);
    let ground_toe = ground(&toe_pos).unwrap_or(ground_heel);

    let frames_of = |secs: f64| (secs * fps).round() as usize;
    let max_gap = frames_of(options.max_gap);
    let min_len = frames_of(options.min_duration).max(1);
    let h_on = options.height_tolerance * height;
    let v_on = options.speed_tolerance * height;
    let planted = |track: &[DVec3], g: f64| {
        let raw = threshold(track, g, h_on, v_on, options.hysteresis, fps);
        clean(raw, max_gap, min_len)
    };
    let mut out = feet.iter().enumerate().map(|(k, (heel, toe))| {
        let heel_iv = planted(&heel_pos[k], ground_heel);
        let toe_iv = if toe.is_some() {
            planted(&toe_pos[k], ground_toe)
        } else {
            Vec::new()
        };
        let foot = clean(union(&heel_iv, &toe_iv), max_gap, min_len);
        FootContacts {
            heel_joint: *heel,
            toe: *toe,
            heel: heel_iv,
            toe_intervals: toe_iv,
            foot,
        }
    });
    let (Some(left), Some(right)) = (out.next(), out.next()) else {
        return Err(Error::InvalidArgument(
            "contact detection needs two feet".into(),
        ));
    };
    Ok(Contacts {
        left,
        right,
        height,
        ground_heel,
        ground_toe,
        frames: n,
    })
}

/// Centred moving average over `2·half + 1` frames, the window shrunk
/// symmetrically at the ends.
/// The toe point of `toe` as an offset in the ankle's frame, when it is
/// rigid with the ankle: the ankle's End Site, or a toe joint whose parent
/// is the ankle (its offset). `None` otherwise.
pub(crate) fn toe_offset(
    skeleton: &Skeleton,
    ankle: usize,
    toe: Option<ToePoint>,
) -> Option<DVec3> {
    match toe? {
        ToePoint::Joint(t) if skeleton.parent(t) == Some(ankle) => Some(skeleton.joint(t).offset),
        ToePoint::Joint(_) => None,
        ToePoint::EndSite(a) if a == ankle => skeleton.joint(a).end_site,
        ToePoint::EndSite(_) => None,
    }
}

/// Ankle goals through one contact `r` of a foot that keep its heel, then
/// its toe, where they land: no sliding.
///
/// `goal(f)` is the ankle's position and world orientation the edit wants
/// at frame `f` (the source's, moved onto the new character or ground); it
/// may slide, as captured feet do. The *anchor* frame `a` is the frame of
/// the contact where the foot is stillest (the least sum of the ankle's and
/// the toe's speeds in the goals), among its flat frames (heel and toe
/// both planted) if it has any, else among its heel frames, else all. With
/// `A, R_a = goal(a)` and the toe point `T = A + R_a·o` (`o` = `toe`, the
/// toe in the ankle's frame), the goals are
///
/// * orientation: the goal's own `R_f` at every frame (the foot keeps its
///   roll from heel strike to toe off);
/// * position: `A` up to the anchor (the heel pivots), `T − R_f·o` after
///   it (the toe pivots while the heel lifts).
///
/// The two agree at `a`, so the goals are as continuous as `goal`; the
/// ankle stays at `A` until the anchor and the toe at `T` after it.
/// Without a rigid toe point the ankle stays at `A` throughout. Returns
/// `(frame, position, orientation)` for every frame of `r`.
pub(crate) fn anchored_ankle_goals(
    fc: &FootContacts,
    r: Range<usize>,
    toe: Option<DVec3>,
    goal: impl Fn(usize) -> (DVec3, DQuat),
) -> Vec<(usize, DVec3, DQuat)> {
    if r.is_empty() {
        return Vec::new();
    }
    let goals: Vec<(DVec3, DQuat)> = r.clone().map(&goal).collect();
    let o = toe.unwrap_or(DVec3::ZERO);
    let at = |f: usize| goals[f - r.start];
    let toe_at = |f: usize| at(f).0 + at(f).1 * o;
    let speed = |f: usize| {
        let (lo, hi) = (f.saturating_sub(1).max(r.start), (f + 1).min(r.end - 1));
        (at(hi).0 - at(lo).0).length() + (toe_at(hi) - toe_at(lo)).length()
    };
    let in_any = |v: &[Range<usize>], f: usize| v.iter().any(|x| x.contains(&f));
    let heel = |f: usize| in_any(&fc.heel, f);
    let toe_down = |f: usize| toe.is_some() && in_any(&fc.toe_intervals, f);
    let flat: Vec<usize> = r.clone().filter(|&f| heel(f) && toe_down(f)).collect();
    let heels: Vec<usize> = r.clone().filter(|&f| heel(f)).collect();
    let all: Vec<usize> = r.clone().collect();
    let candidates = [flat, heels, all]
        .into_iter()
        .find(|v| !v.is_empty())
        .unwrap_or_default();
    let a = candidates
        .iter()
        .copied()
        .min_by(|&x, &y| speed(x).total_cmp(&speed(y)))
        .unwrap_or(r.start);
    let (anchor, r_a) = at(a);
    let toe_anchor = anchor + r_a * o;
    r.clone()
        .map(|f| {
            let (_, r_f) = at(f);
            let pos = if toe.is_some() && f > a {
                toe_anchor - r_f * o
            } else {
                anchor
            };
            (f, pos, r_f)
        })
        .collect()
}

fn moving_average(v: &[DVec3], half: usize) -> Vec<DVec3> {
    if half == 0 {
        return v.to_vec();
    }
    let n = v.len();
    (0..n)
        .map(|i| {
            let h = half.min(i).min(n - 1 - i);
            let s: DVec3 = v[i - h..=i + h].iter().copied().sum();
            s / (2 * h + 1) as f64
        })
        .collect()
}

/// The `p`-th percentile (0–100) by linear interpolation between order
/// statistics; `None` for no values. NaN never occurs (FK of a validated
/// motion is finite) and sorts last.
fn percentile(v: &mut [f64], p: f64) -> Option<f64> {
    if v.is_empty() {
        return None;
    }
    v.sort_by(f64::total_cmp);
    let x = p / 100.0 * (v.len() - 1) as f64;
    let i = x.floor() as usize;
    let j = (i + 1).min(v.len() - 1);
    Some(v[i] + (v[j] - v[i]) * (x - i as f64))
}

/// Planted frames by height and speed thresholds with hysteresis.
fn threshold(
    track: &[DVec3],
    ground: f64,
    h_on: f64,
    v_on: f64,
    hyst: f64,
    fps: f64,
) -> Vec<Range<usize>> {
    let n = track.len();
    let speed = |i: usize| {
        if n < 2 {
            return 0.0;
        }
        let (a, b) = (i.saturating_sub(1), (i + 1).min(n - 1));
        track[b].distance(track[a]) * fps / (b - a) as f64
    };
    let mut out = Vec::new();
    let mut start = None;
    for (i, p) in track.iter().enumerate() {
        let h = p.y - ground;
        let v = speed(i);
        let on = match start {
            None => h < h_on && v < v_on,
            Some(_) => h < h_on * hyst && v < v_on * hyst,
        };
        match (on, start) {
            (true, None) => start = Some(i),
            (false, Some(s)) => {
                out.push(s..i);
                start = None;
            }
            _ => {}
        }
    }
    if let Some(s) = start {
        out.push(s..n);
    }
    out
}

/// Closes gaps shorter than `max_gap` frames, then drops intervals
/// shorter than `min_len` frames.
fn clean(v: Vec<Range<usize>>, max_gap: usize, min_len: usize) -> Vec<Range<usize>> {
    let mut merged: Vec<Range<usize>> = Vec::with_capacity(v.len());
    for r in v {
        match merged.last_mut() {
            Some(last) if r.start <= last.end + max_gap => last.end = last.end.max(r.end),
            _ => merged.push(r),
        }
    }
    merged.retain(|r| r.end - r.start >= min_len);
    merged
}

/// The union of two sorted lists of disjoint ranges.
fn union(a: &[Range<usize>], b: &[Range<usize>]) -> Vec<Range<usize>> {
    let mut all: Vec<Range<usize>> = a.iter().chain(b).cloned().collect();
    all.sort_by_key(|r| r.start);
    clean(all, 0, 0)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn clean_merges_gaps_and_drops_short() {
        let v = vec![0..5, 6..10, 20..21, 30..40];
        assert_eq!(clean(v.clone(), 1, 2), vec![0..10, 30..40]);
        assert_eq!(clean(v, 0, 1), vec![0..5, 6..10, 20..21, 30..40]);
        assert_eq!(union(&[0..3, 10..12], &[2..6, 12..13]), vec![0..6, 10..13]);
    }

    #[test]
    fn percentile_interpolates() {
        let mut v = vec![3.0, 1.0, 2.0, 4.0, 5.0];
        assert_eq!(percentile(&mut v, 0.0), Some(1.0));
        assert_eq!(percentile(&mut v, 50.0), Some(3.0));
        assert_eq!(percentile(&mut v, 100.0), Some(5.0));
        assert_eq!(percentile(&mut v, 12.5), Some(1.5));
        assert_eq!(percentile(&mut [], 5.0), None);
    }

    #[test]
    fn threshold_has_hysteresis() {
        // Height 0, 0.5, 1.2, 0.5, 2 with on = 1 and off = 1.5: frames 0–3
        // are planted (1.2 < 1.5 keeps it), frame 4 is not.
        let track: Vec<DVec3> = [0.0, 0.5, 1.2, 0.5, 2.0]
            .iter()
            .map(|&y| DVec3::new(0.0, y, 0.0))
            .collect();
        assert_eq!(threshold(&track, 0.0, 1.0, 1e9, 1.5, 1.0), vec![0..4]);
        // Starting above `on` but below `off` does not plant.
        let track: Vec<DVec3> = [1.2, 0.5]
            .iter()
            .map(|&y| DVec3::new(0.0, y, 0.0))
            .collect();
        assert_eq!(threshold(&track, 0.0, 1.0, 1e9, 1.5, 1.0), vec![1..2]);
    }

    #[test]
    fn moving_average_keeps_lines() {
        let v: Vec<DVec3> = (0..6).map(|i| DVec3::splat(i as f64)).collect();
        assert_eq!(moving_average(&v, 2), v);
    }

    #[test]
    fn alternation_faults_found() {
        let foot = |iv: Vec<Range<usize>>| FootContacts {
            heel_joint: 0,
            toe: None,
            heel: iv.clone(),
            toe_intervals: Vec::new(),
            foot: iv,
        };
        let mut c = Contacts {
            left: foot(vec![0..10, 20..30, 40..50]),
            right: foot(vec![0..5, 12..25, 32..45]),
            height: 1.0,
            ground_heel: 0.0,
            ground_toe: 0.0,
            frames: 50,
        };
        assert!(
            c.alternation_faults().is_empty(),
            "{:?}",
            c.alternation_faults()
        );
        c.right = foot(vec![0..5, 45..48]);
        assert_eq!(c.alternation_faults(), vec![(Foot::Left, 1)]);
    }

    #[test]
    fn bad_options_rejected() {
        assert!(ContactOptions::default().validate().is_ok());
        assert!(
            ContactOptions::default()
                .hysteresis(0.5)
                .validate()
                .is_err()
        );
        assert!(
            ContactOptions::default()
                .height_tolerance(f64::NAN)
                .validate()
                .is_err()
        );
    }
}
