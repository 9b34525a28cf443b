//! Transitions between real clips (Sec. 6, Figure 5(e)): no pose or
//! velocity jump and no foot sliding. Every check re-reads the written
//! BVH and runs forward kinematics on it.
#![allow(clippy::unwrap_used)]

use spacetime::apps::transition::{TransitionOptions, transition};
use spacetime::{
    Clip, HumanoidMap, Motion, character_height, forward_kinematics, read_bvh_file,
    write_bvh_file_atomic,
};

/// Per joint, the largest local rotation per frame, radians.
fn angular_speeds(m: &Motion, joints: usize) -> Vec<f64> {
    let mut out = vec![0.0f64; joints];
    for f in 1..m.len() {
        let (a, b) = (m.pose(f - 1), m.pose(f));
        for (j, o) in out.iter_mut().enumerate() {
            let d = a.rotations[j].dot(b.rotations[j]).abs().min(1.0);
            *o = o.max(2.0 * d.acos());
        }
    }
    out
}

/// The largest speed of the pelvis (world units per frame).
fn pelvis_speed(c: &Clip, pelvis: usize) -> f64 {
    let m = &c.motion;
    let pos = |f: usize| {
        forward_kinematics(&c.skeleton, m.pose(f), m.frame_translations(f))[pelvis].position_world
    };
    (1..m.len())
        .map(|f| pos(f).distance(pos(f - 1)))
        .fold(0.0, f64::max)
}

fn check(a_name: &str, b_name: &str, options: &TransitionOptions) {
    let (Some(pa), Some(pb)) = (tests::mocap_clip(a_name), tests::mocap_clip(b_name)) else {
        return;
    };
    let a = read_bvh_file(&pa).unwrap().clip;
    let b = read_bvh_file(&pb).unwrap().clip;
    let (out, report, info) = transition(&a, &b, options).unwrap();
    let file = std::env::temp_dir().join(format!(
        "spacetime_transition_{}_{a_name}_{b_name}",
        std::process::id()
    ));
    write_bvh_file_atomic(&file, &out, true).unwrap();
    let back = read_bvh_file(&file).unwrap().clip;
    std::fs::remove_file(&file).ok();
    assert_eq!(back.motion.len(), info.frames);
    let sk = &a.skeleton;
    let h = character_height(sk, Some(&a.motion));
    let n = sk.len();

    // Joint angular velocities: within 1.5x the larger input's maximum
    // (plus 0.2° per frame for joints that hardly move in either input).
    let (wa, wb, wo) = (
        angular_speeds(&a.motion, n),
        angular_speeds(&b.motion, n),
        angular_speeds(&back.motion, n),
    );
    let mut worst_ratio = 0.0f64;
    let mut worst_joint = 0;
    for j in 0..n {
        let bound = wa[j].max(wb[j]);
        let ratio = wo[j] / bound.max(1e-9);
        assert!(
            wo[j] <= 1.5 * bound + 0.2f64.to_radians(),
            "{a_name} -> {b_name}: joint '{}' turns {:.3}°/frame, inputs at most {:.3}°/frame",
            sk.joint(j).name,
            wo[j].to_degrees(),
            bound.to_degrees()
        );
        if bound > 0.2f64.to_radians() && ratio > worst_ratio {
            worst_ratio = ratio;
            worst_joint = j;
        }
    }
    // Root (pelvis) speed likewise.
    let pelvis = HumanoidMap::detect(sk).pelvis();
    let (va, vb, vo) = (
        pelvis_speed(&a, pelvis),
        pelvis_speed(&b, pelvis),
        pelvis_speed(&back, pelvis),
    );
    assert!(
        vo <= 1.5 * va.max(vb),
        "{a_name} -> {b_name}: pelvis speed {vo:.4} per frame, inputs at most {:.4}",
        va.max(vb)
    );
    // No heel slides off its target.
    let mut worst_slide = 0.0f64;
    for c in &info.contacts {
        let target = glam::DVec3::from_array(c.target);
        for f in c.frames.clone() {
            let p = forward_kinematics(
                &back.skeleton,
                back.motion.pose(f),
                back.motion.frame_translations(f),
            )[c.joint]
                .position_world;
            let e = p.distance(target) / h * 100.0;
            assert!(
                e < 1.0,
                "{a_name} -> {b_name}: {} heel {:?} at frame {f} is {e:.3} % of height off its target",
                c.foot.name(),
                c.frames
            );
            worst_slide = worst_slide.max(e);
        }
    }
    assert!(!info.contacts.is_empty());
    eprintln!(
        "{a_name} -> {b_name}: window A {}..{} / B {}.., keys A {} B {} (aligned {}), turn {:.1}°; \
         worst angular-velocity ratio {worst_ratio:.3} ('{}'), pelvis speed {vo:.3} vs inputs {va:.3}/{vb:.3} per frame; \
         {} heel contacts, worst slide {worst_slide:.2e} % of height; fit max error by level {:?}",
        info.window_start,
        info.window_start + info.window_frames,
        info.b_window_start,
        info.a_key,
        info.b_key,
        info.phase_aligned,
        info.heading_degrees,
        sk.joint(worst_joint).name,
        info.contacts.len(),
        report
            .levels
            .iter()
            .map(|l| l.max_error_percent)
            .collect::<Vec<_>>()
    );
}

#[test]
fn accad_stand_to_walk_into_walk_turn_left() {
    check(
        "accad_f1_B01_stand_to_walk.bvh",
        "accad_f1_B09_walk_turn_left90.bvh",
        &TransitionOptions::default(),
    );
}

#[test]
fn bandai_walk_into_walk_turn_left() {
    check(
        "bandai2_walk_normal_001.bvh",
        "bandai2_walk_turn_left_normal_001.bvh",
        &TransitionOptions::default(),
    );
}

#[test]
fn bandai_walk_into_itself_half_a_cycle_later() {
    check(
        "bandai2_walk_normal_001.bvh",
        "bandai2_walk_normal_001.bvh",
        &TransitionOptions::default().at(100).window(20).b_start(60),
    );
}

#[test]
fn cmu_into_accad_is_refused_naming_the_joint() {
    let (Some(pa), Some(pb)) = (
        tests::mocap_clip("cmu_mb_02_01_walk.bvh"),
        tests::mocap_clip("accad_f1_B01_stand_to_walk.bvh"),
    ) else {
        return;
    };
    let a = read_bvh_file(&pa).unwrap().clip;
    let b = read_bvh_file(&pb).unwrap().clip;
    let e = transition(&a, &b, &TransitionOptions::default())
        .unwrap_err()
        .to_string();
    assert!(
        e.contains("not compatible") && e.contains("LHipJoint") && e.contains("ToSpine"),
        "{e}"
    );
}

/// A Bandai transition keeps `joint_Root` exactly still (what the blend
/// and the fit move the root by goes into Hips' channels) and the walk on
/// Hips' own position channels, read back from BVH.
#[test]
fn transition_root_motion_stays_on_the_joint_that_carried_it() {
    let (Some(pa), Some(pb)) = (
        tests::mocap_clip("bandai2_walk_normal_001.bvh"),
        tests::mocap_clip("bandai2_walk_turn_left_normal_001.bvh"),
    ) else {
        return;
    };
    let a = read_bvh_file(&pa).unwrap().clip;
    let b = read_bvh_file(&pb).unwrap().clip;
    let h = character_height(&a.skeleton, Some(&a.motion));
    let (out, report, info) = transition(&a, &b, &TransitionOptions::default()).unwrap();
    let p0 = a.motion.pose(0);
    let kept = tests::travel_kept(&out, (p0.root_position, p0.rotations[0]), "Hips");
    println!(
        "{kept:?}; fit {:.4} %; window at {}",
        report.final_max_error_percent(),
        info.window_start
    );
    assert!(kept.root_drift_percent < 1e-4, "the root moved: {kept:?}");
    assert!(kept.root_turn_degrees < 1e-4, "the root turned: {kept:?}");
    assert_eq!(kept.detected, "Hips");
    assert!((kept.channel_travel - kept.world_travel).abs() < 1e-6 * h);
    assert!(kept.world_travel > 2.0 * h, "{kept:?}");
}
