//! Character morphing (Sec. 6, Figure 5(d)): bone lengths that change over
//! time, with the stride kept and the feet planted.
//!
//! # Method
//!
//! 1. **Scale curves.** Each body part ([`BodyPart`]) has a [`ScaleCurve`]:
//!    keys `(frame, scale)` joined by cubic Hermite segments with
//!    Catmull-Rom tangents at interior keys and zero slope at the first
//!    and last key (constant outside the keys). A joint's scale at frame
//!    `f` is the product of the curves of every part it belongs to.
//! 2. **Time-varying skeleton.** A BVH file has one fixed skeleton, so the
//!    scaled joints get `Xposition Yposition Zposition` channels in the
//!    output skeleton (placed before their rotation channels) and the
//!    motion carries their per-frame local translations
//!    (`s_j(f) · OFFSET_j`, [`Skeleton::translated_joints`],
//!    [`Motion::frame_translations`]); the OFFSET written is frame 0's.
//!    `End Site` offsets stay as in the input (a BVH End Site has no
//!    channels). The bones below each ankle (the foot) keep the scale they
//!    have at the middle of each of the foot's contacts through the whole
//!    contact and catch up with the curve while the foot is in the air
//!    (`g(f)`: held at its mid-contact value, eased between contacts): a planted foot that grew would
//!    push its ball away from its held heel (3.4 % of the height on
//!    `accad_f1_A05_pick_up_box` with legs 1.0 → 1.3 → 0.85).
//! 3. **Travel.** The leg scale `s(f)` (legs × all) scales the height of
//!    the body's carrier above the floor and its horizontal velocity:
//!    `r'(f) = r'(f−1) + s(f − ½)·(r(f) − r(f−1))`. The carrier is the
//!    root, or, where the root stands still for the whole clip and the
//!    pelvis is a child of it with position channels (the Bandai rig), the
//!    pelvis's world position (its translation is rewritten; the "all"
//!    curve does not scale it again; the fit then keeps the still root's
//!    rotation stiff, and what it still moves the root by is carried by
//!    the travel joint's channels instead, [`TravelJoint::carry`], so the
//!    root stays exactly where it was).
//! 4. **Stride.** The foot contacts of the input
//!    ([`detect_contacts_with_height`], default options; a foot is planted
//!    while any of its heel, ball and tip is) become footprints: `P_c` the
//!    ankle's mean position over contact `c`, `m_c` its mid frame,
//!    `s_c = s(m_c)`. The first footprint of each foot is placed around the
//!    new carrier position, `Q_0 = r'(m_0) + s_0·(P_0 − r(m_0))`, the next
//!    ones by the scaled stride, `Q_{c+1} = Q_c + s̄_c·(P_{c+1} − P_c)`
//!    (horizontally), with `s̄_c` the leg scale averaged over the carrier's
//!    travel from `m_c` to `m_{c+1}`,
//!    `s̄ = Σ_f s(f − ½)·|Δr(f)| / Σ_f |Δr(f)|` (`s(m_{c+1})` if it did not
//!    travel): each stride is the original one times the leg scale of the
//!    time the body travelled it, as the carrier's is, so the footprints
//!    and the carrier stay together even where the scale changes during a
//!    long contact (a stop).
//! 5. **Feet.** Through each contact, and the eased frames around it, the
//!    foot's free trajectory is the input ankle scaled by the foot's
//!    scale `g(f)` about `P_c` and placed at `Q_c` (its height above the
//!    floor scaled by `g(f)` too), with the input's rotation, shifted
//!    where the foot rolls on a tip the morph cannot scale (an End Site)
//!    so that the tip rolls about its own scaled place (`tip_roll`);
//!    each foot point is then held through its own contacts, eased in and out,
//!    every point kept above the floor by its clearance times `g(f)`
//!    ([`crate::feet`]), so the heel rises and the foot rolls over its
//!    ball as captured.
//! 6. **Fit.** [`fit_motion`] edits the scaled motion to meet them.

use std::ops::Range;

use glam::DVec3;
use quatmap::Pose;

use crate::feet::{FitFoot, Ground, HoldOptions, HoldProblem, Placement, add_contact_holds};
use crate::fit::{FitOptions, FitReport, FrameConstraints, fit_motion};
use crate::ik::{HumanoidLimitOptions, Rigidity, limits_for};
use crate::{
    Channel, Clip, ContactOptions, Error, Foot, HumanoidMap, LimbId, Motion, Skeleton, TravelJoint,
    WorldTransform, character_height, detect_contacts_with_height,
};

/// A part of the body whose bones a [`ScaleCurve`] scales.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum BodyPart {
    /// Both legs below the hip joints (thigh, shin, foot); also the root's
    /// height and horizontal travel, so the stride scales.
    Legs,
    /// Both arms below the shoulder joints.
    Arms,
    /// The spine joints and the neck joint's offset.
    Spine,
    /// The head joint's offset and everything below it.
    Head,
    /// Every bone (and, like [`BodyPart::Legs`], the root's travel).
    All,
}

impl BodyPart {
    /// The name used in `--keys` specifications.
    #[must_use]
    pub fn name(self) -> &'static str {
        match self {
            BodyPart::Legs => "legs",
            BodyPart::Arms => "arms",
            BodyPart::Spine => "spine",
            BodyPart::Head => "head",
            BodyPart::All => "all",
        }
    }

    /// The part named `name` (`legs`, `arms`, `spine`, `head`, `all`).
    #[must_use]
    pub fn from_name(name: &str) -> Option<BodyPart> {
        [
            BodyPart::Legs,
            BodyPart::Arms,
            BodyPart::Spine,
            BodyPart::Head,
            BodyPart::All,
        ]
        .into_iter()
        .find(|p| p.name() == name)
    }
}

/// A scale factor over time: keys `(frame, scale)` with strictly
/// increasing frames and positive finite scales, interpolated by cubic
/// Hermite segments (Catmull-Rom tangents inside, zero slope at the end
/// keys), constant before the first and after the last key.
#[derive(Clone, Debug, PartialEq)]
pub struct ScaleCurve {
    keys: Vec<(f64, f64)>,
}

impl ScaleCurve {
    /// A curve through `keys`.
    ///
    /// # Errors
    /// An argument error ([`Error::is_argument`]) naming the key when there is none, a
    /// value is not finite, a scale is not positive or frames do not
    /// increase.
    pub fn new(keys: Vec<(f64, f64)>) -> Result<ScaleCurve, Error> {
        if keys.is_empty() {
            return Err(Error::Empty {
                what: "a scale curve needs a key".into(),
            });
        }
        for (i, &(f, s)) in keys.iter().enumerate() {
            if !(f.is_finite() && f >= 0.0) {
                return Err(Error::out_of_range(
                    format!("scale key {i} ({f}:{s}): the frame"),
                    f,
                    "a non-negative number",
                ));
            }
            if !(s.is_finite() && s > 0.0) {
                return Err(Error::out_of_range(
                    format!("scale key {i} ({f}:{s}): the scale"),
                    s,
                    "a positive number",
                ));
            }
            if i > 0 && f <= keys[i - 1].0 {
                return Err(Error::Syntax {
                    text: format!("{f}:{s}"),
                    what: format!(
                        "scale key {i} ({f}:{s}): frames must increase (previous key at frame {})",
                        keys[i - 1].0
                    ),
                });
            }
        }
        Ok(ScaleCurve { keys })
    }

    /// A constant scale.
    ///
    /// # Errors
    /// When `s` is not a positive number.
    pub fn constant(s: f64) -> Result<ScaleCurve, Error> {
        ScaleCurve::new(vec![(0.0, s)])
    }

    /// The keys.
    #[must_use]
    pub fn keys(&self) -> &[(f64, f64)] {
        &self.keys
    }

    /// The scale at (fractional) frame `t`. Always positive: a Catmull-Rom
    /// overshoot is clamped to a tenth of the smallest key.
    #[must_use]
    pub fn at(&self, t: f64) -> f64 {
        let k = &self.keys;
        let n = k.len();
        if n == 1 || t <= k[0].0 {
            return k[0].1;
        }
        if t >= k[n - 1].0 {
            return k[n - 1].1;
        }
        let i = k
            .partition_point(|&(f, _)| f <= t)
            .saturating_sub(1)
            .min(n - 2);
        let (f0, s0) = k[i];
        let (f1, s1) = k[i + 1];
        let slope = |j: usize| -> f64 {
            if j == 0 || j == n - 1 {
                0.0
            } else {
                (k[j + 1].1 - k[j - 1].1) / (k[j + 1].0 - k[j - 1].0)
            }
        };
        let dt = f1 - f0;
        let (m0, m1) = (slope(i) * dt, slope(i + 1) * dt);
        let u = (t - f0) / dt;
        let (u2, u3) = (u * u, u * u * u);
        let v = (2.0 * u3 - 3.0 * u2 + 1.0) * s0
            + (u3 - 2.0 * u2 + u) * m0
            + (-2.0 * u3 + 3.0 * u2) * s1
            + (u3 - u2) * m1;
        let floor = 0.1 * k.iter().map(|p| p.1).fold(f64::INFINITY, f64::min);
        v.max(floor)
    }
}

/// Parses a key specification `PART=FRAME:SCALE,FRAME:SCALE,…`, e.g.
/// `legs=0:1.0,100:1.5,200:0.8`.
///
/// # Errors
/// An argument error ([`Error::is_argument`]) naming the bad part or key.
pub fn parse_scale_keys(spec: &str) -> Result<(BodyPart, ScaleCurve), Error> {
    let bad = |what: String| Error::Syntax {
        text: spec.to_string(),
        what: format!("scale keys '{spec}': {what}"),
    };
    let (part, list) = spec
        .split_once('=')
        .ok_or_else(|| bad("expected PART=FRAME:SCALE,… (e.g. legs=0:1.0,100:1.5)".into()))?;
    let part = part.trim();
    let part = BodyPart::from_name(part).ok_or_else(|| {
        bad(format!(
            "unknown body part '{part}' (expected legs, arms, spine, head or all)"
        ))
    })?;
    let mut keys = Vec::new();
    for key in list.split(',') {
        let key = key.trim();
        let (f, s) = key
            .split_once(':')
            .ok_or_else(|| bad(format!("bad key '{key}': expected FRAME:SCALE")))?;
        let f: f64 = f.trim().parse().map_err(|_| {
            bad(format!(
                "bad key '{key}': frame '{}' is not a number",
                f.trim()
            ))
        })?;
        let s: f64 = s.trim().parse().map_err(|_| {
            bad(format!(
                "bad key '{key}': scale '{}' is not a number",
                s.trim()
            ))
        })?;
        if !(f.is_finite() && f >= 0.0) {
            return Err(bad(format!(
                "bad key '{key}': the frame must be a non-negative number"
            )));
        }
        if !(s.is_finite() && s > 0.0) {
            return Err(bad(format!(
                "bad key '{key}': the scale must be a positive number"
            )));
        }
        if let Some(&(pf, _)) = keys.last()
            && f <= pf
        {
            return Err(bad(format!(
                "bad key '{key}': frames must increase (previous key at frame {pf})"
            )));
        }
        keys.push((f, s));
    }
    Ok((part, ScaleCurve::new(keys).map_err(|e| bad(e.to_string()))?))
}

/// Options of [`morph`].
#[derive(Clone, Debug)]
pub struct MorphOptions {
    /// The scale curves, per body part (a part listed twice: the curves
    /// multiply).
    pub curves: Vec<(BodyPart, ScaleCurve)>,
    /// The fitter's options (default: the paper's 4 levels, 16 frames per
    /// knot at the coarsest; no exact finish, which brought back one-frame
    /// pops: see [`crate::apps::retarget::RetargetOptions::fit`]).
    pub fit: FitOptions,
    /// Contact detection on the input.
    pub contacts: ContactOptions,
    /// How the feet are held ([`crate::feet`]): each foot point through its
    /// own contacts, eased in and out, every point kept above the floor.
    pub holds: HoldOptions,
    /// The joint limits of the fit: the humanoid limits measured on the
    /// input clip ([`humanoid_limits`](crate::ik::humanoid_limits),
    /// default options; the morph changes lengths, not rotations, and
    /// keeps every joint's frame); `None`: no limits.
    pub limits: Option<HumanoidLimitOptions>,
}

impl Default for MorphOptions {
    fn default() -> Self {
        Self {
            curves: Vec::new(),
            fit: FitOptions::default(),
            contacts: ContactOptions::default(),
            holds: HoldOptions::default(),
            limits: Some(HumanoidLimitOptions::default()),
        }
    }
}

impl MorphOptions {
    /// Adds a scale curve for `part`.
    #[must_use]
    pub fn curve(mut self, part: BodyPart, curve: ScaleCurve) -> Self {
        self.curves.push((part, curve));
        self
    }

    /// Sets the fitter's options.
    #[must_use]
    pub fn fit(mut self, fit: FitOptions) -> Self {
        self.fit = fit;
        self
    }

    /// Sets the joint limits (`None`: none).
    #[must_use]
    pub fn limits(mut self, limits: Option<HumanoidLimitOptions>) -> Self {
        self.limits = limits;
        self
    }
}

/// The joints whose OFFSET a part scales.
fn part_joints(sk: &Skeleton, map: &HumanoidMap, part: BodyPart) -> Result<Vec<usize>, Error> {
    let below = |top: usize, inclusive: bool| -> Vec<usize> {
        (1..sk.len())
            .filter(|&j| (inclusive || j != top) && sk.is_ancestor_or_self(top, j))
            .collect()
    };
    let missing = |what: &str| {
        Error::missing_part(
            what,
            format!(
                "cannot morph the {}: the skeleton has no recognisable {what}",
                part.name()
            ),
        )
    };
    Ok(match part {
        BodyPart::All => (1..sk.len()).collect(),
        BodyPart::Legs | BodyPart::Arms => {
            let ids: [LimbId; 2] = if part == BodyPart::Legs {
                [LimbId::LeftLeg, LimbId::RightLeg]
            } else {
                [LimbId::LeftArm, LimbId::RightArm]
            };
            let mut v = Vec::new();
            for id in ids {
                let limb = map.limb(id).ok_or_else(|| missing(id.name()))?;
                v.extend(below(limb.upper(), false));
            }
            v
        }
        BodyPart::Spine => {
            if map.spine().is_empty() {
                return Err(missing("spine"));
            }
            let mut v = map.spine().to_vec();
            v.extend(map.neck());
            v
        }
        BodyPart::Head => below(map.head().ok_or_else(|| missing("head"))?, true),
    })
}

/// Morphs `clip`: bone lengths scaled over time by `options.curves`, the
/// stride scaled with the legs and the heel contacts kept planted (see the
/// module docs for the method and the output skeleton's layout).
///
/// Returns the morphed clip (a skeleton with position channels on every
/// scaled joint) and the fitter's report, with errors in % of the input's
/// character height.
///
/// # Errors
/// An argument error ([`Error::is_argument`]) when no curve is given, the skeleton lacks a
/// part a curve names or its legs, or the fit fails.
pub fn morph(clip: &Clip, options: &MorphOptions) -> Result<(Clip, FitReport), Error> {
    let (sk, m) = (&clip.skeleton, &clip.motion);
    if options.curves.is_empty() {
        return Err(Error::Empty {
            what: "morph needs at least one scale curve".into(),
        });
    }
    let map = options.fit.humanoid_map(sk);
    for id in [LimbId::LeftLeg, LimbId::RightLeg] {
        if map.limb(id).is_none() {
            return Err(Error::missing_part(
                id.name(),
                format!(
                    "cannot morph: the skeleton has no recognisable {}",
                    id.name()
                ),
            ));
        }
    }
    // 3. (first) the joint that carries the travel; 1. the scale curves.
    let carrier = Carrier::of(sk, m, map.pelvis());
    let curves = Curves::new(sk, &map, options, &carrier)?;
    // Contacts and floor of the input.
    let h = character_height(sk, Some(m));
    let travel_joint = TravelJoint::detect(sk, m, h);
    let contacts = detect_contacts_with_height(sk, m, &map, h, &options.contacts)?;
    let floor = contacts.floor;
    let mut curves = curves;
    curves.freeze_feet(sk, &contacts, m.len());
    // 3. The travel: scaled height above the floor and horizontal velocity.
    let new_travel = carrier.scaled_travel(m, &curves, floor);
    // 2. The time-varying skeleton and the scaled motion.
    let (out_sk, scaled_motion) = scaled_motion(sk, m, &carrier, &curves, &new_travel)?;
    // 4. The footprints, chained by the scaled stride; 5. the feet held.
    let input = Input {
        m,
        worlds: crate::feet::all_worlds(sk, m),
        contacts: &contacts,
        h,
        floor,
    };
    let ease = options.holds.ease_frames(m.fps());
    let prints = Footprints::place(&input, &carrier, &curves, &new_travel, ease);
    let constraints = hold_feet(
        &input,
        (&out_sk, &scaled_motion),
        &prints,
        &curves,
        &options.holds,
    )?;
    // 6. The fit.
    let mut fit = options.fit.clone();
    if carrier.k.is_some() && fit.rigidity.is_none() {
        // A still root that only holds the rig: keep its rotation (the
        // pelvis turns instead), the root translation as stiff as the
        // fitter's default.
        let mut r = Rigidity::for_skeleton(&out_sk);
        r.set(0, 40.0)?;
        r.set(1, 1e4)?;
        fit = fit.rigidity(r);
    }
    let limits = limits_for(sk, m, &map, options.limits.as_ref())?;
    let (fitted, report) = fit_motion(&out_sk, &scaled_motion, &constraints, &limits, h, &fit)?;
    let fitted = travel_joint.carry(&out_sk, &fitted)?;
    Ok((
        Clip {
            skeleton: out_sk,
            motion: fitted,
        },
        report,
    ))
}

/// Step 3's carrier of the travel: the root, or the pelvis where the root
/// stands still and the pelvis has position channels (Bandai).
struct Carrier {
    /// The pelvis's index among the translated joints when it carries.
    k: Option<usize>,
    pelvis: usize,
    /// The root's pose at frame 0.
    p0: DVec3,
    q0: glam::DQuat,
}

impl Carrier {
    fn of(sk: &Skeleton, m: &Motion, pelvis: usize) -> Carrier {
        let root_static = m.poses().iter().all(|p| {
            p.root_position.distance(m.pose(0).root_position) < 1e-9
                && p.rotations[0].dot(m.pose(0).rotations[0]).abs() > 1.0 - 1e-12
        });
        let k = sk
            .translated_joints()
            .iter()
            .position(|&t| t == pelvis)
            .filter(|_| root_static && sk.parent(pelvis) == Some(0));
        Carrier {
            k,
            pelvis,
            p0: m.pose(0).root_position,
            q0: m.pose(0).rotations[0],
        }
    }

    /// The carrier's world position at frame `f` of the input.
    fn travel(&self, m: &Motion, f: usize) -> DVec3 {
        match self.k {
            Some(k) => self.p0 + self.q0 * m.frame_translations(f)[k],
            None => m.pose(f).root_position,
        }
    }

    /// `r'(f)`: the carrier's height above the floor scaled by `s(f)` and
    /// its horizontal velocity by `s(f − ½)` (world coordinates).
    fn scaled_travel(&self, m: &Motion, curves: &Curves<'_>, floor: f64) -> Vec<DVec3> {
        let n = m.len();
        let mut new_travel = Vec::with_capacity(n);
        let mut prev = DVec3::ZERO;
        for f in 0..n {
            let p = self.travel(m, f);
            let r = if f == 0 {
                DVec3::new(p.x, 0.0, p.z)
            } else {
                let d = p - self.travel(m, f - 1);
                prev + curves.leg(f as f64 - 0.5) * DVec3::new(d.x, 0.0, d.z)
            };
            prev = r;
            new_travel.push(DVec3::new(
                r.x,
                floor + curves.leg(f as f64) * (p.y - floor),
                r.z,
            ));
        }
        new_travel
    }
}

/// Step 1: per joint the curves that scale it, and the leg scale `s(f)`
/// for the travel and the stride; after [`Curves::freeze_feet`], the
/// scale of each foot's bones per frame.
struct Curves<'a> {
    joint: Vec<Vec<&'a ScaleCurve>>,
    leg: Vec<&'a ScaleCurve>,
    /// Per joint below an ankle, its scale at every frame, held still
    /// through the foot's contacts.
    frozen: Vec<Option<Vec<f64>>>,
    /// Per foot (left, right), the foot's scale `g(f)` at every frame.
    foot: [Vec<f64>; 2],
}

impl<'a> Curves<'a> {
    fn new(
        sk: &Skeleton,
        map: &HumanoidMap,
        options: &'a MorphOptions,
        carrier: &Carrier,
    ) -> Result<Self, Error> {
        let mut joint: Vec<Vec<&ScaleCurve>> = vec![Vec::new(); sk.len()];
        let mut leg: Vec<&ScaleCurve> = Vec::new();
        for (part, curve) in &options.curves {
            for j in part_joints(sk, map, *part)? {
                if carrier.k.is_none() || j != carrier.pelvis {
                    joint[j].push(curve);
                }
            }
            if matches!(part, BodyPart::Legs | BodyPart::All) {
                leg.push(curve);
            }
        }
        Ok(Curves {
            frozen: vec![None; joint.len()],
            joint,
            leg,
            foot: [Vec::new(), Vec::new()],
        })
    }

    /// Holds the scale of each foot's bones (the joints below its ankle)
    /// still through the foot's contacts: a planted foot that grew would
    /// slide its ball away from its heel. Over contact `c` the scale is
    /// the value at its mid frame, `v_c`; between contacts it is the
    /// curve's plus a correction eased from the end of one contact to the
    /// start of the next, `g(f) = p(f) + (1 − w)·(v_c − p(e_c)) +
    /// w·(v_{c+1} − p(b_{c+1}))` with `w` the smooth step over the gap,
    /// so the foot catches up while it is in the air ([`frozen_scale`]).
    fn freeze_feet(&mut self, sk: &Skeleton, contacts: &crate::Contacts, n: usize) {
        for (k, foot) in Foot::BOTH.into_iter().enumerate() {
            let fc = contacts.foot(foot);
            let ankle = fc.heel_joint;
            for j in 1..sk.len() {
                if j != ankle && sk.is_ancestor_or_self(ankle, j) && !self.joint[j].is_empty() {
                    let curves = &self.joint[j];
                    self.frozen[j] = Some(frozen_scale(
                        |f| Self::product(curves, f as f64),
                        &fc.foot,
                        n,
                    ));
                }
            }
            let leg = &self.leg;
            self.foot[k] = frozen_scale(|f| Self::product(leg, f as f64), &fc.foot, n);
        }
    }

    /// Foot `k`'s scale at frame `f` (the leg scale before
    /// [`Curves::freeze_feet`]).
    fn of_foot(&self, k: usize, f: usize) -> f64 {
        self.foot[k]
            .get(f)
            .copied()
            .unwrap_or_else(|| self.leg(f as f64))
    }

    /// The product of `curves` at time `t` (frames).
    fn product(curves: &[&ScaleCurve], t: f64) -> f64 {
        curves.iter().map(|c| c.at(t)).product::<f64>()
    }

    /// Joint `j`'s scale at frame `f`.
    fn of_joint(&self, j: usize, f: usize) -> f64 {
        match &self.frozen[j] {
            Some(v) if f < v.len() => v[f],
            _ => Self::product(&self.joint[j], f as f64),
        }
    }

    /// The leg scale `s(t)`.
    fn leg(&self, t: f64) -> f64 {
        Self::product(&self.leg, t)
    }
}

/// `p(f)` for `f` in `0..n`, held at `p(mid)` through each interval of
/// `contacts` and eased between them (see [`Curves::freeze_feet`]).
fn frozen_scale(p: impl Fn(usize) -> f64, contacts: &[Range<usize>], n: usize) -> Vec<f64> {
    let mut g: Vec<f64> = (0..n).map(&p).collect();
    let held: Vec<(usize, usize, f64)> = contacts
        .iter()
        .map(|r| (r.start.min(n), r.end.min(n)))
        .filter(|(a, b)| a < b)
        .map(|(a, b)| (a, b - 1, p((a + b - 1) / 2)))
        .collect();
    let Some((&(first, _, v0), &(_, last, vl))) = held.first().zip(held.last()) else {
        return g;
    };
    for (f, x) in g.iter_mut().enumerate().take(first) {
        *x = p(f) + v0 - p(first);
    }
    for (f, x) in g.iter_mut().enumerate().skip(last + 1) {
        *x = p(f) + vl - p(last);
    }
    for w in held.windows(2) {
        let ((_, e, va), (b, _, vb)) = (w[0], w[1]);
        let (da, db) = (va - p(e), vb - p(b));
        for (f, x) in g.iter_mut().enumerate().take(b).skip(e + 1) {
            let t = (f - e) as f64 / (b - e) as f64;
            let s = t * t * (3.0 - 2.0 * t);
            *x = p(f) + (1.0 - s) * da + s * db;
        }
    }
    for &(a, e, v) in &held {
        for x in &mut g[a..=e] {
            *x = v;
        }
    }
    g
}

/// Step 2: the output skeleton (position channels on every scaled joint,
/// frame 0's OFFSETs) and the scaled motion, its carrier on the scaled
/// travel.
fn scaled_motion(
    sk: &Skeleton,
    m: &Motion,
    carrier: &Carrier,
    curves: &Curves<'_>,
    new_travel: &[DVec3],
) -> Result<(Skeleton, Motion), Error> {
    let n = m.len();
    let scaled: Vec<bool> = curves.joint.iter().map(|c| !c.is_empty()).collect();
    let old_translated = sk.translated_joints();
    let mut joints = sk.joints().to_vec();
    for (j, joint) in joints.iter_mut().enumerate().skip(1) {
        if scaled[j] && !joint.has_position_channels() {
            let mut ch = vec![Channel::Xposition, Channel::Yposition, Channel::Zposition];
            ch.extend(joint.channels.iter().copied());
            joint.channels = ch;
        }
    }
    let mut out_sk = Skeleton::new(joints)?;
    let new_translated = out_sk.translated_joints().to_vec();
    let local = |f: usize, j: usize| -> DVec3 {
        if carrier.k.is_some() && j == carrier.pelvis {
            return carrier.q0.inverse() * (new_travel[f] - carrier.p0);
        }
        match old_translated.iter().position(|&t| t == j) {
            Some(k) => m.frame_translations(f)[k],
            None => sk.joint(j).offset,
        }
    };
    let mut translations = Vec::with_capacity(n * new_translated.len());
    for f in 0..n {
        for &j in &new_translated {
            translations.push(local(f, j) * curves.of_joint(j, f));
        }
    }
    for &j in &new_translated {
        out_sk.set_offset(j, local(0, j) * curves.of_joint(j, 0))?;
    }
    let mut poses: Vec<Pose> = m.poses().to_vec();
    if carrier.k.is_none() {
        for (pose, r) in poses.iter_mut().zip(new_travel) {
            pose.root_position = *r;
        }
    }
    let motion = Motion::new(&out_sk, m.frame_time(), poses, translations)?;
    Ok((out_sk, motion))
}

/// Step 4: per foot and contact its footprint `(P_c, Q_c)` (horizontal),
/// and per frame the contact whose free trajectory it follows.
struct Footprints {
    prints: [Vec<(DVec3, DVec3)>; 2],
    nears: [Vec<Option<usize>>; 2],
}

impl Footprints {
    fn place(
        input: &Input<'_>,
        carrier: &Carrier,
        curves: &Curves<'_>,
        new_travel: &[DVec3],
        ease: usize,
    ) -> Footprints {
        let Input {
            m,
            worlds: ref worlds_in,
            contacts,
            h,
            ..
        } = *input;
        let n = m.len();
        let root_h: Vec<DVec3> = new_travel
            .iter()
            .map(|r| DVec3::new(r.x, 0.0, r.z))
            .collect();
        // `w[f]` and `ws[f]`: the carrier's horizontal travel up to frame
        // f, unscaled and scaled by s(f − ½) per frame (for the stride's
        // mean scale).
        let mut w = Vec::with_capacity(n);
        let mut ws = Vec::with_capacity(n);
        let (mut acc, mut acc_s) = (0.0, 0.0);
        for f in 0..n {
            if f > 0 {
                let d = carrier.travel(m, f) - carrier.travel(m, f - 1);
                let step = DVec3::new(d.x, 0.0, d.z).length();
                acc += step;
                acc_s += curves.leg(f as f64 - 0.5) * step;
            }
            w.push(acc);
            ws.push(acc_s);
        }
        let stride_scale = |a: usize, b: usize| -> f64 {
            let d = w[b] - w[a];
            if d > 1e-9 * h {
                (ws[b] - ws[a]) / d
            } else {
                curves.leg(b as f64)
            }
        };
        let mut out = Footprints {
            prints: [Vec::new(), Vec::new()],
            nears: [Vec::new(), Vec::new()],
        };
        for (k, foot) in Foot::BOTH.into_iter().enumerate() {
            let fc = contacts.foot(foot);
            let ankle = fc.heel_joint;
            let mut last: Option<(DVec3, DVec3, usize)> = None; // (P_c, Q_c) horizontal, m_c
            for r in &fc.foot {
                let r = r.start.min(n)..r.end.min(n);
                let mut mean = DVec3::ZERO;
                for f in r.clone() {
                    mean += worlds_in[f][ankle].position_world;
                }
                mean /= r.len().max(1) as f64;
                let mid = (r.start + r.end.max(r.start + 1) - 1) / 2;
                let s = curves.leg(mid as f64);
                let p = DVec3::new(mean.x, 0.0, mean.z);
                let q = match last {
                    None => {
                        let rp = carrier.travel(m, mid);
                        root_h[mid] + s * (p - DVec3::new(rp.x, 0.0, rp.z))
                    }
                    Some((pp, pq, pm)) => pq + stride_scale(pm, mid) * (p - pp),
                };
                last = Some((p, q, mid));
                out.prints[k].push((p, q));
            }
            out.nears[k] = crate::feet::nearest_interval(&fc.foot, n, ease);
        }
        out
    }
}

/// The input as steps 4–5 read it: the motion, every frame's world
/// transforms, the contacts, the character height and the floor.
struct Input<'a> {
    m: &'a Motion,
    worlds: Vec<Vec<WorldTransform>>,
    contacts: &'a crate::Contacts,
    h: f64,
    floor: f64,
}

/// Step 5: through each contact, and the eased frames around it, the
/// foot's free trajectory is the input ankle scaled by `s(f)` about `P_c`
/// and placed at `Q_c`, with the input's rotation; each foot point is held
/// through its own contacts above the floor by its clearance times `s(f)`
/// ([`crate::feet`]). `out` is the output skeleton and the scaled motion.
fn hold_feet(
    input: &Input<'_>,
    out: (&Skeleton, &Motion),
    prints: &Footprints,
    curves: &Curves<'_>,
    holds: &HoldOptions,
) -> Result<FrameConstraints, Error> {
    let (out_sk, scaled_motion) = out;
    let Input {
        worlds: ref worlds_in,
        contacts,
        h,
        floor,
        ..
    } = *input;
    let feet = Foot::BOTH.map(|f| FitFoot::of_contacts(contacts, f));
    let worlds_out = crate::feet::all_worlds(out_sk, scaled_motion);
    let rolls = Foot::BOTH.map(|foot| {
        let k = usize::from(foot == Foot::Right);
        tip_roll(
            contacts.foot(foot),
            [worlds_in, &worlds_out],
            &prints.nears[k],
            |f| curves.of_foot(k, f),
        )
    });
    let ankle = |foot: Foot, f: usize| {
        let k = usize::from(foot == Foot::Right);
        let w = worlds_in[f][feet[k].ankle];
        let x = w.position_world;
        let s = curves.of_foot(k, f);
        let pos = match prints.nears[k][f] {
            Some(c) => {
                let (p, q) = prints.prints[k][c];
                let d = DVec3::new(x.x, 0.0, x.z) - p;
                DVec3::new(q.x + s * d.x, floor + s * (x.y - floor), q.z + s * d.z) + rolls[k][f]
            }
            None => x,
        };
        (pos, w.rotation_world)
    };
    let identity = |_: Foot, _: usize| Placement {
        rotation: glam::DQuat::IDENTITY,
        from: DVec3::ZERO,
        to: DVec3::ZERO,
    };
    let foot_scale = |foot: Foot, f: usize| curves.of_foot(usize::from(foot == Foot::Right), f);
    let mut constraints = FrameConstraints::new();
    add_contact_holds(
        &mut constraints,
        &HoldProblem {
            motion: scaled_motion,
            worlds: &worlds_out,
            contacts,
            feet,
            height: h,
            ground: &Ground::Flat(floor),
            ankle: &ankle,
            placement: &identity,
            clearance_scale: &foot_scale,
        },
        holds,
    )?;
    Ok(constraints)
}

/// The shift of one foot's free ankle (step 5) that makes a foot rolling
/// on its tip roll about the tip's scaled place, per frame (zero away from
/// the contacts).
///
/// The free ankle is the input ankle scaled by the foot's scale `g` about
/// the footprint, and so is every point whose offset from the ankle the
/// morph scales by `g` (the heel, the ball); a tip that is an End Site
/// keeps its input offset, as a BVH End Site has no channels. So where the
/// capture's foot rolls on its tip (the tip planted, the ball not: the
/// heel rising at the end of a contact), the free tip moved
/// `g·Δt_in − Δt_out` more than the capture's scaled tip, `t = tip − ball`
/// in the input and the scaled motion: on the ladder clip's morph, legs
/// at 1.275, the rolling tip moved 1.45 times the capture's. Through each
/// contact the shift adds up `g(f)·Δt_in(f) − Δt_out(f)` over the frames
/// where the tip rolls, so the tip's free place is the capture's scaled
/// about the footprint, and is constant elsewhere (a foot flat on the
/// ground is not shifted; it starts at zero at each contact's first
/// eased frame). A tip the morph scales (a joint) gives no shift.
fn tip_roll(
    fc: &crate::FootContacts,
    [input, scaled]: [&[Vec<WorldTransform>]; 2],
    near: &[Option<usize>],
    scale: impl Fn(usize) -> f64,
) -> Vec<DVec3> {
    use crate::FootPointKind as K;
    let n = near.len().min(input.len()).min(scaled.len());
    let mut out = vec![DVec3::ZERO; n];
    let (Some(ball), Some(tip)) = (fc.point(K::Ball), fc.point(K::Tip)) else {
        return out;
    };
    let toe = |w: &[WorldTransform]| {
        crate::contacts::body_point_world(w, tip.point)
            - crate::contacts::body_point_world(w, ball.point)
    };
    let mut acc = DVec3::ZERO;
    for f in 0..n {
        if near[f].is_none() {
            continue;
        }
        if f == 0 || near[f - 1] != near[f] {
            acc = DVec3::ZERO;
        } else if tip.is_planted(f) && tip.is_planted(f - 1) && !ball.is_planted(f) {
            let d_in = toe(&input[f]) - toe(&input[f - 1]);
            let d_out = toe(&scaled[f]) - toe(&scaled[f - 1]);
            acc += scale(f) * d_in - d_out;
        }
        out[f] = acc;
    }
    out
}

#[cfg(test)]
mod tests {
    #![allow(clippy::unwrap_used)]
    use super::*;
    use crate::example_walk;

    #[test]
    fn curve_interpolates_keys_with_flat_ends() {
        let c = ScaleCurve::new(vec![(0.0, 1.0), (100.0, 1.5), (200.0, 0.8)]).unwrap();
        assert_eq!(c.at(-5.0), 1.0);
        assert_eq!(c.at(0.0), 1.0);
        assert!((c.at(100.0) - 1.5).abs() < 1e-12);
        assert_eq!(c.at(250.0), 0.8);
        // Zero slope at the ends.
        assert!((c.at(1e-4) - 1.0).abs() < 1e-6);
        let mid = c.at(50.0);
        assert!(mid > 1.0 && mid < 1.6, "{mid}");
    }

    #[test]
    fn bad_keys_name_the_key() {
        let e = parse_scale_keys("legs=0:1.0,abc:1.5")
            .unwrap_err()
            .to_string();
        assert!(e.contains("'abc:1.5'"), "{e}");
        let e = parse_scale_keys("legs=0:1.0,10:-2")
            .unwrap_err()
            .to_string();
        assert!(e.contains("'10:-2'"), "{e}");
        let e = parse_scale_keys("legs=5:1.0,3:1.2")
            .unwrap_err()
            .to_string();
        assert!(e.contains("'3:1.2'"), "{e}");
        let e = parse_scale_keys("tail=0:1").unwrap_err().to_string();
        assert!(e.contains("'tail'"), "{e}");
        let e = parse_scale_keys("legs").unwrap_err().to_string();
        assert!(e.contains("PART="), "{e}");
        let (p, c) = parse_scale_keys("spine=0:1,10:2").unwrap();
        assert_eq!(p, BodyPart::Spine);
        assert_eq!(c.keys().len(), 2);
    }

    #[test]
    fn frozen_scale_holds_through_contacts_and_eases_between() {
        let p = |f: usize| 1.0 + 0.01 * f as f64;
        let g = frozen_scale(p, &[10..20, 40..50], 60);
        // Held at the mid frame's value through each contact.
        assert!(g[10..20].iter().all(|&x| x == p(14)), "{:?}", &g[10..20]);
        assert!(g[40..50].iter().all(|&x| x == p(44)));
        // Continuous into and out of the contacts: steps between frames no
        // larger than the curve's own plus the catch-up spread over the gap.
        for w in g.windows(2) {
            assert!((w[1] - w[0]).abs() < 0.02, "{w:?}");
        }
        // Outside the contacts it moves with the curve, offset.
        assert!((g[5] - (p(5) + p(14) - p(10))).abs() < 1e-12);
        assert!((g[55] - (p(55) + p(44) - p(49))).abs() < 1e-12);
        // No contacts: the curve itself.
        assert_eq!(frozen_scale(p, &[], 5), (0..5).map(p).collect::<Vec<_>>());
    }

    #[test]
    fn a_planted_foot_keeps_its_size_while_the_legs_grow() {
        let clip = example_walk();
        let n = clip.motion.len() as f64;
        let opts = MorphOptions::default().curve(
            BodyPart::Legs,
            ScaleCurve::new(vec![(0.0, 1.0), (n - 1.0, 1.3)]).unwrap(),
        );
        let (out, _) = morph(&clip, &opts).unwrap();
        let map = HumanoidMap::detect(&clip.skeleton);
        let h = character_height(&clip.skeleton, Some(&clip.motion));
        let contacts = detect_contacts_with_height(
            &clip.skeleton,
            &clip.motion,
            &map,
            h,
            &ContactOptions::default(),
        )
        .unwrap();
        let worlds = crate::feet::all_worlds(&out.skeleton, &out.motion);
        let mut checked = 0;
        for foot in Foot::BOTH {
            let fc = contacts.foot(foot);
            let Some(crate::ToePoint::Joint(ball)) = fc.toe else {
                panic!("the example has toe joints")
            };
            for r in &fc.foot {
                let len = |f: usize| {
                    worlds[f][fc.heel_joint]
                        .position_world
                        .distance(worlds[f][ball].position_world)
                };
                let l0 = len(r.start);
                for f in r.clone() {
                    assert!((len(f) - l0).abs() < 1e-9 * h, "frame {f}");
                }
                checked += 1;
            }
            // The foot did grow over the clip, between its contacts.
            let (first, last) = (fc.foot[0].start, fc.foot[fc.foot.len() - 1].start);
            let grew = |f: usize| {
                worlds[f][fc.heel_joint]
                    .position_world
                    .distance(worlds[f][ball].position_world)
            };
            assert!(grew(last) > 1.1 * grew(first));
        }
        assert!(checked >= 4);
    }

    #[test]
    fn morph_example_walk_scales_legs_and_plants_heels() {
        let clip = example_walk();
        let n = clip.motion.len() as f64;
        let opts = MorphOptions::default().curve(
            BodyPart::Legs,
            ScaleCurve::new(vec![(0.0, 1.0), (n - 1.0, 1.3)]).unwrap(),
        );
        let (out, report) = morph(&clip, &opts).unwrap();
        assert_eq!(out.motion.len(), clip.motion.len());
        assert!(!out.skeleton.translated_joints().is_empty());
        assert!(
            report.final_max_error_percent() < 1.0,
            "{}",
            report.final_max_error_percent()
        );
    }
}
