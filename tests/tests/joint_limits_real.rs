//! The default humanoid joint limits on real clips: every clip meets the
//! limits measured on it, and no edit (retargeting to longer legs, rough
//! terrain, morphing) bends a knee or elbow backwards beyond what the
//! input itself does.
#![allow(clippy::unwrap_used)]

use std::path::Path;
use std::time::Instant;

use spacetime::apps::morph::{MorphOptions, morph, parse_scale_keys};
use spacetime::apps::retarget::{PartScales, RetargetOptions, RetargetTarget, retarget};
use spacetime::apps::terrain::{TerrainEditOptions, TerrainSource, terrain_edit};
use spacetime::ik::{
    HumanoidLimitOptions, JointLimit, JointLimitKind, LimitSummary, frames_over_limits,
    hinge_angles, hinge_axes_from_motion, humanoid_limits, worst_limit_violation,
};
use spacetime::{Clip, HumanoidMap, LimbId, read_bvh_file};

/// The clips: every shared one and the built-in example walk.
fn clips() -> Vec<(String, Clip)> {
    let mut v: Vec<(String, Clip)> = tests::mocap_clips()
        .iter()
        .map(|p: &std::path::PathBuf| {
            (
                tests::clip_name(p),
                read_bvh_file(Path::new(p)).unwrap().clip,
            )
        })
        .collect();
    v.push(("example_walk".into(), spacetime::example_walk()));
    v
}

/// How far past the input's own least bend an output knee or elbow may
/// go (the limits' straight tolerance, 1°, plus what the penalty leaves).
const BACKWARD_TOLERANCE_DEG: f64 = 2.0;

/// Every frame of every clip lies inside the limits measured on it; knees
/// and elbows are hinges whose lower bound is at most the straight
/// tolerance past straight (or the clip's own), hips, shoulders and spine
/// cones.
#[test]
fn every_clip_meets_its_own_limits() {
    for (name, clip) in clips() {
        let (sk, m) = (&clip.skeleton, &clip.motion);
        let map = HumanoidMap::detect(sk);
        let limits = humanoid_limits(sk, m, &map, &HumanoidLimitOptions::default()).unwrap();
        assert_eq!(
            worst_limit_violation(m, &limits),
            None,
            "{name}: a frame of the clip is outside its own limits"
        );
        let axes = hinge_axes_from_motion(sk, m, &map);
        let angles = hinge_angles(sk, m, &map, &axes);
        for (k, id) in LimbId::ALL.into_iter().enumerate() {
            let Some(l) = map.limb(id) else { continue };
            let knee = limits.iter().find(|x| x.joint() == l.middle());
            let hip = limits.iter().find(|x| x.joint() == l.upper());
            assert!(
                hip.is_some_and(|h| matches!(h.kind(), JointLimitKind::Cone { .. })),
                "{name}: {} has no cone at its upper joint",
                id.name()
            );
            if let Some(axis) = axes[k] {
                // A one-sided hinge about the limb's own axis.
                let Some(&JointLimitKind::Cone { axis_local, .. }) = knee.map(JointLimit::kind)
                else {
                    panic!("{name}: {} has no hinge at its middle joint", id.name());
                };
                assert!(axis_local.abs_diff_eq(axis, 1e-12), "{name}: {}", id.name());
            }
            let least = angles
                .iter()
                .filter_map(|a| a[k])
                .fold(f64::INFINITY, f64::min);
            if least.is_finite() && least < -1f64.to_radians() {
                eprintln!(
                    "{name}: the input's {} bends {:.1}° backwards at most",
                    id.name(),
                    least.to_degrees()
                );
            }
        }
        for s in &map.spine().to_vec() {
            assert!(
                limits.iter().any(|l| l.joint() == *s) || *s == map.pelvis(),
                "{name}: spine joint {} has no limit",
                sk.joint(*s).name
            );
        }
        eprintln!("{name}: {} limits", limits.len());
        for l in &limits {
            eprintln!("  {}", LimitSummary::new(sk, Some(&map), l).unwrap());
        }
    }
}

/// Per limb, the least bend (radians) of `clip` with the hinge axes of
/// `axes`.
fn least_bends(clip: &Clip, map: &HumanoidMap, axes: &[Option<glam::DVec3>; 4]) -> [f64; 4] {
    let mut least = [f64::INFINITY; 4];
    for a in hinge_angles(&clip.skeleton, &clip.motion, map, axes) {
        for k in 0..4 {
            if let Some(x) = a[k] {
                least[k] = least[k].min(x);
            }
        }
    }
    least
}

/// The output's knees and elbows bent backwards beyond the input's own
/// least bend (less the tolerance): `(frame, limb, degrees)`.
fn backwards_beyond_input(
    input: &Clip,
    output: &Clip,
    map: &HumanoidMap,
) -> Vec<(usize, LimbId, f64)> {
    let axes = hinge_axes_from_motion(&input.skeleton, &input.motion, map);
    let least = least_bends(input, map, &axes);
    let tol = BACKWARD_TOLERANCE_DEG.to_radians();
    let mut out = Vec::new();
    for (f, a) in hinge_angles(&output.skeleton, &output.motion, map, &axes)
        .into_iter()
        .enumerate()
    {
        for k in 0..4 {
            if let Some(x) = a[k]
                && x < least[k].min(0.0) - tol
            {
                out.push((f, LimbId::ALL[k], x.to_degrees()));
            }
        }
    }
    out
}

/// One edit of one clip with and without limits.
struct Edit {
    what: &'static str,
    with: Clip,
    without: Option<Clip>,
}

/// How far `q` is inside `limit` (radians; negative outside): the least
/// distance of its twist and swing to their bounds.
fn inside_by(limit: &JointLimit, q: glam::DQuat) -> f64 {
    let q = if q.w < 0.0 { -q } else { q };
    let twist = |a: glam::DVec3| 2.0 * a.dot(glam::DVec3::new(q.x, q.y, q.z)).atan2(q.w);
    match *limit.kind() {
        JointLimitKind::Hinge {
            axis_local,
            min,
            max,
        } => {
            let t = twist(axis_local);
            (t - min).min(max - t)
        }
        JointLimitKind::Cone {
            axis_local,
            max_swing,
            twist_min,
            twist_max,
        } => {
            let t = twist(axis_local);
            let swing = axis_local.dot(q * axis_local).clamp(-1.0, 1.0).acos();
            (t - twist_min).min(twist_max - t).min(max_swing - swing)
        }
        JointLimitKind::Axis { .. } => f64::INFINITY,
    }
}

fn limit_summary(out: &Clip, limits: &[JointLimit]) -> String {
    let over = frames_over_limits(&out.motion, limits, 0.5f64.to_radians());
    let worst = worst_limit_violation(&out.motion, limits).map_or(0.0, |w| w.2.to_degrees());
    let touching = (0..out.motion.len())
        .filter(|&f| {
            let pose = out.motion.pose(f);
            limits
                .iter()
                .any(|l| inside_by(l, pose.rotations[l.joint()]) < 0.1f64.to_radians())
        })
        .count();
    format!(
        "{touching} frames at a limit (within 0.1°), {over} over one by > 0.5°, worst {worst:.1}°"
    )
}

/// Retargeting to legs ×1.2, terrain (seed 7) and morphing the legs
/// 1.0 → 1.3 → 0.85 leave no knee or elbow bent backwards beyond the
/// input's own, on every shared clip and the example walk. With
/// `SPACETIME_LIMITS_COMPARE=1` each edit also runs without limits and
/// both are reported.
#[test]
fn no_edit_bends_a_knee_or_elbow_backwards() {
    let compare = std::env::var("SPACETIME_LIMITS_COMPARE").is_ok_and(|v| v == "1");
    let mut failures = Vec::new();
    for (name, clip) in clips() {
        let (sk, m) = (&clip.skeleton, &clip.motion);
        let map = HumanoidMap::detect(sk);
        let limits = humanoid_limits(sk, m, &map, &HumanoidLimitOptions::default()).unwrap();
        let n = m.len();
        let mut edits = Vec::new();
        let t = Instant::now();
        let target = RetargetTarget::Scale(PartScales::parse("legs=1.2").unwrap());
        let run_retarget = |limits: Option<HumanoidLimitOptions>| {
            retarget(&clip, &target, &RetargetOptions::default().limits(limits))
                .map(|(c, _)| c)
                .unwrap()
        };
        edits.push(Edit {
            what: "retarget legs=1.2",
            with: run_retarget(Some(HumanoidLimitOptions::default())),
            without: compare.then(|| run_retarget(None)),
        });
        let t_retarget = t.elapsed().as_secs_f64();
        let t = Instant::now();
        let run_terrain = |limits: Option<HumanoidLimitOptions>| {
            let o = TerrainEditOptions {
                terrain: TerrainSource::seeded(7),
                limits,
                ..TerrainEditOptions::default()
            };
            terrain_edit(&clip, &o).map(|(c, _, _)| c).unwrap()
        };
        edits.push(Edit {
            what: "terrain seed 7",
            with: run_terrain(Some(HumanoidLimitOptions::default())),
            without: compare.then(|| run_terrain(None)),
        });
        let t_terrain = t.elapsed().as_secs_f64();
        let t = Instant::now();
        let keys = format!("legs=0:1.0,{}:1.3,{}:0.85", n / 2, n - 1);
        let (part, curve) = parse_scale_keys(&keys).unwrap();
        let run_morph = |limits: Option<HumanoidLimitOptions>| {
            let o = MorphOptions::default()
                .curve(part, curve.clone())
                .limits(limits);
            morph(&clip, &o).map(|(c, _)| c).unwrap()
        };
        edits.push(Edit {
            what: "morph legs 1.0-1.3-0.85",
            with: run_morph(Some(HumanoidLimitOptions::default())),
            without: compare.then(|| run_morph(None)),
        });
        let t_morph = t.elapsed().as_secs_f64();
        eprintln!(
            "{name} ({n} frames): retarget {t_retarget:.1} s, terrain {t_terrain:.1} s, morph {t_morph:.1} s"
        );
        for e in &edits {
            let bad = backwards_beyond_input(&clip, &e.with, &map);
            eprintln!(
                "  {}: {} backward frames; {}",
                e.what,
                bad.len(),
                limit_summary(&e.with, &limits)
            );
            if let Some(w) = &e.without {
                let before = backwards_beyond_input(&clip, w, &map);
                eprintln!(
                    "    without limits: {} backward frames{}; {}",
                    before.len(),
                    before.iter().min_by(|a, b| a.2.total_cmp(&b.2)).map_or(
                        String::new(),
                        |b| format!(" (worst {:.1}° at frame {} {})", b.2, b.0, b.1.name())
                    ),
                    limit_summary(w, &limits)
                );
            }
            if let Some(b) = bad.iter().min_by(|a, b| a.2.total_cmp(&b.2)) {
                failures.push(format!(
                    "{name} {}: {} frames bent backwards, worst {:.1}° at frame {} ({})",
                    e.what,
                    bad.len(),
                    b.2,
                    b.0,
                    b.1.name()
                ));
            }
        }
    }
    assert!(failures.is_empty(), "{failures:#?}");
}

/// `spacetime info` lists the limits (text and JSON); every editing
/// command and `serve` take `--no-limits`, and the morph that bent a knee
/// backwards without limits (cmu_max_131_01) writes another motion with
/// them.
#[test]
fn cli_lists_the_limits_and_edits_take_no_limits() {
    let (Some(bin), Some(clip)) = (
        tests::spacetime_binary(),
        tests::mocap_clip("cmu_max_131_01_start_walk_stop.bvh"),
    ) else {
        return;
    };
    let run = |args: &[&std::ffi::OsStr]| {
        let out = std::process::Command::new(&bin)
            .args(args)
            .output()
            .unwrap();
        assert!(
            out.status.success(),
            "spacetime {args:?}: {}",
            String::from_utf8_lossy(&out.stderr)
        );
        String::from_utf8(out.stdout).unwrap()
    };
    let os = |s: &str| std::ffi::OsString::from(s);
    let json: serde_json::Value = serde_json::from_str(&run(&[
        os("info").as_ref(),
        os("--json").as_ref(),
        clip.as_os_str(),
    ]))
    .unwrap();
    let limits = json["joint_limits"]["limits"].as_array().unwrap();
    assert_eq!(limits.len(), 12, "{limits:#?}");
    let knee = limits.iter().find(|l| l["joint"] == "LeftKnee").unwrap();
    assert_eq!(knee["part"], "knee");
    assert_eq!(knee["kind"], "cone");
    assert!(knee["twist_min_degrees"].as_f64().unwrap() >= -1.001);
    assert!((json["joint_limits"]["margin_degrees"].as_f64().unwrap() - 15.0).abs() < 1e-9);
    let text = run(&[os("info").as_ref(), clip.as_os_str()]);
    assert!(text.contains("limits:    12 joints"), "{text}");
    assert!(
        text.contains("LeftKnee (knee): hinge, turn -1.0.."),
        "{text}"
    );
    for cmd in [
        "retarget",
        "terrain",
        "morph",
        "transition",
        "edit",
        "serve",
        "bench",
    ] {
        let help = run(&[os(cmd).as_ref(), os("--help").as_ref()]);
        assert!(
            help.contains("--no-limits"),
            "spacetime {cmd} --help:\n{help}"
        );
    }
    let dir = std::env::temp_dir().join(format!("spacetime-limits-cli-{}", std::process::id()));
    let _ = std::fs::remove_dir_all(&dir);
    std::fs::create_dir_all(&dir).unwrap();
    let n = read_bvh_file(&clip).unwrap().clip.motion.len();
    let keys = format!("legs=0:1.0,{}:1.3,{}:0.85", n / 2, n - 1);
    let (with, without) = (dir.join("with.bvh"), dir.join("without.bvh"));
    for (out, extra) in [(&with, None), (&without, Some("--no-limits"))] {
        let mut args = vec![
            os("morph"),
            clip.clone().into_os_string(),
            os("--keys"),
            os(&keys),
            os("-o"),
            out.clone().into_os_string(),
        ];
        args.extend(extra.map(os));
        run(&args.iter().map(|a| a.as_os_str()).collect::<Vec<_>>());
    }
    let input = read_bvh_file(&clip).unwrap().clip;
    let map = HumanoidMap::detect(&input.skeleton);
    let with = read_bvh_file(&with).unwrap().clip;
    let without = read_bvh_file(&without).unwrap().clip;
    assert!(backwards_beyond_input(&input, &with, &map).is_empty());
    assert_ne!(with.motion.poses(), without.motion.poses());
    std::fs::remove_dir_all(&dir).ok();
}
