//! One editing session: pins on joints, undo and redo, and the incremental
//! refit after every edit.

use std::sync::Arc;
use std::time::Instant;

use glam::{DQuat, DVec3};

use crate::fit::{FitOptions, FitReport, IncrementalFitter};
use crate::ik::{BodyPoint, Constraint, HumanoidLimitOptions, JointLimit, humanoid_limits};
use crate::{
    Clip, ContactOptions, Contacts, Error, Foot, HumanoidMap, TravelJoint, WorldTransform,
    character_height, detect_contacts_with_height, end_site_world, forward_kinematics_into,
};

/// The most pins a session holds.
pub const MAX_PINS: usize = 256;
/// The most undo steps a session keeps.
pub const MAX_HISTORY: usize = 1000;

/// A clip opened for editing, shared by every session on it: the clip, its
/// height, its detected foot contacts and its original joint positions.
#[derive(Debug)]
pub struct EditorClip {
    name: String,
    clip: Clip,
    height: f64,
    map: HumanoidMap,
    contacts: Option<Contacts>,
    /// Per frame, the world transforms of the original motion.
    original: Vec<Vec<WorldTransform>>,
    /// The joint indices whose End Site is drawn, in point order after the
    /// joints.
    end_sites: Vec<usize>,
    /// The joint that carries the clip's travel (exports keep it there).
    travel: TravelJoint,
    /// The joint limits of sessions with [`EditorOptions::limits`] on.
    limits: Vec<JointLimit>,
    /// Per frame and foot (left, right), the held foot's goal: the
    /// original ankle's world position and rotation through each contact,
    /// eased in and out around it ([`crate::feet`], following the clip).
    holds: Vec<[Option<(glam::DVec3, glam::DQuat, f64)>; 2]>,
}

impl EditorClip {
    /// Opens `clip` (named `name` in exports and messages): measures its
    /// height, detects its foot contacts (none on a rig without two
    /// legs, which then cannot hold its feet) and measures its humanoid
    /// joint limits ([`humanoid_limits`], default options).
    ///
    /// # Errors
    /// An argument error ([`Error::is_argument`]) for a clip without frames or of zero
    /// height.
    pub fn new(name: &str, clip: Clip) -> Result<Self, Error> {
        Self::with_map(name, clip, None)
    }

    /// [`EditorClip::new`] with the humanoid map `map` (the `--humanoid`
    /// override of a rig detection gets wrong) instead of the detected one.
    ///
    /// # Errors
    /// As [`EditorClip::new`].
    pub fn with_map(name: &str, clip: Clip, map: Option<HumanoidMap>) -> Result<Self, Error> {
        if clip.motion.is_empty() {
            return Err(Error::Empty {
                what: format!("{name}: the clip has no frames"),
            });
        }
        let height = character_height(&clip.skeleton, Some(&clip.motion));
        if !(height.is_finite() && height > 0.0) {
            return Err(Error::out_of_range(
                format!("{name}: the figure's height"),
                height,
                "a positive number (not every joint at one point)",
            ));
        }
        let map = map.unwrap_or_else(|| HumanoidMap::detect(&clip.skeleton));
        let contacts = detect_contacts_with_height(
            &clip.skeleton,
            &clip.motion,
            &map,
            height,
            &ContactOptions::default(),
        )
        .ok();
        let mut original = Vec::with_capacity(clip.motion.len());
        for f in 0..clip.motion.len() {
            let mut w = Vec::new();
            forward_kinematics_into(
                &clip.skeleton,
                clip.motion.pose(f),
                clip.motion.frame_translations(f),
                &mut w,
            );
            original.push(w);
        }
        let end_sites = (0..clip.skeleton.len())
            .filter(|&j| clip.skeleton.joint(j).end_site.is_some())
            .collect();
        let limits = humanoid_limits(
            &clip.skeleton,
            &clip.motion,
            &map,
            &HumanoidLimitOptions::default(),
        )?;
        let travel = TravelJoint::detect(&clip.skeleton, &clip.motion, height);
        let holds = match &contacts {
            Some(c) => crate::feet::follow_goals(
                &original,
                c,
                clip.motion.fps(),
                &crate::HoldOptions::default(),
            ),
            None => vec![[None; 2]; clip.motion.len()],
        };
        Ok(Self {
            name: name.to_owned(),
            clip,
            height,
            map,
            contacts,
            original,
            end_sites,
            travel,
            limits,
            holds,
        })
    }

    /// The clip with its joint limits measured with `options` instead,
    /// or with none (`None`: sessions then never limit a joint).
    ///
    /// # Errors
    /// Options out of range ([`humanoid_limits`]).
    pub fn with_limits(mut self, options: Option<&HumanoidLimitOptions>) -> Result<Self, Error> {
        self.limits =
            crate::ik::limits_for(&self.clip.skeleton, &self.clip.motion, &self.map, options)?;
        Ok(self)
    }

    /// The joint limits of sessions with [`EditorOptions::limits`] on.
    #[must_use]
    pub fn limits(&self) -> &[JointLimit] {
        &self.limits
    }

    /// The clip's name.
    #[must_use]
    pub fn name(&self) -> &str {
        &self.name
    }

    /// The clip.
    #[must_use]
    pub fn clip(&self) -> &Clip {
        &self.clip
    }

    /// The character height errors are measured against.
    #[must_use]
    pub fn height(&self) -> f64 {
        self.height
    }

    /// The detected foot contacts, `None` for a rig without two legs.
    #[must_use]
    pub fn contacts(&self) -> Option<&Contacts> {
        self.contacts.as_ref()
    }

    /// The number of frames.
    #[must_use]
    pub fn frames(&self) -> usize {
        self.clip.motion.len()
    }

    /// The joints whose End Site is one of the drawn points (after the
    /// joints, in this order).
    #[must_use]
    pub fn end_sites(&self) -> &[usize] {
        &self.end_sites
    }

    /// The original world transform of `joint` at `frame`.
    #[must_use]
    pub fn original(&self, frame: usize, joint: usize) -> WorldTransform {
        self.original[frame][joint]
    }

    /// The drawn points of the original motion, `[x, y, z]` per point per
    /// frame (joints, then End Sites), flattened.
    #[must_use]
    pub fn original_points(&self) -> Vec<f64> {
        let mut out = Vec::with_capacity(self.frames() * self.point_count() * 3);
        for w in &self.original {
            push_points(&self.clip.skeleton, w, &self.end_sites, &mut out);
        }
        out
    }

    /// The number of drawn points per frame.
    #[must_use]
    pub fn point_count(&self) -> usize {
        self.clip.skeleton.len() + self.end_sites.len()
    }

    /// The joint index of `name`.
    #[must_use]
    pub fn joint_index(&self, name: &str) -> Option<usize> {
        self.clip.skeleton.find(name)
    }

    /// About how many bytes a [`Session`] on this clip holds with
    /// `options` and pins covering `pin_frames` frames in all (a pin over
    /// frames 10..=19 covers 10), an upper bound for deciding whether it
    /// may be built before building it.
    ///
    /// The estimate is `1 MiB + F·(J + 4)·b + 1 KiB·pin_frames` for `F`
    /// frames and `J` joints, where `b` bytes are 100, plus 170 with the
    /// exact finish, plus per level 95 while its knot spacing
    /// (`coarsest_spacing / 2^k`) is 2 frames or more, 180 below that (a
    /// finer level keeps more per frame). It assumes every frame is
    /// constrained, as planted feet or pins may make it.
    ///
    /// Calibrated on the example walk (`spacetime example --frames F
    /// --joints J`, feet held, so nearly every frame constrained): the
    /// growth of `spacetime serve`'s resident memory per
    /// `POST /api/sessions`, the mean of two sessions, against this
    /// estimate, with the default options (4 levels from 16 frames, exact
    /// finish) unless given:
    ///
    /// | F × J | options | measured | estimate |
    /// |---|---|---:|---:|
    /// | 344 × 21 | | 5.3 MB | 6.6 MB |
    /// | 10,000 × 21 | | 155 MB | 164 MB |
    /// | 10,000 × 100 | | 655 MB | 677 MB |
    /// | 3,000 × 300 | | 533 MB | 594 MB |
    /// | 100,000 × 21 | | 1.52 GB | 1.63 GB |
    /// | 10,000 × 21 | 1 level, not exact | 46 MB | 50 MB |
    /// | 10,000 × 21 | 8 levels | 296 MB | 344 MB |
    /// | 10,000 × 21 | 8 levels from 1 frame | 376 MB | 429 MB |
    /// | 10,000 × 21 | 4 levels from 4096 frames | 150 MB | 164 MB |
    ///
    /// Pins over every frame add about 0.2 KiB per pin and frame for an
    /// orientation (20 pins on 2,000 frames: 9 MB) and up to 1 KiB with a
    /// position and an orientation (10,000 frames: 5 to 10 MB per pin).
    #[must_use]
    pub fn session_bytes(&self, options: &EditorOptions, pin_frames: usize) -> u64 {
        let mut per = 100.0 + if options.exact { 170.0 } else { 0.0 };
        let mut spacing = options.coarsest_spacing;
        // Valid options have at most 8 levels; the bound keeps an estimate
        // of invalid ones (refused when the session is built) short.
        for _ in 0..options.levels.min(64) {
            per += if spacing >= 2.0 { 95.0 } else { 180.0 };
            spacing /= 2.0;
        }
        let frames = self.frames() as f64;
        let joints = self.clip.skeleton.len() as f64;
        let bytes =
            f64::from(1u32 << 20) + frames * (joints + 4.0) * per + 1024.0 * pin_frames as f64;
        // Far below 2^64 for any clip that fits in memory; saturates.
        bytes.ceil() as u64
    }

    /// The feet planted at `frame`, with the leg joints they hold.
    fn planted(&self, frame: usize) -> impl Iterator<Item = Foot> + '_ {
        Foot::BOTH
            .into_iter()
            .filter(move |&foot| self.hold(foot, frame).is_some())
    }

    /// The held foot's goal at `frame` (see `holds`), if it has one there.
    fn hold(&self, foot: Foot, frame: usize) -> Option<(glam::DVec3, glam::DQuat, f64)> {
        self.holds[frame][usize::from(foot == Foot::Right)]
    }

    /// Whether `joint` belongs to the leg of `foot` (hip to toe).
    fn in_leg(&self, foot: Foot, joint: usize) -> bool {
        self.map
            .limb(foot.leg())
            .is_some_and(|leg| self.clip.skeleton.is_ancestor_or_self(leg.upper(), joint))
    }
}

/// Appends the drawn points of one frame: joints, then End Sites.
fn push_points(
    skeleton: &crate::Skeleton,
    world: &[WorldTransform],
    end_sites: &[usize],
    out: &mut Vec<f64>,
) {
    for w in world {
        out.extend(w.position_world.to_array().map(round));
    }
    for &j in end_sites {
        let p = end_site_world(skeleton, world, j).unwrap_or(world[j].position_world);
        out.extend(p.to_array().map(round));
    }
}

/// Rounds a coordinate to 1e-4 units (short JSON, far below what a view
/// shows).
fn round(x: f64) -> f64 {
    (x * 1e4).round() / 1e4
}

/// What one pin asks: a joint held at a world position and/or orientation
/// over an inclusive range of frames.
#[derive(Clone, Debug, PartialEq)]
pub struct PinSpec {
    /// The joint.
    pub joint: usize,
    /// The first frame.
    pub first: usize,
    /// The last frame (inclusive, `≥ first`).
    pub last: usize,
    /// The joint's world position over the range, when held.
    pub position: Option<DVec3>,
    /// The joint's world orientation over the range, when held.
    pub orientation: Option<DQuat>,
}

/// A pin of a session: its id and what it asks.
#[derive(Clone, Debug, PartialEq)]
pub struct Pin {
    /// The pin's id, unique within its session.
    pub id: u64,
    /// Changes whenever the pin does.
    revision: u64,
    /// What it asks.
    pub spec: PinSpec,
}

/// How far the residual of a pin is from its target after a fit.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct PinResidual {
    /// The largest position error over the pin's frames, % of the
    /// character height (0 when the pin holds no position).
    pub position_percent: f64,
    /// The largest orientation error over the pin's frames, degrees.
    pub orientation_degrees: f64,
}

/// The options of a session.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct EditorOptions {
    /// Frames per knot at the coarsest level: how far in time an edit
    /// spreads (Figure 2).
    pub coarsest_spacing: f64,
    /// The number of levels.
    pub levels: usize,
    /// Keep the feet where they are in the original motion while they are
    /// planted.
    pub hold_feet: bool,
    /// Finish with a level that interpolates the IK answers, so that every
    /// pin is met at its frames.
    pub exact: bool,
    /// Apply the clip's joint limits ([`EditorClip::limits`]).
    pub limits: bool,
}

impl Default for EditorOptions {
    fn default() -> Self {
        Self {
            coarsest_spacing: 16.0,
            levels: 4,
            hold_feet: true,
            exact: true,
            limits: true,
        }
    }
}

impl EditorOptions {
    /// The fit of these options; `map` is the clip's humanoid map, given
    /// so that the fitter does not detect it again at every level.
    fn fit_options(&self, map: &HumanoidMap) -> FitOptions {
        FitOptions::default()
            .coarsest_spacing(self.coarsest_spacing)
            .levels(self.levels)
            .exact_finish(self.exact)
            // The initial root shift (Sec. 4.5) moves the root by the
            // contacts' shifts; the editor's only contacts are the held
            // feet, at their own places, so the shift is nothing and
            // computing it only costs time.
            .initial_guess(false)
            // An edit re-solves about a hundred frames per level, a few
            // microseconds each: waking the thread pool for each parallel
            // section costs more than it saves (benches/editor.rs on this
            // 2-core machine: 5.6 ms per drag move in parallel, 4.3 ms
            // serial), and a server refitting several sessions at once
            // keeps the cores busy anyway.
            .parallel(false)
            .humanoid(map.clone())
            // Closed-form limbs where the torso need not move, else
            // numerical LM until the pins are met (the nearest such pose
            // costs several times the iterations and changes the edit by
            // far less than the fit's own error).
            .ik(FitOptions::default_ik())
    }

    pub(crate) fn validate(&self) -> Result<(), Error> {
        if !(self.coarsest_spacing.is_finite() && (1.0..=4096.0).contains(&self.coarsest_spacing)) {
            return Err(Error::out_of_range(
                "coarsest_spacing",
                self.coarsest_spacing,
                "a number of frames from 1 to 4096",
            ));
        }
        if !(1..=8).contains(&self.levels) {
            return Err(Error::out_of_range(
                "levels",
                self.levels as f64,
                "a count from 1 to 8",
            ));
        }
        Ok(())
    }
}

/// The last fit of a session.
#[derive(Clone, Debug)]
pub struct FitSummary {
    /// The fitter's report.
    pub report: FitReport,
    /// Wall time of the refit (IK and splines), seconds.
    pub seconds: f64,
    /// Per pin, in pin order.
    pub residuals: Vec<PinResidual>,
}

/// What the constraints of one frame were built from, to rebuild only
/// frames whose constraints changed (so the fitter reuses the others).
#[derive(Clone, Debug, Default, PartialEq)]
struct FrameKey {
    /// Bit 0: left foot held; bit 1: right foot held.
    feet: u8,
    /// `(id, revision)` of the pins covering the frame, in pin order.
    pins: Vec<(u64, u64)>,
}

#[derive(Clone, Debug)]
struct Snapshot {
    pins: Vec<Pin>,
    options: EditorOptions,
}

/// One editing session over an [`EditorClip`]: pins on joints, options,
/// undo and redo. Every edit refits the motion incrementally (only frames
/// whose constraints changed are solved again; see [`IncrementalFitter`]).
#[derive(Debug)]
pub struct Session {
    clip: Arc<EditorClip>,
    fitter: IncrementalFitter,
    pins: Vec<Pin>,
    options: EditorOptions,
    history: Vec<Snapshot>,
    cursor: usize,
    keys: Vec<FrameKey>,
    next_id: u64,
    next_revision: u64,
    last: Option<FitSummary>,
    world: Vec<WorldTransform>,
}

impl Session {
    /// A session with no pins and `options`, fitted once (holding the feet
    /// when asked, the motion is then the original one up to the fit's
    /// tolerance).
    ///
    /// # Errors
    /// Invalid options, or a failing fit.
    pub fn new(clip: Arc<EditorClip>, options: EditorOptions) -> Result<Self, Error> {
        options.validate()?;
        let mut fitter = IncrementalFitter::new(
            clip.clip.skeleton.clone(),
            clip.clip.motion.clone(),
            clip.height,
            options.fit_options(&clip.map),
        )?;
        if options.limits {
            fitter.set_limits(clip.limits.clone());
        }
        let n = clip.frames();
        let mut s = Self {
            clip,
            fitter,
            pins: Vec::new(),
            options,
            history: vec![Snapshot {
                pins: Vec::new(),
                options,
            }],
            cursor: 0,
            keys: vec![FrameKey::default(); n],
            next_id: 1,
            next_revision: 1,
            last: None,
            world: Vec::new(),
        };
        s.sync()?;
        s.refit()?;
        Ok(s)
    }

    /// The clip edited.
    #[must_use]
    pub fn clip(&self) -> &Arc<EditorClip> {
        &self.clip
    }

    /// The pins, in the order they were added.
    #[must_use]
    pub fn pins(&self) -> &[Pin] {
        &self.pins
    }

    /// The options.
    #[must_use]
    pub fn options(&self) -> EditorOptions {
        self.options
    }

    /// The last fit.
    #[must_use]
    pub fn last_fit(&self) -> Option<&FitSummary> {
        self.last.as_ref()
    }

    /// The edited motion as a clip, its travel on the joint that carried
    /// it in the original ([`TravelJoint::carry`]: the fitter moves the
    /// root, so a still root's displacement goes into its walking child's
    /// channels; every joint's world transform is the edit's).
    #[must_use]
    pub fn edited_clip(&self) -> Clip {
        let skeleton = &self.clip.clip.skeleton;
        let motion = match self.fitter.current() {
            None => self.clip.clip.motion.clone(),
            // The travel joint was found on this skeleton, so carrying
            // cannot fail; if it did, the fitted motion is the same motion.
            Some((m, _)) => self
                .clip
                .travel
                .carry(skeleton, m)
                .unwrap_or_else(|_| m.clone()),
        };
        Clip {
            skeleton: skeleton.clone(),
            motion,
        }
    }

    /// The frames covered by the pins, summed over the pins.
    #[must_use]
    pub fn pin_frames(&self) -> usize {
        self.pins
            .iter()
            .map(|p| p.spec.last - p.spec.first + 1)
            .sum()
    }

    /// [`EditorClip::session_bytes`] for this session as it is now.
    #[must_use]
    pub fn estimated_bytes(&self) -> u64 {
        self.clip.session_bytes(&self.options, self.pin_frames())
    }

    /// Whether there is an edit to undo.
    #[must_use]
    pub fn can_undo(&self) -> bool {
        self.cursor > 0
    }

    /// Whether there is an undone edit to redo.
    #[must_use]
    pub fn can_redo(&self) -> bool {
        self.cursor + 1 < self.history.len()
    }

    /// The number of edits since the session began (its position in the
    /// history).
    #[must_use]
    pub fn revision(&self) -> usize {
        self.cursor
    }

    /// Adds a pin and refits; returns its id.
    ///
    /// # Errors
    /// An invalid pin (joint or frames out of range, nothing held,
    /// non-finite values), too many pins; the session is then unchanged.
    pub fn add_pin(&mut self, spec: PinSpec) -> Result<u64, Error> {
        self.check_pin(&spec)?;
        if self.pins.len() >= MAX_PINS {
            return Err(Error::out_of_range(
                "the pins of a session",
                (MAX_PINS + 1) as f64,
                format!("at most {MAX_PINS}"),
            ));
        }
        let id = self.next_id;
        let revision = self.bump();
        let mut pins = self.pins.clone();
        pins.push(Pin { id, revision, spec });
        self.commit(pins, self.options)?;
        self.next_id += 1;
        Ok(id)
    }

    /// Replaces what pin `id` asks and refits.
    ///
    /// # Errors
    /// An unknown pin or an invalid spec; the session is then unchanged.
    pub fn update_pin(&mut self, id: u64, spec: PinSpec) -> Result<(), Error> {
        self.update_pin_with(id, spec, false)
    }

    /// [`Session::update_pin`] that, with `merge`, replaces the last undo
    /// step instead of adding one when that step was an edit of this pin
    /// (the moves of one drag make one undo step).
    ///
    /// # Errors
    /// As [`Session::update_pin`].
    pub fn update_pin_with(&mut self, id: u64, spec: PinSpec, merge: bool) -> Result<(), Error> {
        self.check_pin(&spec)?;
        let i = self.pin_index(id)?;
        let revision = self.bump();
        let mut pins = self.pins.clone();
        pins[i] = Pin { id, revision, spec };
        let merge = merge && self.last_step_edited(id);
        self.commit_with(pins, self.options, merge)
    }

    /// Whether the newest history step (with nothing to redo) added or
    /// changed pin `id` and nothing else.
    fn last_step_edited(&self, id: u64) -> bool {
        if self.cursor == 0 || self.can_redo() {
            return false;
        }
        let (prev, now) = (&self.history[self.cursor - 1], &self.history[self.cursor]);
        if prev.options != now.options {
            return false;
        }
        let others =
            |pins: &[Pin]| -> Vec<Pin> { pins.iter().filter(|p| p.id != id).cloned().collect() };
        now.pins.iter().any(|p| p.id == id) && others(&prev.pins) == others(&now.pins)
    }

    /// Removes pin `id` and refits.
    ///
    /// # Errors
    /// An unknown pin.
    pub fn remove_pin(&mut self, id: u64) -> Result<(), Error> {
        let i = self.pin_index(id)?;
        let mut pins = self.pins.clone();
        pins.remove(i);
        self.commit(pins, self.options)
    }

    /// Replaces the options and refits.
    ///
    /// # Errors
    /// Invalid options; the session is then unchanged.
    pub fn set_options(&mut self, options: EditorOptions) -> Result<(), Error> {
        options.validate()?;
        self.commit(self.pins.clone(), options)
    }

    /// Undoes the last edit and refits; `false` when there is none.
    ///
    /// # Errors
    /// A failing fit.
    pub fn undo(&mut self) -> Result<bool, Error> {
        if !self.can_undo() {
            return Ok(false);
        }
        self.restore(self.cursor - 1)?;
        Ok(true)
    }

    /// Redoes the last undone edit and refits; `false` when there is none.
    ///
    /// # Errors
    /// A failing fit.
    pub fn redo(&mut self) -> Result<bool, Error> {
        if !self.can_redo() {
            return Ok(false);
        }
        self.restore(self.cursor + 1)?;
        Ok(true)
    }

    /// The drawn points of the edited motion (joints, then End Sites),
    /// `[x, y, z]` per point per frame, flattened.
    #[must_use]
    pub fn points(&mut self) -> Vec<f64> {
        let clip = Arc::clone(&self.clip);
        let mut out = Vec::with_capacity(clip.frames() * clip.point_count() * 3);
        let Some((motion, _)) = self.fitter.current() else {
            return clip.original_points();
        };
        for f in 0..motion.len() {
            forward_kinematics_into(
                &clip.clip.skeleton,
                motion.pose(f),
                motion.frame_translations(f),
                &mut self.world,
            );
            push_points(&clip.clip.skeleton, &self.world, &clip.end_sites, &mut out);
        }
        out
    }

    /// The world transform of `joint` at `frame` in the edited motion.
    #[must_use]
    pub fn world(&mut self, frame: usize, joint: usize) -> WorldTransform {
        match self.fitter.current() {
            Some((m, _)) => {
                forward_kinematics_into(
                    &self.clip.clip.skeleton,
                    m.pose(frame),
                    m.frame_translations(frame),
                    &mut self.world,
                );
                self.world[joint]
            }
            None => self.clip.original(frame, joint),
        }
    }

    fn bump(&mut self) -> u64 {
        self.next_revision += 1;
        self.next_revision
    }

    fn pin_index(&self, id: u64) -> Result<usize, Error> {
        self.pins
            .iter()
            .position(|p| p.id == id)
            .ok_or_else(|| Error::NotFound {
                what: format!("no pin {id} in this session"),
            })
    }

    fn check_pin(&self, spec: &PinSpec) -> Result<(), Error> {
        let sk = &self.clip.clip.skeleton;
        if spec.joint >= sk.len() {
            return Err(Error::joint(
                spec.joint.to_string(),
                format!(
                    "joint {} is out of range: the skeleton has {} joints",
                    spec.joint,
                    sk.len()
                ),
            ));
        }
        let n = self.clip.frames();
        if spec.first > spec.last || spec.last >= n {
            return Err(Error::FrameRangeOutOfRange {
                what: "a pin's frame range (end exclusive)".into(),
                start: spec.first,
                end: spec.last.saturating_add(1),
                frames: n,
            });
        }
        if spec.position.is_none() && spec.orientation.is_none() {
            return Err(Error::Empty {
                what: "a pin holds a position, an orientation or both; it has neither".into(),
            });
        }
        if let Some(p) = spec.position {
            // Farther than a million heights is no edit, and keeps every
            // squared distance far from overflow.
            if !p.is_finite() || p.length() > 1e6 * self.clip.height {
                return Err(Error::NotFinite {
                    what: format!("position {p} is not finite or absurdly far"),
                });
            }
        }
        if let Some(q) = spec.orientation
            && !(q.is_finite() && q.length() > 1e-9)
        {
            return Err(Error::NotFinite {
                what: "orientation is not finite or is the zero quaternion".into(),
            });
        }
        Ok(())
    }

    /// Makes `pins`/`options` current as a new history step and refits; on
    /// failure everything is as before.
    fn commit(&mut self, pins: Vec<Pin>, options: EditorOptions) -> Result<(), Error> {
        self.commit_with(pins, options, false)
    }

    /// [`Session::commit`]; with `merge` the new state replaces the newest
    /// history step.
    fn commit_with(
        &mut self,
        pins: Vec<Pin>,
        options: EditorOptions,
        merge: bool,
    ) -> Result<(), Error> {
        let before = (std::mem::replace(&mut self.pins, pins), self.options);
        if let Err(e) = self
            .apply_options(options)
            .and_then(|()| self.sync())
            .and_then(|()| self.refit())
        {
            self.pins = before.0;
            // The old state was valid, so going back cannot fail in a way
            // worse than the error reported.
            let _ = self
                .apply_options(before.1)
                .and_then(|()| self.sync())
                .and_then(|()| self.refit());
            return Err(e);
        }
        let snapshot = Snapshot {
            pins: self.pins.clone(),
            options: self.options,
        };
        if merge {
            self.history[self.cursor] = snapshot;
            return Ok(());
        }
        self.history.truncate(self.cursor + 1);
        self.history.push(snapshot);
        if self.history.len() > MAX_HISTORY {
            self.history.remove(0);
        }
        self.cursor = self.history.len() - 1;
        Ok(())
    }

    fn restore(&mut self, index: usize) -> Result<(), Error> {
        let snap = self.history[index].clone();
        self.pins = snap.pins;
        self.apply_options(snap.options)?;
        self.sync()?;
        self.refit()?;
        self.cursor = index;
        Ok(())
    }

    fn apply_options(&mut self, options: EditorOptions) -> Result<(), Error> {
        let o = self.options;
        if o.coarsest_spacing != options.coarsest_spacing
            || o.levels != options.levels
            || o.exact != options.exact
        {
            self.fitter
                .set_options(options.fit_options(&self.clip.map))?;
        }
        if o.limits != options.limits {
            self.fitter.set_limits(if options.limits {
                self.clip.limits.clone()
            } else {
                Vec::new()
            });
        }
        self.options = options;
        Ok(())
    }

    /// Rebuilds the constraints of the frames whose pins or held feet
    /// changed.
    fn sync(&mut self) -> Result<(), Error> {
        let clip = Arc::clone(&self.clip);
        let mut key = FrameKey::default();
        for f in 0..clip.frames() {
            key.pins.clear();
            key.pins.extend(
                self.pins
                    .iter()
                    .filter(|p| (p.spec.first..=p.spec.last).contains(&f))
                    .map(|p| (p.id, p.revision)),
            );
            key.feet = 0;
            if self.options.hold_feet {
                for foot in clip.planted(f) {
                    // A pin on a joint of this leg lets the foot go.
                    let pinned = self.pins.iter().any(|p| {
                        (p.spec.first..=p.spec.last).contains(&f) && clip.in_leg(foot, p.spec.joint)
                    });
                    if !pinned {
                        key.feet |= foot_bit(foot);
                    }
                }
            }
            if key == self.keys[f] {
                continue;
            }
            let mut cs = Vec::new();
            for foot in Foot::BOTH {
                if key.feet & foot_bit(foot) == 0 {
                    continue;
                }
                let Some(leg) = clip.map.limb(foot.leg()) else {
                    continue;
                };
                let ankle = leg.lower();
                let Some((p, q, ease)) = clip.hold(foot, f) else {
                    continue;
                };
                cs.push(
                    Constraint::position(BodyPoint::joint(ankle), p)?
                        .as_contact(true)
                        .with_ease(ease)?,
                );
                cs.push(Constraint::orientation(ankle, q)?.with_ease(ease)?);
            }
            for p in self
                .pins
                .iter()
                .filter(|p| (p.spec.first..=p.spec.last).contains(&f))
            {
                if let Some(t) = p.spec.position {
                    cs.push(Constraint::position(BodyPoint::joint(p.spec.joint), t)?);
                }
                if let Some(q) = p.spec.orientation {
                    cs.push(Constraint::orientation(p.spec.joint, q.normalize())?);
                }
            }
            self.fitter.constraints_mut().set_frame(f, cs);
            self.keys[f] = key.clone();
        }
        Ok(())
    }

    fn refit(&mut self) -> Result<(), Error> {
        let t0 = Instant::now();
        let report = self.fitter.refit()?.1.clone();
        let seconds = t0.elapsed().as_secs_f64();
        let h = self.clip.height;
        let mut residuals = Vec::with_capacity(self.pins.len());
        let pins = self.pins.clone();
        for p in &pins {
            let mut r = PinResidual {
                position_percent: 0.0,
                orientation_degrees: 0.0,
            };
            for f in p.spec.first..=p.spec.last {
                let w = self.world(f, p.spec.joint);
                if let Some(t) = p.spec.position {
                    r.position_percent = r
                        .position_percent
                        .max(100.0 * w.position_world.distance(t) / h);
                }
                if let Some(q) = p.spec.orientation {
                    let d = w.rotation_world.angle_between(q.normalize()).to_degrees();
                    r.orientation_degrees = r.orientation_degrees.max(d);
                }
            }
            residuals.push(r);
        }
        self.last = Some(FitSummary {
            report,
            seconds,
            residuals,
        });
        Ok(())
    }
}

fn foot_bit(foot: Foot) -> u8 {
    match foot {
        Foot::Left => 1,
        Foot::Right => 2,
    }
}
