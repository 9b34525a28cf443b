//! Transitions between clips (Sec. 6, Figure 5(e), after Rose et al.):
//! clip A fades into clip B over a window, then the fitter enforces the
//! foot contacts so that nothing slides.
//!
//! # Method
//!
//! 1. **Compatibility.** A and B must have the same joints (names,
//!    parents, translated joints, in the same order); the first mismatch
//!    is an error. No name mapping is attempted. The output uses A's
//!    skeleton (OFFSETs and channel layout). B is resampled to A's frame
//!    rate when the two differ.
//! 2. **Contacts.** Foot contacts of both clips are detected
//!    ([`detect_contacts_with_height`], A's character height).
//! 3. **Window and time warp.** The window is `w` frames
//!    ([`TransitionOptions::window`], default 1 s) starting at A's frame
//!    `a0`. The key of A, `kA`, is the start of a left-foot contact of A:
//!    the one nearest to the window's centre when `a0` is given
//!    ([`TransitionOptions::at`]), else the last one with `w/2` frames of A
//!    on either side (`a0 = kA − w/2`). The key of B, `kB`, is a left-foot
//!    contact start of B: the one nearest to `b_start + (kA − a0)` when
//!    [`TransitionOptions::b_start`] is given, else the first one that
//!    leaves enough frames of B before and after the window. B is then
//!    played with the linear time warp `τ(t) = t + kB − kA` (slope 1, so
//!    B's own speed is kept), which puts the two left-foot contact starts
//!    on the same output frame. Where a clip has no suitable contact start
//!    the window centre is used and [`TransitionInfo::phase_aligned`] is
//!    false.
//! 4. **Alignment.** B is rotated about the vertical axis and translated
//!    so that at the window start its root is where A's root is
//!    horizontally (B keeps its own root height) and its heading matches
//!    A's. The heading is that of the line from the right hip joint to the
//!    left one, projected on the ground plane (the root's left axis, so
//!    it does not depend on which local axis a rig calls forward). Where
//!    both clips' roots stand still at the same pose and the pelvis is a
//!    child of the root with position channels (the Bandai rig), the
//!    pelvis carries this rotation and translation instead, so the root
//!    keeps its pose (and the fit keeps the root's rotation stiff).
//! 5. **Blending.** Over the window, with `u = (t − a0)/w` and the smooth
//!    Hermite weight `α = 3u² − 2u³`: root position `(1−α)·p_A + α·p_B`
//!    (in the aligned frame), every joint rotation `q_A·exp(α·log(q_A⁻¹·
//!    q_B))` (slerp in the joint's local frame, about A's pose), and
//!    translated joints linearly (a translated child of the root, such as
//!    a pelvis with position channels, in world coordinates, so that the
//!    root's turn does not swing it on an arc). Before the window the output is A, after
//!    it the aligned, warped B.
//! 6. **Contacts enforced.** The planted heels (ankle joints) are: A's
//!    heel contacts before the window, B's (warped) after it and inside the
//!    window those detected on the blended motion; overlapping or touching
//!    intervals of a foot are merged. Each contact holds its ankle at one
//!    constant target, its mean position in the blended motion, by
//!    position constraints marked [`Constraint::as_contact`], and
//!    [`fit_motion`] edits the blended motion to meet them.
//! 7. **Travel.** The output's travel is carried by A's travel joint
//!    ([`TravelJoint`]): where A keeps its root still and carries the walk
//!    on a child (Bandai), whatever the blend and the fit moved the root
//!    by is rewritten into that child's channels
//!    ([`TravelJoint::carry`]), every joint's world transform unchanged.

use std::ops::Range;

use glam::{DQuat, DVec3};
use quatmap::{Pose, exp, log};
use serde::Serialize;

use crate::fit::{FitOptions, FitReport, FrameConstraints, fit_motion};
use crate::ik::{BodyPoint, Constraint, HumanoidLimitOptions, Rigidity, limits_for};
use crate::{
    Clip, ContactOptions, Contacts, Error, Foot, LimbId, Motion, Skeleton, TravelJoint,
    character_height, detect_contacts_with_height, forward_kinematics,
};

/// Options of [`transition`].
#[derive(Clone, Debug)]
pub struct TransitionOptions {
    /// A's frame where the window starts (default: chosen from A's
    /// left-foot contacts, see the module docs).
    pub at: Option<usize>,
    /// The window length in frames (default: one second of A, at least
    /// 2 frames).
    pub window: Option<usize>,
    /// B's frame to line up with the window start (default: chosen from
    /// B's left-foot contacts).
    pub b_start: Option<usize>,
    /// The fitter's options (default: the paper's 4 levels from 16 frames
    /// per knot, with [`FitOptions::exact_finish`] on so that every heel
    /// target is met at its frame, and IK at every frame of every level,
    /// [`FitOptions::samples_per_knot`] 0).
    pub fit: FitOptions,
    /// Contact detection on both clips and on the blend.
    pub contacts: ContactOptions,
    /// The joint limits of the fit: the humanoid limits measured on the
    /// blended motion, which holds A's frames, the blend and B's
    /// ([`humanoid_limits`](crate::ik::humanoid_limits), default
    /// options); `None`: no limits.
    pub limits: Option<HumanoidLimitOptions>,
}

impl Default for TransitionOptions {
    fn default() -> Self {
        Self {
            at: None,
            window: None,
            b_start: None,
            // IK at every frame of every level: a transition's window is a
            // few knots long, so sampling the coarse levels saves little,
            // and the joints' speed through it is what it is judged by
            // (sampled, the worst joint turned 1.55 times the inputs'
            // fastest on B01 -> B09, against 1.40).
            fit: FitOptions::default()
                .exact_finish(true)
                .samples_per_knot(0.0),
            contacts: ContactOptions::default(),
            limits: Some(HumanoidLimitOptions::default()),
        }
    }
}

impl TransitionOptions {
    /// Sets the window start in A's frames.
    #[must_use]
    pub fn at(mut self, frame: usize) -> Self {
        self.at = Some(frame);
        self
    }

    /// Sets the window length in frames.
    #[must_use]
    pub fn window(mut self, frames: usize) -> Self {
        self.window = Some(frames);
        self
    }

    /// Sets B's frame at the window start.
    #[must_use]
    pub fn b_start(mut self, frame: usize) -> Self {
        self.b_start = Some(frame);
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

/// One planted heel of the output, as enforced by the fit.
#[derive(Clone, Debug, PartialEq, Serialize)]
pub struct PlantedContact {
    /// The foot.
    pub foot: Foot,
    /// The ankle joint held.
    pub joint: usize,
    /// Output frames (end exclusive).
    pub frames: Range<usize>,
    /// The ankle's target, world coordinates (constant over the contact).
    pub target: [f64; 3],
}

/// What [`transition`] chose and enforced.
#[derive(Clone, Debug, Serialize)]
pub struct TransitionInfo {
    /// The window's first frame, in A's (and the output's) frames.
    pub window_start: usize,
    /// The window length, frames.
    pub window_frames: usize,
    /// B's frame at the window start (`τ(window_start)`).
    pub b_window_start: usize,
    /// A's left-foot contact start used as the key (output frame).
    pub a_key: usize,
    /// B's left-foot contact start put on `a_key`.
    pub b_key: usize,
    /// Whether both keys are contact starts (else the window centre).
    pub phase_aligned: bool,
    /// The rotation applied to B about the vertical axis, degrees.
    pub heading_degrees: f64,
    /// The horizontal translation applied to B after the rotation (x, z).
    pub translation_xz: [f64; 2],
    /// Whether B was resampled to A's frame rate.
    pub resampled_b: bool,
    /// The number of output frames.
    pub frames: usize,
    /// The heel contacts held by the fit.
    pub contacts: Vec<PlantedContact>,
}

/// The first difference between two skeletons' joint layouts, if any.
fn compatibility(a: &Skeleton, b: &Skeleton) -> Result<(), Error> {
    let bad = |what: String| Error::Incompatible {
        what: format!("clips are not compatible: {what}"),
    };
    let name =
        |s: &Skeleton, p: Option<usize>| p.map_or("none".to_string(), |p| s.joint(p).name.clone());
    for i in 0..a.len().min(b.len()) {
        let (ja, jb) = (a.joint(i), b.joint(i));
        if ja.name != jb.name {
            return Err(bad(format!(
                "joint {i} is '{}' in A but '{}' in B",
                ja.name, jb.name
            )));
        }
        if ja.parent != jb.parent {
            return Err(bad(format!(
                "joint '{}' has parent '{}' in A but '{}' in B",
                ja.name,
                name(a, ja.parent),
                name(b, jb.parent)
            )));
        }
        if ja.has_position_channels() != jb.has_position_channels() {
            return Err(bad(format!(
                "joint '{}' has position channels in only one of the clips",
                ja.name
            )));
        }
    }
    if a.len() != b.len() {
        let (longer, s, n) = if a.len() > b.len() {
            ("A", a, b.len())
        } else {
            ("B", b, a.len())
        };
        return Err(bad(format!(
            "A has {} joints, B {}; the first joint only in {longer} is '{}'",
            a.len(),
            b.len(),
            s.joint(n).name
        )));
    }
    Ok(())
}

fn left_starts(c: &Contacts) -> Vec<usize> {
    c.left.foot.iter().map(|r| r.start).collect()
}

/// Merges sorted-or-not intervals that overlap or touch.
fn merge(mut v: Vec<Range<usize>>) -> Vec<Range<usize>> {
    v.retain(|r| !r.is_empty());
    v.sort_by_key(|r| r.start);
    let mut out: Vec<Range<usize>> = Vec::new();
    for r in v {
        match out.last_mut() {
            Some(l) if r.start <= l.end => l.end = l.end.max(r.end),
            _ => out.push(r),
        }
    }
    out
}

/// A transition from clip `a` into clip `b` (see the module docs for the
/// method). Returns the output clip (A's skeleton), the fitter's report
/// (errors in % of A's character height) and what was chosen.
///
/// # Errors
/// An argument error ([`Error::is_argument`]) when the skeletons differ (naming the first
/// mismatch), the rig has no legs, or the window does not fit in the
/// clips.
pub fn transition(
    a: &Clip,
    b: &Clip,
    options: &TransitionOptions,
) -> Result<(Clip, FitReport, TransitionInfo), Error> {
    // 1. Compatibility; B at A's frame rate.
    compatibility(&a.skeleton, &b.skeleton)?;
    let (sk, ma) = (&a.skeleton, &a.motion);
    let resampled_b = (b.motion.frame_time() - ma.frame_time()).abs() > 1e-6 * ma.frame_time();
    let mb = if resampled_b {
        b.motion.resample(ma.fps())?
    } else {
        b.motion.clone()
    };
    let map = options.fit.humanoid_map(sk);
    let (Some(ll), Some(rl)) = (map.limb(LimbId::LeftLeg), map.limb(LimbId::RightLeg)) else {
        return Err(Error::missing_part(
            "legs",
            "a transition needs a rig with two recognisable legs",
        ));
    };
    // 2. Contacts of both clips.
    let h = character_height(sk, Some(ma));
    let ca = detect_contacts_with_height(sk, ma, &map, h, &options.contacts)?;
    let cb = detect_contacts_with_height(&b.skeleton, &mb, &map, h, &options.contacts)?;
    // 3. Window and time warp.
    let win = Window::choose(ma, &mb, &ca, &cb, options)?;
    // 4. B aligned to A at the window start.
    let legs = (ll.upper(), rl.upper());
    let align = Alignment::new([sk, &b.skeleton], [ma, &mb], &win, legs, map.pelvis());
    // 5. The blend.
    let blended = blend(sk, ma, &mb, &win, &align)?;
    // 6. The contacts enforced.
    let cm = detect_contacts_with_height(sk, &blended, &map, h, &options.contacts)?;
    let (constraints, planted) = heel_holds(sk, &blended, [&ca, &cb, &cm], &win)?;
    let mut fit = options.fit.clone();
    if align.carrier.is_some() && fit.rigidity.is_none() {
        // A still root that only holds the rig: keep its rotation (the
        // pelvis turns instead) and the root translation as stiff as the
        // fitter's default.
        let mut r = Rigidity::for_skeleton(sk);
        r.set(0, 40.0)?;
        r.set(1, 1e4)?;
        fit = fit.rigidity(r);
    }
    let limits = limits_for(sk, &blended, &map, options.limits.as_ref())?;
    let (fitted, report) = fit_motion(sk, &blended, &constraints, &limits, h, &fit)?;
    // 7. The travel on A's travel joint.
    let fitted = TravelJoint::detect(sk, ma, h).carry(sk, &fitted)?;
    let info = TransitionInfo {
        window_start: win.a0,
        window_frames: win.w,
        b_window_start: win.b0,
        a_key: win.ka,
        b_key: win.kb as usize,
        phase_aligned: win.a_ok && win.b_ok,
        heading_degrees: align.yaw.to_degrees(),
        translation_xz: [align.off.x, align.off.z],
        resampled_b,
        frames: win.total,
        contacts: planted,
    };
    Ok((
        Clip {
            skeleton: sk.clone(),
            motion: fitted,
        },
        report,
        info,
    ))
}

/// Step 3: the window and the time warp of B.
struct Window {
    /// The window's length, frames.
    w: usize,
    /// A's frame where the window starts.
    a0: usize,
    /// A's key (a left-foot contact start, or the window centre).
    ka: usize,
    /// B's key.
    kb: i64,
    /// Whether each key is a contact start.
    a_ok: bool,
    b_ok: bool,
    /// `kB − kA`: output frame `t ≥ a0` plays B's frame `t + shift`.
    shift: i64,
    /// The output's frame count.
    total: usize,
    /// B's frame at the window start.
    b0: usize,
}

impl Window {
    fn choose(
        ma: &Motion,
        mb: &Motion,
        ca: &Contacts,
        cb: &Contacts,
        options: &TransitionOptions,
    ) -> Result<Window, Error> {
        let (na, nb) = (ma.len(), mb.len());
        let w = options
            .window
            .unwrap_or_else(|| ma.fps().round().max(2.0) as usize);
        if w < 2 {
            return Err(Error::out_of_range(
                "the transition window (frames)",
                w as f64,
                "at least 2",
            ));
        }
        if w >= na || w >= nb {
            return Err(Error::out_of_range(
                "the transition window (frames)",
                w as f64,
                format!("shorter than both clips (A {na} frames, B {nb})"),
            ));
        }
        let half = w / 2;
        // A's key and the window start.
        let sa = left_starts(ca);
        let (a0, ka, a_ok) = match options.at {
            Some(at) => {
                if at + w > na {
                    return Err(Error::FrameRangeOutOfRange {
                        what: format!("window start {at}: the window in A"),
                        start: at,
                        end: at + w,
                        frames: na,
                    });
                }
                let centre = at + half;
                match sa.iter().min_by_key(|&&s| s.abs_diff(centre)) {
                    Some(&k) if k.abs_diff(centre) <= w => (at, k, true),
                    _ => (at, centre, false),
                }
            }
            None => match sa.iter().rev().find(|&&s| s >= half && s - half + w <= na) {
                Some(&k) => (k - half, k, true),
                None => {
                    let at = (na - w) / 2;
                    (at, at + half, false)
                }
            },
        };
        let lead = ka as i64 - a0 as i64; // frames from window start to A's key
        let tail = (a0 + w) as i64 - ka as i64; // from the key to the window end
        // B's key: b0 = kB − lead ≥ 0 and b1 = kB + tail ≤ nB − 2 (a frame
        // of B after the window).
        let fits = |k: i64| k - lead >= 0 && k + tail < nb as i64 - 1;
        let sb: Vec<i64> = left_starts(cb).into_iter().map(|s| s as i64).collect();
        let (kb, b_ok) = match options.b_start {
            Some(bs) => {
                let want = bs as i64 + lead;
                match sb
                    .iter()
                    .filter(|&&s| fits(s))
                    .min_by_key(|&&s| (s - want).abs())
                {
                    Some(&k) if (k - want).abs() <= w as i64 => (k, true),
                    _ => (want, false),
                }
            }
            None => match sb.iter().find(|&&s| fits(s)) {
                Some(&k) => (k, true),
                None => (lead, false),
            },
        };
        if !fits(kb) {
            return Err(Error::Incompatible {
                what: format!(
                    "B ({nb} frames) is too short for the window: B frames {}..{} are needed",
                    kb - lead,
                    kb + tail + 2
                ),
            });
        }
        let shift = kb - ka as i64;
        Ok(Window {
            w,
            a0,
            ka,
            kb,
            a_ok,
            b_ok,
            shift,
            total: (nb as i64 - shift) as usize,
            b0: (a0 as i64 + shift) as usize,
        })
    }

    /// B's frame played at output frame `t` (only for `t ≥ a0`).
    fn b_at(&self, t: usize) -> usize {
        (t as i64 + self.shift) as usize
    }
}

/// Step 4: B turned about the vertical and moved so that at the window
/// start its pelvis is over A's with A's heading.
struct Alignment {
    /// The turn, radians, and the horizontal translation.
    yaw: f64,
    rot: DQuat,
    off: DVec3,
    /// The translated joint (index among the translated joints) that
    /// carries the alignment instead of the root, where both clips' roots
    /// stand still at the same pose (Bandai).
    carrier: Option<usize>,
    /// The pelvis.
    pelvis: usize,
    /// B's root pose at frame 0.
    p0: DVec3,
    q0: DQuat,
}

impl Alignment {
    /// From A's and B's skeletons and motions (B at A's frame rate).
    fn new(
        [sk, sk_b]: [&Skeleton; 2],
        [ma, mb]: [&Motion; 2],
        win: &Window,
        hips: (usize, usize),
        pel: usize,
    ) -> Alignment {
        let world_a = forward_kinematics(sk, ma.pose(win.a0), ma.frame_translations(win.a0));
        let world_b = forward_kinematics(sk_b, mb.pose(win.b0), mb.frame_translations(win.b0));
        let hip_heading = |w: &[crate::WorldTransform]| {
            let d = w[hips.0].position_world - w[hips.1].position_world;
            if d.x.abs() + d.z.abs() < 1e-12 {
                0.0
            } else {
                d.x.atan2(d.z)
            }
        };
        let yaw = hip_heading(&world_a) - hip_heading(&world_b);
        let rot = DQuat::from_rotation_y(yaw);
        let flat = |v: DVec3| DVec3::new(v.x, 0.0, v.z);
        let off = flat(world_a[pel].position_world) - rot * flat(world_b[pel].position_world);
        // The joint that carries the alignment: the root, or the pelvis
        // where both clips' roots stand still at the same pose and the
        // pelvis is a translated child of the root (Bandai), so the root
        // keeps its pose.
        let still = |m: &Motion| {
            m.poses().iter().all(|p| {
                p.root_position.distance(m.pose(0).root_position) < 1e-9
                    && p.rotations[0].dot(m.pose(0).rotations[0]).abs() > 1.0 - 1e-12
            })
        };
        let carrier = sk
            .translated_joints()
            .iter()
            .position(|&t| t == pel)
            .filter(|_| {
                sk.parent(pel) == Some(0)
                    && still(ma)
                    && still(mb)
                    && ma.pose(0).root_position.distance(mb.pose(0).root_position) < 1e-9
                    && ma.pose(0).rotations[0].dot(mb.pose(0).rotations[0]).abs() > 1.0 - 1e-12
            });
        Alignment {
            yaw,
            rot,
            off,
            carrier,
            pelvis: pel,
            p0: mb.pose(0).root_position,
            q0: mb.pose(0).rotations[0],
        }
    }

    /// B's frame `f`, aligned: its pose and translations.
    fn aligned(&self, mb: &Motion, f: usize) -> (Pose, Vec<DVec3>) {
        let mut p = mb.pose(f).clone();
        let mut tr = mb.frame_translations(f).to_vec();
        let (rot, off, p0, q0) = (self.rot, self.off, self.p0, self.q0);
        match self.carrier {
            None => {
                p.root_position = rot * p.root_position + off;
                p.rotations[0] = (rot * p.rotations[0]).normalize();
            }
            Some(k) => {
                let world = rot * (p0 + q0 * tr[k]) + off;
                tr[k] = q0.inverse() * (world - p0);
                let pel = self.pelvis;
                p.rotations[pel] = (q0.inverse() * rot * q0 * p.rotations[pel]).normalize();
            }
        }
        (p, tr)
    }
}

/// Step 5: A before the window, the aligned and warped B after it, and
/// over it the smooth blend of the two. Translated children of the root
/// (a pelvis with position channels) are blended in world coordinates,
/// so that the turn of the root does not swing them on an arc.
fn blend(
    sk: &Skeleton,
    ma: &Motion,
    mb: &Motion,
    win: &Window,
    align: &Alignment,
) -> Result<Motion, Error> {
    let (a0, w, total) = (win.a0, win.w, win.total);
    let translated = sk.translated_joints();
    let root_child: Vec<bool> = translated
        .iter()
        .map(|&j| sk.parent(j) == Some(0))
        .collect();
    let mut poses = Vec::with_capacity(total);
    let mut translations = Vec::with_capacity(total * translated.len());
    for t in 0..total {
        if t < a0 {
            poses.push(ma.pose(t).clone());
            translations.extend_from_slice(ma.frame_translations(t));
        } else if t >= a0 + w {
            let (p, tr) = align.aligned(mb, win.b_at(t));
            poses.push(p);
            translations.extend(tr);
        } else {
            let u = (t - a0) as f64 / w as f64;
            let alpha = u * u * (3.0 - 2.0 * u);
            let pa_t = ma.pose(t);
            let (pb_t, tb_t) = align.aligned(mb, win.b_at(t));
            let rotations: Vec<DQuat> = pa_t
                .rotations
                .iter()
                .zip(&pb_t.rotations)
                .map(|(qa, qb)| (*qa * exp(alpha * log(qa.inverse() * *qb))).normalize())
                .collect();
            let root_p = pa_t.root_position.lerp(pb_t.root_position, alpha);
            let root_q = rotations[0];
            for (k, (x, y)) in ma.frame_translations(t).iter().zip(&tb_t).enumerate() {
                if root_child[k] {
                    let xa = pa_t.root_position + pa_t.rotations[0] * *x;
                    let xb = pb_t.root_position + pb_t.rotations[0] * *y;
                    translations.push(root_q.inverse() * (xa.lerp(xb, alpha) - root_p));
                } else {
                    translations.push(x.lerp(*y, alpha));
                }
            }
            poses.push(Pose::new(root_p, rotations));
        }
    }
    Motion::new(sk, ma.frame_time(), poses, translations)
}

/// Step 6: the heel contacts (A's before the window, B's warped after it,
/// the blend's inside it; overlapping ones of a foot merged), each
/// holding its ankle at its mean position in the blended motion.
/// `contacts` are A's, B's and the blend's.
fn heel_holds(
    sk: &Skeleton,
    blended: &Motion,
    [ca, cb, cm]: [&Contacts; 3],
    win: &Window,
) -> Result<(FrameConstraints, Vec<PlantedContact>), Error> {
    let (a0, w, total, shift) = (win.a0, win.w, win.total, win.shift);
    let mut constraints = FrameConstraints::new();
    let mut planted = Vec::new();
    for foot in Foot::BOTH {
        let mut v: Vec<Range<usize>> = Vec::new();
        for r in &ca.foot(foot).heel {
            v.push(r.start.min(a0)..r.end.min(a0));
        }
        for r in &cb.foot(foot).heel {
            let (s, e) = (r.start as i64 - shift, r.end as i64 - shift);
            let lo = (a0 + w) as i64;
            v.push((s.max(lo).min(total as i64) as usize)..(e.max(lo).min(total as i64) as usize));
        }
        for r in &cm.foot(foot).heel {
            if r.start < a0 + w && r.end > a0 {
                v.push(r.clone());
            }
        }
        let ankle = cm.foot(foot).heel_joint;
        for r in merge(v) {
            let mut mean = DVec3::ZERO;
            for f in r.clone() {
                mean += forward_kinematics(sk, blended.pose(f), blended.frame_translations(f))
                    [ankle]
                    .position_world;
            }
            mean /= r.len() as f64;
            constraints.add_interval(r.clone(), |_| {
                Ok(Constraint::position(BodyPoint::joint(ankle), mean)?.as_contact(true))
            })?;
            planted.push(PlantedContact {
                foot,
                joint: ankle,
                frames: r,
                target: mean.to_array(),
            });
        }
    }
    Ok((constraints, planted))
}

#[cfg(test)]
mod tests {
    #![allow(clippy::unwrap_used)]
    use super::*;
    use crate::{Joint, example_walk};

    #[test]
    fn walk_into_itself_is_continuous_and_planted() {
        let clip = example_walk();
        let (out, report, info) = transition(&clip, &clip, &TransitionOptions::default()).unwrap();
        assert_eq!(out.motion.len(), info.frames);
        assert!(info.phase_aligned, "{info:?}");
        assert!(
            report.final_max_error_percent() < 1.0,
            "{}",
            report.final_max_error_percent()
        );
    }

    #[test]
    fn incompatible_skeletons_name_the_joint() {
        let a = example_walk();
        let mut joints = a.skeleton.joints().to_vec();
        joints[3].name = "Renamed".into();
        let sk = Skeleton::new(joints).unwrap();
        let b = Clip {
            skeleton: sk,
            motion: a.motion.clone(),
        };
        let e = transition(&a, &b, &TransitionOptions::default())
            .unwrap_err()
            .to_string();
        assert!(e.contains("Renamed") && e.contains("joint 3"), "{e}");
        let mut joints: Vec<Joint> = a.skeleton.joints().to_vec();
        joints.pop();
        let short = Skeleton::new(joints).unwrap();
        assert!(compatibility(&a.skeleton, &short).is_err());
    }
}
