//! How good a robot trajectory is, measured from the trajectory alone
//! (with the robot's forward kinematics) and the human clip's contacts.
//!
//! - **limits**: the largest excess of a joint over its position limits
//!   (rad or m) and of its per-frame change over `velocity/fps`;
//! - **feet**: per human foot contact, the horizontal extent of the robot
//!   foot's contact points over the frames both the human heel and ball
//!   are planted (the foot flat), and over the whole contact for the
//!   point that is held (slide, cm); the lowest contact point below the
//!   ground anywhere (penetration, cm) and the lowest one above it while
//!   the foot is flat (float, cm);
//! - **jitter**: joint angular acceleration `(q(f+1) − 2q(f) + q(f−1))·fps²`,
//!   its 99th percentile and maximum over all joints and frames (rad/s²);
//! - **tracking**: the distance of the feet (ankle links), knees and hands
//!   (wrist links) from their goals, the scaled human motion, in cm (mean
//!   and max; feet over held frames only). A knee far from the human's
//!   (a leg twisted round at its hip, the knee bending the other way) is
//!   a leg the eye sees wrong at once, whatever the feet do.

use glam::DVec3;
use spacetime::{Clip, Foot, FootPointKind};

use crate::map::RobotMap;
use crate::model::{Frame, RobotModel};
use crate::{Error, RetargetOptions, RobotMotion};

/// The measures of one trajectory (see the module docs).
#[derive(Clone, Debug, Default, PartialEq, serde::Serialize)]
pub struct RobotQuality {
    /// Frames.
    pub frames: usize,
    /// Largest position-limit excess, rad (or m).
    pub limit_excess: f64,
    /// Largest velocity-limit excess at the output rate, rad/s.
    pub velocity_excess: f64,
    /// Largest slide of a flat foot during a contact, cm.
    pub slide_cm: f64,
    /// Deepest foot contact point below the ground, cm (0 when none).
    pub penetration_cm: f64,
    /// Highest lowest contact point of a flat foot above the ground, cm.
    pub float_cm: f64,
    /// 99th percentile of joint angular acceleration, rad/s².
    pub jitter_p99: f64,
    /// Largest joint angular acceleration, rad/s².
    pub jitter_max: f64,
    /// Mean / max distance of a held foot from its goal, cm.
    pub feet_error_cm: (f64, f64),
    /// Mean / max distance of a knee from its goal, cm.
    pub knees_error_cm: (f64, f64),
    /// Mean / max distance of a hand from its goal, cm.
    pub hands_error_cm: (f64, f64),
}

impl RobotQuality {
    /// One line for a terminal.
    #[must_use]
    pub fn summary_line(&self) -> String {
        format!(
            "limits +{:.2e} rad, +{:.2e} rad/s; feet slide {:.2} cm, below ground {:.2} cm, float {:.2} cm; \
             jitter p99 {:.0} rad/s² (max {:.0}); feet {:.2}/{:.2} cm, knees {:.1}/{:.1} cm, hands {:.1}/{:.1} cm from goal (mean/max)",
            self.limit_excess,
            self.velocity_excess,
            self.slide_cm,
            self.penetration_cm,
            self.float_cm,
            self.jitter_p99,
            self.jitter_max,
            self.feet_error_cm.0,
            self.feet_error_cm.1,
            self.knees_error_cm.0,
            self.knees_error_cm.1,
            self.hands_error_cm.0,
            self.hands_error_cm.1,
        )
    }
}

/// Measures `motion` (a trajectory of `model` made from `clip` with
/// `options`; the goals are rebuilt from the clip).
///
/// # Errors
/// As [`crate::retarget()`], and [`Error::Map`] when the motion's joints are
/// not the model's.
pub fn measure(
    clip: &Clip,
    model: &RobotModel,
    map: &RobotMap,
    options: &RetargetOptions,
    motion: &RobotMotion,
) -> Result<RobotQuality, Error> {
    let names: Vec<&str> = model.joints().iter().map(|j| j.name.as_str()).collect();
    if motion
        .joint_names
        .iter()
        .map(String::as_str)
        .ne(names.iter().copied())
    {
        return Err(Error::Map(
            "the trajectory's joints are not the robot's (names or order differ)".into(),
        ));
    }
    let clip = crate::retarget::resampled(clip, options.fps)?;
    let problem = crate::retarget::problem(&clip, model, map, options)?;
    let n = motion.len().min(problem.goals.len());
    let fps = motion.fps;
    let mut q = RobotQuality {
        frames: n,
        ..RobotQuality::default()
    };
    // Limits.
    for f in 0..n {
        for (i, (x, j)) in motion.q[f].iter().zip(model.joints()).enumerate() {
            q.limit_excess = q.limit_excess.max(j.lower - x).max(x - j.upper);
            if f > 0 {
                let v = (x - motion.q[f - 1][i]).abs() * fps;
                q.velocity_excess = q.velocity_excess.max(v - j.velocity);
            }
        }
    }
    q.limit_excess = q.limit_excess.max(0.0);
    q.velocity_excess = q.velocity_excess.max(0.0);
    // Jitter.
    let mut acc: Vec<f64> = Vec::with_capacity(n * model.joints().len());
    for f in 1..n.saturating_sub(1) {
        for j in 0..model.joints().len() {
            let a = (motion.q[f + 1][j] - 2.0 * motion.q[f][j] + motion.q[f - 1][j]) * fps * fps;
            acc.push(a.abs());
        }
    }
    acc.sort_by(f64::total_cmp);
    if let Some(&m) = acc.last() {
        q.jitter_max = m;
        q.jitter_p99 = acc[((acc.len() as f64 * 0.99) as usize).min(acc.len() - 1)];
    }
    // World frames of every frame.
    let frames: Vec<Vec<Frame>> = (0..n)
        .map(|f| model.forward(&motion.base[f], &motion.q[f]))
        .collect();
    // Feet, over the human contacts the retarget held.
    let contacts = &problem.human_contacts;
    let ground = options.ground;
    for (k, foot) in Foot::BOTH.into_iter().enumerate() {
        let rf = crate::retarget::robot_foot(model, map, k);
        let pts = &rf.points;
        let world = |f: usize, p: DVec3| frames[f][rf.link].apply(p);
        let fc = contacts.foot(foot);
        let toe = crate::retarget::toe_kind(fc);
        let planted = |kind: FootPointKind, f: usize| {
            fc.points.iter().any(|p| p.kind == kind && p.is_planted(f))
        };
        for f in 0..n {
            let low = pts
                .iter()
                .map(|&p| world(f, p).z)
                .fold(f64::INFINITY, f64::min)
                - ground;
            q.penetration_cm = q.penetration_cm.max(-100.0 * low);
            if planted(FootPointKind::Heel, f) && planted(toe, f) {
                q.float_cm = q.float_cm.max(100.0 * low);
            }
        }
        for r in &fc.foot {
            let flat: Vec<usize> = (r.start..r.end.min(n))
                .filter(|&f| planted(FootPointKind::Heel, f) && planted(toe, f))
                .collect();
            for (u, kind) in [(rf.heel, FootPointKind::Heel), (rf.toe, toe)] {
                // The flat frames, and every frame its own point is planted.
                let held: Vec<usize> = (r.start..r.end.min(n))
                    .filter(|&f| planted(kind, f))
                    .collect();
                for set in [&flat, &held] {
                    let (mut lo, mut hi) =
                        (DVec3::splat(f64::INFINITY), DVec3::splat(f64::NEG_INFINITY));
                    for &f in set.iter() {
                        let p = world(f, u);
                        lo = lo.min(p);
                        hi = hi.max(p);
                    }
                    if set.len() > 1 {
                        let d = hi - lo;
                        q.slide_cm = q.slide_cm.max(100.0 * d.x.hypot(d.y));
                    }
                }
            }
        }
    }
    // Tracking.
    let pose_err = |f: usize, link: usize, held_only: bool| -> Option<f64> {
        problem.goals[f]
            .iter()
            .filter(|g| g.link == link)
            .filter_map(|g| g.position.map(|(p, w)| (g, p, w)))
            .filter(|(g, _, w)| !held_only || (g.hold && *w >= crate::retarget::HOLD_WEIGHT))
            .map(|(g, p, _)| (g, p))
            .map(|(g, p)| 100.0 * frames[f][link].apply(g.offset).distance(p))
            .reduce(f64::max)
    };
    let stats = |links: [usize; 2], held: bool| {
        let (mut sum, mut max, mut count) = (0.0, 0.0_f64, 0usize);
        for f in 0..n {
            if held && !problem.held[f] {
                continue;
            }
            for &l in &links {
                if let Some(e) = pose_err(f, l, held) {
                    sum += e;
                    max = max.max(e);
                    count += 1;
                }
            }
        }
        (sum / count.max(1) as f64, max)
    };
    q.feet_error_cm = stats([map.legs[0].lower, map.legs[1].lower], true);
    q.knees_error_cm = stats([map.legs[0].middle, map.legs[1].middle], false);
    q.hands_error_cm = stats([map.arms[0].lower, map.arms[1].lower], false);
    Ok(q)
}
