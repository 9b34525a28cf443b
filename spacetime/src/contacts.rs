//! Foot contacts: the frame intervals in which each foot is planted,
//! found from the heights and speeds of the heel and toe in world
//! coordinates (forward kinematics), with thresholds scaled by the
//! character's height and the frame rate.

use std::ops::Range;

use glam::DVec3;
use serde::Serialize;

use crate::ik::BodyPoint;
use crate::{
    Error, HumanoidMap, LimbId, Motion, Skeleton, WorldTransform, character_height,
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
    /// A heel is not planted where its foot is pitched toe-down more than
    /// this many degrees beyond its flat pitch (the heel-to-ball line's
    /// median slope over the frames heel and ball are both planted): the
    /// foot stands on its toes, as in a kneel, however close the heel is
    /// to its ground. Default 40 (on the shared clips a planted heel's
    /// foot pitches at most 22° toe-down, a boxer's turn once 37°; the
    /// kneel of `cmu_max_131_01` 53°).
    pub toe_stand_degrees: f64,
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
            toe_stand_degrees: 40.0,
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

    /// Sets [`ContactOptions::toe_stand_degrees`].
    #[must_use]
    pub fn toe_stand_degrees(mut self, v: f64) -> Self {
        self.toe_stand_degrees = v;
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
            (
                "toe_stand_degrees",
                self.toe_stand_degrees,
                self.toe_stand_degrees > 0.0 && self.toe_stand_degrees <= 180.0,
            ),
        ];
        for (name, v, ok) in checks {
            if !(v.is_finite() && ok) {
                return Err(Error::out_of_range(
                    format!("contact option {name}"),
                    v,
                    "a finite number in its range",
                ));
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

/// One of the three points of the foot model.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Hash, Serialize)]
#[serde(rename_all = "snake_case")]
pub enum FootPointKind {
    /// The ankle joint.
    Heel,
    /// The toe joint (the ball of the foot).
    Ball,
    /// The toe's End Site, else the last joint below the toe (or the
    /// ankle's End Site on a rig without a toe joint).
    Tip,
}

impl FootPointKind {
    /// Heel, ball, tip.
    pub const ALL: [FootPointKind; 3] = [Self::Heel, Self::Ball, Self::Tip];

    /// `"heel"`, `"ball"` or `"tip"`.
    #[must_use]
    pub fn name(self) -> &'static str {
        match self {
            Self::Heel => "heel",
            Self::Ball => "ball",
            Self::Tip => "tip",
        }
    }
}

/// One foot point with its own contacts.
#[derive(Clone, Debug, PartialEq, Serialize)]
pub struct PointContacts {
    /// Heel, ball or tip.
    pub kind: FootPointKind,
    /// The point: a joint, or an End Site as an offset in its joint's
    /// frame.
    pub point: BodyPoint,
    /// The point's own ground: the height it has when planted (a low
    /// percentile of its heights), world units. Its clearance above the
    /// floor is `ground − Contacts::floor`.
    pub ground: f64,
    /// Frames where this point is planted (sorted, disjoint, end
    /// exclusive).
    pub intervals: Vec<Range<usize>>,
}

impl PointContacts {
    /// Whether the point is planted at frame `f`.
    #[must_use]
    pub fn is_planted(&self, f: usize) -> bool {
        self.intervals.iter().any(|r| r.contains(&f))
    }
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
    /// Frames where the toe point ([`FootContacts::toe`]) is planted
    /// (empty without a toe point).
    pub toe_intervals: Vec<Range<usize>>,
    /// Frames where the foot is planted: any of its points.
    pub foot: Vec<Range<usize>>,
    /// The foot model: heel, then ball and tip where the rig has them,
    /// each with its own contacts.
    pub points: Vec<PointContacts>,
}

impl FootContacts {
    /// Replaces the contacts of the point of kind `kind` by `intervals`
    /// (sorted, disjoint, end exclusive) and rebuilds the foot's own
    /// (the union), heel and toe intervals.
    ///
    /// # Errors
    /// When the rig's foot has no such point (a message naming it).
    pub fn override_point(
        &mut self,
        kind: FootPointKind,
        intervals: Vec<Range<usize>>,
    ) -> Result<(), String> {
        let Some(p) = self.points.iter_mut().find(|p| p.kind == kind) else {
            return Err(format!("the foot has no {} point", kind.name()));
        };
        p.intervals = intervals;
        let of = |k: FootPointKind| {
            self.points
                .iter()
                .find(|p| p.kind == k)
                .map(|p| p.intervals.clone())
                .unwrap_or_default()
        };
        self.heel = of(FootPointKind::Heel);
        self.toe_intervals = match self.toe {
            Some(ToePoint::Joint(_)) => of(FootPointKind::Ball),
            Some(ToePoint::EndSite(_)) => of(FootPointKind::Tip),
            None => Vec::new(),
        };
        self.foot = self
            .points
            .iter()
            .fold(Vec::new(), |acc, p| union(&acc, &p.intervals));
        Ok(())
    }

    /// The point of kind `kind`, if the rig has it.
    #[must_use]
    pub fn point(&self, kind: FootPointKind) -> Option<&PointContacts> {
        self.points.iter().find(|p| p.kind == kind)
    }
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
    /// The floor: the lowest ground of all foot points (tips included),
    /// world units.
    pub floor: f64,
    /// The number of frames of the motion.
    pub frames: usize,
}

impl Contacts {
    /// The contacts as `spacetime info --json` (and the Python package's
    /// `contacts()`) show them, joints named from `skeleton`: per foot
    /// `foot`, `heel` and `toe` intervals `[start, end)` and `points`
    /// (`kind`, `joint`, `offset`, `ground`, `clearance` above the floor,
    /// `intervals`), then `ground_heel`, `ground_toe` and `floor`.
    #[must_use]
    pub fn to_json(&self, skeleton: &crate::Skeleton) -> serde_json::Value {
        use serde_json::json;
        let name = |i: usize| skeleton.joint(i).name.clone();
        let intervals = |v: &[Range<usize>]| v.iter().map(|r| [r.start, r.end]).collect::<Vec<_>>();
        let foot = |f: Foot| {
            let fc = self.foot(f);
            let points: Vec<serde_json::Value> = fc
                .points
                .iter()
                .map(|p| {
                    json!({
                        "kind": p.kind.name(),
                        "joint": name(p.point.joint),
                        "offset": p.point.offset_local.to_array(),
                        "ground": p.ground,
                        "clearance": p.ground - self.floor,
                        "intervals": intervals(&p.intervals),
                    })
                })
                .collect();
            json!({
                "foot": intervals(&fc.foot),
                "heel": intervals(&fc.heel),
                "toe": intervals(&fc.toe_intervals),
                "points": points,
            })
        };
        json!({"left": foot(Foot::Left), "right": foot(Foot::Right),
               "ground_heel": self.ground_heel, "ground_toe": self.ground_toe,
               "floor": self.floor})
    }

    /// The contacts of `foot`.
    #[must_use]
    pub fn foot(&self, foot: Foot) -> &FootContacts {
        match foot {
            Foot::Left => &self.left,
            Foot::Right => &self.right,
        }
    }

    /// [`FootContacts::override_point`] on `foot`.
    ///
    /// # Errors
    /// As that, naming the foot.
    pub fn override_point(
        &mut self,
        foot: Foot,
        kind: FootPointKind,
        intervals: Vec<Range<usize>>,
    ) -> Result<(), String> {
        let fc = match foot {
            Foot::Left => &mut self.left,
            Foot::Right => &mut self.right,
        };
        fc.override_point(kind, intervals)
            .map_err(|e| format!("{} foot: {e}", foot.name()))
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
/// 1. **Points.** Per foot the model has three points ([`foot_points`]):
///    the *heel* (the ankle joint, the leg's lower joint), the *ball* (the
///    leg's toe joint) and the *tip* (the toe's End Site, else the last
///    joint below the toe; the ankle's End Site on a rig without a toe
///    joint). Each gets its own contacts, so heel strike (heel only), flat
///    foot (all), a pivot on the ball (ball and tip) and toe-off (tip
///    only) are distinct phases. The legacy *toe* point
///    ([`FootContacts::toe`]) is the ball, else the ankle's End Site.
/// 2. **Smoothing.** World positions are smoothed by a centred moving
///    average of [`ContactOptions::smoothing`] seconds, and speeds taken by
///    central differences of the smoothed positions (units per second).
/// 3. **Ground.** The ground height of each point kind is a low percentile
///    ([`ContactOptions::ground_percentile`]) of that point's heights over
///    both feet and all frames, so it is estimated per clip and the ankle's
///    height above the sole cancels out. The floor
///    ([`Contacts::floor`]) is the lowest of them.
/// 4. **Thresholds with hysteresis.** A point becomes planted where its
///    height above its ground is below `height_tolerance · H` and its speed
///    below `speed_tolerance · H` per second (`H` the
///    [`character_height`](crate::character_height)); it stays planted
///    while both are below `hysteresis` times those values. A heel is
///    not planted where its foot stands on its toes
///    ([`ContactOptions::toe_stand_degrees`]).
/// 5. **Clean-up.** Gaps shorter than [`ContactOptions::max_gap`] between
///    two planted intervals are closed, then intervals shorter than
///    [`ContactOptions::min_duration`] (and than 3 frames) are dropped. The
///    foot is planted where any of its points is (the union, cleaned up
///    the same way).
///
/// Intervals are frame ranges `start..end`: **inclusive start, exclusive
/// end**, in frames of the motion given.
///
/// # Errors
/// An argument error ([`Error::is_argument`]) when an option is out of range or `map`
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
        return Err(Error::out_of_range(
            "character height",
            height,
            "a positive number",
        ));
    }
    let legs = [Foot::Left, Foot::Right].map(|f| map.limb(f.leg()).copied());
    let (Some(left_leg), Some(right_leg)) = (legs[0], legs[1]) else {
        return Err(Error::missing_part(
            "legs",
            format!(
                "contact detection needs both legs; the humanoid map misses {}",
                map.missing_in_words()
            ),
        ));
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
        (heel, toe, foot_points(skeleton, heel, leg.end()))
    });

    let n = motion.len();
    let fps = motion.fps();
    let tracks = foot_tracks(skeleton, motion, &feet, options);
    let grounds = Grounds::of(&feet, &tracks, options);
    let ground_heel = grounds.heel();
    let frames_of = |secs: f64| (secs * fps).round() as usize;
    let max_gap = frames_of(options.max_gap);
    let min_len = frames_of(options.min_duration).max(MIN_CONTACT_FRAMES);
    let h_on = options.height_tolerance * height;
    let v_on = options.speed_tolerance * height;
    let planted = |track: &[DVec3], g: f64| {
        let raw = threshold(track, g, h_on, v_on, options.hysteresis, fps);
        clean(raw, max_gap, min_len)
    };
    let mut out = feet
        .iter()
        .zip(&tracks)
        .map(|((heel, toe, points), tracks)| {
            let mut points: Vec<PointContacts> = points
                .iter()
                .zip(tracks)
                .map(|((kind, point), track)| {
                    let ground = grounds.by_kind[*kind as usize].unwrap_or(ground_heel);
                    PointContacts {
                        kind: *kind,
                        point: *point,
                        ground,
                        intervals: planted(track, ground),
                    }
                })
                .collect();
            release_toe_stands(&mut points, tracks, options.toe_stand_degrees, min_len);
            foot_contacts(*heel, *toe, points, max_gap, min_len)
        });
    let (Some(left), Some(right)) = (out.next(), out.next()) else {
        return Err(Error::missing_part(
            "feet",
            "contact detection needs two feet",
        ));
    };
    let (ground_toe, floor) = (grounds.toe(&feet), grounds.floor());
    Ok(Contacts {
        left,
        right,
        height,
        ground_heel,
        ground_toe,
        floor,
        frames: n,
    })
}

/// A foot of the contact detector: its heel joint, its toe point and its
/// heel, ball and tip.
type FootSetup = (usize, Option<ToePoint>, Vec<(FootPointKind, BodyPoint)>);

/// Per foot and foot point, its world positions at every frame, smoothed
/// by a moving average over [`ContactOptions::smoothing`].
fn foot_tracks(
    skeleton: &Skeleton,
    motion: &Motion,
    feet: &[FootSetup; 2],
    options: &ContactOptions,
) -> [Vec<Vec<DVec3>>; 2] {
    let n = motion.len();
    let mut world: Vec<WorldTransform> = Vec::with_capacity(skeleton.len());
    let mut tracks: [Vec<Vec<DVec3>>; 2] = [
        vec![Vec::with_capacity(n); feet[0].2.len()],
        vec![Vec::with_capacity(n); feet[1].2.len()],
    ];
    for f in 0..n {
        forward_kinematics_into(
            skeleton,
            motion.pose(f),
            motion.frame_translations(f),
            &mut world,
        );
        for (k, (_, _, points)) in feet.iter().enumerate() {
            for (track, (_, p)) in tracks[k].iter_mut().zip(points) {
                track.push(body_point_world(&world, *p));
            }
        }
    }
    let half = (options.smoothing * motion.fps() / 2.0).round() as usize;
    tracks.map(|t| {
        t.iter()
            .map(|v| moving_average(v, half))
            .collect::<Vec<_>>()
    })
}

/// The ground of each foot point kind: a low percentile of its heights
/// over both feet and all frames (`None` for a kind neither foot has).
struct Grounds {
    by_kind: [Option<f64>; 3],
}

impl Grounds {
    fn of(feet: &[FootSetup; 2], tracks: &[Vec<Vec<DVec3>>; 2], options: &ContactOptions) -> Self {
        let ground_of = |kind: FootPointKind| {
            let mut ys: Vec<f64> = (0..2)
                .flat_map(|k| {
                    feet[k]
                        .2
                        .iter()
                        .zip(&tracks[k])
                        .filter(|((kk, _), _)| *kk == kind)
                        .flat_map(|(_, t)| t.iter().map(|p| p.y))
                })
                .collect();
            percentile(&mut ys, options.ground_percentile)
        };
        Grounds {
            by_kind: FootPointKind::ALL.map(ground_of),
        }
    }

    /// The heel's ground (0 without heels).
    fn heel(&self) -> f64 {
        self.by_kind[0].unwrap_or(0.0)
    }

    /// The ground of the toe point ([`Contacts::ground_toe`]).
    fn toe(&self, feet: &[FootSetup; 2]) -> f64 {
        feet.iter()
            .find_map(|(_, toe, _)| match toe {
                Some(ToePoint::Joint(_)) => self.by_kind[1],
                Some(ToePoint::EndSite(_)) => self.by_kind[2],
                None => None,
            })
            .unwrap_or(self.heel())
    }

    /// The floor: the lowest of the points' grounds.
    fn floor(&self) -> f64 {
        self.by_kind
            .iter()
            .flatten()
            .copied()
            .fold(self.heel(), f64::min)
    }
}

/// A foot's contacts from its points': the heel's and the toe point's
/// intervals, and the foot planted while any of its points is.
fn foot_contacts(
    heel: usize,
    toe: Option<ToePoint>,
    points: Vec<PointContacts>,
    max_gap: usize,
    min_len: usize,
) -> FootContacts {
    let of = |kind: FootPointKind| {
        points
            .iter()
            .find(|p| p.kind == kind)
            .map(|p| p.intervals.clone())
            .unwrap_or_default()
    };
    let heel_iv = of(FootPointKind::Heel);
    let toe_iv = match toe {
        Some(ToePoint::Joint(_)) => of(FootPointKind::Ball),
        Some(ToePoint::EndSite(_)) => of(FootPointKind::Tip),
        None => Vec::new(),
    };
    let all = points
        .iter()
        .fold(Vec::new(), |acc, p| union(&acc, &p.intervals));
    let foot = clean(all, max_gap, min_len);
    FootContacts {
        heel_joint: heel,
        toe,
        heel: heel_iv,
        toe_intervals: toe_iv,
        foot,
        points,
    }
}

/// No point contact is shorter than this many frames: a one- or two-frame
/// "contact" is a foot passing near the floor, and holding it would jerk
/// the leg.
const MIN_CONTACT_FRAMES: usize = 3;

/// The foot model of a leg whose ankle is `ankle` and toe joint `toe`:
/// the heel (the ankle joint), the ball (the toe joint) and the tip (the
/// toe's End Site, else the last joint of the chain below the toe; on a
/// rig without a toe joint, the ankle's End Site). Points the rig lacks
/// are left out; a tip that coincides with the ball is left out too.
#[must_use]
pub fn foot_points(
    skeleton: &Skeleton,
    ankle: usize,
    toe: Option<usize>,
) -> Vec<(FootPointKind, BodyPoint)> {
    let mut out = vec![(FootPointKind::Heel, BodyPoint::joint(ankle))];
    let tip = match toe {
        Some(t) => {
            out.push((FootPointKind::Ball, BodyPoint::joint(t)));
            // Down the first child chain to a leaf.
            let mut j = t;
            while let Some(c) = (j + 1..skeleton.len()).find(|&c| skeleton.parent(c) == Some(j)) {
                j = c;
            }
            match skeleton.joint(j).end_site {
                Some(e) => Some(BodyPoint::at(j, e)),
                None if j != t => Some(BodyPoint::joint(j)),
                None => None,
            }
        }
        None => skeleton
            .joint(ankle)
            .end_site
            .map(|e| BodyPoint::at(ankle, e)),
    };
    if let Some(tip) = tip
        && (tip.joint != toe.unwrap_or(usize::MAX) || tip.offset_local.length() > 1e-9)
    {
        out.push((FootPointKind::Tip, tip));
    }
    out
}

/// The world position of a body point.
pub(crate) fn body_point_world(world: &[WorldTransform], p: BodyPoint) -> DVec3 {
    let w = world[p.joint];
    w.position_world + w.rotation_world * p.offset_local
}

/// Centred moving average over `2·half + 1` frames, the window shrunk
/// symmetrically at the ends.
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
pub(crate) fn percentile(v: &mut [f64], p: f64) -> Option<f64> {
    if v.is_empty() {
        return None;
    }
    v.sort_by(f64::total_cmp);
    let x = p / 100.0 * (v.len() - 1) as f64;
    let i = x.floor() as usize;
    let j = (i + 1).min(v.len() - 1);
    Some(v[i] + (v[j] - v[i]) * (x - i as f64))
}

/// The heel's intervals without the frames where the foot stands on its
/// toes ([`ContactOptions::toe_stand_degrees`]): its heel-to-ball line
/// pitched toe-down more than `degrees` beyond its flat pitch, the median
/// over the frames heel and ball are both planted (the rig's own, so a
/// foot modelled with a high ankle is flat at its own slope). Pieces
/// shorter than `min_len` frames are dropped. Nothing changes on a foot
/// without a ball or with no frame where both are planted.
fn release_toe_stands(
    points: &mut [PointContacts],
    tracks: &[Vec<DVec3>],
    degrees: f64,
    min_len: usize,
) {
    let index = |kind: FootPointKind| points.iter().position(|p| p.kind == kind);
    let (Some(h), Some(b)) = (index(FootPointKind::Heel), index(FootPointKind::Ball)) else {
        return;
    };
    let (heel, ball) = (&tracks[h], &tracks[b]);
    let pitch = |f: usize| {
        let d = heel[f] - ball[f];
        d.y.atan2(d.x.hypot(d.z))
    };
    let n = heel.len().min(ball.len());
    let mut both: Vec<f64> = (0..n)
        .filter(|&f| points[h].is_planted(f) && points[b].is_planted(f))
        .map(pitch)
        .collect();
    let Some(flat) = percentile(&mut both, 50.0) else {
        return;
    };
    let limit = flat + degrees.to_radians();
    let mut kept = Vec::with_capacity(points[h].intervals.len());
    for r in &points[h].intervals {
        runs(r.start..r.end.min(n), |f, _| pitch(f) <= limit, &mut kept);
    }
    points[h].intervals = clean(kept, 0, min_len);
}

/// Appends to `out` the runs of `frames` where `on(frame, in_run)` holds
/// (`in_run`: whether the frame before is in a run), each `start..end`.
fn runs(
    frames: Range<usize>,
    mut on: impl FnMut(usize, bool) -> bool,
    out: &mut Vec<Range<usize>>,
) {
    let end = frames.end;
    let mut start = None;
    for f in frames {
        match (on(f, start.is_some()), start) {
            (true, None) => start = Some(f),
            (false, Some(s)) => {
                out.push(s..f);
                start = None;
            }
            _ => {}
        }
    }
    if let Some(s) = start {
        out.push(s..end);
    }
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
    runs(
        0..n,
        |i, planted| {
            let (h, v) = (track[i].y - ground, speed(i));
            let k = if planted { hyst } else { 1.0 };
            h < h_on * k && v < v_on * k
        },
        &mut out,
    );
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
            points: Vec::new(),
        };
        let mut c = Contacts {
            left: foot(vec![0..10, 20..30, 40..50]),
            right: foot(vec![0..5, 12..25, 32..45]),
            height: 1.0,
            ground_heel: 0.0,
            ground_toe: 0.0,
            floor: 0.0,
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
