//! Foot holds: the foot model's planted points turned into ankle goals
//! for the fitter, eased in and out, with every foot point kept on or
//! above the ground.
//!
//! # Rule
//!
//! Each foot has up to three points (heel = ankle joint, ball = toe
//! joint, tip = the toe's End Site; [`crate::foot_points`]), each with its
//! own contact intervals ([`crate::PointContacts`]). For every interval of
//! every point:
//!
//! 1. **Anchor.** The point's place in the edit's *free* foot trajectory
//!    (where the edit wants the foot frame by frame, before any hold: the
//!    capture's foot moved onto the new character or ground) at the
//!    interval's stillest frame — or, where other points of the foot are
//!    held by then, its place in the foot those holds give, so the anchors
//!    of one foot fit its rigid shape. Only its horizontal place is held
//!    (step 4); the height is the free foot's, lifted onto the ground.
//!    A ball hold holds the point of the toe (`ball + α·(tip − ball)`,
//!    `α` in `[−1, 1]`) that the free foot slides least while the tip is
//!    planted too, so a foot the capture turns on its toe about a point
//!    other than the ball turns about that point as captured (most holds
//!    keep the ball: each step off it costs a little).
//! 2. **Hold weight** `s(f)`: 1 through the interval, eased in over the
//!    `k` frames before it and out over the `k` after it by the smooth
//!    step `3t² − 2t³` (`k` = [`HoldOptions::ease_seconds`] at the clip's
//!    frame rate). Ramps outside the interval keep the whole detected
//!    contact held exactly, and the frames they cover are the ones where
//!    the capture's point is already (still) moving.
//! 3. **Follow.** Where a contact's points are not held (none stays still:
//!    the capture slides or spins the whole foot) the foot follows its free
//!    trajectory: every point gets its free place as a target, with the
//!    weight the holds leave, `(1 − p·max s)` times the contact's own
//!    eased weight, where `p = max_P (s_P / max s)·1/(1 + (d_P/ρ)²)` falls
//!    as even the stillest held point's free place moves away from its
//!    anchor (`d_P` that horizontal distance, `ρ` the still
//!    radius; each point counted as far as it is held, so one let go
//!    stops pinning the foot as smoothly as its hold eases out: counted
//!    in full to its last eased frame, it made the foot jump over to
//!    following, 1.1 % of the height on `cmu_max_131_01`): a foot
//!    the capture slides farther than that while planted eases over to
//!    following the slide instead of being pinned through it and
//!    catching up in the few frames after the contact.
//! 4. **Ankle goal.** At each frame with a held point the goal is the
//!    free foot `(x_f, R_f)` moved horizontally and turned about the
//!    vertical, `R = Rot_ψ·R_f`, so that its held points come nearest
//!    their anchors in the horizontal:
//!
//!    `min_{ψ, t} Σ_held λ_P w_P |h(Rot_ψ·p_P + t) − h(a_P)|² +
//!     Σ_axes |h(Rot_ψ R_f e) − h(R_f e)|²`
//!
//!    (`h(·)` the horizontal part, `p_P = x_f + R_f·u_P` the point's free
//!    place, `u_P` the point in the ankle's frame at that frame, `a_P` its
//!    anchor, `e` the ankle frame's axes scaled by the foot's size; the
//!    tip's weight `s` times one less the ball's, since the tip sits on
//!    the bending toe and only holds the foot once the ball lifts;
//!    `λ_P = r/(1 − r + 10⁻³)` with `r = s_P / max s`; the *stillness*
//!    `w_P = 1/(1 + (d_P/w)²)`, `d_P` how far the free point has moved
//!    horizontally since its anchor's frame and `w` 3 % of the still
//!    radius), in closed form (a 2-D weighted Procrustes problem). The
//!    height is the free one, lifted until no point of the foot is below
//!    its ground (the anchors' own heights do not pull the foot: a point
//!    the capture sets down a little high or low stays so, and the
//!    ground alone lifts a foot). The lift is eased like a hold: each
//!    goal is raised by the most any goal within the ease `k` frames
//!    needed, times `1 − smoothstep(Δf/(k+1))`, so a toe the capture
//!    sinks through its floor for a frame or two raises the foot smoothly
//!    rather than bumping the ankle up and down (near a straight knee
//!    the bump swung the knee several times as far: a 0.57 % pop on the
//!    ladder clip; the eased lift also took the worst terrain depths from
//!    0.62 / 0.68 % to 0.20 / 0.30 %). So the foot keeps the capture's own pitch and roll —
//!    heel strike, heel-off and toe-off roll the foot as captured, and the
//!    heel rises about a planted ball as it did — while its planted
//!    points keep their places on the ground; the stillness lets the
//!    point that moves in the capture (the heel at heel-off) give way to
//!    the one that stays, smoothly, and a foot the capture slides as a
//!    whole give way to the follow targets of step 3 (on the shared
//!    clips this rule took the worst slide beyond the capture's from 5.7
//!    to 3.6 % of the height, the worst pop from 1.6 to 1.1 % and the
//!    worst depth from 2.0 / 2.9 % (in contact / between) to 0.6 / 0.7 %,
//!    against holding the foot at 3-D anchors; docs/feet.md); all weights change smoothly, so
//!    the goal does too as points are picked up and let go.
//! 5. **Easing into the fit.** The goal is a position and an orientation
//!    constraint on the ankle (so closed-form limbs still apply), marked
//!    as a contact, with ease `max s` ([`crate::ik::Constraint::with_ease`]):
//!    where a foot lands or lifts off the fitter moves it only part of the
//!    way from the smooth motion towards the goal, so no level's
//!    displacement — nor the exact finish — steps between a held frame and
//!    the next free one.
//! 6. **Ground.** At every frame where a foot point is not held in full
//!    and comes within [`HoldOptions::ground_margin`] of its ground in the
//!    fit's input, it gets an inequality: on or above the ground
//!    (raised by its clearance). The levels meet those and the holds only
//!    to the fit's tolerance, so the holds also hand the fit its *ground
//!    finish* (`fit::ground`): after the last level, a foot still more
//!    than 0.05 % of the height below its ground is lifted onto it, the
//!    lift eased like step 4's (the built-in walk's toe-off on the
//!    terrain was 0.23 % under).

use std::ops::Range;
use std::sync::Arc;

use glam::{DQuat, DVec3};

use crate::contacts::{FootContacts, FootPointKind};
use crate::fit::FrameConstraints;
use crate::fit::ground::{FinishFoot, GroundFinish};
use crate::ik::{BodyPoint, Constraint, ConstraintKind, HeightField};
use crate::{Error, Motion, Skeleton, WorldTransform, forward_kinematics_into};

/// Options of the foot holds.
#[derive(Clone, Copy, Debug, PartialEq, serde::Serialize)]
pub struct HoldOptions {
    /// How long a hold eases in before its contact and out after it,
    /// seconds (0.1: 3 frames at 30 fps, 12 at 120 fps; at least one
    /// frame).
    pub ease_seconds: f64,
    /// A foot point not held in full gets a ground inequality where the
    /// fit's input has it less than this fraction of the character height
    /// above its ground (0.15).
    pub ground_margin: f64,
    /// Add those ground inequalities at all (on).
    pub keep_above: bool,
    /// A planted point is held over the frames of its contact where the
    /// edit's free trajectory keeps it within this fraction of the
    /// character height of its place at the contact's stillest frame
    /// (0.015), or where no other point of the foot is planted and still
    /// then: a point that turns about another one as part of the captured
    /// motion (the heel rising about the ball, the ball and tip about a
    /// planted heel, the tip about the ball) is let go there and follows
    /// the foot the still points hold; a foot the capture slides as a
    /// whole stays held until the capture has slid it about this far,
    /// then eases over to following the capture (the module's
    /// rule, steps 3 and 4).
    pub still_radius: f64,
    /// Hold planted points at anchors (on). Off, every foot follows its
    /// free trajectory through its contacts (eased in and out the same
    /// way): the feet stay exactly where the input has them, slides and
    /// all, and frames the edit does not reach are left as they are.
    pub anchor: bool,
}

impl Default for HoldOptions {
    fn default() -> Self {
        Self {
            ease_seconds: 0.1,
            ground_margin: 0.15,
            keep_above: true,
            still_radius: 0.015,
            anchor: true,
        }
    }
}

impl HoldOptions {
    /// The ease in frames at `fps`, at least 1.
    #[must_use]
    pub fn ease_frames(&self, fps: f64) -> usize {
        let k = (self.ease_seconds * fps).round();
        if k.is_finite() && k >= 1.0 {
            k as usize
        } else {
            1
        }
    }

    /// Checks the options.
    ///
    /// # Errors
    /// An argument error ([`Error::is_argument`]) for a negative or non-finite value.
    pub fn validate(&self) -> Result<(), Error> {
        for (name, v) in [
            ("ease_seconds", self.ease_seconds),
            ("ground_margin", self.ground_margin),
            ("still_radius", self.still_radius),
        ] {
            if !(v.is_finite() && v >= 0.0) {
                return Err(Error::out_of_range(
                    format!("foot hold option {name}"),
                    v,
                    "a non-negative number",
                ));
            }
        }
        Ok(())
    }
}

/// The ground a foot stands on: a flat floor or a height field.
#[derive(Clone, Debug)]
pub enum Ground {
    /// `y = height`.
    Flat(f64),
    /// `y = h(x, z)`.
    Surface(Arc<dyn HeightField>),
}

impl Ground {
    /// The ground's height under `(x, z)`.
    #[must_use]
    pub fn height(&self, x: f64, z: f64) -> f64 {
        match self {
            Ground::Flat(h) => *h,
            Ground::Surface(s) => s.height(x, z),
        }
    }

    /// The inequality keeping `point` at least `clearance` above the
    /// ground.
    ///
    /// # Errors
    /// When the numbers are not finite.
    pub fn above(&self, point: BodyPoint, clearance: f64) -> Result<Constraint, Error> {
        match self {
            Ground::Flat(h) => Constraint::new(ConstraintKind::AbovePlane {
                point,
                normal: DVec3::Y,
                distance: h + clearance,
            }),
            Ground::Surface(s) => Constraint::new(ConstraintKind::AboveSurface {
                point,
                surface: Arc::new(Raised {
                    surface: Arc::clone(s),
                    by: clearance,
                }),
            }),
        }
    }
}

/// A height field raised by a constant.
#[derive(Debug)]
pub(crate) struct Raised {
    pub(crate) surface: Arc<dyn HeightField>,
    pub(crate) by: f64,
}

impl HeightField for Raised {
    fn height(&self, x: f64, z: f64) -> f64 {
        self.surface.height(x, z) + self.by
    }
    fn gradient(&self, x: f64, z: f64) -> (f64, f64) {
        self.surface.gradient(x, z)
    }
}

/// One foot of the fit's input, as the holds need it.
pub(crate) struct FootInput<'a> {
    /// The foot's contacts (detected on the source; frames are the fit's).
    pub(crate) contacts: &'a FootContacts,
    /// The ankle joint in the fit's skeleton.
    pub(crate) ankle: usize,
    /// Per point kind (heel, ball, tip), the point in the fit's skeleton,
    /// if it has it.
    pub(crate) points: [Option<BodyPoint>; 3],
    /// Per point kind, its clearance above the ground when planted, world
    /// units of the fit's skeleton.
    pub(crate) clearance: [f64; 3],
    /// The clearances' scale at each frame (1, or the foot's scale on a
    /// character whose feet grow and shrink).
    pub(crate) clearance_scale: &'a dyn Fn(usize) -> f64,
    /// The free ankle pose at each frame (world position, rotation): where
    /// the edit wants the ankle before any hold.
    pub(crate) free: &'a dyn Fn(usize) -> (DVec3, DQuat),
    /// A point is held only over the frames of its contact where its free
    /// trajectory stays within this horizontal distance of its place at
    /// the stillest frame, world units.
    pub(crate) still_radius: f64,
    /// Hold points at anchors; off, the foot only follows its free
    /// trajectory ([`HoldOptions::anchor`]).
    pub(crate) anchor: bool,
}

/// A frame's ankle goal.
#[derive(Clone, Copy, Debug, PartialEq)]
pub(crate) struct AnkleGoal {
    pub(crate) frame: usize,
    pub(crate) position: DVec3,
    pub(crate) orientation: DQuat,
    /// `max s` over the held points, in (0, 1].
    pub(crate) ease: f64,
}

/// One hold: a point's contact interval and its anchor.
#[derive(Clone, Debug)]
struct Hold {
    kind: usize,
    /// Where on the toe the hold is, for a ball hold: the held point is
    /// `ball + along·(tip − ball)` in the ankle's frame (0 the ball itself;
    /// [`Goals::pivot`]); 0 for the other kinds.
    along: f64,
    interval: Range<usize>,
    anchor: DVec3,
    /// The free point's place at the anchor's frame.
    free_at: DVec3,
    /// The foot contact (index into [`FootContacts::foot`]) it belongs to.
    contact: Option<usize>,
}

/// The smooth step `3t² − 2t³` on `[0, 1]`.
fn smoothstep(t: f64) -> f64 {
    let t = t.clamp(0.0, 1.0);
    t * t * (3.0 - 2.0 * t)
}

/// A hold's weight at frame `f` with `k` frames of easing: 1 through the
/// interval `r`, eased in over the `k` frames before it and out over the
/// `k` after it by the smooth step `3t² − 2t³`, 0 farther (the rule of
/// the module docs, step 2; `spacetime-robot` holds its feet by it too).
#[must_use]
pub fn hold_weight(r: &Range<usize>, f: usize, k: usize) -> f64 {
    let kk = (k + 1) as f64;
    if r.contains(&f) {
        1.0
    } else if f < r.start && f + k >= r.start {
        smoothstep((k + 1 - (r.start - f)) as f64 / kk)
    } else if f >= r.end && f < r.end + k {
        smoothstep((r.end + k - f) as f64 / kk)
    } else {
        0.0
    }
}

/// The eased envelope of per-frame lifts `values` (each at least 0) with
/// `k` frames of easing, into `out` (resized to `values`' length):
/// `out(f) = max_g values(g)·(1 − smoothstep(|f − g| / (k + 1)))` over the
/// frames `g` within `k` of `f`. So `out ≥ values`, and a lift needed at
/// one frame rises and falls by the smooth step around it instead of
/// stepping in and out (the holds' lifts onto the ground, the fit's
/// ground finish and `spacetime-robot`'s base lift are eased by it).
pub fn eased_envelope(values: &[f64], k: usize, out: &mut Vec<f64>) {
    let n = values.len();
    let kk = (k + 1) as f64;
    out.clear();
    out.resize(n, 0.0);
    for (g, &l) in values.iter().enumerate() {
        if l <= 0.0 {
            continue;
        }
        for (f, o) in out
            .iter_mut()
            .enumerate()
            .take((g + k + 1).min(n))
            .skip(g.saturating_sub(k))
        {
            *o = o.max(l * (1.0 - smoothstep(f.abs_diff(g) as f64 / kk)));
        }
    }
}

/// The points of every frame in the ankle's frame, per kind, from the
/// world transforms of each frame of the fit's input.
pub(crate) fn local_points(
    worlds: &[Vec<WorldTransform>],
    ankle: usize,
    points: &[Option<BodyPoint>; 3],
) -> Vec<[Option<DVec3>; 3]> {
    worlds
        .iter()
        .map(|world| {
            let a = world[ankle];
            let inv = a.rotation_world.inverse();
            points.map(|p| {
                p.map(|p| {
                    let w = world[p.joint];
                    inv * (w.position_world + w.rotation_world * p.offset_local - a.position_world)
                })
            })
        })
        .collect()
}

/// The world transforms of every frame of `motion`.
pub(crate) fn all_worlds(skeleton: &Skeleton, motion: &Motion) -> Vec<Vec<WorldTransform>> {
    let mut world: Vec<WorldTransform> = Vec::new();
    (0..motion.len())
        .map(|f| {
            forward_kinematics_into(
                skeleton,
                motion.pose(f),
                motion.frame_translations(f),
                &mut world,
            );
            world.clone()
        })
        .collect()
}

/// The ankle goals of one foot through the clip (frames `0..n`).
pub(crate) fn ankle_goals(
    foot: &FootInput<'_>,
    local: &[[Option<DVec3>; 3]],
    ground: &Ground,
    ease: usize,
) -> Vec<AnkleGoal> {
    let n = local.len();
    let goals = Goals {
        foot,
        local,
        ground,
        ease,
        // Each frame belongs to the nearest foot contact (the frames
        // between two are split half way), and only that contact's holds
        // act there: a ramp never reaches into the next step's.
        near: nearest_interval(&foot.contacts.foot, n, ease),
    };
    let holds = goals.anchor(goals.hold_intervals());
    // Frames any contact reaches, eased ramps included.
    let mut reach: Vec<bool> = vec![false; n];
    for r in &foot.contacts.foot {
        let lo = r.start.saturating_sub(ease).min(n);
        let hi = (r.end + ease).min(n);
        reach[lo..hi].iter_mut().for_each(|v| *v = true);
    }
    let raw: Vec<(AnkleGoal, f64)> = (0..n)
        .filter(|&f| reach[f])
        .filter_map(|f| goals.at(f, &holds))
        .collect();
    ease_lifts(raw, ease)
}

/// The goals with their lifts onto the ground eased (step 4 of the
/// module's rule): each goal is raised to `L'(f) = max_g L(g)·(1 −
/// smoothstep(|f − g| / (k + 1)))` over the goals `g` within `k` frames,
/// `L(g)` the lift `g`'s placement needed. So `L' ≥ L`, no point goes
/// below the ground, and a captured foot point that sinks for a frame or
/// two (a toe poking through its floor) no longer bumps the ankle up and
/// down within them: near a straight knee such a bump of the ankle swings
/// the knee several times as far.
fn ease_lifts(raw: Vec<(AnkleGoal, f64)>, k: usize) -> Vec<AnkleGoal> {
    let n = raw.last().map_or(0, |(g, _)| g.frame + 1);
    let mut lifts = vec![0.0; n];
    for (g, l) in &raw {
        lifts[g.frame] = *l;
    }
    let mut eased = Vec::new();
    eased_envelope(&lifts, k, &mut eased);
    raw.into_iter()
        .map(|(mut goal, own)| {
            goal.position.y += eased[goal.frame].max(own) - own;
            goal
        })
        .collect()
}

/// One foot's goals through the clip: its input, every frame's foot
/// points in the ankle's frame, the ground, the ease and each frame's
/// nearest foot contact.
struct Goals<'a, 'b> {
    foot: &'b FootInput<'a>,
    local: &'b [[Option<DVec3>; 3]],
    ground: &'b Ground,
    ease: usize,
    near: Vec<Option<usize>>,
}

impl Goals<'_, '_> {
    /// Point `kind`'s place in the free foot trajectory at frame `f`.
    fn point_free(&self, f: usize, kind: usize) -> Option<DVec3> {
        self.held_free(f, kind, 0.0)
    }

    /// The point a hold of `kind` at `along` holds, in the ankle's frame at
    /// frame `f` ([`Hold::along`]).
    fn held_local(&self, f: usize, kind: usize, along: f64) -> Option<DVec3> {
        let u = self.local[f][kind]?;
        if along == 0.0 {
            return Some(u);
        }
        Some(self.local[f][2].map_or(u, |t| u + along * (t - u)))
    }

    /// That point's place in the free foot trajectory at frame `f`.
    fn held_free(&self, f: usize, kind: usize, along: f64) -> Option<DVec3> {
        let u = self.held_local(f, kind, along)?;
        let (x, r) = (self.foot.free)(f);
        Some(x + r * u)
    }

    /// Where on the toe a ball hold over `frames` with its stillest frame
    /// `a` holds the foot ([`Hold::along`]): the point `ball + α·(tip −
    /// ball)`, `α` in `[−1, 1]` in steps of 1/20, whose free place slides
    /// least over the frames where the tip is planted too (its slide the
    /// diameter of its horizontal track, as the quality report measures
    /// it), each step of `α` costing [`PIVOT_COST`] of the still radius, so
    /// the ball is kept unless another point is clearly stiller. A foot the
    /// capture turns on its toe about a point other than the ball (a
    /// boxer's pivot, the ball itself sliding 2 units the other way) then
    /// turns about that point as captured: holding the ball still instead
    /// swept the tip farther than the capture's tip went (0.96 % of the
    /// height beyond it on the boxing clip's retarget, 0.50 % now).
    fn pivot(&self, frames: &Range<usize>, a: usize) -> f64 {
        let h = |v: DVec3| glam::DVec2::new(v.x, v.z);
        let tip_planted = |f: usize| {
            self.foot
                .contacts
                .points
                .iter()
                .any(|pc| pc.kind == FootPointKind::Tip && pc.is_planted(f))
        };
        // Per frame where the tip is planted too, the free ball's and
        // tip's horizontal places.
        let places: Vec<(glam::DVec2, glam::DVec2)> = frames
            .clone()
            .filter(|&f| tip_planted(f))
            .filter_map(|f| Some((h(self.point_free(f, 1)?), h(self.point_free(f, 2)?))))
            .collect();
        if places.len() < 2 || self.local[a][2].is_none() {
            return 0.0;
        }
        // The diameter of the track of `ball + α·(tip − ball)` within 2 %:
        // the widest of its extents along 16 directions.
        let slide = |along: f64| {
            (0..16)
                .map(|k| {
                    let d = glam::DVec2::from_angle(f64::from(k) * std::f64::consts::PI / 16.0);
                    let (lo, hi) = places.iter().fold(
                        (f64::INFINITY, f64::NEG_INFINITY),
                        |(lo, hi), &(b, t)| {
                            let x = (b + along * (t - b)).dot(d);
                            (lo.min(x), hi.max(x))
                        },
                    );
                    hi - lo
                })
                .fold(0.0, f64::max)
        };
        let cost = |i: i32| {
            slide(f64::from(i) / 20.0) + PIVOT_COST * self.foot.still_radius * f64::from(i.abs())
        };
        let best = (-20..=20)
            .min_by(|&x, &y| cost(x).total_cmp(&cost(y)))
            .unwrap_or(0);
        f64::from(best) / 20.0
    }

    /// Whether point `kind`'s free place at frame `f` is within the still
    /// radius of `place`, horizontally.
    fn within(&self, f: usize, kind: usize, place: DVec3) -> bool {
        self.point_free(f, kind).is_some_and(|p| {
            let d = p - place;
            d.x.hypot(d.z) <= self.foot.still_radius
        })
    }

    /// The foot contact that holds the interval `r`.
    fn contact_of(&self, r: &Range<usize>) -> Option<usize> {
        self.foot
            .contacts
            .foot
            .iter()
            .position(|c| c.start <= r.start && r.end <= c.end)
    }

    /// The goal at frame `f` from `holds`.
    fn at(&self, f: usize, holds: &[Hold]) -> Option<(AnkleGoal, f64)> {
        let (foot, local, ground, ease, near) =
            (self.foot, self.local, self.ground, self.ease, &self.near);
        // Per kind the strongest hold at f.
        let mut held: [Option<(f64, DVec3)>; 3] = [None; 3];
        // Per kind how far its free point has moved horizontally since its
        // anchor's frame.
        let mut moved = [0.0; 3];
        // Per kind the held point in the ankle's frame.
        let mut held_local = local[f];
        for h in holds.iter().filter(|h| h.contact == near[f]) {
            let s = hold_weight(&h.interval, f, ease);
            if s > 0.0 && held[h.kind].is_none_or(|(t, _)| s > t) {
                held[h.kind] = Some((s, h.anchor));
                held_local[h.kind] = self.held_local(f, h.kind, h.along);
                moved[h.kind] = self.held_free(f, h.kind, h.along).map_or(0.0, |p| {
                    let d = p - h.free_at;
                    d.x.hypot(d.z)
                });
            }
        }
        // The tip is on the toe, which bends: while the ball is held the
        // tip adds nothing but a fight with the bend, so it counts only
        // as far as the ball is let go (toe-off on the tip).
        if let (Some((sb, _)), Some((st, a))) = (held[1], held[2]) {
            let st = st * (1.0 - sb);
            held[2] = (st > 0.0).then_some((st, a));
        }
        let held_max = held.iter().flatten().map(|h| h.0).fold(0.0, f64::max);
        // Where the contact's points are not held (none is still, or
        // between one's release and the next's hold) the foot follows its
        // free trajectory, weighted by what the holds leave.
        let in_contact = near[f].map_or(0.0, |c| hold_weight(&foot.contacts.foot[c], f, ease));
        // ... and where the held points' free places have all moved far
        // from their anchors (the capture slides the planted foot), the
        // foot eases over to following the capture, so it is not pinned
        // through the slide only to catch up when the contact ends.
        // How pinned the foot is: its stillest held point's stillness, each
        // point's counted as far as it is held (so a point let go
        // smoothly stops counting smoothly, not at its last frame).
        let pinned = held
            .iter()
            .zip(held_local)
            .zip(moved)
            .filter_map(|((h, u), d)| {
                let (s, _) = (*h)?;
                u?;
                Some(s / held_max * falloff(d, FOLLOW_WIDTH * foot.still_radius))
            })
            .reduce(f64::max)
            .unwrap_or(1.0);
        let follow = in_contact * (1.0 - held_max * pinned);
        let smax = held_max.max(follow);
        if smax <= 0.0 {
            return None;
        }
        let (x_f, r_f) = (foot.free)(f);
        let lambda = |s: f64| {
            let r = s / smax;
            r / (1.0 - r + 1e-3)
        };
        let mut targets = [(DVec3::ZERO, DVec3::ZERO, 0.0); 6];
        let mut nt = 0;
        // A held point whose free place has moved since its anchor's frame
        // (the heel rising about the ball at heel-off, a foot the capture
        // slides) weighs less, so the stiller point carries the foot and
        // the other is let go smoothly, and a foot the capture slides as a
        // whole eases over to following it.
        let width = STILLNESS_WIDTH * foot.still_radius;
        for ((h, u), d) in held.iter().zip(held_local).zip(moved) {
            if let (Some((s, a)), Some(u)) = (*h, u) {
                targets[nt] = (u, a, lambda(s) * falloff(d, width));
                nt += 1;
            }
        }
        if follow > 0.0 {
            for u in local[f].iter().flatten() {
                targets[nt] = (*u, x_f + r_f * *u, lambda(follow));
                nt += 1;
            }
        }
        let mut all = [(DVec3::ZERO, 0.0); 3];
        let mut na = 0;
        for (u, c) in local[f].iter().zip(foot.clearance) {
            if let Some(u) = *u {
                all[na] = (u, c * (foot.clearance_scale)(f));
                na += 1;
            }
        }
        // Without anchors the foot follows its free trajectory exactly
        // (the ground term would move the frames the input has below its
        // percentile ground).
        let (position, orientation, lift) = if foot.anchor {
            place_foot(x_f, r_f, &targets[..nt], &all[..na], ground)
        } else {
            let (x, r) = procrustes(x_f, r_f, &targets[..nt], &all[..na]);
            (x, r, 0.0)
        };
        let goal = AnkleGoal {
            frame: f,
            position,
            orientation,
            ease: smax.min(1.0),
        };
        Some((goal, lift))
    }

    /// Per foot point and contact interval, the frames it is held (around
    /// its stillest frame, while the free point stays near its stillest
    /// place or no other point of the foot is planted and still) and that
    /// frame:
    /// `(kind, frames, stillest)`.
    fn hold_intervals(&self) -> Vec<(usize, Range<usize>, usize)> {
        let (foot, n) = (self.foot, self.local.len());
        let point_free = |f: usize, kind: usize| self.point_free(f, kind);
        // Per point and interval: its stillest frame `a`, its place there
        // and the frames around `a` over which the free point stays within
        // the still radius of that place (its *still* frames).
        struct Still {
            kind: usize,
            interval: Range<usize>,
            a: usize,
            place: DVec3,
            still: Range<usize>,
        }
        let mut stills: Vec<Still> = Vec::new();
        for pc in foot.contacts.points.iter().filter(|_| foot.anchor) {
            let kind = pc.kind as usize;
            if foot.points[kind].is_none() {
                continue;
            }
            for r in &pc.intervals {
                let r = r.start.min(n)..r.end.min(n);
                if r.is_empty() {
                    continue;
                }
                let speed = |f: usize| {
                    let (lo, hi) = (f.saturating_sub(1).max(r.start), (f + 1).min(r.end - 1));
                    match (point_free(hi, kind), point_free(lo, kind)) {
                        (Some(a), Some(b)) => a.distance(b),
                        _ => f64::INFINITY,
                    }
                };
                let a = r
                    .clone()
                    .min_by(|&x, &y| speed(x).total_cmp(&speed(y)))
                    .unwrap_or(r.start);
                let Some(place) = point_free(a, kind) else {
                    continue;
                };
                let still = grow(&r, a, |f| self.within(f, kind, place));
                stills.push(Still {
                    kind,
                    interval: r,
                    a,
                    place,
                    still,
                });
            }
        }
        // A point is held over its still frames, and beyond them as long as
        // no other point of the foot is planted and still then: a point
        // that turns about another one as part of the captured motion (the
        // heel rising about a ball the foot pivots on, the ball and tip
        // turning about a planted heel, the tip about the ball) is let go
        // there and follows the foot the still points hold, whichever point
        // that is; a foot the capture slides as a whole stays held.
        let other_still = |kind: usize, f: usize| {
            stills
                .iter()
                .any(|s| s.kind != kind && s.still.contains(&f))
        };
        stills
            .iter()
            .map(|s| {
                let near = |f: usize| self.within(f, s.kind, s.place) || !other_still(s.kind, f);
                (s.kind, grow(&s.interval, s.a, near), s.a)
            })
            .collect()
    }

    /// Anchors, in the order the holds begin: each point at the stillest
    /// frame of each of its intervals (in the free trajectory), where the
    /// holds begun before it put it then (so a ball landing while the heel
    /// is held lands where the held foot brings it, not where the sliding
    /// capture had it).
    fn anchor(&self, mut pending: Vec<(usize, Range<usize>, usize)>) -> Vec<Hold> {
        let mut holds: Vec<Hold> = Vec::new();
        pending.sort_by_key(|(kind, r, _)| (r.start, *kind));
        for (kind, interval, a) in pending {
            let along = if kind == 1 {
                self.pivot(&interval, a)
            } else {
                0.0
            };
            let Some(u) = self.held_local(a, kind, along) else {
                continue;
            };
            let anchor = match self.at(a, &holds) {
                Some((g, _)) => g.position + g.orientation * u,
                None => match self.held_free(a, kind, along) {
                    Some(p) => p,
                    None => continue,
                },
            };
            let contact = self.contact_of(&interval);
            let free_at = self.held_free(a, kind, along).unwrap_or(anchor);
            holds.push(Hold {
                kind,
                along,
                interval,
                anchor,
                free_at,
                contact,
            });
        }
        holds
    }
}

/// `1/(1 + (d/w)²)`: 1 at `d = 0`, ½ at `d = w`; 1 for `w = 0`.
fn falloff(d: f64, w: f64) -> f64 {
    if w > 0.0 {
        1.0 / (1.0 + (d / w).powi(2))
    } else {
        1.0
    }
}

/// The frames of `r` around `a` (which is in `r`) reached from it
/// through frames where `keep` holds: `lo..hi` with `a` in it.
fn grow(r: &Range<usize>, a: usize, keep: impl Fn(usize) -> bool) -> Range<usize> {
    let mut lo = a;
    while lo > r.start && keep(lo - 1) {
        lo -= 1;
    }
    let mut hi = a + 1;
    while hi < r.end && keep(hi) {
        hi += 1;
    }
    lo..hi
}

/// The weight of the ankle's position prior `|x − x_f|²`: small, so it
/// only keeps the problem well posed (with a point held the ankle's place
/// comes from it; any more weight would turn the foot towards `x_f`).
const POSITION_PRIOR: f64 = 1e-6;

/// A held point's weight is divided by `1 + (d/w)²`, `d` the horizontal
/// distance its free place has moved since its anchor's frame and `w`
/// this fraction of the still radius ([`HoldOptions::still_radius`]).
const STILLNESS_WIDTH: f64 = 0.03;

/// What each 1/20 of the toe's length a ball hold moves off the ball costs
/// ([`Goals::pivot`]), as a fraction of the still radius.
const PIVOT_COST: f64 = 0.02;

/// The follow targets' weight is `(1 − max s·p)` times the contact's,
/// `p = max_P (s_P / max s)/(1 + (d_P/ρ)²)`, `d_P` the horizontal
/// distance held point `P`'s free place has moved since its anchor's
/// frame and `ρ` this multiple of the still radius
/// ([`HoldOptions::still_radius`]).
const FOLLOW_WIDTH: f64 = 1.0;

/// The rotation prior's points: the ankle frame's axes scaled by the
/// foot's size (its farthest point), so `Σ |R·e − R_f·e|²` pulls every
/// turn, the roll about the nearly straight heel–ball–tip line included,
/// towards the free rotation.
fn prior_axes(all: &[(DVec3, f64)]) -> [DVec3; 3] {
    let size = all
        .iter()
        .map(|(u, _)| u.length())
        .fold(0.0, f64::max)
        .max(1e-9);
    [DVec3::X * size, DVec3::Y * size, DVec3::Z * size]
}

/// The ankle pose of step 4 of the module's rule: the free foot moved
/// horizontally and turned about the vertical so that its held points
/// come nearest their anchors, then lifted until no point of the foot is
/// below its ground; with the lift.
///
/// With the held points' free places `p_i = x_f + R_f·u_i`, their anchors
/// `a_i` and weights `λ_i` (and the position prior as the pair `(x_f,
/// x_f, ε)`), writing `h(·)` for the horizontal part, `P̄`, `Ā` for the
/// weighted centroids of `h(p_i)`, `h(a_i)` and `P_i = h(p_i) − P̄`,
/// `A_i = h(a_i) − Ā`, the turn `ψ` about the vertical minimises
/// `Σ λ_i |Rot_ψ P_i − A_i|² + Σ_axes |h(Rot_ψ R_f e) − h(R_f e)|²`,
/// in closed form
/// `ψ = atan2(Σ λ_i (P_i,z A_i,x − P_i,x A_i,z), Σ λ_i P_i·A_i + 2 s²)`
/// (`s` the foot's size, the axes' prior of the module's rule);
/// then `R = Rot_ψ·R_f` and `h(x) = Rot_ψ(h(x_f) − P̄) + Ā`. The height is
/// the free one, raised by the most any point of the foot is below its
/// ground (its ground's height under it plus its clearance). The foot
/// keeps the free trajectory's pitch and roll, so the captured roll of
/// the foot (heel strike, heel-off, toe-off) stays, and held points stay
/// where they were put in the horizontal.
fn place_foot(
    x_f: DVec3,
    r_f: DQuat,
    targets: &[(DVec3, DVec3, f64)],
    all: &[(DVec3, f64)],
    ground: &Ground,
) -> (DVec3, DQuat, f64) {
    let size = all
        .iter()
        .map(|(u, _)| u.length())
        .fold(0.0, f64::max)
        .max(1e-9);
    let h = |v: DVec3| DVec3::new(v.x, 0.0, v.z);
    let mut w = POSITION_PRIOR;
    let (mut pc, mut ac) = (h(x_f) * POSITION_PRIOR, h(x_f) * POSITION_PRIOR);
    for (u, a, l) in targets {
        w += l;
        pc += h(x_f + r_f * *u) * *l;
        ac += h(*a) * *l;
    }
    let (pc, ac) = (pc / w, ac / w);
    let (mut sc, mut ss) = (2.0 * size * size, 0.0);
    for (u, a, l) in targets {
        let p = h(x_f + r_f * *u) - pc;
        let q = h(*a) - ac;
        sc += l * (p.x * q.x + p.z * q.z);
        ss += l * (p.z * q.x - p.x * q.z);
    }
    let turn = DQuat::from_rotation_y(ss.atan2(sc));
    let r = (turn * r_f).normalize();
    let mut x = turn * (h(x_f) - pc) + ac;
    x.y = x_f.y;
    // Onto the ground.
    let lift = all
        .iter()
        .map(|(u, c)| {
            let p = x + r * *u;
            ground.height(p.x, p.z) + c - p.y
        })
        .fold(0.0, f64::max);
    x.y += lift;
    (x, r, lift)
}

/// The foot without anchors ([`HoldOptions::anchor`] off): the weighted
/// Procrustes fit of the targets, in closed form. With the targets and
/// the position prior `(u = 0, x_f, ε)` as weighted pairs `(u_i, a_i,
/// w_i)`, their weighted centroids `ū`, `ā`, and `M = Σ w_i (a_i −
/// ā)(u_i − ū)ᵀ + Σ_axes (R_f e) eᵀ`, the rotation is `R = U·diag(1, 1,
/// det UVᵀ)·Vᵀ` for `M = UΣVᵀ` and `x = ā − R·ū`.
fn procrustes(
    x_f: DVec3,
    r_f: DQuat,
    targets: &[(DVec3, DVec3, f64)],
    all: &[(DVec3, f64)],
) -> (DVec3, DQuat) {
    let pairs = targets
        .iter()
        .copied()
        .chain(std::iter::once((DVec3::ZERO, x_f, POSITION_PRIOR)));
    let (mut w, mut cu, mut ca) = (0.0, DVec3::ZERO, DVec3::ZERO);
    for (u, a, l) in pairs.clone() {
        w += l;
        cu += l * u;
        ca += l * a;
    }
    let (cu, ca) = (cu / w, ca / w);
    let outer = |a: DVec3, b: DVec3| {
        nalgebra::Matrix3::new(
            a.x * b.x,
            a.x * b.y,
            a.x * b.z,
            a.y * b.x,
            a.y * b.y,
            a.y * b.z,
            a.z * b.x,
            a.z * b.y,
            a.z * b.z,
        )
    };
    let mut m = nalgebra::Matrix3::<f64>::zeros();
    for (u, a, l) in pairs {
        m += outer(a - ca, u - cu) * l;
    }
    for e in prior_axes(all) {
        m += outer(r_f * e, e);
    }
    let svd = m.svd(true, true);
    let (Some(uu), Some(vt)) = (svd.u, svd.v_t) else {
        return (ca - r_f * cu, r_f);
    };
    // nalgebra does not sort the singular values: a reflection is undone
    // on the smallest one's axis.
    let mut d = nalgebra::Matrix3::<f64>::identity();
    if (uu * vt).determinant() < 0.0 {
        let k = (0..3)
            .min_by(|&i, &j| svd.singular_values[i].total_cmp(&svd.singular_values[j]))
            .unwrap_or(2);
        d[(k, k)] = -1.0;
    }
    let rm = uu * d * vt;

    let mat = glam::DMat3::from_cols(
        DVec3::new(rm[(0, 0)], rm[(1, 0)], rm[(2, 0)]),
        DVec3::new(rm[(0, 1)], rm[(1, 1)], rm[(2, 1)]),
        DVec3::new(rm[(0, 2)], rm[(1, 2)], rm[(2, 2)]),
    );
    let mut r = DQuat::from_mat3(&mat).normalize();
    if r.dot(r_f) < 0.0 {
        r = -r;
    }
    if !r.is_finite() {
        return (ca - r_f * cu, r_f);
    }
    (ca - r * cu, r)
}

/// Adds one foot's holds and ground inequalities to `out`: the ankle
/// goals of [`ankle_goals`] as position and orientation constraints
/// (contacts, eased), and an inequality for every foot point at every
/// frame where it is not held in full and the fit's input `input_world`
/// (world positions of the fit's input, per frame) has it within
/// `margin` of its ground (none for `None`). Returns the number of held
/// frames and the frames of the foot's capture glitches (which get no
/// constraint).
pub(crate) fn add_foot_holds(
    out: &mut FrameConstraints,
    foot: &FootInput<'_>,
    local: &[[Option<DVec3>; 3]],
    input_world: &dyn Fn(usize, BodyPoint) -> DVec3,
    ground: &Ground,
    ease: usize,
    margin: Option<f64>,
) -> Result<(usize, Vec<bool>), Error> {
    let n = local.len();
    // A capture glitch of the foot (a marker swap, a synthetic first
    // frame) gets no constraint: a hold or a ground inequality there would
    // move the edit at that frame alone.
    let glitch = capture_glitches(foot, local, input_world);
    let goals: Vec<AnkleGoal> = ankle_goals(foot, local, ground, ease)
        .into_iter()
        .filter(|g| !glitch[g.frame])
        .collect();
    let mut full = glitch.clone();
    for g in &goals {
        if !(g.position.is_finite() && g.orientation.is_finite()) {
            return Err(Error::NotFinite {
                what: format!(
                    "the foot goal of joint {} at frame {} is not finite",
                    foot.ankle, g.frame
                ),
            });
        }
        out.add(
            g.frame,
            Constraint::position(BodyPoint::joint(foot.ankle), g.position)?
                .as_contact(true)
                .with_ease(g.ease)?,
        );
        out.add(
            g.frame,
            Constraint::orientation(foot.ankle, g.orientation)?
                .as_contact(true)
                .with_ease(g.ease)?,
        );
        full[g.frame] = g.ease >= 1.0;
    }
    let Some(margin) = margin else {
        return Ok((goals.len(), glitch));
    };
    for (kind, point) in foot.points.iter().enumerate() {
        let Some(point) = *point else { continue };
        let mut c = None;
        for f in (0..n).filter(|&f| !full[f]) {
            let clearance = foot.clearance[kind] * (foot.clearance_scale)(f);
            let p = input_world(f, point);
            if p.y - (ground.height(p.x, p.z) + clearance) < margin {
                // One constraint while the clearance stays the same.
                let make = match &c {
                    Some((cl, _)) => *cl != clearance,
                    None => true,
                };
                if make {
                    c = Some((clearance, ground.above(point, clearance)?));
                }
                if let Some((_, k)) = &c {
                    out.add(f, k.clone());
                }
            }
        }
    }
    Ok((goals.len(), glitch))
}

/// Frames where the fit's input has a point of `foot` off its own track,
/// in the world or in the ankle's frame ([`mark_spikes`] at half the
/// foot's length, ankle to its farthest point): a spike of at most 3
/// frames, which a captured foot shows only where its markers swap or a
/// frame is not of the take (a T-pose frame 0).
fn capture_glitches(
    foot: &FootInput<'_>,
    local: &[[Option<DVec3>; 3]],
    input_world: &dyn Fn(usize, BodyPoint) -> DVec3,
) -> Vec<bool> {
    let n = local.len();
    let mut lengths: Vec<f64> = local
        .iter()
        .filter_map(|l| l.iter().flatten().map(|u| u.length()).reduce(f64::max))
        .collect();
    let mut glitch = vec![false; n];
    let Some(size) = crate::contacts::percentile(&mut lengths, 50.0) else {
        return glitch;
    };
    let radius = 0.5 * size;
    for point in foot.points.iter().flatten() {
        let track: Vec<DVec3> = (0..n).map(|f| input_world(f, *point)).collect();
        mark_spikes(&track, radius, &mut glitch);
    }
    // In the ankle's frame too: a toe flipped over for a few frames is a
    // spike there even where the fit's input slides the whole foot (a
    // morph's scaled motion).
    for kind in 0..3 {
        if local.iter().any(|l| l[kind].is_none()) {
            continue;
        }
        let track: Vec<DVec3> = local.iter().filter_map(|l| l[kind]).collect();
        mark_spikes(&track, radius, &mut glitch);
    }
    glitch
}

/// Marks in `out` the frames where `track` is a spike of at most 3 frames
/// off an otherwise slow point: farther than `radius` from the
/// component-wise median of its positions over the 7 frames around it
/// (fewer at the ends), while the median of its steps over those frames
/// is under a quarter of `radius`. Smooth motion stays near that median
/// (the median of a monotone run is its middle), and a fast turn-about
/// (a running foot at 30 fps) has long steps.
pub(crate) fn mark_spikes(track: &[DVec3], radius: f64, out: &mut [bool]) {
    let n = track.len();
    let mut axis: Vec<f64> = Vec::with_capacity(7);
    for f in 0..n {
        let (lo, hi) = (f.saturating_sub(3), (f + 4).min(n));
        let window = &track[lo..hi];
        axis.clear();
        axis.extend(window.windows(2).map(|w| w[0].distance(w[1])));
        if axis.is_empty() {
            continue;
        }
        axis.sort_by(f64::total_cmp);
        if axis[axis.len() / 2] >= 0.25 * radius {
            continue;
        }
        let mut median = [0.0; 3];
        for (k, m) in median.iter_mut().enumerate() {
            axis.clear();
            axis.extend(window.iter().map(|p| p.to_array()[k]));
            axis.sort_by(f64::total_cmp);
            *m = axis[axis.len() / 2];
        }
        if track[f].distance(DVec3::from_array(median)) > radius {
            out[f] = true;
        }
    }
}

/// Per frame, the index of the interval of `intervals` that is nearest,
/// if it is at most `reach` frames away (0 inside it); a frame between two
/// goes to the nearer (the earlier on a tie).
#[must_use]
pub fn nearest_interval(intervals: &[Range<usize>], n: usize, reach: usize) -> Vec<Option<usize>> {
    (0..n)
        .map(|f| {
            intervals
                .iter()
                .enumerate()
                .map(|(i, r)| {
                    let d = if f < r.start {
                        r.start - f
                    } else if f >= r.end {
                        f + 1 - r.end
                    } else {
                        0
                    };
                    (d, i)
                })
                .filter(|(d, _)| *d <= reach)
                .min()
                .map(|(_, i)| i)
        })
        .collect()
}

/// A rigid placement `x ↦ to + R·(x − from)` of one foot contact.
#[derive(Clone, Copy, Debug, PartialEq)]
pub(crate) struct Placement {
    pub(crate) rotation: DQuat,
    pub(crate) from: DVec3,
    pub(crate) to: DVec3,
}

/// One foot of the fit's skeleton: its ankle, its points and their
/// clearances above the ground.
#[derive(Clone, Copy, Debug, PartialEq)]
pub(crate) struct FitFoot {
    pub(crate) ankle: usize,
    pub(crate) points: [Option<BodyPoint>; 3],
    pub(crate) clearance: [f64; 3],
}

impl FitFoot {
    /// The foot the contacts were detected on, its clearances the points'
    /// grounds above the floor.
    pub(crate) fn of_contacts(contacts: &crate::Contacts, foot: crate::Foot) -> FitFoot {
        let fc = contacts.foot(foot);
        FitFoot {
            ankle: fc.heel_joint,
            points: FootPointKind::ALL.map(|k| fc.point(k).map(|p| p.point)),
            clearance: FootPointKind::ALL.map(|k| {
                fc.point(k)
                    .map_or(0.0, |p| (p.ground - contacts.floor).max(0.0))
            }),
        }
    }
}

/// What [`add_contact_holds`] needs of an edit.
pub(crate) struct HoldProblem<'a> {
    /// The fit's input motion (its frames are the contacts' frames).
    pub(crate) motion: &'a Motion,
    /// Its world transforms at every frame ([`all_worlds`]).
    pub(crate) worlds: &'a [Vec<WorldTransform>],
    /// The contacts (detected on the source of the edit).
    pub(crate) contacts: &'a crate::Contacts,
    /// Left and right foot in the fit's skeleton.
    pub(crate) feet: [FitFoot; 2],
    /// The fit's character height.
    pub(crate) height: f64,
    /// The ground the feet stand on.
    pub(crate) ground: &'a Ground,
    /// The ankle's pose at a frame before its contact is placed (world
    /// position, rotation of the fit's ankle).
    pub(crate) ankle: &'a dyn Fn(crate::Foot, usize) -> (DVec3, DQuat),
    /// Where a foot contact (an index into [`FootContacts::foot`]) goes.
    pub(crate) placement: &'a dyn Fn(crate::Foot, usize) -> Placement,
    /// Per foot, the clearances' scale at each frame (see [`FootInput`]).
    pub(crate) clearance_scale: &'a dyn Fn(crate::Foot, usize) -> f64,
}

/// Both feet's holds (and ground inequalities) for an edit that moves
/// each foot contact (an interval of [`FootContacts::foot`]) by a rigid
/// placement: the free ankle trajectory through a contact, and the eased
/// frames around it, is `problem.ankle` placed by `problem.placement`.
/// Returns the number of frames with an ankle goal.
pub(crate) fn add_contact_holds(
    out: &mut FrameConstraints,
    problem: &HoldProblem<'_>,
    options: &HoldOptions,
) -> Result<usize, Error> {
    options.validate()?;
    let n = problem.motion.len();
    let ease = options.ease_frames(problem.motion.fps());
    let worlds = problem.worlds;
    let input_world = |f: usize, p: BodyPoint| {
        let w = worlds[f][p.joint];
        w.position_world + w.rotation_world * p.offset_local
    };
    let mut held = 0;
    let mut finish = Vec::new();
    for (foot, fit) in crate::Foot::BOTH.into_iter().zip(problem.feet) {
        let fc = problem.contacts.foot(foot);
        let near = nearest_interval(&fc.foot, n, ease);
        let free = |f: usize| {
            let (x, r) = (problem.ankle)(foot, f);
            match near[f] {
                Some(c) => {
                    let p = (problem.placement)(foot, c);
                    (p.to + p.rotation * (x - p.from), p.rotation * r)
                }
                None => (x, r),
            }
        };
        let clearance_scale = |f: usize| (problem.clearance_scale)(foot, f);
        let input = FootInput {
            contacts: fc,
            ankle: fit.ankle,
            points: fit.points,
            clearance: fit.clearance,
            clearance_scale: &clearance_scale,
            free: &free,
            still_radius: options.still_radius * problem.height,
            anchor: options.anchor,
        };
        let local = local_points(worlds, fit.ankle, &fit.points);
        let (frames, glitch) = add_foot_holds(
            out,
            &input,
            &local,
            &input_world,
            problem.ground,
            ease,
            options
                .keep_above
                .then_some(options.ground_margin * problem.height),
        )?;
        held += frames;
        finish.push(FinishFoot {
            glitch: glitch.into(),
            ankle: fit.ankle,
            points: fit
                .points
                .iter()
                .zip(fit.clearance)
                .filter_map(|(p, c)| Some(((*p)?, c)))
                .collect(),
            scale: (0..n).map(clearance_scale).collect(),
        });
    }
    if options.keep_above {
        out.set_ground_finish(GroundFinish {
            feet: finish,
            ground: problem.ground.clone(),
            ease,
        });
    }
    Ok(held)
}

/// Per frame and foot (left, right) the eased goal of a foot that follows
/// the input through its contacts ([`HoldOptions::anchor`] off): the
/// input ankle's world position and rotation, and the ease.
#[cfg(feature = "editor")] // only the editor's session uses it
pub(crate) fn follow_goals(
    worlds: &[Vec<WorldTransform>],
    contacts: &crate::Contacts,
    fps: f64,
    options: &HoldOptions,
) -> Vec<[Option<(DVec3, DQuat, f64)>; 2]> {
    let n = worlds.len();
    let ease = options.ease_frames(fps);
    let mut out = vec![[None; 2]; n];
    for (k, foot) in crate::Foot::BOTH.into_iter().enumerate() {
        let fit = FitFoot::of_contacts(contacts, foot);
        let free = |f: usize| {
            let w = worlds[f][fit.ankle];
            (w.position_world, w.rotation_world)
        };
        let input = FootInput {
            contacts: contacts.foot(foot),
            ankle: fit.ankle,
            points: fit.points,
            clearance: fit.clearance,
            clearance_scale: &|_| 1.0,
            free: &free,
            still_radius: 0.0,
            anchor: false,
        };
        let local = local_points(worlds, fit.ankle, &fit.points);
        for g in ankle_goals(&input, &local, &Ground::Flat(contacts.floor), ease) {
            out[g.frame][k] = Some((g.position, g.orientation, g.ease));
        }
    }
    out
}

/// [`add_contact_holds`] for an edit that keeps the skeleton: the feet
/// are those the contacts were detected on, and a contact's ankle before
/// its placement is the input's (`worlds`: the input's world transforms
/// at every frame, [`all_worlds`]).
pub(crate) fn add_placed_contact_holds(
    out: &mut FrameConstraints,
    motion: &Motion,
    worlds: &[Vec<WorldTransform>],
    contacts: &crate::Contacts,
    ground: &Ground,
    options: &HoldOptions,
    placement: &dyn Fn(crate::Foot, usize) -> Placement,
) -> Result<usize, Error> {
    let feet = crate::Foot::BOTH.map(|f| FitFoot::of_contacts(contacts, f));
    let ankle = |foot: crate::Foot, f: usize| {
        let w = worlds[f][feet[usize::from(foot == crate::Foot::Right)].ankle];
        (w.position_world, w.rotation_world)
    };
    add_contact_holds(
        out,
        &HoldProblem {
            motion,
            worlds,
            contacts,
            feet,
            height: contacts.height,
            ground,
            ankle: &ankle,
            placement,
            clearance_scale: &|_, _| 1.0,
        },
        options,
    )
}

#[cfg(test)]
mod tests {
    #![allow(clippy::unwrap_used, clippy::single_range_in_vec_init)]

    use super::*;

    /// A spike of up to 3 frames off a still point is marked, and nothing
    /// of a point moving fast and smoothly, turning about fast, or
    /// standing still.
    #[test]
    fn spikes_off_a_slow_track_are_marked_and_fast_motion_is_not() {
        let still = |f: usize| DVec3::new(1.0, 0.0, 0.01 * f as f64);
        let mut track: Vec<DVec3> = (0..40).map(still).collect();
        track[0] = DVec3::new(3.0, 0.5, 0.0); // a synthetic frame 0
        for p in &mut track[20..23] {
            *p += DVec3::new(0.0, -2.0, 1.0); // a marker swap, 3 frames
        }
        let mut out = vec![false; 40];
        mark_spikes(&track, 1.0, &mut out);
        let marked: Vec<usize> = (0..40).filter(|&f| out[f]).collect();
        assert_eq!(marked, vec![0, 20, 21, 22]);
        // Fast (a foot at 0.5 radius per frame) and turning about.
        let fast: Vec<DVec3> = (0..40)
            .map(|f| {
                let t = f as f64;
                DVec3::new(0.5 * t, (0.4 * t).sin(), 0.0)
            })
            .collect();
        let back: Vec<DVec3> = (0..40)
            .map(|f| DVec3::new(0.6 * (f as f64 - 20.0).abs(), 0.0, 0.0))
            .collect();
        for t in [fast, back] {
            let mut out = vec![false; 40];
            mark_spikes(&t, 1.0, &mut out);
            assert!(out.iter().all(|g| !g), "{out:?}");
        }
    }

    /// Per frame the points in the ankle's frame.
    type Local = Vec<[Option<DVec3>; 3]>;

    #[test]
    fn weights_ease_outside_the_interval() {
        let r = 10..20;
        assert_eq!(hold_weight(&r, 10, 3), 1.0);
        assert_eq!(hold_weight(&r, 19, 3), 1.0);
        assert_eq!(hold_weight(&r, 6, 3), 0.0);
        assert_eq!(hold_weight(&r, 23, 3), 0.0);
        let before: Vec<f64> = (7..10).map(|f| hold_weight(&r, f, 3)).collect();
        let after: Vec<f64> = (20..23).map(|f| hold_weight(&r, f, 3)).collect();
        assert!(before.windows(2).all(|w| w[0] < w[1]), "{before:?}");
        assert!(after.windows(2).all(|w| w[0] > w[1]), "{after:?}");
        // Symmetric ramps.
        for (a, b) in before.iter().zip(after.iter().rev()) {
            assert!((a - b).abs() < 1e-12);
        }
        assert!(before.iter().all(|&s| s > 0.0 && s < 1.0));
    }

    fn foot_input<'a>(
        contacts: &'a FootContacts,
        free: &'a dyn Fn(usize) -> (DVec3, DQuat),
    ) -> FootInput<'a> {
        FootInput {
            contacts,
            ankle: 0,
            points: [
                Some(BodyPoint::joint(0)),
                Some(BodyPoint::joint(1)),
                Some(BodyPoint::joint(2)),
            ],
            clearance: [0.08, 0.02, 0.0],
            clearance_scale: &|_| 1.0,
            free,
            still_radius: 1.0,
            anchor: true,
        }
    }

    fn contacts(heel: Vec<Range<usize>>, ball: Vec<Range<usize>>) -> FootContacts {
        let pc = |kind, joint, intervals| crate::PointContacts {
            kind,
            point: BodyPoint::joint(joint),
            ground: 0.0,
            intervals,
        };
        FootContacts {
            heel_joint: 0,
            toe: None,
            heel: heel.clone(),
            toe_intervals: ball.clone(),
            foot: heel
                .iter()
                .chain(&ball)
                .cloned()
                .reduce(|a, b| a.start.min(b.start)..a.end.max(b.end))
                .into_iter()
                .collect(),
            points: vec![
                pc(FootPointKind::Heel, 0, heel),
                pc(FootPointKind::Ball, 1, ball),
            ],
        }
    }

    /// A foot sliding forward 1 cm a frame, ankle 8 cm up, ball 15 cm
    /// ahead and 2 cm up, tip 20 cm ahead on the floor.
    fn sliding_foot(n: usize) -> (Local, impl Fn(usize) -> (DVec3, DQuat)) {
        let local = vec![
            [
                Some(DVec3::ZERO),
                Some(DVec3::new(0.0, -0.06, 0.15)),
                Some(DVec3::new(0.0, -0.08, 0.2)),
            ];
            n
        ];
        let free = |f: usize| (DVec3::new(0.0, 0.08, 0.01 * f as f64), DQuat::IDENTITY);
        (local, free)
    }

    /// A foot on its toes that the capture turns 48° about the point half
    /// way from the ball to the tip (a boxer's pivot: the ball itself
    /// slides the other way). The ball hold holds that point, so ball and
    /// tip sweep no farther than the capture's; holding the ball still
    /// swept the tip 1.4 times as far as the capture's tip went.
    #[test]
    fn a_foot_turning_about_a_point_of_its_toe_turns_about_it() {
        let n = 50;
        let (ball, tip) = (DVec3::new(0.0, -0.06, 0.15), DVec3::new(0.0, -0.08, 0.25));
        let local = vec![[Some(DVec3::ZERO), Some(ball), Some(tip)]; n];
        let pivot = 0.5 * (ball + tip);
        let turn = |f: usize| {
            let t = ((f as f64 - 10.0) / 20.0).clamp(0.0, 1.0);
            DQuat::from_rotation_y(48f64.to_radians() * smoothstep(t))
        };
        // The ankle placed so that the pivot stays at (0, ·, 0.2).
        let free = move |f: usize| {
            let r = turn(f);
            (DVec3::new(0.0, 0.08, 0.2) - r * pivot, r)
        };
        let pc = |kind, joint| crate::PointContacts {
            kind,
            point: BodyPoint::joint(joint),
            ground: 0.0,
            intervals: vec![0..n],
        };
        let c = FootContacts {
            heel_joint: 0,
            toe: None,
            heel: Vec::new(),
            toe_intervals: vec![0..n],
            foot: vec![0..n],
            points: vec![pc(FootPointKind::Ball, 1), pc(FootPointKind::Tip, 2)],
        };
        let mut foot = foot_input(&c, &free);
        foot.still_radius = 0.05;
        let goals = ankle_goals(&foot, &local, &Ground::Flat(0.0), 4);
        assert_eq!(goals.len(), n);
        let extent = |track: &[DVec3]| {
            let mut d: f64 = 0.0;
            for a in track {
                for b in track {
                    d = d.max((*a - *b).x.hypot((*a - *b).z));
                }
            }
            d
        };
        for (name, u) in [("ball", ball), ("tip", tip)] {
            let edit: Vec<DVec3> = goals
                .iter()
                .map(|g| g.position + g.orientation * u)
                .collect();
            let capture: Vec<DVec3> = (0..n).map(|f| free(f).0 + free(f).1 * u).collect();
            let (e, c) = (extent(&edit), extent(&capture));
            assert!(
                e <= c + 1e-3,
                "{name}: the edit slides {e}, the capture {c}"
            );
        }
        let held: Vec<DVec3> = goals
            .iter()
            .map(|g| g.position + g.orientation * pivot)
            .collect();
        assert!(extent(&held) < 1e-3, "the pivot slides {}", extent(&held));
    }

    /// A tip the capture sinks 1 cm below its floor for two frames of a
    /// flat contact: the foot is raised out of the ground there and eased
    /// up before and down after, not bumped up for two frames alone.
    #[test]
    fn a_toe_sunk_for_two_frames_raises_the_foot_smoothly() {
        let n = 40;
        let flat = [
            Some(DVec3::ZERO),
            Some(DVec3::new(0.0, -0.06, 0.15)),
            Some(DVec3::new(0.0, -0.08, 0.2)),
        ];
        let mut local = vec![flat; n];
        for l in &mut local[20..22] {
            l[2] = Some(DVec3::new(0.0, -0.09, 0.2));
        }
        let free = |_: usize| (DVec3::new(0.0, 0.08, 0.0), DQuat::IDENTITY);
        let c = contacts(vec![5..35], vec![5..35]);
        let foot = foot_input(&c, &free);
        let k = 4;
        let goals = ankle_goals(&foot, &local, &Ground::Flat(0.0), k);
        let y = |f: usize| goals.iter().find(|g| g.frame == f).unwrap().position.y;
        // Goals in the contact (frames 5..35) and its eased ramps.
        let lifted: Vec<f64> = (0..n)
            .map(|f| {
                if (5..35).contains(&f) {
                    y(f) - 0.08
                } else {
                    0.0
                }
            })
            .collect();
        // Out of the ground where it sinks, untouched farther than k frames.
        for f in 20..22 {
            assert!((lifted[f] - 0.01).abs() < 1e-12, "{f}: {lifted:?}");
        }
        for f in (0..20 - k).chain(22 + k..n) {
            assert!(lifted[f].abs() < 1e-12, "{f}: {lifted:?}");
        }
        // Eased: rising monotonically over the k frames before, falling
        // over the k after, and no step larger than the lift shared over
        // the ramp.
        assert!(
            lifted[20 - k - 1..=20]
                .windows(2)
                .all(|w| w[0] < w[1] || w[1] == 0.01)
        );
        assert!(
            lifted[21..=22 + k]
                .windows(2)
                .all(|w| w[0] > w[1] || w[0] == 0.01)
        );
        let step = lifted
            .windows(2)
            .map(|w| (w[1] - w[0]).abs())
            .fold(0.0, f64::max);
        assert!(step < 0.01 * 0.5, "{step}: {lifted:?}");
    }

    /// A foot the capture slides while its ball is let go and its heel
    /// held: the goal moves smoothly through the frames where the ball's
    /// hold ends (its stillness had counted in full to its last frame, so
    /// the foot jumped over to following the capture there).
    #[test]
    fn letting_a_point_go_moves_the_goal_smoothly() {
        let n = 60;
        let local = vec![
            [
                Some(DVec3::ZERO),
                Some(DVec3::new(0.0, -0.06, 0.15)),
                Some(DVec3::new(0.0, -0.08, 0.2)),
            ];
            n
        ];
        let free = |f: usize| (DVec3::new(0.0, 0.08, 0.04 * f as f64), DQuat::IDENTITY);
        let c = contacts(vec![10..50], vec![8..30]);
        let foot = foot_input(&c, &free);
        let goals = ankle_goals(&foot, &local, &Ground::Flat(0.0), 8);
        let offset = |f: usize| {
            let g = goals.iter().find(|g| g.frame == f).unwrap();
            g.position - free(f).0
        };
        // From the heel's taking over (frame 31, a step of the strongest
        // hold's handoff) through the ball's ease-out (frames 30..38) to
        // the heel's release: the foot was pinned by the ball's stillness
        // to its last eased frame and jumped 0.3 after it. (0.035 now at
        // frame 32, where the foot the capture slides turns to following
        // it: under 0.02 with the follow width at 1.25 still radii, which held
        // the boxing clip's sliding, pivoting foot too long.)
        let worst = (32..49)
            .map(|f| (offset(f) - 0.5 * (offset(f - 1) + offset(f + 1))).length())
            .fold(0.0, f64::max);
        let series: Vec<String> = (30..50)
            .map(|f| format!("{f}:{:.3}", offset(f).z))
            .collect();
        assert!(worst < 0.04, "{worst} {series:?}");
    }

    #[test]
    fn held_points_stay_put_and_ease_in() {
        let n = 40;
        let (local, free) = sliding_foot(n);
        let c = contacts(vec![10..20], vec![12..25]);
        let foot = foot_input(&c, &free);
        let goals = ankle_goals(&foot, &local, &Ground::Flat(0.0), 3);
        let at = |f: usize| goals.iter().find(|g| g.frame == f).unwrap();
        // The heel is held still through its interval while the ball is
        // not yet (frames 10, 11 are eased in for the ball).
        let a12 = at(12).position;
        for f in 12..20 {
            let g = at(f);
            assert!((g.position - a12).length() < 1e-3, "{f}: {}", g.position);
            assert_eq!(g.ease, 1.0);
        }
        // The ball stays still through its interval.
        let ball = |g: &AnkleGoal| g.position + g.orientation * local[g.frame][1].unwrap();
        let b20 = ball(at(20));
        for f in 12..25 {
            assert!((ball(at(f)) - b20).length() < 2e-3, "{f}: {}", ball(at(f)));
        }
        // Eased before the heel lands and after the ball lifts.
        assert!(at(7).ease > 0.0 && at(7).ease < at(8).ease && at(9).ease < 1.0);
        assert!(at(27).ease < at(26).ease && at(25).ease < 1.0);
        assert!(goals.iter().all(|g| g.frame >= 7 && g.frame < 28));
        // No foot point below its ground, and the goal moves smoothly: no
        // frame's change is far from its neighbours'.
        for g in &goals {
            for (k, cl) in [0.08, 0.02, 0.0].iter().enumerate() {
                let p = g.position + g.orientation * local[g.frame][k].unwrap();
                assert!(p.y >= cl - 1e-3, "frame {} point {k}: {}", g.frame, p.y);
            }
        }
        // (The capture slides this foot 0.01 per frame: as the ball eases
        // out its anchor hands the foot over to the sliding free place,
        // within a few frames.)
        for w in goals.windows(3) {
            let acc = w[0].position - 2.0 * w[1].position + w[2].position;
            assert!(acc.length() < 0.04, "frame {}: {acc}", w[1].frame);
        }
    }

    #[test]
    fn one_point_leaves_the_free_rotation() {
        let n = 20;
        let (local, _) = sliding_foot(n);
        // The heel rises (toes down about x) about the ball, which the
        // free trajectory slides along z while the ball is held.
        let free = |f: usize| {
            let r = DQuat::from_rotation_x(0.03 * f as f64);
            let ball = DVec3::new(0.0, 0.02, 0.01 * f as f64);
            (ball - r * DVec3::new(0.0, -0.06, 0.15), r)
        };
        let c = contacts(vec![], vec![0..20]);
        // (The tip's ground is out of the way: rolling toes-down about the
        // ball would push it into the floor, and the foot would be lifted.)
        let foot = FootInput {
            clearance: [0.08, 0.02, -1.0],
            ..foot_input(&c, &free)
        };
        let goals = ankle_goals(&foot, &local, &Ground::Flat(0.0), 2);
        let b0 = goals[0].position + goals[0].orientation * local[0][1].unwrap();
        for g in &goals {
            let (_, r) = free(g.frame);
            let b = g.position + g.orientation * local[g.frame][1].unwrap();
            assert!((b - b0).length() < 1e-3, "frame {}: ball {b}", g.frame);
            assert!(
                g.orientation.angle_between(r) < 0.02,
                "frame {}: {}",
                g.frame,
                g.orientation.angle_between(r)
            );
        }
    }
}
