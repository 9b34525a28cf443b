//! Walking on rough terrain and under doorways (Sec. 6): foot contacts
//! moved onto a height field, the feet kept above it, the head and chest
//! kept below door lintels, as constraints for the fitter.

use std::str::FromStr;
use std::sync::Arc;

use glam::{DQuat, DVec3};
use serde::{Deserialize, Serialize};

use crate::feet::{Ground, HoldOptions, Placement, add_placed_contact_holds};
use crate::fit::{FitOptions, FitReport, FrameConstraints, fit_motion};
use crate::ik::{
    BodyPoint, Constraint, ConstraintKind, HeightField, HumanoidLimitOptions, limits_for,
};
use crate::{
    Clip, ContactOptions, Contacts, Error, Foot, HumanoidMap, Motion, Skeleton, Terrain,
    TerrainOptions, ToePoint, TravelJoint, WorldTransform, character_height,
    detect_contacts_with_height, forward_kinematics_into,
};

pub use crate::terrain::GridOptions;

/// One contact moved onto the surface: the foot, its frames and how far it
/// was lifted (world units; negative is lowered).
#[derive(Clone, Debug, PartialEq)]
pub struct LiftedContact {
    /// The foot.
    pub foot: Foot,
    /// Its planted frames (end exclusive).
    pub frames: std::ops::Range<usize>,
    /// The lift applied to the whole contact.
    pub lift: f64,
    /// How far the foot was tilted to follow the slope, degrees (0 for
    /// [`contacts_on_surface`]).
    pub tilt_degrees: f64,
}

/// Constraints that put every foot contact of `motion` onto `surface`.
///
/// Each contact (a planted interval of one foot, [`Contacts`]) is lifted
/// by `surface.height(x, z) − ground`, measured under the ankle at the
/// contact's middle frame, where `ground` is the height of the original
/// floor; that is the foot's free trajectory through the contact. Each
/// foot point (heel, ball, tip) is then held through its own contacts at
/// its anchor on the surface, eased in and out (the rule of [`crate::feet`]): the ankle is constrained in position
/// and orientation wherever a point is held. This is the paper's Table 1
/// terrain walk (feet through every contact); [`terrain_edit`] adds the
/// ground inequalities between contacts.
///
/// Returns the constraints and, per contact, its lift.
///
/// # Errors
/// An argument error ([`Error::is_argument`]) when a contact lies outside the motion or a
/// lifted target is not finite.
pub fn contacts_on_surface(
    skeleton: &Skeleton,
    motion: &Motion,
    contacts: &Contacts,
    surface: Arc<dyn HeightField>,
    ground: f64,
) -> Result<(FrameConstraints, Vec<LiftedContact>), Error> {
    let mut lifts = Vec::new();
    let mut placements: [Vec<Placement>; 2] = [Vec::new(), Vec::new()];
    let worlds = crate::feet::all_worlds(skeleton, motion);
    for (k, foot) in Foot::BOTH.into_iter().enumerate() {
        let fc = contacts.foot(foot);
        let ankle = fc.heel_joint;
        for r in &fc.foot {
            if r.end > motion.len() || r.start >= r.end {
                return Err(Error::FrameRangeOutOfRange {
                    what: format!("{} foot contact", foot.name()),
                    start: r.start,
                    end: r.end,
                    frames: motion.len(),
                });
            }
            let mid = (r.start + r.end - 1) / 2;
            let p = worlds[mid][ankle].position_world;
            let lift = surface.height(p.x, p.z) - ground;
            if !lift.is_finite() {
                return Err(Error::NotFinite {
                    what: format!(
                        "the surface height under the {} foot at frame {mid} is not finite",
                        foot.name()
                    ),
                });
            }
            placements[k].push(Placement {
                rotation: DQuat::IDENTITY,
                from: DVec3::ZERO,
                to: DVec3::new(0.0, lift, 0.0),
            });
            lifts.push(LiftedContact {
                foot,
                frames: r.clone(),
                lift,
                tilt_degrees: 0.0,
            });
        }
    }
    let mut out = FrameConstraints::new();
    add_placed_contact_holds(
        &mut out,
        motion,
        &worlds,
        contacts,
        &Ground::Surface(surface),
        &HoldOptions {
            keep_above: false,
            ..HoldOptions::default()
        },
        &|foot, i| placements[usize::from(foot == Foot::Right)][i],
    )?;
    Ok((out, lifts))
}

/// A doorway: an axis-aligned rectangle `[x0, x1] × [z0, z1]` of the ground
/// plane (world units) with a ceiling at world height `height` that the
/// head and chest must pass below.
#[derive(Clone, Copy, Debug, PartialEq, Serialize)]
pub struct Doorway {
    x0: f64,
    z0: f64,
    x1: f64,
    z1: f64,
    height: f64,
}

impl Doorway {
    /// A doorway over the rectangle with corners `(x0, z0)` and `(x1, z1)`
    /// (in either order) and ceiling `height`.
    ///
    /// # Errors
    /// An argument error ([`Error::is_argument`]) for a non-finite number or a rectangle of
    /// zero width or depth.
    pub fn new(x0: f64, z0: f64, x1: f64, z1: f64, height: f64) -> Result<Self, Error> {
        if ![x0, z0, x1, z1, height].iter().all(|v| v.is_finite()) {
            return Err(Error::NotFinite {
                what: format!("doorway {x0},{z0},{x1},{z1},{height}: every number must be finite"),
            });
        }
        if x0 == x1 || z0 == z1 {
            return Err(Error::Syntax {
                text: format!("{x0},{z0},{x1},{z1},{height}"),
                what: format!(
                    "doorway {x0},{z0},{x1},{z1},{height}: the rectangle has zero width or depth"
                ),
            });
        }
        Ok(Self {
            x0: x0.min(x1),
            z0: z0.min(z1),
            x1: x0.max(x1),
            z1: z0.max(z1),
            height,
        })
    }

    /// The footprint `(x0, z0, x1, z1)`, `x0 < x1`, `z0 < z1`, world units.
    #[must_use]
    pub fn footprint(&self) -> (f64, f64, f64, f64) {
        (self.x0, self.z0, self.x1, self.z1)
    }

    /// The ceiling, world height.
    #[must_use]
    pub fn height(&self) -> f64 {
        self.height
    }

    /// Whether `(x, z)` lies within the footprint grown by `pad` on every
    /// side.
    #[must_use]
    pub fn contains(&self, x: f64, z: f64, pad: f64) -> bool {
        (self.x0 - pad..=self.x1 + pad).contains(&x) && (self.z0 - pad..=self.z1 + pad).contains(&z)
    }
}

impl FromStr for Doorway {
    type Err = Error;

    /// Parses `x0,z0,x1,z1,height` (world units).
    fn from_str(s: &str) -> Result<Self, Error> {
        let parts: Vec<&str> = s.split(',').map(str::trim).collect();
        if parts.len() != 5 {
            return Err(Error::Syntax {
                text: s.to_string(),
                what: format!(
                    "doorway '{s}': expected x0,z0,x1,z1,height (5 numbers), got {}",
                    parts.len()
                ),
            });
        }
        let mut v = [0.0; 5];
        for (k, (p, name)) in parts
            .iter()
            .zip(["x0", "z0", "x1", "z1", "height"])
            .enumerate()
        {
            v[k] = p.parse().map_err(|_| Error::Syntax {
                text: s.to_string(),
                what: format!("doorway '{s}': {name} '{p}' is not a number"),
            })?;
        }
        Self::new(v[0], v[1], v[2], v[3], v[4])
    }
}

/// Where the terrain of [`terrain_edit`] comes from.
#[derive(Clone, Debug, PartialEq)]
pub enum TerrainSource {
    /// A seeded random bicubic B-spline terrain ([`Terrain::random`])
    /// spanning the feet's travel ([`terrain_for`]), its mean height at
    /// the clip's floor.
    Random {
        /// Control heights within ±`amplitude`·height of the floor
        /// (fraction of the character height).
        amplitude: f64,
        /// Control-point spacing, world units (`None`: 80 % of the
        /// character height, the paper's).
        spacing: Option<f64>,
        /// The seed.
        seed: u64,
    },
    /// A given terrain (for instance read by [`Terrain::read_grid_file`]),
    /// its heights relative to the clip's floor (a terrain of zeros leaves
    /// the feet where they are).
    Given {
        /// The surface.
        terrain: Terrain,
        /// Move it horizontally so its grid centre lies under the centre of
        /// the feet's travel ([`terrain_for`]; otherwise it is used where
        /// it is).
        centre: bool,
    },
}

impl TerrainSource {
    /// The random terrain of `spacetime terrain --seed SEED` with the
    /// default amplitude (15 % of the height) and spacing (the paper's
    /// 80 % of the height).
    #[must_use]
    pub fn seeded(seed: u64) -> TerrainSource {
        TerrainSource::Random {
            amplitude: 0.15,
            spacing: None,
            seed,
        }
    }
}

impl Default for TerrainSource {
    fn default() -> Self {
        TerrainSource::seeded(1)
    }
}

/// Options of [`terrain_edit`].
#[derive(Clone, Debug)]
pub struct TerrainEditOptions {
    /// The terrain (default: random, amplitude 15 % of the height, spacing
    /// 80 % of the height, seed 1).
    pub terrain: TerrainSource,
    /// The doorways (none).
    pub doorways: Vec<Doorway>,
    /// How far below a doorway's ceiling the head and chest are kept,
    /// fraction of the character height (0.02).
    pub doorway_margin: f64,
    /// The largest tilt of a planted foot following the slope, degrees
    /// (20).
    pub max_tilt_degrees: f64,
    /// Keep every foot point (heel, ball, tip) on or above the terrain
    /// wherever it is not held (on).
    pub keep_feet_above: bool,
    /// How the foot points are held and eased ([`HoldOptions`]).
    pub holds: HoldOptions,
    /// The fitter's options: the paper's 16 frames per knot at the
    /// coarsest level and the initial-guess root shift, with its 4 levels,
    /// stopping early at a level whose max error is at most 0.25 % of the
    /// height. Finer levels (1 frame per knot and below) follow each
    /// frame's IK answer, and those jitter from frame to frame: on the
    /// shared clips 5 and 6 levels gave one-frame pops of 1.3–13 % of the
    /// height where 4 gave 0.5–1.5 %.
    pub fit: FitOptions,
    /// The joint limits of the fit: the humanoid limits measured on the
    /// clip ([`humanoid_limits`](crate::ik::humanoid_limits), default
    /// options); `None`: no limits.
    pub limits: Option<HumanoidLimitOptions>,
}

impl Default for TerrainEditOptions {
    fn default() -> Self {
        Self {
            terrain: TerrainSource::default(),
            doorways: Vec::new(),
            doorway_margin: 0.02,
            max_tilt_degrees: 20.0,
            keep_feet_above: true,
            holds: HoldOptions::default(),
            fit: FitOptions::default()
                .initial_guess(true)
                .levels(4)
                .tolerance_percent(0.25),
            limits: Some(HumanoidLimitOptions::default()),
        }
    }
}

/// What [`terrain_edit`] built: the surface and obstacles (for a
/// renderer), and what it did with the contacts.
#[derive(Clone, Debug)]
pub struct TerrainEditInfo {
    /// The scene: terrain and doorways, in world units.
    pub scene: TerrainScene,
    /// The character height, world units.
    pub height: f64,
    /// The clip's floor (the lower of the heel and toe ground heights).
    pub ground: f64,
    /// Per foot contact, its lift and tilt.
    pub contacts: Vec<LiftedContact>,
    /// Frames with at least one doorway constraint.
    pub doorway_frames: usize,
    /// The constraints the fitter was given.
    pub constraints: usize,
}

impl TerrainEditInfo {
    /// The edit's part of `spacetime terrain --json` (and of the Python
    /// package's report): `height`, `ground`, `contacts` (per contact
    /// `foot`, `frames` `[start, end)`, `lift`, `tilt_degrees`) and
    /// `doorway_frames`.
    #[must_use]
    pub fn to_json(&self) -> serde_json::Value {
        serde_json::json!({
            "height": self.height,
            "ground": self.ground,
            "contacts": self.contacts.iter().map(|c| serde_json::json!({
                "foot": c.foot.name(),
                "frames": [c.frames.start, c.frames.end],
                "lift": c.lift,
                "tilt_degrees": c.tilt_degrees,
            })).collect::<Vec<_>>(),
            "doorway_frames": self.doorway_frames,
        })
    }

    /// How much of the character's height the planted feet's heights
    /// span, when more than half: a terrain that steep is more climbing
    /// than walking, which the command line and the Python package warn
    /// of. `None` for a walk.
    #[must_use]
    pub fn steepness_percent(&self) -> Option<f64> {
        let (lo, hi) = self
            .contacts
            .iter()
            .fold((f64::INFINITY, f64::NEG_INFINITY), |(lo, hi), c| {
                (lo.min(c.lift), hi.max(c.lift))
            });
        (hi - lo > 0.5 * self.height).then(|| 100.0 * (hi - lo) / self.height)
    }
}

/// The terrain and doorways of an edit, serialisable for renderers as
/// `{"terrain": {"x0", "z0", "spacing", "nx", "nz", "heights"},
/// "doorways": [{"x0", "z0", "x1", "z1", "height"}, …]}`.
#[derive(Clone, Debug, PartialEq, Serialize)]
pub struct TerrainScene {
    /// The height field.
    pub terrain: Terrain,
    /// The doorways.
    pub doorways: Vec<Doorway>,
}

#[derive(Deserialize)]
#[serde(deny_unknown_fields)]
struct RawTerrain {
    x0: f64,
    z0: f64,
    spacing: f64,
    nx: usize,
    nz: usize,
    heights: Vec<f64>,
}

#[derive(Deserialize)]
#[serde(deny_unknown_fields)]
struct RawDoorway {
    x0: f64,
    z0: f64,
    x1: f64,
    z1: f64,
    height: f64,
}

#[derive(Deserialize)]
#[serde(deny_unknown_fields)]
struct RawScene {
    terrain: RawTerrain,
    #[serde(default)]
    doorways: Vec<RawDoorway>,
}

impl TerrainScene {
    /// The scene as pretty-printed JSON.
    #[must_use]
    pub fn to_json_string(&self) -> String {
        serde_json::to_string_pretty(self).unwrap_or_else(|_| "{}".into())
    }

    /// Reads a scene written by [`TerrainScene::to_json_string`],
    /// validating it as [`Terrain::new`] and [`Doorway::new`] do. `file`
    /// names the source in errors.
    ///
    /// # Errors
    /// [`Error::Parse`] with line and column for malformed JSON,
    /// An argument error ([`Error::is_argument`]) for bad values.
    pub fn from_json_str(json: &str, file: &str) -> Result<Self, Error> {
        let raw: RawScene =
            serde_json::from_str(json).map_err(|e| crate::apps::edit::json_error(&e, file))?;
        let t = raw.terrain;
        Ok(Self {
            terrain: Terrain::new(t.x0, t.z0, t.spacing, t.nx, t.nz, t.heights)?,
            doorways: raw
                .doorways
                .iter()
                .map(|d| Doorway::new(d.x0, d.z0, d.x1, d.z1, d.height))
                .collect::<Result<_, _>>()?,
        })
    }
}

/// The head's top: the head joint's End Site when it has one, else the
/// head joint (`None` without a head).
#[must_use]
pub fn head_point(skeleton: &Skeleton, map: &HumanoidMap) -> Option<BodyPoint> {
    let head = map.head()?;
    Some(match skeleton.joint(head).end_site {
        Some(e) => BodyPoint::at(head, e),
        None => BodyPoint::joint(head),
    })
}

/// The smallest and largest horizontal positions (x, z) of both feet of
/// `motion` over every frame: each foot's ankle (the contacts' heel
/// joint), the joints below it and their End Sites. The feet, not the
/// root, because a rig may keep its root still and carry the travel on a
/// child (Bandai's `joint_Root` stays at the origin while the walk covers
/// 10 m).
fn feet_extent_xz(
    skeleton: &Skeleton,
    motion: &Motion,
    contacts: &Contacts,
) -> (glam::DVec2, glam::DVec2) {
    let (mut lo, mut hi) = (
        glam::DVec2::splat(f64::INFINITY),
        glam::DVec2::splat(f64::NEG_INFINITY),
    );
    let feet: Vec<usize> = (0..skeleton.len())
        .filter(|&j| {
            Foot::BOTH
                .iter()
                .any(|&f| skeleton.is_ancestor_or_self(contacts.foot(f).heel_joint, j))
        })
        .collect();
    let mut world = Vec::new();
    for f in 0..motion.len() {
        forward_kinematics_into(
            skeleton,
            motion.pose(f),
            motion.frame_translations(f),
            &mut world,
        );
        for &j in &feet {
            let p = world[j].position_world;
            let e = crate::end_site_world(skeleton, &world, j).unwrap_or(p);
            for q in [p, e] {
                let q = glam::DVec2::new(q.x, q.z);
                lo = lo.min(q);
                hi = hi.max(q);
            }
        }
    }
    (lo, hi)
}

/// The terrain [`terrain_edit`] walks `clip` over, from `source`: for
/// [`TerrainSource::Random`] one covering the feet's whole travel (both
/// feet's ankles, toes and End Sites over every frame) with a margin of
/// one character height on every side (and [`Terrain::random`]'s two
/// control points more), its mean height at the clip's floor; a
/// [`TerrainSource::Given`] terrain raised to the floor and, when asked,
/// centred under the middle of that travel.
///
/// # Errors
/// An argument error ([`Error::is_argument`]) for a clip without two legs (no feet) or bad
/// terrain options.
pub fn terrain_for(clip: &Clip, source: &TerrainSource) -> Result<Terrain, Error> {
    let (sk, m) = (&clip.skeleton, &clip.motion);
    let map = HumanoidMap::detect(sk);
    let h = character_height(sk, Some(m));
    let contacts = detect_contacts_with_height(sk, m, &map, h, &ContactOptions::default())?;
    build_terrain(sk, m, &contacts, h, source)
}

/// [`terrain_for`] with the clip's height and contacts already measured.
fn build_terrain(
    sk: &Skeleton,
    m: &Motion,
    contacts: &Contacts,
    h: f64,
    source: &TerrainSource,
) -> Result<Terrain, Error> {
    let ground = contacts.ground_toe.min(contacts.ground_heel);
    let (lo, hi) = feet_extent_xz(sk, m, contacts);
    match source {
        TerrainSource::Random {
            amplitude,
            spacing,
            seed,
        } => {
            let mut o = TerrainOptions::for_height(h, *amplitude, ground, *seed);
            if let Some(s) = spacing {
                o.spacing = *s;
            }
            Terrain::random(lo.x - h, hi.x + h, lo.y - h, hi.y + h, &o)
        }
        TerrainSource::Given { terrain, centre } => {
            let (dx, dz) = if *centre {
                let (cx, cz) = terrain.grid_centre();
                let mid = 0.5 * (lo + hi);
                (mid.x - cx, mid.y - cz)
            } else {
                (0.0, 0.0)
            };
            terrain.translated(dx, ground, dz)
        }
    }
}

/// The smallest and largest root positions of `motion` over the ground
/// plane (x, z) (the Table 1 terrain walk's extent, [`crate::bench`]).
#[cfg(feature = "bench")] // only the Table 1 scenarios use it
pub(crate) fn root_extent_xz(motion: &Motion) -> (glam::DVec2, glam::DVec2) {
    let (mut lo, mut hi) = (
        glam::DVec2::splat(f64::INFINITY),
        glam::DVec2::splat(f64::NEG_INFINITY),
    );
    for p in motion.poses() {
        let q = glam::DVec2::new(p.root_position.x, p.root_position.z);
        lo = lo.min(q);
        hi = hi.max(q);
    }
    (lo, hi)
}

/// A foot's toe point as a body point.
fn toe_point(skeleton: &Skeleton, toe: Option<ToePoint>) -> Option<BodyPoint> {
    match toe? {
        ToePoint::Joint(j) => Some(BodyPoint::joint(j)),
        ToePoint::EndSite(a) => skeleton.joint(a).end_site.map(|e| BodyPoint::at(a, e)),
    }
}

fn world_point(world: &[WorldTransform], p: BodyPoint) -> DVec3 {
    let w = world[p.joint];
    w.position_world + w.rotation_world * p.offset_local
}

/// The rotation taking world up to the unit normal `n`, its angle clamped
/// to `max_tilt` radians. Returns it and its angle.
fn tilt_towards(n: DVec3, max_tilt: f64) -> (DQuat, f64) {
    let angle = n.y.clamp(-1.0, 1.0).acos();
    let axis = DVec3::Y.cross(n);
    if axis.length() < 1e-12 || angle < 1e-12 {
        return (DQuat::IDENTITY, 0.0);
    }
    let a = angle.min(max_tilt);
    (DQuat::from_axis_angle(axis.normalize(), a), a)
}

/// Walks `clip` over rough terrain and under doorways (paper Sec. 6).
///
/// 1. The foot contacts are detected ([`detect_contacts_with_height`]).
/// 2. Each contact is moved onto the terrain as one rigid motion about
///    its pivot `p0` (the floor point between the ankle and the toe at
///    the contact's middle frame): with `s` the surface point above `p0`
///    and `R` the rotation taking world up to the surface normal at `s`,
///    its angle clamped to [`TerrainEditOptions::max_tilt_degrees`], the
///    ankle's target at frame `f` is `s + R·(x_f − p0)` and its world
///    orientation `R·q_f` (`x_f`, `q_f` the original): the foot's free
///    trajectory, the sole on the tangent plane. Each foot point (heel,
///    ball, tip) is held through its own contacts where it is stillest, on
///    or above the terrain, eased in and out ([`crate::feet`]; the holds
///    are contacts, which drive the initial-guess root shift, Sec. 4.5).
/// 3. Every foot point not held in full is kept on or above the terrain
///    raised by its height above the floor when planted, wherever the
///    input has it near the ground
///    ([`TerrainEditOptions::keep_feet_above`]).
/// 4. At every frame where the head's top ([`head_point`]) is within a
///    doorway's footprint (grown by the margin and 15 % of the height),
///    the head's top and the
///    chest are kept below its ceiling less the margin (`BelowHeight`).
/// 5. [`fit_motion`] adapts the motion. Where the edited head has entered
///    a footprint at a frame not yet constrained, that frame gets the
///    doorway's constraints and the motion is refitted (up to 6 times).
/// 6. The travel stays on the joint that carried it in the input
///    ([`TravelJoint::carry`]): a still root (Bandai's `joint_Root`) stays
///    still and its child's position channels take the edit.
///
/// The terrain covers the feet's whole travel ([`terrain_for`]).
///
/// # Errors
/// An argument error ([`Error::is_argument`]) for a clip without two legs, bad options or
/// a doorway on a figure without a head; the fitter's errors.
pub fn terrain_edit(
    clip: &Clip,
    options: &TerrainEditOptions,
) -> Result<(Clip, FitReport, TerrainEditInfo), Error> {
    let (sk, m) = (&clip.skeleton, &clip.motion);
    check_options(m, options)?;
    let map = options.fit.humanoid_map(sk);
    let h = character_height(sk, Some(m));
    let contacts = detect_contacts_with_height(sk, m, &map, h, &ContactOptions::default())?;
    let ground = contacts.ground_toe.min(contacts.ground_heel);
    // The terrain, over the feet's whole travel.
    let terrain = Arc::new(build_terrain(sk, m, &contacts, h, &options.terrain)?);
    let travel = TravelJoint::detect(sk, m, h);
    let worlds = crate::feet::all_worlds(sk, m);
    // 1. Each contact moved onto the surface.
    let max_tilt = options.max_tilt_degrees.to_radians();
    let (placements, lifted) = place_contacts(sk, &worlds, &contacts, &terrain, ground, max_tilt);
    // 2–3. Held point by point (heel, ball, tip), eased in and out; every
    // foot point kept above the terrain where it is not held.
    let mut fc = FrameConstraints::new();
    let surface: Arc<dyn HeightField> = terrain.clone();
    let holds = HoldOptions {
        keep_above: options.keep_feet_above,
        ..options.holds
    };
    add_placed_contact_holds(
        &mut fc,
        m,
        &worlds,
        &contacts,
        &Ground::Surface(surface),
        &holds,
        &|foot, i| placements[usize::from(foot == Foot::Right)][i],
    )?;
    // 4. The doorways at the frames where the head's top is near one.
    let mut doors = Doors::new(sk, &map, options, h)?;
    doors.near(&mut fc, &worlds)?;
    // 5. The fit, refitted while the edited head enters more doorways.
    let limits = limits_for(sk, m, &map, options.limits.as_ref())?;
    let (mut motion, mut report) = fit_motion(sk, m, &fc, &limits, h, &options.fit)?;
    for _ in 0..6 {
        if !doors.entered(&mut fc, sk, &motion)? {
            break;
        }
        (motion, report) = fit_motion(sk, m, &fc, &limits, h, &options.fit)?;
    }
    // 6. The travel back on the joint that carried it (the fitter moved the
    // root).
    let motion = travel.carry(sk, &motion)?;
    let info = TerrainEditInfo {
        scene: TerrainScene {
            terrain: (*terrain).clone(),
            doorways: options.doorways.clone(),
        },
        height: h,
        ground,
        contacts: lifted,
        doorway_frames: doors.frames(),
        constraints: fc.len(),
    };
    Ok((
        Clip {
            skeleton: sk.clone(),
            motion,
        },
        report,
        info,
    ))
}

/// The options [`terrain_edit`] checks before it starts.
fn check_options(m: &Motion, options: &TerrainEditOptions) -> Result<(), Error> {
    if m.is_empty() {
        return Err(Error::Empty {
            what: "the clip has no frames".into(),
        });
    }
    if !(options.max_tilt_degrees.is_finite() && (0.0..=89.0).contains(&options.max_tilt_degrees)) {
        return Err(Error::out_of_range(
            "max tilt (degrees)",
            options.max_tilt_degrees,
            "a number from 0 to 89",
        ));
    }
    if !(options.doorway_margin.is_finite() && options.doorway_margin >= 0.0) {
        return Err(Error::out_of_range(
            "doorway margin",
            options.doorway_margin,
            "a non-negative fraction of the height",
        ));
    }
    Ok(())
}

/// Step 1: per foot and contact, its placement on the terrain (the
/// contact's pivot, between ankle and toe at its middle frame, moved onto
/// the surface and the foot tilted towards the surface's normal by at most
/// `max_tilt`), and what the report says of it.
fn place_contacts(
    sk: &Skeleton,
    worlds: &[Vec<WorldTransform>],
    contacts: &Contacts,
    terrain: &Terrain,
    ground: f64,
    max_tilt: f64,
) -> ([Vec<Placement>; 2], Vec<LiftedContact>) {
    let mut lifted = Vec::new();
    let mut placements: [Vec<Placement>; 2] = [Vec::new(), Vec::new()];
    for (k, foot) in Foot::BOTH.into_iter().enumerate() {
        let c = contacts.foot(foot);
        let ankle = c.heel_joint;
        let toe = toe_point(sk, c.toe);
        for r in &c.foot {
            let mid = (r.start + r.end - 1) / 2;
            let w = &worlds[mid];
            let a = w[ankle].position_world;
            let pivot_xz = match toe {
                Some(t) => 0.5 * (a + world_point(w, t)),
                None => a,
            };
            let p0 = DVec3::new(pivot_xz.x, ground, pivot_xz.z);
            let (y, gx, gz) = terrain.evaluate(p0.x, p0.z);
            let s = DVec3::new(p0.x, y, p0.z);
            let n = DVec3::new(-gx, 1.0, -gz).normalize();
            let (rot, tilt) = tilt_towards(n, max_tilt);
            placements[k].push(Placement {
                rotation: rot,
                from: p0,
                to: s,
            });
            lifted.push(LiftedContact {
                foot,
                frames: r.clone(),
                lift: y - ground,
                tilt_degrees: tilt.to_degrees(),
            });
        }
    }
    (placements, lifted)
}

/// Step 4's doorways: the head's top and the chest kept below a doorway's
/// ceiling less the margin at the frames where the head's top is within
/// its footprint.
struct Doors<'a> {
    options: &'a TerrainEditOptions,
    map: &'a HumanoidMap,
    /// The head's top (`None` without doorways).
    head: Option<BodyPoint>,
    /// The margin, in the skeleton's units, and the character height.
    margin: f64,
    h: f64,
    /// The `(frame, doorway)` pairs constrained so far.
    done: std::collections::BTreeSet<(usize, usize)>,
    /// Forward-kinematics scratch.
    world: Vec<WorldTransform>,
}

impl<'a> Doors<'a> {
    fn new(
        sk: &Skeleton,
        map: &'a HumanoidMap,
        options: &'a TerrainEditOptions,
        h: f64,
    ) -> Result<Self, Error> {
        let head = if options.doorways.is_empty() {
            None
        } else {
            Some(head_point(sk, map).ok_or_else(|| {
                Error::missing_part(
                    "head",
                    "doorways need a head, and no head joint was found in the skeleton",
                )
            })?)
        };
        Ok(Doors {
            options,
            map,
            head,
            margin: options.doorway_margin * h,
            h,
            done: std::collections::BTreeSet::new(),
            world: Vec::new(),
        })
    }

    /// Doorway `d`'s constraints at frame `f`, once.
    fn add(&mut self, fc: &mut FrameConstraints, f: usize, d: usize) -> Result<(), Error> {
        let Some(head) = self.head else {
            return Ok(());
        };
        if !self.done.insert((f, d)) {
            return Ok(());
        }
        let ceiling = self.options.doorways[d].height() - self.margin;
        fc.add(
            f,
            Constraint::new(ConstraintKind::BelowHeight {
                point: head,
                max_height: ceiling,
            })?,
        );
        if let Some(chest) = self.map.chest() {
            fc.add(
                f,
                Constraint::new(ConstraintKind::BelowHeight {
                    point: BodyPoint::joint(chest),
                    max_height: ceiling,
                })?,
            );
        }
        Ok(())
    }

    /// Constrains the frames where the input's head's top (`worlds`) is
    /// within a footprint grown by the margin and 15 % of the height.
    fn near(
        &mut self,
        fc: &mut FrameConstraints,
        worlds: &[Vec<WorldTransform>],
    ) -> Result<(), Error> {
        let Some(head) = self.head else {
            return Ok(());
        };
        let grow = self.margin + 0.15 * self.h;
        for (f, w) in worlds.iter().enumerate() {
            let hp = world_point(w, head);
            for d in 0..self.options.doorways.len() {
                if self.options.doorways[d].contains(hp.x, hp.z, grow) {
                    self.add(fc, f, d)?;
                }
            }
        }
        Ok(())
    }

    /// The frames where the edited `motion`'s head has entered a footprint
    /// (grown by the margin) unconstrained, constrained; whether there were
    /// any.
    fn entered(
        &mut self,
        fc: &mut FrameConstraints,
        sk: &Skeleton,
        motion: &Motion,
    ) -> Result<bool, Error> {
        let Some(head) = self.head else {
            return Ok(false);
        };
        let before = self.done.len();
        for f in 0..motion.len() {
            forward_kinematics_into(
                sk,
                motion.pose(f),
                motion.frame_translations(f),
                &mut self.world,
            );
            let hp = world_point(&self.world, head);
            for d in 0..self.options.doorways.len() {
                if self.options.doorways[d].contains(hp.x, hp.z, self.margin) {
                    self.add(fc, f, d)?;
                }
            }
        }
        Ok(self.done.len() != before)
    }

    /// The number of frames with a doorway constraint.
    fn frames(&self) -> usize {
        self.done
            .iter()
            .map(|(f, _)| *f)
            .collect::<std::collections::BTreeSet<_>>()
            .len()
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn doorway_parses_and_rejects() {
        let d: Doorway = "10, -5, 0, 5, 150".parse().unwrap();
        assert_eq!(d.footprint(), (0.0, -5.0, 10.0, 5.0));
        assert_eq!(d.height(), 150.0);
        assert!(d.contains(5.0, 0.0, 0.0) && !d.contains(11.0, 0.0, 0.5));
        for bad in [
            "1,2,3,4",
            "1,2,3,4,x",
            "1,2,1,4,5",
            "1,2,3,4,inf",
            "1,2,3,4,5,6",
        ] {
            let e = bad.parse::<Doorway>().unwrap_err().to_string();
            assert!(e.contains("doorway"), "{bad}: {e}");
        }
    }

    #[test]
    fn tilt_is_clamped() {
        let n = DVec3::new(1.0, 1.0, 0.0).normalize();
        let (q, a) = tilt_towards(n, 20f64.to_radians());
        assert!((a.to_degrees() - 20.0).abs() < 1e-9);
        let up = q * DVec3::Y;
        assert!((up.angle_between(DVec3::Y).to_degrees() - 20.0).abs() < 1e-9);
        assert!(up.x > 0.0, "tilts towards the normal: {up}");
        let (q, a) = tilt_towards(n, 80f64.to_radians());
        assert!((a.to_degrees() - 45.0).abs() < 1e-9);
        assert!((q * DVec3::Y - n).length() < 1e-12);
    }

    #[test]
    fn scene_round_trips() {
        let scene = TerrainScene {
            terrain: Terrain::new(1.0, 2.0, 3.0, 2, 2, vec![0.0, 1.0, 2.0, 3.0]).unwrap(),
            doorways: vec![Doorway::new(0.0, 0.0, 1.0, 1.0, 2.0).unwrap()],
        };
        let json = scene.to_json_string();
        assert!(json.contains("\"heights\"") && json.contains("\"spacing\""));
        let back = TerrainScene::from_json_str(&json, "scene.json").unwrap();
        assert_eq!(back, scene);
        let e = TerrainScene::from_json_str("{\"terrain\": 3}", "s.json").unwrap_err();
        assert!(e.to_string().starts_with("s.json:1:"), "{e}");
    }

    #[test]
    fn example_walk_on_terrain_under_a_doorway() {
        let clip = crate::example_walk();
        let (sk, m) = (&clip.skeleton, &clip.motion);
        let map = HumanoidMap::detect(sk);
        let h = character_height(sk, Some(m));
        let head = head_point(sk, &map).unwrap();
        let mid = m.len() / 2;
        let w = crate::forward_kinematics(sk, m.pose(mid), m.frame_translations(mid));
        let hp = world_point(&w, head);
        let door = Doorway::new(
            hp.x - 0.2 * h,
            hp.z - 0.2 * h,
            hp.x + 0.2 * h,
            hp.z + 0.2 * h,
            hp.y - 0.05 * h,
        )
        .unwrap();
        let options = TerrainEditOptions {
            doorways: vec![door],
            ..TerrainEditOptions::default()
        };
        let (out, report, info) = terrain_edit(&clip, &options).unwrap();
        assert!(info.doorway_frames > 0);
        assert!(
            info.contacts.iter().any(|c| c.lift.abs() > 0.02 * h),
            "uneven ground: {:?}",
            info.contacts
        );
        assert!(
            report.final_max_error_percent() < 2.0,
            "{}",
            report.final_max_error_percent()
        );
        let wo =
            crate::forward_kinematics(sk, out.motion.pose(mid), out.motion.frame_translations(mid));
        let y = world_point(&wo, head).y;
        assert!(
            y <= door.height() + 0.01 * h,
            "head {y} above the doorway {}",
            door.height()
        );
    }

    /// The built-in walk on the terrain the feet tests use: every foot
    /// point of the output (its own forward kinematics, against the
    /// scene's terrain raised by the point's planted height) is on or
    /// above the terrain to the ground finish's tolerance, 0.05 % of the
    /// height. Without the finish the left tip went 0.23 % under at the
    /// toe-off of frame 173.
    #[test]
    fn example_walk_on_terrain_keeps_every_foot_point_on_it() {
        let clip = crate::example_walk();
        let (sk, m) = (&clip.skeleton, &clip.motion);
        let options = TerrainEditOptions {
            terrain: TerrainSource::seeded(7),
            ..TerrainEditOptions::default()
        };
        let (out, report, info) = terrain_edit(&clip, &options).unwrap();
        let map = HumanoidMap::detect(sk);
        let h = character_height(sk, Some(m));
        let contacts =
            detect_contacts_with_height(sk, m, &map, h, &ContactOptions::default()).unwrap();
        let terrain = &info.scene.terrain;
        let mut worst = f64::NEG_INFINITY;
        for f in 0..out.motion.len() {
            let w = crate::forward_kinematics(
                &out.skeleton,
                out.motion.pose(f),
                out.motion.frame_translations(f),
            );
            for foot in Foot::BOTH {
                for p in &contacts.foot(foot).points {
                    let q = world_point(&w, p.point);
                    let ground = terrain.height(q.x, q.z) + (p.ground - contacts.floor).max(0.0);
                    worst = worst.max(100.0 * (ground - q.y) / h);
                }
            }
        }
        assert!(
            worst < 0.05 + 1e-9,
            "a foot point {worst} % of the height under"
        );
        assert!(
            report.lifted_frames > 0,
            "nothing lifted: the test checks nothing"
        );
    }
}
