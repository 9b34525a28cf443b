//! Character morphing (Sec. 6, Figure 5(d)) on real clips: bone lengths
//! change over time, the stride follows the leg scale (of the time the
//! body travelled it) and the heels stay planted. Every check re-reads the written BVH and runs forward
//! kinematics on it.
#![allow(clippy::unwrap_used)]

use glam::DVec3;
use spacetime::apps::morph::{BodyPart, MorphOptions, ScaleCurve, morph, parse_scale_keys};
use spacetime::{
    Clip, ContactOptions, Foot, HumanoidMap, LimbId, character_height, detect_contacts_with_height,
    forward_kinematics, read_bvh_file, write_bvh_file_atomic,
};

fn ankle_world(clip: &Clip, ankle: usize, f: usize) -> DVec3 {
    forward_kinematics(
        &clip.skeleton,
        clip.motion.pose(f),
        clip.motion.frame_translations(f),
    )[ankle]
        .position_world
}

fn flat(v: DVec3) -> DVec3 {
    DVec3::new(v.x, 0.0, v.z)
}

/// The largest horizontal distance of `points` from their mean.
fn horizontal_spread(points: &[DVec3]) -> f64 {
    let mean = points.iter().copied().sum::<DVec3>() / points.len() as f64;
    points
        .iter()
        .map(|p| flat(*p - mean).length())
        .fold(0.0, f64::max)
}

/// Morphs `name` by `curve` on the legs, writes and re-reads it, and checks
/// stride, heel heights, sliding and bone lengths. Returns the worst
/// (stride %, height %, slide %).
fn check(name: &str, keys: &str) -> Option<(f64, f64, f64)> {
    let path = tests::mocap_clip(name)?;
    let clip = read_bvh_file(&path).unwrap().clip;
    let (part, curve) = parse_scale_keys(keys).unwrap();
    assert_eq!(part, BodyPart::Legs);
    let (out, report) = morph(&clip, &MorphOptions::default().curve(part, curve.clone())).unwrap();
    let file = std::env::temp_dir().join(format!("spacetime_morph_{}_{name}", std::process::id()));
    write_bvh_file_atomic(&file, &out, true).unwrap();
    let back = read_bvh_file(&file).unwrap().clip;
    std::fs::remove_file(&file).ok();
    assert_eq!(back.motion.len(), clip.motion.len());
    assert!(!back.skeleton.translated_joints().is_empty());

    let (sk, m) = (&clip.skeleton, &clip.motion);
    let map = HumanoidMap::detect(sk);
    let h = character_height(sk, Some(m));
    let contacts = detect_contacts_with_height(sk, m, &map, h, &ContactOptions::default()).unwrap();
    let floor = contacts.ground_toe.min(contacts.ground_heel);
    // A stride's scale: the leg scale averaged over the body's horizontal
    // travel between the two contacts' mid frames (the root's, or the
    // pelvis's where the root stands still, as on the Bandai rig).
    let root_moves = (1..m.len()).any(|f| m.pose(f).root_position != m.pose(0).root_position);
    let carrier = if root_moves { 0 } else { map.pelvis() };
    let path: Vec<DVec3> = (0..m.len())
        .map(|f| flat(ankle_world(&clip, carrier, f)))
        .collect();
    let stride_scale = |a: usize, b: usize| {
        let (mut d, mut ds) = (0.0, 0.0);
        for f in a + 1..=b {
            let step = path[f].distance(path[f - 1]);
            d += step;
            ds += curve.at(f as f64 - 0.5) * step;
        }
        if d > 0.0 { ds / d } else { curve.at(b as f64) }
    };
    let (mut worst_stride, mut worst_height, mut worst_slide) = (0.0f64, 0.0f64, 0.0f64);
    for foot in Foot::BOTH {
        let ankle = contacts.foot(foot).heel_joint;
        let mut prev: Option<(DVec3, DVec3, usize)> = None; // (original mean, output mean, mid frame)
        for r in &contacts.foot(foot).heel {
            let len = r.len() as f64;
            let orig = r
                .clone()
                .map(|f| ankle_world(&clip, ankle, f))
                .sum::<DVec3>()
                / len;
            let outs: Vec<DVec3> = r.clone().map(|f| ankle_world(&back, ankle, f)).collect();
            let mean = outs.iter().copied().sum::<DVec3>() / len;
            let mid = (r.start + r.end - 1) / 2;
            let s = curve.at(mid as f64);
            // Planted: no sliding over the contact beyond the capture's own
            // (scaled): the horizontal spread about the mean place, as the
            // quality report measures slide. (The heel may rise where the
            // capture's does, rolling onto the ball before the contact
            // ends; its height is checked below.)
            let ins: Vec<DVec3> = r.clone().map(|f| ankle_world(&clip, ankle, f)).collect();
            let slide =
                horizontal_spread(&outs) / h * 100.0 - s * horizontal_spread(&ins) / h * 100.0;
            // At the target height: the original height above the floor, scaled.
            let dh = (mean.y - (floor + s * (orig.y - floor))).abs() / h * 100.0;
            assert!(
                slide < 1.0,
                "{name} {} heel {r:?}: slides {slide:.3} % of height",
                foot.name()
            );
            assert!(
                dh < 1.0,
                "{name} {} heel {r:?}: {dh:.3} % of height off its target height",
                foot.name()
            );
            worst_slide = worst_slide.max(slide);
            worst_height = worst_height.max(dh);
            if let Some((po, pm, pmid)) = prev {
                let target = stride_scale(pmid, mid) * flat(orig - po).length();
                let got = flat(mean - pm).length();
                let err = if target > 0.1 * h {
                    (got - target).abs() / target * 100.0
                } else {
                    (got - target).abs() / h * 100.0
                };
                assert!(
                    err < 2.0,
                    "{name} {} stride ending at {r:?}: {got:.3} vs scaled target {target:.3} ({err:.3} %)",
                    foot.name()
                );
                worst_stride = worst_stride.max(err);
            }
            prev = Some((orig, mean, mid));
        }
    }
    // No jitter from the fit: per joint, the largest rotation per frame
    // stays within 1.5x the input's (plus 0.5° per frame).
    let speeds = |c: &Clip| {
        let mut out = vec![0.0f64; c.skeleton.len()];
        for f in 1..c.motion.len() {
            let (a, b) = (c.motion.pose(f - 1), c.motion.pose(f));
            for (j, o) in out.iter_mut().enumerate() {
                *o = o.max(2.0 * a.rotations[j].dot(b.rotations[j]).abs().min(1.0).acos());
            }
        }
        out
    };
    let (w_in, w_out) = (speeds(&clip), speeds(&back));
    let mut worst_ratio = 0.0f64;
    for j in 0..w_in.len() {
        assert!(
            w_out[j] <= 1.5 * w_in[j] + 0.5f64.to_radians(),
            "{name}: joint '{}' turns {:.3}°/frame, input at most {:.3}°/frame",
            sk.joint(j).name,
            w_out[j].to_degrees(),
            w_in[j].to_degrees()
        );
        if w_in[j] > 0.2f64.to_radians() {
            worst_ratio = worst_ratio.max(w_out[j] / w_in[j]);
        }
    }
    eprintln!("{name}: worst angular-velocity ratio output/input {worst_ratio:.3}");
    // The shin really has the scaled length at every frame.
    let leg = map.limb(LimbId::LeftLeg).unwrap();
    for f in (0..m.len()).step_by(7) {
        let w0 = forward_kinematics(sk, m.pose(f), m.frame_translations(f));
        let w1 = forward_kinematics(
            &back.skeleton,
            back.motion.pose(f),
            back.motion.frame_translations(f),
        );
        let l0 = w0[leg.middle()]
            .position_world
            .distance(w0[leg.lower()].position_world);
        let l1 = w1[leg.middle()]
            .position_world
            .distance(w1[leg.lower()].position_world);
        let s = curve.at(f as f64);
        assert!(
            (l1 - s * l0).abs() < 1e-4 * h,
            "{name} frame {f}: shin {l1} vs {s}·{l0}"
        );
    }
    eprintln!(
        "{name} {keys}: worst stride error {worst_stride:.2e} %, heel height error {worst_height:.2e} % of height, slide {worst_slide:.2e} % of height; fit max error by level {:?}",
        report
            .levels
            .iter()
            .map(|l| (l.max_error_percent * 1e3).round() / 1e3)
            .collect::<Vec<_>>()
    );
    Some((worst_stride, worst_height, worst_slide))
}

#[test]
fn accad_stand_to_walk_legs_grow_then_shrink() {
    check(
        "accad_f1_B01_stand_to_walk.bvh",
        "legs=0:1.0,90:1.3,187:0.85",
    );
}

#[test]
fn bandai_walk_legs_grow() {
    // Bandai's root stands still; the pelvis (a joint with position
    // channels) carries the travel.
    check("bandai2_walk_normal_001.bvh", "legs=0:1.0,136:1.25,272:1.1");
}

#[test]
fn bad_keys_name_the_bad_key() {
    let e = parse_scale_keys("legs=0:1.0,100:x")
        .unwrap_err()
        .to_string();
    assert!(e.contains("'100:x'"), "{e}");
    let e = parse_scale_keys("wings=0:1").unwrap_err().to_string();
    assert!(e.contains("'wings'"), "{e}");
    assert!(ScaleCurve::new(vec![(0.0, 1.0), (0.0, 2.0)]).is_err());
}

#[test]
fn cmu_walk_whole_body_grows() {
    check_all("cmu_mb_02_01_walk.bvh", "all=0:1.0,343:1.2");
}

/// Like [`check`] for a curve on the whole body: heel contacts stay
/// planted and the shin follows the curve.
fn check_all(name: &str, keys: &str) {
    let Some(path) = tests::mocap_clip(name) else {
        return;
    };
    let clip = read_bvh_file(&path).unwrap().clip;
    let (part, curve) = parse_scale_keys(keys).unwrap();
    assert_eq!(part, BodyPart::All);
    let (out, report) = morph(&clip, &MorphOptions::default().curve(part, curve.clone())).unwrap();
    let file =
        std::env::temp_dir().join(format!("spacetime_morph_all_{}_{name}", std::process::id()));
    write_bvh_file_atomic(&file, &out, true).unwrap();
    let back = read_bvh_file(&file).unwrap().clip;
    std::fs::remove_file(&file).ok();
    let (sk, m) = (&clip.skeleton, &clip.motion);
    let map = HumanoidMap::detect(sk);
    let h = character_height(sk, Some(m));
    let contacts = detect_contacts_with_height(sk, m, &map, h, &ContactOptions::default()).unwrap();
    let mut worst = 0.0f64;
    for foot in Foot::BOTH {
        let ankle = contacts.foot(foot).heel_joint;
        for r in &contacts.foot(foot).heel {
            let outs: Vec<DVec3> = r.clone().map(|f| ankle_world(&back, ankle, f)).collect();
            let ins: Vec<DVec3> = r.clone().map(|f| ankle_world(&clip, ankle, f)).collect();
            let scale = curve.at(((r.start + r.end - 1) / 2) as f64);
            // Beyond the capture's own horizontal spread, scaled (see
            // `check`).
            let slide = (horizontal_spread(&outs) - scale * horizontal_spread(&ins)) / h * 100.0;
            assert!(
                slide < 1.0,
                "{name} {} heel {r:?}: slides {slide:.3} %",
                foot.name()
            );
            worst = worst.max(slide);
        }
    }
    let spine = map.spine()[map.spine().len() - 1];
    let f = m.len() - 1;
    let w0 = forward_kinematics(sk, m.pose(f), m.frame_translations(f));
    let w1 = forward_kinematics(
        &back.skeleton,
        back.motion.pose(f),
        back.motion.frame_translations(f),
    );
    let l0 = w0[spine]
        .position_world
        .distance(w0[map.pelvis()].position_world);
    let l1 = w1[spine]
        .position_world
        .distance(w1[map.pelvis()].position_world);
    assert!(
        (l1 / l0 - curve.at(f as f64)).abs() < 1e-3,
        "{name}: torso {l1} vs {l0}"
    );
    eprintln!(
        "{name} {keys}: worst slide {worst:.2e} % of height, final fit error {:.2e} %",
        report.final_max_error_percent()
    );
}

/// Morphing the Bandai walk keeps `joint_Root` exactly still (the fit's
/// root displacement goes into Hips' channels) and the walk on Hips' own
/// position channels, read back from BVH.
#[test]
fn morph_root_motion_stays_on_the_joint_that_carried_it() {
    let Some(path) = tests::mocap_clip("bandai2_walk_normal_001.bvh") else {
        return;
    };
    let clip = read_bvh_file(&path).unwrap().clip;
    let h = character_height(&clip.skeleton, Some(&clip.motion));
    let (part, curve) = parse_scale_keys("legs=0:1.0,136:1.25,272:1.1").unwrap();
    let (out, report) = morph(&clip, &MorphOptions::default().curve(part, curve)).unwrap();
    let p0 = clip.motion.pose(0);
    let kept = tests::travel_kept(&out, (p0.root_position, p0.rotations[0]), "Hips");
    println!("{kept:?}; fit {:.4} %", report.final_max_error_percent());
    assert!(kept.root_drift_percent < 1e-4, "the root moved: {kept:?}");
    assert!(kept.root_turn_degrees < 1e-4, "the root turned: {kept:?}");
    assert_eq!(kept.detected, "Hips");
    assert!((kept.channel_travel - kept.world_travel).abs() < 1e-6 * h);
    // Longer legs, longer travel than the input's 1007.5.
    assert!(kept.world_travel > 1007.0, "{kept:?}");
}
