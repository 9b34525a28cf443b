//! A motion quality report measured from two clips alone: an original
//! and an edited version of it, compared frame by frame.
//!
//! [`measure_quality`] answers what an edit did to the motion that the
//! fit report (constraint errors at the constrained frames) does not
//! show: planted feet that slide or sink, joints that jump for one frame,
//! accelerations that grow, bones that stretch.
//!
//! # Units and matching
//!
//! Every length is in **% of the character's height** `H`
//! ([`character_height`]`(skeleton, Some(motion))`): the original's height
//! `H_o` for figures of the original, the edited clip's own height `H_e`
//! for figures of the edited clip, so a retargeted character with longer
//! legs is measured against its own size. Joints of the two clips are
//! matched **by name** (joints of either clip without a namesake are
//! listed and skipped); an End Site is matched where both namesakes have
//! one and named `<joint>_end`. Both clips must have the same number of
//! frames. Foot contacts are the original's
//! ([`detect_contacts_with_height`] with [`QualityOptions::contacts`]):
//! the edit is judged on where the capture planted its feet.
//!
//! # Foot points
//!
//! Per foot the heel, ball and tip ([`foot_points`]) of the original, each
//! with its own planted intervals `I` and its own planted height `g_P`
//! ([`PointContacts::ground`]); its clearance above the floor `F_o`
//! ([`Contacts::floor`]) is `c_P = g_P − F_o`. The edited clip's point of
//! the same foot and kind is found on its own skeleton
//! ([`HumanoidMap::detect`], [`foot_points`]). Writing `p(f)` for a
//! point's world position at frame `f` and `xz(·)` for its horizontal
//! part:
//!
//! * **slide** over an interval `I`: `slide(I) = max_{a,b ∈ I} |xz(p(a)) −
//!   xz(p(b))| / H`, the diameter of the point's horizontal track, in the
//!   original and in the edited clip; the edit's own share (*beyond the
//!   capture's*) is `(D_e(I) − s̄(I)·D_o(I)) / H_e`, `D` the diameters
//!   and `s̄(I)` the mean over `I` of the edited foot's size over the
//!   original's (`s(f)` below): the capture's own slide at the edited
//!   foot's size, so that a foot pivoting as captured on a longer foot
//!   slides no more than the capture did (`slide_e(I) − slide_o(I)`
//!   where the sizes and heights agree);
//! * **depth** below the ground at frame `f`: `depth(f) = (G(x, z) +
//!   c_P·s(f) − y(f)) / H`, where for the original `G = F_o` and `s = 1`,
//!   and for the edited clip `G = surface.height(x, z)` when a surface is
//!   given, else its own floor `F_e`, and `s(f) = |ball_e − heel_e| /
//!   |ball_o − heel_o|` at frame `f` (the tip where a foot has no ball),
//!   the edited foot's size over the original's; where the foot has no
//!   point across a bone from the heel (a tip that is an End Site of the
//!   ankle, whose offset no BVH edit can scale) the legs' length ratio of
//!   the pops below, else the heights'. The
//!   edit's own share at a frame is `depth_e(f) − max(depth_o(f), 0)`:
//!   the edited point's depth beyond what the capture itself sank there
//!   (never crediting the edit for a capture that floats). The edited
//!   floor is the original's moved by the edit: `F_e = F_o + Δ`, over
//!   every foot point `P` and every frame the original plants it on or
//!   above its own ground, `Δ` the low percentile (the contacts' ground
//!   percentile, 5) of `y_e − c_P·s(f)` less that of `y_o − c_P` (the
//!   planted points' lowest heights less their clearances, in each clip:
//!   the floors the points stand on); without such frames, the
//!   floor detected on the edited clip as `F_o` is on the original. (Not
//!   detected on the edited clip alone: an edit that lifts toes the
//!   capture had sunk below its floor would raise that estimate, and its
//!   other points would read as below ground: 0.56 % on the morph of
//!   `cmu_max_131_01`, whose left toe the capture sinks 2.6 % of the
//!   height.) Maxima are
//!   taken over the point's contact frames and over the frames between
//!   them separately; a negative maximum means the point stayed that far
//!   above its ground.
//!
//! # Whole-body measures
//!
//! With `D[x](f) = |x(f) − ½(x(f−1) + x(f+1))|`, a point's deviation
//! from the mean of its neighbouring frames, per matched joint (and End
//! Site):
//!
//! * **pop** `(f) = max(0, D[p_e](f) − s(f)·D[p_o](f)) / H_e`, the pop
//!   the edit introduces: how much more the edited point deviates than
//!   the capture did, at the edited figure's scale `s` (for a point on a
//!   leg the edited legs' length over the original's at that frame, thigh
//!   plus shin, as the travel and every foot's swing scale with the legs;
//!   for the other points, or without two legs in both clips, `H_e/H_o`).
//!   A one-frame jump `δ` at frame `f` of a clip that is smooth there pops
//!   `|δ|` at `f` and `|δ|/2` at `f ± 1`; a figure scaled as a whole pops
//!   nothing, and nor does an edit that takes a captured jump out;
//! * **displacement pop** `(f) = |d(f) − ½(d(f−1) + d(f+1))| / H_e` with
//!   `d = p_e − p_o`, reported beside it: at least the pop where the
//!   heights agree, it also counts the capture's own jumps that the edit
//!   removed, and `s − 1` times those it scaled. Both are zero at the first and
//!   last frame, and within a frame of a capture glitch at that point
//!   (the original itself deviating from the mean of its neighbours by
//!   more than 5 % of its height: a synthetic T-pose frame, a marker
//!   swap; counted in [`QualityReport::pop_glitch_frames`]). The pop does
//!   not see an edit that turns a captured jump without growing it;
//! * **acceleration ratio** per joint: `(mean_f |Δ²p_e(f)| / H_e) /
//!   (mean_f |Δ²p_o(f)| / H_o)` with `Δ²p(f) = p(f+1) − 2p(f) + p(f−1)`;
//!   joints whose original mean is below `1e-9·H_o` per frame² (still) are
//!   left out;
//! * **bone drift** per bone (a matched non-root joint to its parent in
//!   each clip, whose length the original keeps within 1 % of `H_o`: a
//!   joint the capture moves along its parent, such as Bandai's pelvis
//!   with position channels under a still root, is no bone): `max(0,
//!   range_e / H_e − range_o / H_o)` with `range = max_f L(f) − min_f
//!   L(f)` of the bone length `L`: how much more the edit stretches the
//!   bone over the clip than the capture did.
//!
//! The per-frame series for plotting are the pop (max over joints) and
//! the **slide speed**: per frame `f ≥ 1` the largest `|xz(p(f)) −
//! xz(p(f−1))| / H` over the foot points planted (in the original) at
//! both `f − 1` and `f`, for each clip.

use std::ops::Range;

use glam::DVec3;
use serde::Serialize;

use crate::contacts::{body_point_world, percentile};
use crate::ik::{BodyPoint, HeightField};
use crate::{
    Clip, ContactOptions, Contacts, Error, Foot, FootPointKind, HumanoidMap, LimbId, PointContacts,
    Skeleton, WorldTransform, character_height, detect_contacts_with_height, foot_points,
    forward_kinematics_into,
};

#[cfg(feature = "render")]
mod plot;

#[cfg(feature = "render")]
pub use plot::render_quality_plot;

/// Options of [`measure_quality`].
///
/// ```
/// use spacetime::quality::QualityOptions;
/// let o = QualityOptions::default();
/// assert!(o.end_sites);
/// ```
#[derive(Clone, Debug, PartialEq)]
pub struct QualityOptions {
    /// How the original's (and, for its floor, the edited clip's) foot
    /// contacts are detected. Default [`ContactOptions::default`], the
    /// applications' own.
    pub contacts: ContactOptions,
    /// Whether End Sites count as points of the pop and acceleration
    /// measures. Default true.
    pub end_sites: bool,
}

impl Default for QualityOptions {
    fn default() -> Self {
        Self {
            contacts: ContactOptions::default(),
            end_sites: true,
        }
    }
}

/// A largest value and the frame where it is.
#[derive(Clone, Copy, Debug, PartialEq, Serialize)]
pub struct Peak {
    /// The value, % of the height.
    pub percent: f64,
    /// The frame.
    pub frame: usize,
}

/// A largest slide over a contact interval.
#[derive(Clone, Copy, Debug, PartialEq, Serialize)]
pub struct SlidePeak {
    /// The slide, % of the height (for the edit's share, edited % minus
    /// original %).
    pub percent: f64,
    /// The contact interval `[start, end)`, frames.
    pub interval: [usize; 2],
    /// The two frames of the interval farthest apart horizontally (the
    /// edited clip's, for the edit's share).
    pub frames: [usize; 2],
}

/// The largest depths below the ground over a set of frames.
#[derive(Clone, Copy, Debug, PartialEq, Serialize)]
pub struct DepthPeaks {
    /// The edited point's largest `depth_e(f)`.
    pub edited: Peak,
    /// The original point's largest `depth_o(f)`.
    pub original: Peak,
    /// The largest `depth_e(f) − max(depth_o(f), 0)`: the edit's own.
    pub beyond: Peak,
}

/// One foot point's slides and depths.
#[derive(Clone, Debug, PartialEq, Serialize)]
pub struct PointQuality {
    /// The foot.
    pub foot: Foot,
    /// Heel, ball or tip.
    pub kind: FootPointKind,
    /// The original's joint of the point (an End Site as `<joint>_end`).
    pub original_point: String,
    /// The edited clip's.
    pub edited_point: String,
    /// The point's contact intervals in the original.
    pub contacts: usize,
    /// The planted frames.
    pub planted_frames: usize,
    /// The largest slide of the edited point over one contact.
    pub slide_edited: Option<SlidePeak>,
    /// The largest slide of the original point over one contact.
    pub slide_original: Option<SlidePeak>,
    /// The largest `slide_e(I) − slide_o(I)` over the contacts `I`.
    pub slide_beyond: Option<SlidePeak>,
    /// Depths during the point's contacts (`None` without contacts).
    pub depth_in_contact: Option<DepthPeaks>,
    /// Depths between them (`None` when planted throughout).
    pub depth_between: Option<DepthPeaks>,
}

impl PointQuality {
    /// `"left heel"`, `"right tip"`, ….
    #[must_use]
    pub fn label(&self) -> String {
        format!("{} {}", self.foot.name(), self.kind.name())
    }
}

/// A largest per-joint value with its joint and frame.
#[derive(Clone, Debug, PartialEq, Serialize)]
pub struct JointPeak {
    /// The joint (the edited clip's name; an End Site as `<joint>_end`).
    pub joint: String,
    /// The frame.
    pub frame: usize,
    /// The value, % of the edited height.
    pub percent: f64,
}

/// The largest acceleration ratio.
#[derive(Clone, Debug, PartialEq, Serialize)]
pub struct AccelRatio {
    /// The joint.
    pub joint: String,
    /// `(mean |Δ²p_e| / H_e) / (mean |Δ²p_o| / H_o)`.
    pub ratio: f64,
    /// The edited joint's mean `|Δ²p_e| / H_e`, % per frame².
    pub edited_percent: f64,
    /// The original joint's mean `|Δ²p_o| / H_o`, % per frame².
    pub original_percent: f64,
}

/// The largest bone drift.
#[derive(Clone, Debug, PartialEq, Serialize)]
pub struct BoneDrift {
    /// The bone's child joint.
    pub joint: String,
    /// Its parent in the edited clip.
    pub parent: String,
    /// `max(0, range_e / H_e − range_o / H_o)`, %.
    pub percent: f64,
    /// The edited bone's length range over the clip, % of `H_e`.
    pub edited_change_percent: f64,
    /// The original bone's, % of `H_o`.
    pub original_change_percent: f64,
}

/// A foot point's worst value over all points.
#[derive(Clone, Debug, PartialEq, Serialize)]
pub struct PointPeak {
    /// The point, `"left ball"`.
    pub point: String,
    /// The value, %.
    pub percent: f64,
    /// Its frame (for a slide: the interval's start).
    pub frame: usize,
}

/// The worst foot values over all points, the headline numbers.
#[derive(Clone, Debug, Default, PartialEq, Serialize)]
pub struct WorstFeet {
    /// The largest slide beyond the capture's.
    pub slide_beyond: Option<PointPeak>,
    /// The largest depth beyond the capture's during contacts.
    pub depth_in_contact: Option<PointPeak>,
    /// …between contacts.
    pub depth_between: Option<PointPeak>,
}

/// Per-frame series for plotting, one value per frame, % of the height.
#[derive(Clone, Debug, Default, PartialEq, Serialize)]
pub struct QualitySeries {
    /// The pop the edit introduces, max over joints (0 at the first and
    /// last frame).
    pub pop: Vec<f64>,
    /// The displacement's pop, max over joints.
    pub displacement_pop: Vec<f64>,
    /// The edited clip's largest planted-point slide speed, % of `H_e`
    /// per frame (0 at frame 0).
    pub slide_speed_edited: Vec<f64>,
    /// The original's, % of `H_o` per frame.
    pub slide_speed_original: Vec<f64>,
}

/// What [`measure_quality`] found. See the [module](self) for the
/// definitions.
#[derive(Clone, Debug, PartialEq, Serialize)]
pub struct QualityReport {
    /// Frames compared.
    pub frames: usize,
    /// `H_o`, the original's units.
    pub original_height: f64,
    /// `H_e`, the edited clip's units.
    pub edited_height: f64,
    /// `F_o`, the original's floor (`None` without feet measured).
    pub original_floor: Option<f64>,
    /// `F_e`, the edited clip's floor.
    pub edited_floor: Option<f64>,
    /// Whether the edited depths are against a given surface (else `F_e`).
    pub surface: bool,
    /// Matched joints.
    pub matched_joints: usize,
    /// Matched End Sites (0 unless [`QualityOptions::end_sites`]).
    pub matched_end_sites: usize,
    /// Joints of the original without a namesake in the edited clip.
    pub unmatched_original: Vec<String>,
    /// Joints of the edited clip without a namesake in the original.
    pub unmatched_edited: Vec<String>,
    /// Why the feet were not measured (`None` when they were).
    pub feet_note: Option<String>,
    /// Per foot point, left heel first.
    pub points: Vec<PointQuality>,
    /// The worst foot values.
    pub worst: WorstFeet,
    /// Frames whose pop was not judged at some point because the original
    /// itself jumps there by more than 5 % of its height in one frame
    /// (a capture glitch or a synthetic T-pose frame), ± 1 frame.
    pub pop_glitch_frames: usize,
    /// Frames where a foot point of the original is a capture glitch (a
    /// spike off its own track: farther than half the foot's length from
    /// its median over the 7 frames around it, such as a marker swap or a
    /// frame 0 that is not of the take): the depth of that foot is not
    /// judged there, as the edit carries its neighbours' displacement
    /// across such frames and leaves the glitch as captured.
    pub foot_glitch_frames: usize,
    /// The largest pop the edit introduces (`None` without matched joints
    /// or with fewer than 3 frames).
    pub pop: Option<JointPeak>,
    /// The largest pop of the displacement `d = p_e − p_o` (see the
    /// module): at least [`pop`](Self::pop) where the heights agree, and
    /// also counting the capture's own jitter that the edit removed or
    /// scaled.
    pub displacement_pop: Option<JointPeak>,
    /// The largest acceleration ratio (`None` when every joint is still
    /// or there are fewer than 3 frames).
    pub accel: Option<AccelRatio>,
    /// The largest bone drift (`None` without matched bones that the
    /// original keeps rigid).
    pub bone_drift: Option<BoneDrift>,
    /// The per-frame series.
    pub series: QualitySeries,
}

impl QualityReport {
    /// The report in one line:
    ///
    /// ```text
    /// quality: pop 0.31 % (RightLeg @ 134; displacement 0.48 % @ 134), slide +0.12 % (left ball), below ground 0.05 % in contact / 0.20 % between, accel x1.08 (LeftFoot), bone drift 0.00 %
    /// ```
    ///
    /// *slide* is the largest slide beyond the capture's (negative when the
    /// edit slides every point less than the capture did), *below ground*
    /// the largest depth beyond the capture's (0 when the edited points
    /// never sink deeper than the capture's), *accel* the largest
    /// acceleration ratio.
    #[must_use]
    pub fn summary_line(&self) -> String {
        let pop = match (&self.pop, &self.displacement_pop) {
            (Some(p), Some(d)) => format!(
                "pop {:.2} % ({} @ {}; displacement {:.2} % @ {})",
                p.percent, p.joint, p.frame, d.percent, d.frame
            ),
            _ => "pop -".to_owned(),
        };
        let feet = match (&self.feet_note, &self.worst.slide_beyond) {
            (Some(note), _) => format!("feet not measured ({note})"),
            (None, slide) => {
                let slide = slide.as_ref().map_or_else(
                    || "slide - (no contacts)".to_owned(),
                    |s| format!("slide {:+.2} % ({})", s.percent, s.point),
                );
                let depth = |p: &Option<PointPeak>| {
                    p.as_ref().map_or_else(
                        || "-".to_owned(),
                        |p| format!("{:.2} %", p.percent.max(0.0)),
                    )
                };
                format!(
                    "{slide}, below ground {} in contact / {} between",
                    depth(&self.worst.depth_in_contact),
                    depth(&self.worst.depth_between)
                )
            }
        };
        let accel = match &self.accel {
            Some(a) => format!("accel x{:.2} ({})", a.ratio, a.joint),
            None => "accel -".to_owned(),
        };
        let drift = match &self.bone_drift {
            Some(b) if b.percent >= 0.005 => format!("bone drift {:.2} % ({})", b.percent, b.joint),
            Some(_) => "bone drift 0.00 %".to_owned(),
            None => "bone drift -".to_owned(),
        };
        format!("quality: {pop}, {feet}, {accel}, {drift}")
    }

    /// The per-point table: per foot point its contacts, its largest slide
    /// (edited, original, beyond the original's, with the interval) and
    /// its largest depths in contact and between contacts (edited,
    /// original, beyond, with the frame of the beyond value), all in % of
    /// the height. One line per point after two header lines; `-` where a
    /// value does not exist.
    #[must_use]
    pub fn point_table(&self) -> String {
        let mut out = format!(
            "  {:<11}  {:>8}  {:<40}  {:<34}  {}\n",
            "",
            "",
            "largest slide over a contact, %",
            "largest depth in contact, %",
            "largest depth between contacts, %"
        );
        let cols = ["edited", "original", "beyond"];
        out.push_str(&format!(
            "  {:<11}  {:>8}  {:>8}  {:>8}  {:>8}  {:<10}  {:>8}  {:>8}  {:>8}  {:>4}  {:>8}  {:>8}  {:>8}  {:>4}\n",
            "point",
            "contacts",
            cols[0],
            cols[1],
            cols[2],
            "interval",
            cols[0],
            cols[1],
            cols[2],
            "at",
            cols[0],
            cols[1],
            cols[2],
            "at",
        ));
        if let Some(note) = &self.feet_note {
            out.push_str(&format!("  (feet not measured: {note})\n"));
            return out;
        }
        let v = |p: Option<f64>| p.map_or_else(|| format!("{:>8}", "-"), |x| format!("{x:>8.3}"));
        let signed =
            |p: Option<f64>| p.map_or_else(|| format!("{:>8}", "-"), |x| format!("{x:>+8.3}"));
        let depth = |d: &Option<DepthPeaks>| {
            format!(
                "{}  {}  {}  {:>4}",
                v(d.map(|d| d.edited.percent)),
                v(d.map(|d| d.original.percent)),
                signed(d.map(|d| d.beyond.percent)),
                d.map_or_else(|| "-".to_owned(), |d| d.beyond.frame.to_string()),
            )
        };
        for p in &self.points {
            let interval = p.slide_beyond.map_or_else(
                || "-".to_owned(),
                |s| format!("{}..{}", s.interval[0], s.interval[1]),
            );
            out.push_str(&format!(
                "  {:<11}  {:>8}  {}  {}  {}  {:<10}  {}  {}\n",
                p.label(),
                p.contacts,
                v(p.slide_edited.map(|s| s.percent)),
                v(p.slide_original.map(|s| s.percent)),
                signed(p.slide_beyond.map(|s| s.percent)),
                interval,
                depth(&p.depth_in_contact),
                depth(&p.depth_between),
            ));
        }
        out
    }
}

/// A joint whose distance to its parent changes by more than this
/// fraction of `H_o` over the original is not a bone (see the module).
const MAX_BONE_CHANGE: f64 = 0.01;

/// A point of the original that deviates from the mean of its neighbouring
/// frames by more than this percentage of the height jumps: no captured
/// limb moves so (a swinging foot at 30 fps deviates about 1 %), so it is
/// a glitch of the capture, and the edit's pop is not judged within a
/// frame of it.
const GLITCH_PERCENT: f64 = 5.0;

/// A matched point of both clips.
struct Matched {
    name: String,
    original: BodyPoint,
    edited: BodyPoint,
}

/// One foot point to measure.
struct FootPoint {
    foot: Foot,
    contacts: PointContacts,
    original_name: String,
    edited_name: String,
    edited: BodyPoint,
}

/// The foot set-up: the original's contacts, the edited floor and the
/// points of both clips.
struct Feet {
    contacts: Contacts,
    /// Set once the pass has the tracks ([`edited_floor_from_shift`]).
    edited_floor: f64,
    points: Vec<FootPoint>,
    /// Per foot, the heel and the size point (ball, else tip) of each
    /// clip: `(heel_o, toe_o, heel_e, toe_e)`.
    sizes: [Option<[BodyPoint; 4]>; 2],
}

/// The name of a body point: its joint, or `<joint>_end` off the joint.
fn point_name(skeleton: &Skeleton, p: BodyPoint) -> String {
    let name = &skeleton.joint(p.joint).name;
    if p.offset_local.length() > 0.0 {
        format!("{name}_end")
    } else {
        name.clone()
    }
}

fn both_legs(map: &HumanoidMap) -> bool {
    map.limb(LimbId::LeftLeg).is_some() && map.limb(LimbId::RightLeg).is_some()
}

/// The foot points of `skeleton` per foot (left, right), `None` without
/// two legs.
fn feet_points(
    skeleton: &Skeleton,
    map: &HumanoidMap,
) -> Option<[Vec<(FootPointKind, BodyPoint)>; 2]> {
    let pts = |foot: Foot| {
        map.limb(foot.leg())
            .map(|leg| foot_points(skeleton, leg.lower(), leg.end()))
    };
    Some([pts(Foot::Left)?, pts(Foot::Right)?])
}

impl Feet {
    /// The foot set-up, or why there is none.
    fn new(
        [original, edited]: [&Clip; 2],
        [map_o, map_e]: [&HumanoidMap; 2],
        heights: (f64, f64),
        options: &QualityOptions,
    ) -> Result<Result<Feet, String>, Error> {
        if !both_legs(map_o) {
            return Ok(Err("the original has no two legs".into()));
        }
        let Some(pts_e) = feet_points(&edited.skeleton, map_e) else {
            return Ok(Err("the edited clip has no two legs".into()));
        };
        let contacts = detect_contacts_with_height(
            &original.skeleton,
            &original.motion,
            map_o,
            heights.0,
            &options.contacts,
        )?;
        let mut points = Vec::new();
        let mut sizes = [None, None];
        for (k, foot) in Foot::BOTH.into_iter().enumerate() {
            let fc = contacts.foot(foot);
            let find_e =
                |kind: FootPointKind| pts_e[k].iter().find(|(kk, _)| *kk == kind).map(|(_, p)| *p);
            for pc in &fc.points {
                if let Some(e) = find_e(pc.kind) {
                    points.push(FootPoint {
                        foot,
                        contacts: pc.clone(),
                        original_name: point_name(&original.skeleton, pc.point),
                        edited_name: point_name(&edited.skeleton, e),
                        edited: e,
                    });
                }
            }
            let pair = |kind: FootPointKind| Some((fc.point(kind)?.point, find_e(kind)?));
            // The size is measured across a bone: a tip that is an End Site
            // of the ankle itself keeps the input's offset in every edit a
            // BVH carries (End Sites have no channels; a morph that grows
            // the foot cannot grow it), so its distance from the heel says
            // nothing of the edited foot's size.
            if let (Some((ho, he)), Some((to, te))) = (
                pair(FootPointKind::Heel),
                pair(FootPointKind::Ball).or_else(|| pair(FootPointKind::Tip)),
            ) && to.joint != ho.joint
                && te.joint != he.joint
            {
                sizes[k] = Some([ho, to, he, te]);
            }
        }
        Ok(Ok(Feet {
            contacts,
            edited_floor: f64::NAN,
            points,
            sizes,
        }))
    }
}

/// A clip whose motion fits its skeleton (the fields of [`Clip`] are
/// public, so this is checked rather than assumed).
fn check_clip(clip: &Clip, what: &str) -> Result<(), Error> {
    let (sk, m) = (&clip.skeleton, &clip.motion);
    if m.pose(0).len() != sk.len() || m.frame_translations(0).len() != sk.translated_joints().len()
    {
        return Err(Error::Incompatible {
            what: format!(
                "the {what} clip's motion is not a motion of its skeleton ({} rotations for {} joints)",
                m.pose(0).len(),
                sk.len()
            ),
        });
    }
    Ok(())
}

/// Matched joints and End Sites, and the unmatched names of each clip.
fn match_points(
    original: &Skeleton,
    edited: &Skeleton,
    end_sites: bool,
) -> (Vec<Matched>, usize, Vec<String>, Vec<String>) {
    let mut matched = Vec::new();
    let mut ends = 0;
    let mut unmatched_o = Vec::new();
    for (i, j) in original.joints().iter().enumerate() {
        let Some(k) = edited.find(&j.name) else {
            unmatched_o.push(j.name.clone());
            continue;
        };
        matched.push(Matched {
            name: edited.joint(k).name.clone(),
            original: BodyPoint::joint(i),
            edited: BodyPoint::joint(k),
        });
        if end_sites && let (Some(a), Some(b)) = (j.end_site, edited.joint(k).end_site) {
            ends += 1;
            matched.push(Matched {
                name: format!("{}_end", j.name),
                original: BodyPoint::at(i, a),
                edited: BodyPoint::at(k, b),
            });
        }
    }
    let unmatched_e = edited
        .joints()
        .iter()
        .filter(|j| original.find(&j.name).is_none())
        .map(|j| j.name.clone())
        .collect();
    (matched, ends, unmatched_o, unmatched_e)
}

/// The horizontal diameter of `points` (their XZ parts) and the indices
/// of a farthest pair, `(0.0, 0, 0)` for fewer than two points. The
/// farthest pair lies on the convex hull, so only hull vertices are
/// compared.
fn xz_diameter(points: &[DVec3]) -> (f64, usize, usize) {
    if points.len() < 2 {
        return (0.0, 0, 0);
    }
    let mut idx: Vec<usize> = (0..points.len()).collect();
    idx.sort_by(|&a, &b| {
        points[a]
            .x
            .total_cmp(&points[b].x)
            .then(points[a].z.total_cmp(&points[b].z))
    });
    let cross = |o: usize, a: usize, b: usize| {
        let (po, pa, pb) = (points[o], points[a], points[b]);
        (pa.x - po.x) * (pb.z - po.z) - (pa.z - po.z) * (pb.x - po.x)
    };
    // Andrew's monotone chain.
    let mut hull: Vec<usize> = Vec::with_capacity(2 * idx.len());
    let reversed: Vec<usize> = idx.iter().rev().copied().collect();
    for order in [&idx, &reversed] {
        let start = hull.len();
        for &i in order {
            while hull.len() >= start + 2
                && cross(hull[hull.len() - 2], hull[hull.len() - 1], i) <= 0.0
            {
                hull.pop();
            }
            hull.push(i);
        }
        hull.pop();
    }
    if hull.is_empty() {
        hull.push(idx[0]);
    }
    let xz = |i: usize| glam::DVec2::new(points[i].x, points[i].z);
    let mut best = (0.0, idx[0], idx[0]);
    for (n, &a) in hull.iter().enumerate() {
        for &b in &hull[n + 1..] {
            let d = xz(a).distance(xz(b));
            if d > best.0 {
                best = (d, a.min(b), a.max(b));
            }
        }
    }
    best
}

/// Running maxima of a value with its frame.
#[derive(Clone, Copy)]
struct Max(Option<Peak>);

impl Max {
    fn add(&mut self, percent: f64, frame: usize) {
        if percent.is_finite() && self.0.is_none_or(|p| percent > p.percent) {
            self.0 = Some(Peak { percent, frame });
        }
    }
}

/// The depth peaks of one point over `frames` (its contact frames or the
/// others).
fn depth_peaks(
    frames: impl Iterator<Item = usize>,
    depth_o: &[f64],
    depth_e: &[f64],
) -> Option<DepthPeaks> {
    let (mut e, mut o, mut b) = (Max(None), Max(None), Max(None));
    for f in frames {
        e.add(depth_e[f], f);
        o.add(depth_o[f], f);
        b.add(depth_e[f] - depth_o[f].max(0.0), f);
    }
    Some(DepthPeaks {
        edited: e.0?,
        original: o.0?,
        beyond: b.0?,
    })
}

/// The slide peaks of one point over its contact intervals:
/// `(edited, original, beyond)`.
fn slide_peaks(
    intervals: &[Range<usize>],
    [track_o, track_e]: [&[DVec3]; 2],
    scale: &[f64],
    heights: (f64, f64),
) -> [Option<SlidePeak>; 3] {
    let mut out: [Option<SlidePeak>; 3] = [None; 3];
    let mut keep = |k: usize, s: SlidePeak| {
        if s.percent.is_finite() && out[k].is_none_or(|o| s.percent > o.percent) {
            out[k] = Some(s);
        }
    };
    for r in intervals {
        if r.is_empty() || r.end > track_o.len() {
            continue;
        }
        let (de, ae, be) = xz_diameter(&track_e[r.clone()]);
        let (dor, ao, bo) = xz_diameter(&track_o[r.clone()]);
        let (pe, po) = (100.0 * de / heights.1, 100.0 * dor / heights.0);
        // The capture's slide at the edited foot's size.
        let s = scale[r.clone()].iter().sum::<f64>() / r.len() as f64;
        let interval = [r.start, r.end];
        let frames_e = [r.start + ae, r.start + be];
        keep(
            0,
            SlidePeak {
                percent: pe,
                interval,
                frames: frames_e,
            },
        );
        keep(
            1,
            SlidePeak {
                percent: po,
                interval,
                frames: [r.start + ao, r.start + bo],
            },
        );
        keep(
            2,
            SlidePeak {
                percent: 100.0 * (de - s * dor) / heights.1,
                interval,
                frames: frames_e,
            },
        );
    }
    out
}

/// Measures how `edited` differs from `original` in the ways an edit can
/// spoil a motion: foot slide and depth below the ground per foot point,
/// one-frame pops, acceleration ratios and bone-length drift. The
/// definitions are the [module](self)'s. `surface` is the ground the
/// edited clip walks on (a terrain), `None` for its own floor; the
/// original is always measured against its own floor.
///
/// Feet are measured where both clips have two legs
/// ([`HumanoidMap::detect`]); otherwise [`QualityReport::feet_note`] says
/// why and the whole-body measures are still reported. Fewer than 3
/// frames give no pop or acceleration (zero series), never NaN.
///
/// ```
/// use spacetime::quality::{QualityOptions, measure_quality};
/// let walk = spacetime::example_walk();
/// let r = measure_quality(&walk, &walk, None, &QualityOptions::default()).unwrap();
/// assert_eq!(r.pop.as_ref().unwrap().percent, 0.0);
/// assert!(r.summary_line().starts_with("quality: pop 0.00 %"));
/// ```
///
/// # Errors
/// An argument error ([`Error::is_argument`]) when the clips' frame counts differ (naming
/// both), a clip's motion does not fit its skeleton, or a contact option
/// is out of range.
pub fn measure_quality(
    original: &Clip,
    edited: &Clip,
    surface: Option<&dyn HeightField>,
    options: &QualityOptions,
) -> Result<QualityReport, Error> {
    check_clip(original, "original")?;
    check_clip(edited, "edited")?;
    let (mo, me) = (&original.motion, &edited.motion);
    let n = mo.len();
    if me.len() != n {
        return Err(Error::Incompatible {
            what: format!(
                "the original has {n} frames and the edited clip {}: a quality report compares \
             them frame by frame and needs the same number of frames",
                me.len()
            ),
        });
    }
    let (so, se) = (&original.skeleton, &edited.skeleton);
    let ho = character_height(so, Some(mo));
    let he = character_height(se, Some(me));
    let (matched, matched_end_sites, unmatched_original, unmatched_edited) =
        match_points(so, se, options.end_sites);
    // Each clip's humanoid map, for the feet and the pops' leg scale.
    let maps = [HumanoidMap::detect(so), HumanoidMap::detect(se)];
    let mut feet = Feet::new([original, edited], [&maps[0], &maps[1]], (ho, he), options)?;
    let bones: Vec<Bone> = matched
        .iter()
        .filter(|m| m.original.offset_local == DVec3::ZERO)
        .filter_map(|m| {
            let (i, k) = (m.original.joint, m.edited.joint);
            Some((i, so.parent(i)?, k, se.parent(k)?))
        })
        .collect();

    let legs = Legs::new(se, [&maps[0], &maps[1]], &matched);
    let pass = Pass::run(
        [original, edited],
        &matched,
        &bones,
        feet.as_ref().ok(),
        legs.as_ref(),
        (ho, he),
    );
    if let Ok(ft) = &mut feet {
        ft.edited_floor =
            match edited_floor_from_shift(ft, &pass, options.contacts.ground_percentile) {
                Some(floor) => floor,
                // No frame to measure the shift on: the floor detected on the
                // edited clip as the original's is.
                None => {
                    detect_contacts_with_height(
                        &edited.skeleton,
                        &edited.motion,
                        &maps[1],
                        he,
                        &options.contacts,
                    )?
                    .floor
                }
            };
    }
    let m = matched.len();
    let (pop, pop_series, glitch_frames) = pass.pop_peak(&pass.pops, &matched);
    let (displacement_pop, displacement_pop_series, _) =
        pass.pop_peak(&pass.displacement_pops, &matched);
    let accel = pass.accel_peak(&matched, (ho, he));
    let bone_drift = pass.bone_drift(se, &bones, ho, he);
    let mut series = QualitySeries {
        pop: pop_series,
        displacement_pop: displacement_pop_series,
        slide_speed_edited: vec![0.0; n],
        slide_speed_original: vec![0.0; n],
    };
    let mut points = Vec::new();
    let mut worst = WorstFeet::default();
    let mut foot_glitch_frames = 0;
    let (original_floor, edited_floor, feet_note) = match &feet {
        Err(note) => (None, None, Some(note.clone())),
        Ok(ft) => {
            let glitches = foot_glitches(ft, &pass);
            foot_glitch_frames = (0..n).filter(|&f| glitches[0][f] || glitches[1][f]).count();
            for (i, p) in ft.points.iter().enumerate() {
                let tracks = PointTracks {
                    original: &pass.track_o[i],
                    edited: &pass.track_e[i],
                    glitch: &glitches[usize::from(p.foot == Foot::Right)],
                };
                let q = point_quality(ft, p, tracks, &pass, surface, (ho, he), &mut series);
                worst.take(&q);
                points.push(q);
            }
            (Some(ft.contacts.floor), Some(ft.edited_floor), None)
        }
    };
    Ok(QualityReport {
        frames: n,
        original_height: ho,
        edited_height: he,
        original_floor,
        edited_floor,
        surface: surface.is_some(),
        matched_joints: m - matched_end_sites,
        matched_end_sites,
        unmatched_original,
        unmatched_edited,
        feet_note,
        points,
        worst,
        pop_glitch_frames: glitch_frames,
        foot_glitch_frames,
        pop,
        displacement_pop,
        accel,
        bone_drift,
        series,
    })
}

/// The legs of both clips, for the pop's scale: per leg its upper,
/// middle and lower joint in the original, then in the edit, and per
/// matched point whether it is on a leg (at or below an edited upper leg
/// joint).
struct Legs {
    chains: [[[usize; 3]; 2]; 2],
    on_leg: Vec<bool>,
}

impl Legs {
    fn new(se: &Skeleton, [map_o, map_e]: [&HumanoidMap; 2], matched: &[Matched]) -> Option<Legs> {
        let chain = |map: &HumanoidMap, foot: Foot| {
            map.limb(foot.leg())
                .map(|l| [l.upper(), l.middle(), l.lower()])
        };
        let chains = [
            [chain(map_o, Foot::Left)?, chain(map_o, Foot::Right)?],
            [chain(map_e, Foot::Left)?, chain(map_e, Foot::Right)?],
        ];
        let on_leg = matched
            .iter()
            .map(|m| {
                chains[1]
                    .iter()
                    .any(|c| se.is_ancestor_or_self(c[0], m.edited.joint))
            })
            .collect();
        Some(Legs { chains, on_leg })
    }

    /// The edited legs' length over the original's at one frame (thigh
    /// plus shin, both legs), `None` where a leg has no length.
    fn scale(&self, wo: &[WorldTransform], we: &[WorldTransform]) -> Option<f64> {
        let length = |w: &[WorldTransform], c: &[[usize; 3]; 2]| -> f64 {
            c.iter()
                .map(|&[a, b, k]| {
                    w[a].position_world.distance(w[b].position_world)
                        + w[b].position_world.distance(w[k].position_world)
                })
                .sum()
        };
        let (lo, le) = (length(wo, &self.chains[0]), length(we, &self.chains[1]));
        (lo > 0.0 && le.is_finite()).then(|| le / lo)
    }
}

/// The bones measured for drift: `(joint, parent)` in the original, then
/// in the edit.
type Bone = (usize, usize, usize, usize);

/// One pass over the frames of both clips: forward kinematics, the pop and
/// capture-glitch flag of every matched point at every frame, the summed
/// accelerations, the bone length ranges, the foot points' tracks and the
/// feet's size ratio per frame.
struct Pass {
    /// Frames and matched points.
    n: usize,
    m: usize,
    /// Per frame and point (`f·m + j`): the pop the edit introduces and
    /// the displacement's pop (% of the height), and whether the original
    /// itself jumps there by more than [`GLITCH_PERCENT`] (a synthetic
    /// T-pose frame, a marker swap).
    pops: Vec<f64>,
    displacement_pops: Vec<f64>,
    glitch: Vec<bool>,
    /// Per point, `Σ |x(f+1) − 2x(f) + x(f−1)|` of each clip.
    acc_o: Vec<f64>,
    acc_e: Vec<f64>,
    /// Per bone, `[min, max]` of its length in the original, then the edit.
    bone_range: Vec<[f64; 4]>,
    /// Per foot point, its world positions in each clip.
    track_o: Vec<Vec<DVec3>>,
    track_e: Vec<Vec<DVec3>>,
    /// Per foot, the edited foot's size over the original's, per frame.
    scale: [Vec<f64>; 2],
}

impl Pass {
    fn run(
        [original, edited]: [&Clip; 2],
        matched: &[Matched],
        bones: &[Bone],
        feet: Option<&Feet>,
        legs: Option<&Legs>,
        (ho, he): (f64, f64),
    ) -> Pass {
        let (so, se) = (&original.skeleton, &edited.skeleton);
        let (mo, me) = (&original.motion, &edited.motion);
        let (n, m) = (mo.len(), matched.len());
        let (mut wo, mut we): (Vec<WorldTransform>, Vec<WorldTransform>) = (Vec::new(), Vec::new());
        // The matched points of the last three frames.
        let mut ring_o = [
            vec![DVec3::ZERO; m],
            vec![DVec3::ZERO; m],
            vec![DVec3::ZERO; m],
        ];
        let mut ring_e = ring_o.clone();
        // The edited legs' length over the original's, same frames.
        let mut leg_scale = [1.0; 3];
        let foot_count = feet.map_or(0, |f| f.points.len());
        let mut out = Pass {
            n,
            m,
            pops: vec![0.0; n * m],
            displacement_pops: vec![0.0; n * m],
            glitch: vec![false; n * m],
            acc_o: vec![0.0; m],
            acc_e: vec![0.0; m],
            bone_range: vec![
                [
                    f64::INFINITY,
                    f64::NEG_INFINITY,
                    f64::INFINITY,
                    f64::NEG_INFINITY
                ];
                bones.len()
            ],
            track_o: vec![Vec::with_capacity(n); foot_count],
            track_e: vec![Vec::with_capacity(n); foot_count],
            scale: [vec![1.0; n], vec![1.0; n]],
        };
        for f in 0..n {
            forward_kinematics_into(so, mo.pose(f), mo.frame_translations(f), &mut wo);
            forward_kinematics_into(se, me.pose(f), me.frame_translations(f), &mut we);
            let slot = f % 3;
            leg_scale[slot] = legs.and_then(|l| l.scale(&wo, &we)).unwrap_or(he / ho);
            for (j, p) in matched.iter().enumerate() {
                ring_o[slot][j] = body_point_world(&wo, p.original);
                ring_e[slot][j] = body_point_world(&we, p.edited);
            }
            if f >= 2 {
                let (a, c, b) = ((f - 2) % 3, (f - 1) % 3, slot);
                for j in 0..m {
                    let d = |s: usize| ring_e[s][j] - ring_o[s][j];
                    out.displacement_pops[(f - 1) * m + j] =
                        100.0 * (d(c) - 0.5 * (d(a) + d(b))).length() / he;
                    let dev = |r: &[Vec<DVec3>; 3]| (r[c][j] - 0.5 * (r[a][j] + r[b][j])).length();
                    let jump = dev(&ring_o);
                    // The original's deviation at the edited figure's scale.
                    let scale = match legs {
                        Some(l) if l.on_leg[j] => leg_scale[c],
                        _ => he / ho,
                    };
                    out.pops[(f - 1) * m + j] =
                        f64::max(0.0, 100.0 * (dev(&ring_e) - scale * jump) / he);
                    out.glitch[(f - 1) * m + j] = 100.0 * jump / ho > GLITCH_PERCENT;
                    let acc = |r: &[Vec<DVec3>; 3]| (r[b][j] - 2.0 * r[c][j] + r[a][j]).length();
                    out.acc_o[j] += acc(&ring_o);
                    out.acc_e[j] += acc(&ring_e);
                }
            }
            for (r, &(i, pi, k, pk)) in out.bone_range.iter_mut().zip(bones) {
                let lo = wo[i].position_world.distance(wo[pi].position_world);
                let le = we[k].position_world.distance(we[pk].position_world);
                *r = [r[0].min(lo), r[1].max(lo), r[2].min(le), r[3].max(le)];
            }
            if let Some(ft) = feet {
                for (p, (to, te)) in ft
                    .points
                    .iter()
                    .zip(out.track_o.iter_mut().zip(out.track_e.iter_mut()))
                {
                    to.push(body_point_world(&wo, p.contacts.point));
                    te.push(body_point_world(&we, p.edited));
                }
                for (s, size) in out.scale.iter_mut().zip(&ft.sizes) {
                    // A foot whose size cannot be measured scales with the
                    // legs (the heights' ratio off them).
                    s[f] = leg_scale[slot];
                    if let Some([hoo, too, hee, tee]) = size {
                        let lo = body_point_world(&wo, *hoo).distance(body_point_world(&wo, *too));
                        let le = body_point_world(&we, *hee).distance(body_point_world(&we, *tee));
                        if lo > 1e-9 * ho && le.is_finite() {
                            s[f] = le / lo;
                        }
                    }
                }
            }
        }
        out
    }

    /// The largest pop, the per-frame series (max over points) and the
    /// number of frames left out next to a capture glitch (the pops within
    /// a frame of one are not judged).
    fn pop_peak(&self, pops: &[f64], matched: &[Matched]) -> (Option<JointPeak>, Vec<f64>, usize) {
        let (n, m) = (self.n, self.m);
        let mut glitch_frames = 0;
        let mut pop_series = vec![0.0; n];
        let mut pop_max: Option<(usize, usize, f64)> = None; // (point, frame, %)
        for (f, series) in pop_series
            .iter_mut()
            .enumerate()
            .take(n.saturating_sub(1))
            .skip(1)
        {
            let mut skipped = false;
            for j in 0..m {
                let near = |g: usize| self.glitch[g * m + j];
                if near(f - 1) || near(f) || near(f + 1) {
                    skipped = true;
                    continue;
                }
                let pop = pops[f * m + j];
                *series = f64::max(*series, pop);
                if pop_max.is_none_or(|(_, _, v)| pop > v) {
                    pop_max = Some((j, f, pop));
                }
            }
            glitch_frames += usize::from(skipped);
        }
        let pop = pop_max.map(|(j, frame, percent)| JointPeak {
            joint: matched[j].name.clone(),
            frame,
            percent,
        });
        (pop, pop_series, glitch_frames)
    }

    /// The point whose mean acceleration grew the most, edit over original.
    fn accel_peak(&self, matched: &[Matched], (ho, he): (f64, f64)) -> Option<AccelRatio> {
        let n = self.n;
        if n < 3 {
            return None;
        }
        let steps = (n - 2) as f64;
        (0..self.m)
            .filter_map(|j| {
                let o = 100.0 * self.acc_o[j] / steps / ho;
                let e = 100.0 * self.acc_e[j] / steps / he;
                (o > 1e-7 && o.is_finite() && e.is_finite()).then(|| AccelRatio {
                    joint: matched[j].name.clone(),
                    ratio: e / o,
                    edited_percent: e,
                    original_percent: o,
                })
            })
            .max_by(|a, b| a.ratio.total_cmp(&b.ratio))
    }

    /// The bone whose length changed the most beyond the capture's own.
    fn bone_drift(&self, se: &Skeleton, bones: &[Bone], ho: f64, he: f64) -> Option<BoneDrift> {
        self.bone_range
            .iter()
            .zip(bones)
            // A joint the capture itself moves along its parent (position
            // channels carrying motion, Bandai's pelvis under a still root)
            // is no bone.
            .filter(|(r, _)| r[1] - r[0] <= MAX_BONE_CHANGE * ho)
            .map(|(r, &(_, _, k, pk))| {
                let (co, ce) = (100.0 * (r[1] - r[0]) / ho, 100.0 * (r[3] - r[2]) / he);
                BoneDrift {
                    joint: se.joint(k).name.clone(),
                    parent: se.joint(pk).name.clone(),
                    percent: (ce - co).max(0.0),
                    edited_change_percent: ce,
                    original_change_percent: co,
                }
            })
            .max_by(|a, b| {
                a.percent
                    .total_cmp(&b.percent)
                    .then(a.edited_change_percent.total_cmp(&b.edited_change_percent))
            })
    }
}

/// One foot point's world positions in each clip, and its foot's
/// capture-glitch frames.
#[derive(Clone, Copy)]
struct PointTracks<'a> {
    original: &'a [DVec3],
    edited: &'a [DVec3],
    glitch: &'a [bool],
}

/// The edited clip's floor `F_e = F_o + Δ` (module docs): over every foot
/// point and every frame the original plants it on or above its own
/// ground, `Δ` is the low percentile `p` (the contacts' ground
/// percentile) of `y_e − c_P·s(f)` less that of `y_o − c_P`. `None`
/// without such frames (then the floor detected on the edited clip
/// stands).
fn edited_floor_from_shift(ft: &Feet, pass: &Pass, p: f64) -> Option<f64> {
    let floor_o = ft.contacts.floor;
    let (mut edited, mut original): (Vec<f64>, Vec<f64>) = (Vec::new(), Vec::new());
    for (i, pt) in ft.points.iter().enumerate() {
        let pc = &pt.contacts;
        let clearance = pc.ground - floor_o;
        let s = &pass.scale[usize::from(pt.foot == Foot::Right)];
        let (to, te) = (&pass.track_o[i], &pass.track_e[i]);
        for r in &pc.intervals {
            for f in r.clone().filter(|&f| f < to.len() && f < te.len()) {
                let (e, o) = (te[f].y - clearance * s[f], to[f].y - clearance);
                if to[f].y >= pc.ground && e.is_finite() && o.is_finite() {
                    edited.push(e);
                    original.push(o);
                }
            }
        }
    }
    let shift = percentile(&mut edited, p)? - percentile(&mut original, p)?;
    Some(floor_o + shift)
}

/// One foot point's slide and depth, from its tracks `[original, edited]`
/// (its slide speed added to `series` through its contacts).
fn point_quality(
    ft: &Feet,
    p: &FootPoint,
    tracks: PointTracks<'_>,
    pass: &Pass,
    surface: Option<&dyn HeightField>,
    (ho, he): (f64, f64),
    series: &mut QualitySeries,
) -> PointQuality {
    let PointTracks {
        original: to,
        edited: te,
        glitch,
    } = tracks;
    let n = pass.n;
    let (floor_o, floor_e) = (ft.contacts.floor, ft.edited_floor);
    let pc = &p.contacts;
    let clearance = pc.ground - floor_o;
    let s = &pass.scale[usize::from(p.foot == Foot::Right)];
    let depth_o: Vec<f64> = to.iter().map(|q| 100.0 * (pc.ground - q.y) / ho).collect();
    let depth_e: Vec<f64> = te
        .iter()
        .zip(s)
        .map(|(q, s)| {
            let g = surface.map_or(floor_e, |sf| sf.height(q.x, q.z));
            100.0 * (g + clearance * s - q.y) / he
        })
        .collect();
    let planted = |f: usize| pc.is_planted(f);
    let [slide_edited, slide_original, slide_beyond] =
        slide_peaks(&pc.intervals, [to, te], s, (ho, he));
    for r in &pc.intervals {
        for f in r.start + 1..r.end.min(n) {
            let step =
                |t: &[DVec3]| glam::DVec2::new(t[f].x - t[f - 1].x, t[f].z - t[f - 1].z).length();
            let (ve, vo) = (100.0 * step(te) / he, 100.0 * step(to) / ho);
            series.slide_speed_edited[f] = series.slide_speed_edited[f].max(ve);
            series.slide_speed_original[f] = series.slide_speed_original[f].max(vo);
        }
    }
    PointQuality {
        foot: p.foot,
        kind: pc.kind,
        original_point: p.original_name.clone(),
        edited_point: p.edited_name.clone(),
        contacts: pc.intervals.len(),
        planted_frames: pc.intervals.iter().map(|r| r.len()).sum(),
        slide_edited,
        slide_original,
        slide_beyond,
        depth_in_contact: depth_peaks(
            (0..n).filter(|&f| planted(f) && !glitch[f]),
            &depth_o,
            &depth_e,
        ),
        depth_between: depth_peaks(
            (0..n).filter(|&f| !planted(f) && !glitch[f]),
            &depth_o,
            &depth_e,
        ),
    }
}

/// Per foot, the frames where a point of the original foot is a capture
/// glitch ([`QualityReport::foot_glitch_frames`]; the same rule as the
/// holds', `crate::feet::mark_spikes` at half the foot's length).
fn foot_glitches(ft: &Feet, pass: &Pass) -> [Vec<bool>; 2] {
    let n = pass.n;
    let mut out = [vec![false; n], vec![false; n]];
    for (k, foot) in Foot::BOTH.into_iter().enumerate() {
        let tracks: Vec<&Vec<DVec3>> = ft
            .points
            .iter()
            .zip(&pass.track_o)
            .filter(|(p, _)| p.foot == foot)
            .map(|(_, t)| t)
            .collect();
        let Some(heel) = ft
            .points
            .iter()
            .zip(&pass.track_o)
            .find(|(p, _)| p.foot == foot && p.contacts.kind == FootPointKind::Heel)
            .map(|(_, t)| t)
        else {
            continue;
        };
        let mut sizes: Vec<f64> = (0..n)
            .map(|f| {
                tracks
                    .iter()
                    .map(|t| t[f].distance(heel[f]))
                    .fold(0.0, f64::max)
            })
            .collect();
        let Some(size) = crate::contacts::percentile(&mut sizes, 50.0) else {
            continue;
        };
        for t in tracks {
            crate::feet::mark_spikes(t, 0.5 * size, &mut out[k]);
        }
    }
    out
}

impl WorstFeet {
    /// Keeps `q`'s slide and depths where they are the worst so far.
    fn take(&mut self, q: &PointQuality) {
        let better = |w: &Option<PointPeak>, v: f64| w.as_ref().is_none_or(|w| v > w.percent);
        if let Some(sb) = q.slide_beyond
            && better(&self.slide_beyond, sb.percent)
        {
            self.slide_beyond = Some(PointPeak {
                point: q.label(),
                percent: sb.percent,
                frame: sb.interval[0],
            });
        }
        for (d, w) in [
            (&q.depth_in_contact, &mut self.depth_in_contact),
            (&q.depth_between, &mut self.depth_between),
        ] {
            if let Some(d) = d
                && better(w, d.beyond.percent)
            {
                *w = Some(PointPeak {
                    point: q.label(),
                    percent: d.beyond.percent,
                    frame: d.beyond.frame,
                });
            }
        }
    }
}

#[cfg(test)]
mod tests {
    #![allow(clippy::unwrap_used)] // tests may unwrap: a failure is the report

    use super::*;
    use crate::ik::FlatGround;
    use crate::{Joint, Motion, example_walk};

    /// `clip` with each frame's pose changed by `change(f, pose)`.
    fn with_poses(clip: &Clip, change: impl Fn(usize, &mut quatmap::Pose)) -> Clip {
        let poses = (0..clip.motion.len())
            .map(|f| {
                let mut p = clip.motion.pose(f).clone();
                change(f, &mut p);
                p
            })
            .collect();
        Clip {
            skeleton: clip.skeleton.clone(),
            motion: clip.motion.with_poses(&clip.skeleton, poses).unwrap(),
        }
    }

    /// `clip` with the root moved by `shift(f)` at every frame `f`.
    fn shifted(clip: &Clip, shift: impl Fn(usize) -> DVec3) -> Clip {
        with_poses(clip, |f, p| p.root_position += shift(f))
    }

    /// `by` at frame `k`, zero elsewhere: a one-frame jump for [`shifted`].
    fn jump_at(k: usize, by: DVec3) -> impl Fn(usize) -> DVec3 {
        move |f| if f == k { by } else { DVec3::ZERO }
    }

    fn measure(a: &Clip, b: &Clip, surface: Option<&dyn HeightField>) -> QualityReport {
        measure_quality(a, b, surface, &QualityOptions::default()).unwrap()
    }

    fn height(clip: &Clip) -> f64 {
        character_height(&clip.skeleton, Some(&clip.motion))
    }

    fn point(r: &QualityReport, foot: Foot, kind: FootPointKind) -> &PointQuality {
        r.points
            .iter()
            .find(|p| p.foot == foot && p.kind == kind)
            .unwrap()
    }

    #[test]
    fn a_clip_against_itself_is_clean() {
        let walk = example_walk();
        let r = measure(&walk, &walk, None);
        assert_eq!(r.frames, walk.motion.len());
        assert_eq!(r.points.len(), 6, "heel, ball and tip per foot");
        assert!(r.unmatched_original.is_empty() && r.unmatched_edited.is_empty());
        assert_eq!(r.matched_joints, walk.skeleton.len());
        assert_eq!(r.pop.as_ref().unwrap().percent, 0.0);
        assert!(r.series.pop.iter().all(|&p| p == 0.0));
        assert_eq!(r.bone_drift.as_ref().unwrap().percent, 0.0);
        assert!((r.accel.as_ref().unwrap().ratio - 1.0).abs() < 1e-12);
        for p in &r.points {
            assert!(p.contacts >= 3, "{}: {} contacts", p.label(), p.contacts);
            assert_eq!(p.slide_beyond.unwrap().percent, 0.0, "{}", p.label());
            assert_eq!(
                p.slide_edited.unwrap().percent,
                p.slide_original.unwrap().percent
            );
            // The capture's own depth is not the edit's: at most 0 beyond.
            let d = p.depth_in_contact.unwrap();
            assert_eq!(d.edited, d.original, "{}", p.label());
            assert!(d.beyond.percent.abs() < 1e-9, "{}: {:?}", p.label(), d);
            assert!(p.depth_between.unwrap().beyond.percent <= 1e-9);
        }
        assert_eq!(r.series.slide_speed_edited, r.series.slide_speed_original);
        let line = r.summary_line();
        assert!(
            line.starts_with("quality: pop 0.00 % (")
                && line.contains("slide +0.00 %")
                && line.contains("below ground 0.00 % in contact / 0.00 % between")
                && line.contains("accel x1.00")
                && line.ends_with("bone drift 0.00 %"),
            "{line}"
        );
        let table = r.point_table();
        assert_eq!(table.lines().count(), 8, "{table}");
        assert!(table.contains("left heel") && table.contains("right tip"));
    }

    #[test]
    fn a_glitch_of_the_capture_is_not_judged() {
        let walk = example_walk();
        let h = height(&walk);
        let k = 100;
        // The capture jumps 8 % of the height at frame k; the edit jumps
        // 9.6 % there (it scaled the glitch) and 2 % at frame 150.
        let at = |x: f64| jump_at(k, DVec3::new(x * h, 0.0, 0.0));
        let original = shifted(&walk, at(0.08));
        let (glitch, other) = (at(0.096), jump_at(150, DVec3::new(0.0, 0.02 * h, 0.0)));
        let edited = shifted(&walk, |f| glitch(f) + other(f));
        let r = measure(&original, &edited, None);
        let pop = r.pop.as_ref().unwrap();
        assert_eq!(pop.frame, 150, "{pop:?}");
        assert!((pop.percent - 2.0).abs() < 1e-9, "{pop:?}");
        assert!(r.series.pop[k - 1..=k + 1].iter().all(|&p| p == 0.0));
        assert_eq!(r.pop_glitch_frames, 3);
        // Without the glitch in the original the same edit pops there.
        let r = measure(&walk, &edited, None);
        assert!(r.pop.as_ref().unwrap().percent > 9.0, "{:?}", r.pop);
    }

    /// A captured slide repeated on a foot 1.3 times the size, 1.3 times
    /// as long, is no slide beyond the capture's; on a foot of the same
    /// size it is the difference.
    #[test]
    fn a_captured_slide_on_a_bigger_foot_is_no_slide_beyond() {
        let n = 20;
        let track = |k: f64| -> Vec<DVec3> {
            (0..n)
                .map(|f| DVec3::new(k * 0.01 * f as f64, 0.0, 0.0))
                .collect()
        };
        let (o, e) = (track(1.0), track(1.3));
        let heights = (1.0, 1.0);
        let contact = [Range { start: 0, end: n }];
        let peaks = |s: f64| slide_peaks(&contact[..], [&o, &e], &vec![s; n], heights);
        let [edited, original, beyond] = peaks(1.3);
        assert!((original.unwrap().percent - 19.0).abs() < 1e-9);
        assert!((edited.unwrap().percent - 1.3 * 19.0).abs() < 1e-9);
        assert!(beyond.unwrap().percent.abs() < 1e-9, "{beyond:?}");
        let [_, _, beyond] = peaks(1.0);
        assert!(
            (beyond.unwrap().percent - 0.3 * 19.0).abs() < 1e-9,
            "{beyond:?}"
        );
    }

    /// The built-in walk without toe joints (a DAZ-style foot: its tip an
    /// End Site of the ankle), with every joint OFFSET and the root's
    /// path scaled by `scale` but the End Sites kept, as a morph writes a
    /// grown figure: BVH End Sites carry no channels.
    fn toeless(walk: &Clip, scale: f64) -> Clip {
        let mut text = Vec::new();
        crate::write_bvh(&mut text, walk).unwrap();
        let text = String::from_utf8(text).unwrap();
        let (mut out, mut drop, mut column) = (String::new(), Vec::new(), 0usize);
        let mut in_end_site = false;
        let mut lines = text.lines();
        let scaled = |l: &str| -> String {
            let mut w = l.split_whitespace();
            let head = w.next().unwrap();
            let v: Vec<String> = w
                .map(|x| (x.parse::<f64>().unwrap() * scale).to_string())
                .collect();
            format!("{head} {}", v.join(" "))
        };
        while let Some(l) = lines.next() {
            let t = l.trim();
            if t.starts_with("JOINT") && t.contains("Toe") {
                // The toe joint becomes an End Site at its own offset.
                lines.next(); // {
                let offset = lines.next().unwrap().trim().to_string();
                let channels: usize = lines
                    .next()
                    .unwrap()
                    .split_whitespace()
                    .nth(1)
                    .unwrap()
                    .parse()
                    .unwrap();
                drop.extend(column..column + channels);
                column += channels;
                for _ in 0..4 {
                    lines.next(); // its own End Site
                }
                lines.next(); // }
                out += &format!("End Site\n{{\n{offset}\n}}\n");
            } else if t.starts_with("CHANNELS") {
                column += t
                    .split_whitespace()
                    .nth(1)
                    .unwrap()
                    .parse::<usize>()
                    .unwrap();
                out += &format!("{t}\n");
            } else if t.starts_with("OFFSET") {
                // An End Site's offset is kept, a joint's scaled.
                let l = if in_end_site {
                    t.to_string()
                } else {
                    scaled(t)
                };
                in_end_site = false;
                out += &format!("{l}\n");
            } else if t.starts_with("MOTION") {
                out += "MOTION\n";
                out += &format!("{}\n{}\n", lines.next().unwrap(), lines.next().unwrap());
                for l in lines.by_ref() {
                    let v: Vec<String> = l
                        .split_whitespace()
                        .enumerate()
                        .filter(|(i, _)| !drop.contains(i))
                        .map(|(i, x)| {
                            if i < 3 {
                                (x.parse::<f64>().unwrap() * scale).to_string()
                            } else {
                                x.to_string()
                            }
                        })
                        .collect();
                    out += &format!("{}\n", v.join(" "));
                }
            } else {
                in_end_site |= t == "End Site";
                out += &format!("{t}\n");
            }
        }
        crate::read_bvh_str(&out).unwrap().clip
    }

    /// A capture whose planted feet slide, repeated on a figure with 1.3
    /// times longer legs whose toe-less feet keep their End Sites (a morph
    /// cannot grow those): the heels' slide scales with the legs and is
    /// none beyond the capture's. Measured by the heel-to-tip distance,
    /// which stays the input's, the foot had not grown and 0.3 of the
    /// capture's slide read as the edit's (the DAZ dance's morph, 1.09 %).
    #[test]
    fn a_slide_repeated_on_longer_legs_with_end_site_toes_is_no_slide_beyond() {
        let walk = example_walk();
        let h = height(&walk);
        let n = walk.motion.len() as f64;
        let drift = |f: usize| DVec3::new(0.0, 0.0, 0.04 * h * f as f64 / n);
        let (o, e) = (
            toeless(&shifted(&walk, drift), 1.0),
            toeless(&shifted(&walk, drift), 1.3),
        );
        assert!(o.skeleton.joints().iter().all(|j| !j.name.contains("Toe")));
        let r = measure(&o, &e, None);
        // The heel is the ankle, whose whole track the longer legs scale
        // (the tip adds the foot's turn about the ankle, which the kept End
        // Site does not scale: no one ratio fits that).
        let mut slid = 0.0f64;
        for foot in Foot::BOTH {
            let p = point(&r, foot, FootPointKind::Heel);
            let (d, b) = (p.slide_original.unwrap(), p.slide_beyond.unwrap());
            slid = slid.max(d.percent);
            assert!(b.percent.abs() < 0.02, "{}: {b:?} of {d:?}", p.label());
        }
        assert!(slid > 0.2, "the capture's feet slid only {slid} %");
    }

    /// An edit that takes a jump out of the capture introduces no pop,
    /// though its displacement jumps there; putting the jump back in is a
    /// pop of the jump's size.
    #[test]
    fn an_edit_that_smooths_a_captured_jump_pops_nothing() {
        let walk = example_walk();
        let h = height(&walk);
        let k = 100;
        let jumpy = shifted(&walk, jump_at(k, DVec3::new(0.0, 0.01 * h, 0.0)));
        let smoothed = measure(&jumpy, &walk, None);
        let shown = smoothed.displacement_pop.as_ref().unwrap();
        assert_eq!(shown.frame, k);
        assert!((shown.percent - 1.0).abs() < 1e-9, "{shown:?}");
        assert!(smoothed.pop.as_ref().unwrap().percent < 0.5 * shown.percent);
        let back = measure(&walk, &jumpy, None);
        let pop = back.pop.as_ref().unwrap();
        assert_eq!(pop.frame, k);
        assert!(pop.percent > 0.5 && pop.percent <= 1.0 + 1e-9, "{pop:?}");
    }

    #[test]
    fn a_one_frame_jump_is_a_pop_of_its_size_at_its_frame() {
        let walk = example_walk();
        let h = height(&walk);
        let k = 100;
        let jump = shifted(&walk, jump_at(k, DVec3::new(0.02 * h, 0.0, 0.0)));
        let r = measure(&walk, &jump, None);
        let pop = r.pop.as_ref().unwrap();
        assert_eq!(pop.frame, k);
        assert!((pop.percent - 2.0).abs() < 1e-9, "{pop:?}");
        assert!((r.series.pop[k - 1] - 1.0).abs() < 1e-9);
        assert!((r.series.pop[k + 1] - 1.0).abs() < 1e-9);
        assert!(r.series.pop[k - 2] < 1e-9 && r.series.pop[k + 2] < 1e-9);
        assert!(
            r.summary_line().contains(&format!(
                "pop 2.00 % ({} @ {k}; displacement 2.00 % @ {k})",
                pop.joint
            )),
            "{}",
            r.summary_line()
        );
        // A jump of the whole figure stretches no bone.
        assert!(r.bone_drift.unwrap().percent < 1e-9);
        assert!(r.accel.unwrap().ratio > 1.0);
    }

    #[test]
    fn a_planted_ball_pushed_along_its_contact_slides_that_far_beyond_the_capture() {
        let walk = example_walk();
        let h = height(&walk);
        let base = measure(&walk, &walk, None);
        let ball = point(&base, Foot::Left, FootPointKind::Ball);
        // A contact in the middle of the walk.
        let c = detect_contacts_with_height(
            &walk.skeleton,
            &walk.motion,
            &HumanoidMap::detect(&walk.skeleton),
            h,
            &ContactOptions::default(),
        )
        .unwrap();
        let iv = &c.left.point(FootPointKind::Ball).unwrap().intervals;
        let r = iv[iv.len() / 2].clone();
        assert!(r.len() >= 10, "{r:?}");
        // Sideways by 5 % of the height, growing linearly through the
        // contact and kept after it.
        let delta = 0.05 * h;
        let len = (r.end - 1 - r.start) as f64;
        let slid = shifted(&walk, |f| {
            let u = if f < r.start {
                0.0
            } else {
                ((f - r.start) as f64 / len).min(1.0)
            };
            DVec3::new(u * delta, 0.0, 0.0)
        });
        let q = measure(&walk, &slid, None);
        let p = point(&q, Foot::Left, FootPointKind::Ball);
        let own = ball.slide_original.unwrap().percent;
        assert!(own < 0.6, "the example walk's ball barely slides: {own} %");
        let beyond = p.slide_beyond.unwrap();
        assert_eq!(beyond.interval, [r.start, r.end]);
        // The diameter of the pushed track is the push within the
        // capture's own slide (triangle inequality).
        assert!(
            beyond.percent <= 5.0 + 1e-9 && beyond.percent >= 5.0 - 2.0 * own - 1e-9,
            "beyond {beyond:?}, capture's own slide {own} %"
        );
        let worst = q.worst.slide_beyond.as_ref().unwrap();
        assert!(
            worst.point.starts_with("left ") && worst.percent <= 5.0 + 1e-9,
            "{worst:?}"
        );
        // The slide speed shows the push per frame.
        let per_frame = 5.0 / len;
        for f in r.start + 1..r.end {
            let (e, o) = (
                q.series.slide_speed_edited[f],
                q.series.slide_speed_original[f],
            );
            assert!(
                e + o >= per_frame - 1e-9,
                "frame {f}: {e} + {o} < {per_frame}"
            );
        }
        // A ramp bends twice: small pops at its ends, none inside.
        assert!(
            q.pop.as_ref().unwrap().percent <= 0.5 * per_frame + 1e-9,
            "{:?}",
            q.pop
        );
    }

    #[test]
    fn a_lowered_clip_is_below_the_original_floor_by_that_much() {
        let walk = example_walk();
        let h = height(&walk);
        let lowered = shifted(&walk, |_| DVec3::new(0.0, -0.03 * h, 0.0));
        let floor = measure(&walk, &walk, None).original_floor.unwrap();
        let ground = FlatGround { height: floor };
        let r = measure(&walk, &lowered, Some(&ground));
        assert!(r.surface);
        for p in &r.points {
            let d = p.depth_in_contact.unwrap();
            assert!(
                (d.beyond.percent - 3.0).abs() < 1e-6,
                "{}: {d:?}",
                p.label()
            );
            assert!((d.edited.percent - d.original.percent - 3.0).abs() < 1e-6);
        }
        assert!(
            r.summary_line().contains("below ground 3.00 % in contact"),
            "{}",
            r.summary_line()
        );
        // Without a surface the edited clip is measured against its own
        // floor, which went down with it.
        let own = measure(&walk, &lowered, None);
        assert!((own.edited_floor.unwrap() - (floor - 0.03 * h)).abs() < 1e-9 * h);
        for p in &own.points {
            let d = p.depth_in_contact.unwrap();
            assert!(d.beyond.percent.abs() < 1e-6, "{}: {d:?}", p.label());
        }
    }

    /// The capture sinks its toes below its own floor over a fifth of
    /// the frames (the toe joints bent down 40°); the edit is the same
    /// motion with the toes kept up. The edit moved no floor, and no point
    /// of it is below the capture's: measured on the edited clip alone the
    /// floor rose with the lifted tips and every other point read as below
    /// it.
    #[test]
    fn an_edit_that_lifts_sunk_toes_is_not_below_ground() {
        let walk = example_walk();
        let sk = &walk.skeleton;
        let toes: Vec<usize> = ["LeftToeBase", "RightToeBase"]
            .iter()
            .map(|n| sk.find(n).unwrap())
            .collect();
        let sunk_frames = |f: usize| f % 5 == 0;
        // The bend that lowers the tip, per toe (its sign found by FK).
        let tip_y = |c: &Clip, f: usize, toe: usize| {
            let w = crate::forward_kinematics(
                &c.skeleton,
                c.motion.pose(f),
                c.motion.frame_translations(f),
            );
            let off = sk.joint(toe).end_site.unwrap();
            (w[toe].position_world + w[toe].rotation_world * off).y
        };
        let bend = |sign: f64| {
            with_poses(&walk, |f, p| {
                if sunk_frames(f) {
                    for &t in &toes {
                        p.rotations[t] *= glam::DQuat::from_rotation_x(sign * 0.7);
                    }
                }
            })
        };
        let (a, b) = (bend(1.0), bend(-1.0));
        let sunk = if tip_y(&a, 0, toes[0]) < tip_y(&b, 0, toes[0]) {
            a
        } else {
            b
        };
        assert!(tip_y(&sunk, 0, toes[0]) < tip_y(&walk, 0, toes[0]) - 0.01 * height(&walk));
        let r = measure(&sunk, &walk, None);
        let (fo, fe) = (r.original_floor.unwrap(), r.edited_floor.unwrap());
        assert!(
            (fe - fo).abs() < 1e-6 * height(&walk),
            "floors {fo} and {fe}: the edit moved no floor"
        );
        for p in &r.points {
            let d = p.depth_in_contact.unwrap();
            assert!(d.beyond.percent < 1e-6, "{}: {d:?}", p.label());
        }
    }

    #[test]
    fn a_raised_surface_is_reported_as_depth() {
        let walk = example_walk();
        let h = height(&walk);
        let floor = measure(&walk, &walk, None).original_floor.unwrap();
        let raised = FlatGround {
            height: floor + 0.04 * h,
        };
        let r = measure(&walk, &walk, Some(&raised));
        for p in &r.points {
            let d = p.depth_in_contact.unwrap();
            assert!(
                (d.beyond.percent - 4.0).abs() < 1e-6,
                "{}: {d:?}",
                p.label()
            );
        }
        let w = r.worst.depth_in_contact.as_ref().unwrap();
        assert!((w.percent - 4.0).abs() < 1e-6);
        // Between contacts the feet lift, so less than 4 % but not all of
        // it.
        let b = r.worst.depth_between.as_ref().unwrap();
        assert!(b.percent > 0.0 && b.percent <= 4.0 + 1e-6, "{b:?}");
    }

    #[test]
    fn a_uniformly_scaled_copy_is_as_good_as_the_original() {
        let walk = example_walk();
        let s = 1.5;
        let m = &walk.motion;
        let skeleton = walk.skeleton.scaled(s);
        let poses = m
            .poses()
            .iter()
            .map(|p| {
                let mut p = p.clone();
                p.root_position *= s;
                p
            })
            .collect();
        let big = Clip {
            motion: Motion::new(&skeleton, m.frame_time(), poses, Vec::new()).unwrap(),
            skeleton,
        };
        let r = measure(&walk, &big, None);
        assert!((r.edited_height / r.original_height - s).abs() < 1e-9);
        for p in &r.points {
            assert!(
                p.slide_beyond.unwrap().percent.abs() < 1e-9,
                "{}",
                p.label()
            );
            let d = p.depth_in_contact.unwrap();
            assert!(d.beyond.percent.abs() < 1e-6, "{}: {d:?}", p.label());
        }
        assert!((r.accel.as_ref().unwrap().ratio - 1.0).abs() < 1e-9);
        assert!(r.bone_drift.as_ref().unwrap().percent < 1e-9);
        // It pops nothing, though its displacement `p_e − p_o = (s −
        // 1)·p_o` has the capture's own deviations times `s − 1`.
        let shown = r.displacement_pop.as_ref().unwrap().percent;
        assert!(shown > 0.05, "{}", r.summary_line());
        assert!(
            r.pop.as_ref().unwrap().percent < 1e-9,
            "{}",
            r.summary_line()
        );
    }

    #[test]
    fn joints_are_matched_by_name() {
        let walk = example_walk();
        let sk = &walk.skeleton;
        let last = sk.len() - 1;
        assert!((0..sk.len()).all(|j| sk.parent(j) != Some(last)), "a leaf");
        assert!(sk.translated_joints().is_empty());
        let removed = sk.joint(last).name.clone();
        let mut joints: Vec<Joint> = sk.joints()[..last].to_vec();
        let renamed = sk.find("LeftHand").unwrap();
        joints[renamed].name = "L_Hand".into();
        let other = crate::Skeleton::new(joints).unwrap();
        let h = height(&walk);
        let k = 60;
        let poses = walk
            .motion
            .poses()
            .iter()
            .enumerate()
            .map(|(f, p)| {
                let mut p = p.clone();
                p.rotations.truncate(last);
                if f == k {
                    p.root_position.y += 0.01 * h;
                }
                p
            })
            .collect();
        let edited = Clip {
            motion: Motion::new(&other, walk.motion.frame_time(), poses, Vec::new()).unwrap(),
            skeleton: other,
        };
        let r = measure(&walk, &edited, None);
        assert_eq!(r.matched_joints, sk.len() - 2);
        assert_eq!(r.unmatched_original, vec!["LeftHand".to_owned(), removed]);
        assert_eq!(r.unmatched_edited, vec!["L_Hand".to_owned()]);
        let pop = r.pop.unwrap();
        assert_eq!(pop.frame, k);
        assert!((pop.percent - 1.0).abs() < 1e-9, "{pop:?}");
        assert_eq!(r.points.len(), 6);
    }

    #[test]
    fn frame_counts_must_match() {
        let walk = example_walk();
        let n = walk.motion.len();
        let short = Clip {
            skeleton: walk.skeleton.clone(),
            motion: walk.motion.slice(0..n - 1).unwrap(),
        };
        let e = measure_quality(&walk, &short, None, &QualityOptions::default())
            .unwrap_err()
            .to_string();
        assert!(
            e.contains(&format!("{n} frames")) && e.contains(&(n - 1).to_string()),
            "{e}"
        );
    }

    #[test]
    fn very_short_clips_report_zeros_not_nan() {
        let walk = example_walk();
        for len in [1, 2, 3] {
            let clip = Clip {
                skeleton: walk.skeleton.clone(),
                motion: walk.motion.slice(0..len).unwrap(),
            };
            let r = measure(&clip, &clip, None);
            assert_eq!(r.series.pop.len(), len);
            assert_eq!(r.pop.is_some(), len >= 3, "{len}");
            assert_eq!(r.accel.is_some(), len >= 3, "{len}");
            let line = r.summary_line();
            assert!(!line.contains("NaN") && !line.contains("inf"), "{line}");
            let series = [
                &r.series.pop,
                &r.series.slide_speed_edited,
                &r.series.slide_speed_original,
            ];
            assert!(
                series
                    .iter()
                    .all(|v| v.len() == len && v.iter().all(|x| x.is_finite()))
            );
            for p in &r.points {
                let slides = [p.slide_edited, p.slide_original, p.slide_beyond];
                assert!(slides.iter().flatten().all(|s| s.percent.is_finite()));
                let depths = [p.depth_in_contact, p.depth_between];
                assert!(depths.iter().flatten().all(|d| {
                    [d.edited, d.original, d.beyond]
                        .iter()
                        .all(|x| x.percent.is_finite())
                }));
            }
            serde_json::to_string(&r).unwrap();
            assert!(!r.point_table().contains("NaN"));
        }
    }

    #[test]
    fn a_clip_without_legs_still_gets_the_whole_body_measures() {
        let walk = example_walk();
        let sk = &walk.skeleton;
        let is_leg = |n: &str| ["Leg", "Foot", "Toe"].iter().any(|p| n.contains(p));
        let keep: Vec<usize> = (0..sk.len())
            .filter(|&j| !is_leg(&sk.joint(j).name))
            .collect();
        assert_eq!(keep.len(), sk.len() - 8, "four leg joints a side");
        let new_index = |old: usize| keep.iter().position(|&k| k == old);
        let joints: Vec<Joint> = keep
            .iter()
            .map(|&j| {
                let mut joint = sk.joint(j).clone();
                joint.parent = joint.parent.and_then(new_index);
                joint
            })
            .collect();
        let other = crate::Skeleton::new(joints).unwrap();
        let poses = walk
            .motion
            .poses()
            .iter()
            .map(|p| {
                crate::Pose::new(
                    p.root_position,
                    keep.iter().map(|&j| p.rotations[j]).collect(),
                )
            })
            .collect();
        let legless = Clip {
            motion: Motion::new(&other, walk.motion.frame_time(), poses, Vec::new()).unwrap(),
            skeleton: other,
        };
        let r = measure(&walk, &legless, None);
        assert_eq!(
            r.feet_note.as_deref(),
            Some("the edited clip has no two legs")
        );
        assert!(r.points.is_empty() && r.edited_floor.is_none());
        assert_eq!(r.unmatched_original.len(), 8);
        // The legs' scale is unknown, so the pop compares the deviations at
        // the heights' ratio; the matched joints did not move.
        assert_eq!(r.displacement_pop.as_ref().unwrap().percent, 0.0);
        assert!(
            r.summary_line().contains("feet not measured"),
            "{}",
            r.summary_line()
        );
        let back = measure(&legless, &walk, None);
        assert_eq!(
            back.feet_note.as_deref(),
            Some("the original has no two legs")
        );
    }

    #[test]
    fn diameter_of_points() {
        let p = |x: f64, z: f64| DVec3::new(x, 5.0, z);
        assert_eq!(xz_diameter(&[]), (0.0, 0, 0));
        assert_eq!(xz_diameter(&[p(1.0, 1.0)]), (0.0, 0, 0));
        assert_eq!(xz_diameter(&[p(1.0, 1.0); 4]).0, 0.0);
        let line = [p(0.0, 0.0), p(1.0, 0.0), p(3.0, 0.0), p(2.0, 0.0)];
        assert_eq!(xz_diameter(&line), (3.0, 0, 2));
        let square = [
            p(0.0, 0.0),
            p(1.0, 0.0),
            p(1.0, 1.0),
            p(0.0, 1.0),
            p(0.5, 0.5),
        ];
        let (d, a, b) = xz_diameter(&square);
        assert!((d - 2f64.sqrt()).abs() < 1e-12);
        assert!((a, b) == (0, 2) || (a, b) == (1, 3), "{a} {b}");
        // Brute force on a scatter.
        let pts: Vec<DVec3> = (0..60)
            .map(|i| {
                let t = f64::from(i);
                p((t * 1.7).sin() * t, (t * 0.9).cos() * (60.0 - t))
            })
            .collect();
        let brute = pts
            .iter()
            .flat_map(|a| {
                pts.iter()
                    .map(move |b| glam::DVec2::new(a.x - b.x, a.z - b.z).length())
            })
            .fold(0.0, f64::max);
        assert!((xz_diameter(&pts).0 - brute).abs() < 1e-12);
    }
}
