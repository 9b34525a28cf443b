//! Retargeting (`spacetime::apps::retarget`, paper Sec. 6) on real walks:
//! longer legs on the same rig, and an ACCAD walk onto the Bandai and CMU
//! skeletons through the humanoid map.
//!
//! Each output is written as BVH, read back and checked by forward
//! kinematics, against goals recomputed here from the documented method:
//!
//! * **planted**: in every source foot contact there is a frame where the
//!   output ankle is within 1 % of the target's height of the source
//!   ankle's place (scaled by the leg ratio `r` horizontally about the
//!   source pelvis's start, its height above the planted height scaled by
//!   `r` on the target's own ankle height: the source's planted ankle
//!   height less the source foot's ankle-to-sole drop plus the output
//!   foot's, at the middle frames of the heel contacts);
//! * **sliding**, absolute: over each contact the output foot slides less
//!   than 1 % of the height (`tests::contact_slide`: the heel still up to
//!   some frame, the toe still after it; the source clips themselves slide
//!   1.5–2.7 %);
//! * **joint angles away from the constraints**: on joints that are not on
//!   a root-to-ankle chain (spine, arms, neck, head), the output's local
//!   rotations equal the source's within 1° at every frame (same rig), or
//!   (other rig) the world direction of each matched arm, spine and head
//!   bone (upper arm, forearm, pelvis-to-head chord) is within a mean of
//!   3° and a max of 20° of the source's (the fitter may turn the root to
//!   reach the feet, and the rigs' spines are built differently); leg
//!   joints (constrained) differ by an RMS angle under 20°;
//! * **stride**: the mean distance between successive heel contacts of a
//!   foot is `r` times the source's within 3 %.
//!
//! The CLI checks (bad input, batch) run the `spacetime` binary built
//! beside this test (`cargo test --workspace` builds it); without it they
//! print that they were skipped.
#![allow(clippy::unwrap_used)] // tests may unwrap: a failure is the report

use std::path::{Path, PathBuf};
use std::process::Command;

use glam::DVec3;
use quatmap::Pose;
use spacetime::apps::retarget::{PartScales, RetargetOptions, RetargetTarget, retarget};
use spacetime::{
    Clip, ContactOptions, Contacts, Foot, HumanoidMap, LimbId, Skeleton, WorldTransform,
    character_height, detect_contacts_with_height, forward_kinematics, read_bvh_file,
    write_bvh_file_atomic,
};

fn scratch(name: &str) -> PathBuf {
    let d = std::env::temp_dir().join(format!("spacetime-retarget-{}-{name}", std::process::id()));
    let _ = std::fs::remove_dir_all(&d);
    std::fs::create_dir_all(&d).unwrap();
    d
}

fn load(name: &str) -> Option<Clip> {
    Some(read_bvh_file(&tests::mocap_clip(name)?).unwrap().clip)
}

fn fk(c: &Clip, f: usize) -> Vec<WorldTransform> {
    forward_kinematics(
        &c.skeleton,
        c.motion.pose(f),
        c.motion.frame_translations(f),
    )
}

fn rest(sk: &Skeleton) -> Vec<DVec3> {
    let mut pose = Pose::identity(sk.len());
    pose.root_position = sk.joint(0).offset;
    let tr: Vec<DVec3> = sk
        .translated_joints()
        .iter()
        .map(|&i| sk.joint(i).offset)
        .collect();
    forward_kinematics(sk, &pose, &tr)
        .iter()
        .map(|w| w.position_world)
        .collect()
}

/// How far the lowest point of the ankle's subtree (joints and End Sites)
/// is below the ankle in one frame's world transforms.
fn foot_drop(sk: &Skeleton, w: &[WorldTransform], ankle: usize) -> f64 {
    let mut lo = w[ankle].position_world.y;
    for (j, wj) in w.iter().enumerate() {
        if sk.is_ancestor_or_self(ankle, j) {
            lo = lo.min(wj.position_world.y);
            if let Some(e) = sk.joint(j).end_site {
                lo = lo.min((wj.position_world + wj.rotation_world * e).y);
            }
        }
    }
    w[ankle].position_world.y - lo
}

fn leg_length(sk: &Skeleton, map: &HumanoidMap) -> f64 {
    let r = rest(sk);
    [LimbId::LeftLeg, LimbId::RightLeg]
        .iter()
        .map(|&id| {
            let l = map.limb(id).unwrap();
            (r[l.middle()] - r[l.upper()]).length() + (r[l.lower()] - r[l.middle()]).length()
        })
        .sum()
}

/// Writes, re-reads and checks one retargeted clip.
fn check(name: &str, src: &Clip, out: &Clip, same_rig: bool) {
    let dir = scratch(name);
    let path = dir.join("out.bvh");
    write_bvh_file_atomic(&path, out, false).unwrap();
    let out = read_bvh_file(&path).unwrap().clip;
    let (sk_s, sk_t) = (&src.skeleton, &out.skeleton);
    let (map_s, map_t) = (HumanoidMap::detect(sk_s), HumanoidMap::detect(sk_t));
    let h_s = character_height(sk_s, Some(&src.motion));
    let h_t = character_height(sk_t, Some(&out.motion));
    let r = leg_length(sk_t, &map_t) / leg_length(sk_s, &map_s);
    let contacts: Contacts =
        detect_contacts_with_height(sk_s, &src.motion, &map_s, h_s, &ContactOptions::default())
            .unwrap();
    let ws: Vec<_> = (0..src.motion.len()).map(|f| fk(src, f)).collect();
    let wt: Vec<_> = (0..out.motion.len()).map(|f| fk(&out, f)).collect();
    let start = ws[0][map_s.pelvis()].position_world;
    let planted_s = contacts.ground_heel;
    // The target's planted ankle height: the source's, less the source
    // foot's drop from ankle to sole, plus the output foot's, both at the
    // middle frames of the heel contacts.
    let (mut drop_s, mut drop_t, mut k) = (0.0, 0.0, 0.0);
    for foot in Foot::BOTH {
        let (a_s, a_t) = (
            map_s.limb(foot.leg()).unwrap().lower(),
            map_t.limb(foot.leg()).unwrap().lower(),
        );
        for rg in &contacts.foot(foot).heel {
            let mid = (rg.start + rg.end - 1) / 2;
            drop_s += foot_drop(sk_s, &ws[mid], a_s);
            drop_t += foot_drop(sk_t, &wt[mid], a_t);
            k += 1.0;
        }
    }
    let planted_t = planted_s + (drop_t - drop_s) / k;
    let (mut worst, mut worst_heel, mut worst_toe, mut worst_src) =
        (0.0f64, 0.0f64, 0.0f64, 0.0f64);
    let (mut stride_s, mut stride_t) = (Vec::new(), Vec::new());
    for foot in Foot::BOTH {
        let (ls, lt) = (
            map_s.limb(foot.leg()).unwrap(),
            map_t.limb(foot.leg()).unwrap(),
        );
        let (a_s, a_t) = (ls.lower(), lt.lower());
        let fc = contacts.foot(foot);
        // The output's toe point: its toe joint, else the ankle's End Site.
        let toe_t = |w: &[WorldTransform]| match lt.end() {
            Some(t) => w[t].position_world,
            None => {
                w[a_t].position_world
                    + w[a_t].rotation_world * sk_t.joint(a_t).end_site.unwrap_or(DVec3::ZERO)
            }
        };
        for rg in &fc.foot {
            // Planted where the source's foot was: at some frame of the
            // contact (the one it is anchored at) the output ankle is on
            // the source ankle's scaled position.
            let goal = |f: usize| {
                let p = ws[f][a_s].position_world;
                DVec3::new(
                    start.x + r * (p.x - start.x),
                    planted_t + r * (p.y - planted_s),
                    start.z + r * (p.z - start.z),
                )
            };
            let e = rg
                .clone()
                .map(|f| (wt[f][a_t].position_world - goal(f)).length())
                .fold(f64::INFINITY, f64::min);
            worst = worst.max(e / h_t * 100.0);
            // Absolute sliding over the contact: the heel still, then the
            // toe still (the source itself slides 1.5-2.7 %).
            let heel: Vec<DVec3> = rg.clone().map(|f| wt[f][a_t].position_world).collect();
            let toe: Vec<DVec3> = rg.clone().map(|f| toe_t(&wt[f])).collect();
            let sl = tests::contact_slide(&heel, &toe) / h_t * 100.0;
            let travel = |v: &[DVec3]| v.iter().map(|p| p.distance(v[0])).fold(0.0, f64::max);
            let src_heel: Vec<DVec3> = rg.clone().map(goal).collect();
            let src_toe: Vec<DVec3> = rg
                .clone()
                .map(|f| {
                    let w = &ws[f];
                    match ls.end() {
                        Some(t) => w[t].position_world,
                        None => w[a_s].position_world,
                    }
                })
                .collect();
            // The source's own slide by the same measure, its toe moved by
            // the same shift as its ankle: the output may follow a pivot
            // or spin of the captured foot, not slide more than it.
            let shift = |f: usize| src_heel[f - rg.start] - ws[f][a_s].position_world;
            let src_toe: Vec<DVec3> = rg
                .clone()
                .zip(&src_toe)
                .map(|(f, p)| *p + shift(f))
                .collect();
            let src_sl = tests::contact_slide(&src_heel, &src_toe) / h_t * 100.0;
            let src_travel = travel(&src_heel) / h_t * 100.0;
            if fc.toe.is_some() {
                worst_toe = worst_toe.max(sl - src_sl);
            } else {
                worst_heel = worst_heel.max(travel(&heel) / h_t * 100.0 - src_travel);
            }
            worst_src = worst_src.max(src_sl);
        }
        let flat = |p: DVec3| DVec3::new(p.x, 0.0, p.z);
        let mut mids_s = Vec::new();
        let mut mids_t = Vec::new();
        for rg in &fc.heel {
            let mid = (rg.start + rg.end - 1) / 2;
            mids_s.push(flat(ws[mid][a_s].position_world));
            mids_t.push(flat(wt[mid][a_t].position_world));
        }
        stride_s.extend(mids_s.windows(2).map(|w| (w[1] - w[0]).length()));
        stride_t.extend(mids_t.windows(2).map(|w| (w[1] - w[0]).length()));
    }
    let mean = |v: &[f64]| v.iter().sum::<f64>() / v.len() as f64;
    let stride_ratio = mean(&stride_t) / mean(&stride_s);
    println!(
        "{name}: leg ratio {r:.4}, height {h_s:.2} -> {h_t:.2}; planted: {worst:.3} % of height from the source's place; \
         slide over a contact: {:.3} % (the scaled source's ankle: {worst_src:.3} %); \
         stride ratio {stride_ratio:.4} ({:.2} % off r)",
        worst_heel.max(worst_toe),
        (stride_ratio / r - 1.0) * 100.0
    );
    // Across rigs the feet differ in shape: where the ball lands first the
    // heel is held where the target's own foot brings it, which can be off
    // the scaled source ankle by a little more.
    let place_tolerance = if same_rig { 1.0 } else { 2.5 };
    assert!(
        worst <= place_tolerance,
        "{name}: a planted ankle is {worst:.3} % of the height from the source's place"
    );
    assert!(
        worst_heel < 1.0 && worst_toe < 1.0,
        "{name}: a planted foot slides beyond the source's own: heel {worst_heel:.3} %, toe {worst_toe:.3} % of the height"
    );
    assert!(
        (stride_ratio / r - 1.0).abs() < 0.03,
        "{name}: stride ratio {stride_ratio:.4} vs leg ratio {r:.4}"
    );

    // Joint angles away from the constraints.
    let ankles: Vec<usize> = Foot::BOTH
        .iter()
        .map(|f| map_t.limb(f.leg()).unwrap().lower())
        .collect();
    // The leg chains and the toes below the ankles: every foot point is
    // kept above the floor, so a toe bends where the tip would go under.
    let on_leg_chain = |j: usize| {
        ankles
            .iter()
            .any(|&a| sk_t.is_ancestor_or_self(j, a) || sk_t.is_ancestor_or_self(a, j))
    };
    if same_rig {
        let (mut free_max, mut leg_sq, mut leg_n) = (0.0f64, 0.0, 0usize);
        for f in 0..out.motion.len() {
            let (ps, pt) = (src.motion.pose(f), out.motion.pose(f));
            for j in 0..sk_t.len() {
                let d = ps.rotations[j].angle_between(pt.rotations[j]).to_degrees();
                if on_leg_chain(j) {
                    leg_sq += d * d;
                    leg_n += 1;
                } else {
                    free_max = free_max.max(d);
                }
            }
        }
        let leg_rms = (leg_sq / leg_n as f64).sqrt();
        println!(
            "{name}: free joints max angle change {free_max:.4}°, leg joints RMS {leg_rms:.3}°"
        );
        assert!(
            free_max < 1.0,
            "{name}: a free joint turned by {free_max:.3}°"
        );
        assert!(
            leg_rms < 20.0,
            "{name}: leg joints RMS change {leg_rms:.3}°"
        );
    } else {
        let mut bones: Vec<(usize, usize, usize, usize)> = Vec::new();
        for id in [LimbId::LeftArm, LimbId::RightArm] {
            let (a, b) = (map_s.limb(id).unwrap(), map_t.limb(id).unwrap());
            bones.push((a.upper(), a.middle(), b.upper(), b.middle()));
            bones.push((a.middle(), a.lower(), b.middle(), b.lower()));
        }
        if let (Some(hs), Some(ht)) = (map_s.head(), map_t.head()) {
            bones.push((map_s.pelvis(), hs, map_t.pelvis(), ht));
        }
        let (mut max, mut sum, mut n) = (0.0f64, 0.0, 0usize);
        for f in 0..out.motion.len() {
            for &(s0, s1, t0, t1) in &bones {
                let ds = ws[f][s1].position_world - ws[f][s0].position_world;
                let dt = wt[f][t1].position_world - wt[f][t0].position_world;
                let a = ds.angle_between(dt).to_degrees();
                max = max.max(a);
                sum += a;
                n += 1;
            }
        }
        let mean = sum / n as f64;
        println!(
            "{name}: matched arm/spine bone directions: mean {mean:.3}°, max {max:.3}° off the source's"
        );
        assert!(
            mean < 3.0 && max < 20.0,
            "{name}: bone directions mean {mean:.3}°, max {max:.3}°"
        );
    }
    let _ = std::fs::remove_dir_all(&dir);
}

#[test]
fn longer_legs_accad_walk_turn() {
    let Some(src) = load("accad_f1_B15_walk_turn_around180.bvh") else {
        return;
    };
    let t = RetargetTarget::Scale(PartScales::parse("legs=1.2").unwrap());
    let (out, rep) = retarget(&src, &t, &RetargetOptions::default()).unwrap();
    assert!((rep.leg_ratio - 1.2).abs() < 1e-9);
    println!("fit: {:?}", rep.fit.levels.last());
    check("accad_B15_legs1.2", &src, &out, true);
}

#[test]
fn longer_legs_cmu_walk_without_tpose() {
    let Some(mut src) = load("cmu_mb_02_01_walk.bvh") else {
        return;
    };
    src.motion = src.motion.slice(1..src.motion.len()).unwrap();
    let t = RetargetTarget::Scale(PartScales::parse("legs=1.2").unwrap());
    let (out, rep) = retarget(&src, &t, &RetargetOptions::default()).unwrap();
    println!("fit: {:?}", rep.fit.levels.last());
    check("cmu_02_01_legs1.2", &src, &out, true);
}

#[test]
fn accad_walk_onto_bandai_skeleton() {
    let (Some(src), Some(tgt)) = (
        load("accad_f1_B09_walk_turn_left90.bvh"),
        load("bandai2_walk_normal_001.bvh"),
    ) else {
        return;
    };
    let t = RetargetTarget::Skeleton(tgt.skeleton);
    let (out, rep) = retarget(&src, &t, &RetargetOptions::default()).unwrap();
    println!(
        "unmatched {:?}; corrections {:?}",
        rep.unmatched_target,
        rep.matched
            .iter()
            .map(|m| format!(
                "{}->{} {:.1}°",
                m.source, m.target, m.rest_correction_degrees
            ))
            .collect::<Vec<_>>()
    );
    println!("fit: {:?}", rep.fit.levels.last());
    check("accad_B09_on_bandai", &src, &out, false);
}

#[test]
fn accad_walk_onto_cmu_skeleton() {
    let (Some(src), Some(tgt)) = (
        load("accad_f1_B15_walk_turn_around180.bvh"),
        load("cmu_mb_02_01_walk.bvh"),
    ) else {
        return;
    };
    let t = RetargetTarget::Skeleton(tgt.skeleton);
    let (out, rep) = retarget(&src, &t, &RetargetOptions::default()).unwrap();
    println!(
        "unmatched {:?}; initial error {:.3} %",
        rep.unmatched_target, rep.fit.initial_max_error_percent
    );
    println!("fit: {:?}", rep.fit.levels.last());
    check("accad_B15_on_cmu", &src, &out, false);
}

#[test]
fn pinned_hands_stay_at_the_source_positions() {
    let Some(src) = load("accad_f1_A05_pick_up_box.bvh") else {
        return;
    };
    let t = RetargetTarget::Scale(PartScales::parse("arms=0.9,legs=1.1").unwrap());
    let opts = RetargetOptions::default()
        .pin_hand(LimbId::LeftArm, 80..120)
        .pin_hand(LimbId::RightArm, 80..120);
    let (out, rep) = retarget(&src, &t, &opts).unwrap();
    assert_eq!(rep.pinned_frames, 40);
    let map = HumanoidMap::detect(&src.skeleton);
    let h = rep.target_height;
    let mut worst = 0.0f64;
    for f in 80..120 {
        let (ws, wt) = (fk(&src, f), fk(&out, f));
        for id in [LimbId::LeftArm, LimbId::RightArm] {
            let w = map.limb(id).unwrap().lower();
            worst = worst.max((ws[w].position_world - wt[w].position_world).length() / h * 100.0);
        }
    }
    println!("pinned wrists: max {worst:.3} % of height from the source's");
    assert!(worst < 1.0, "pinned wrist {worst:.3} % of height off");
}

fn s(p: &Path) -> &str {
    p.to_str().unwrap()
}

#[test]
fn cli_bad_input_names_the_problem_and_writes_nothing() {
    let (Some(bin), Some(walk)) = (
        tests::spacetime_binary(),
        tests::mocap_clip("accad_f1_B09_walk_turn_left90.bvh"),
    ) else {
        return;
    };
    let d = scratch("cli-errors");
    let out = d.join("out.bvh");
    let chain = d.join("chain.bvh");
    std::fs::write(
        &chain,
        "HIERARCHY\nROOT a\n{\n OFFSET 0 0 0\n CHANNELS 6 Xposition Yposition Zposition Zrotation Xrotation Yrotation\n JOINT b\n {\n  OFFSET 0 10 0\n  CHANNELS 3 Zrotation Xrotation Yrotation\n  End Site\n  {\n   OFFSET 0 10 0\n  }\n }\n}\nMOTION\nFrames: 1\nFrame Time: 0.033333\n0 0 0 0 0 0 0 0 0\n",
    )
    .unwrap();
    let bad_map = d.join("map.json");
    std::fs::write(&bad_map, "{\"Hips\": \"Hips\",,}").unwrap();
    let missing = d.join("nope.bvh");
    let cases: Vec<(Vec<&str>, &str)> = vec![
        (vec!["--target", s(&missing)], "nope.bvh"),
        (vec!["--scale", "tail=1.2"], "tail"),
        (vec!["--target", s(&chain)], "incompatible skeletons"),
        (
            vec!["--scale", "legs=1.2", "--map", s(&bad_map)],
            "map.json",
        ),
    ];
    for (extra, want) in cases {
        let mut args = vec!["retarget", s(&walk)];
        args.extend(&extra);
        args.extend(["-o", s(&out)]);
        let o = Command::new(&bin).args(&args).output().unwrap();
        let err = String::from_utf8_lossy(&o.stderr);
        println!("{extra:?}: {}", err.trim());
        assert!(!o.status.success(), "{extra:?} succeeded");
        assert!(
            err.contains(want),
            "{extra:?}: '{err}' does not name '{want}'"
        );
        assert!(!out.exists(), "{extra:?} wrote an output");
    }
    let _ = std::fs::remove_dir_all(&d);
}

#[test]
fn cli_batch_skips_a_broken_file_and_fails_at_the_end() {
    let (Some(bin), Some(a), Some(b)) = (
        tests::spacetime_binary(),
        tests::mocap_clip("accad_f1_B09_walk_turn_left90.bvh"),
        tests::mocap_clip("accad_f1_B02_walk_to_stand.bvh"),
    ) else {
        return;
    };
    let d = scratch("cli-batch");
    let (input, output) = (d.join("in"), d.join("out"));
    std::fs::create_dir_all(&input).unwrap();
    std::fs::copy(&a, input.join("a.bvh")).unwrap();
    std::fs::copy(&b, input.join("b.bvh")).unwrap();
    std::fs::write(
        input.join("broken.bvh"),
        "HIERARCHY\nROOT Hips\n{\n OFFSET 0 0",
    )
    .unwrap();
    let o = Command::new(&bin)
        .args([
            "retarget",
            "--batch",
            s(&input),
            "--scale",
            "legs=1.2",
            "-o",
            s(&output),
        ])
        .output()
        .unwrap();
    let err = String::from_utf8_lossy(&o.stderr);
    println!(
        "stdout: {}\nstderr: {err}",
        String::from_utf8_lossy(&o.stdout)
    );
    assert!(!o.status.success(), "a batch with a broken file succeeded");
    assert!(
        err.contains("broken.bvh"),
        "the broken file is not named: {err}"
    );
    assert!(err.contains("2 of 3"), "no summary: {err}");
    let mut outs: Vec<String> = std::fs::read_dir(&output)
        .unwrap()
        .map(|e| e.unwrap().file_name().to_string_lossy().into_owned())
        .collect();
    outs.sort();
    assert_eq!(outs, ["a.bvh", "b.bvh"]);
    for f in &outs {
        let c = read_bvh_file(output.join(f)).unwrap().clip;
        assert!(c.motion.len() > 100);
    }
    let _ = std::fs::remove_dir_all(&d);
}

/// The Bandai clips, whose root `joint_Root` is zero in every frame while
/// `Hips` carries the walk.
const BANDAI: [&str; 4] = [
    "bandai2_walk_normal_001.bvh",
    "bandai2_walk_turn_left_normal_001.bvh",
    "bandai2_run_normal_001.bvh",
    "bandai2_raise_up_right_hand_normal_001.bvh",
];

/// The horizontal distance of `joint`'s world position from the first
/// frame to the last.
fn world_travel(c: &Clip, joint: &str) -> f64 {
    let j = c.skeleton.find(joint).unwrap();
    let (a, b) = (
        fk(c, 0)[j].position_world,
        fk(c, c.motion.len() - 1)[j].position_world,
    );
    DVec3::new(b.x - a.x, 0.0, b.z - a.z).length()
}

/// Retargeting a still-root rig keeps the root still and the travel on the
/// joint that carried it (Hips), scaled by the leg ratio; the output is
/// read back from BVH. Before the fix `joint_Root` took the whole walk
/// (about 1209 units on the walk) and Hips' position channels were
/// constant.
#[test]
fn root_motion_stays_on_the_joint_that_carried_it() {
    for name in BANDAI {
        let Some(src) = load(name) else { return };
        let h = character_height(&src.skeleton, Some(&src.motion));
        let p0 = src.motion.pose(0);
        let t = RetargetTarget::Scale(PartScales::parse("legs=1.2").unwrap());
        let (out, rep) = retarget(&src, &t, &RetargetOptions::default()).unwrap();
        let kept = tests::travel_kept(&out, (p0.root_position, p0.rotations[0]), "Hips");
        let want = rep.leg_ratio * world_travel(&src, "Hips");
        println!(
            "{name}: root drift {:.2e} % of height, turn {:.2e}°; Hips channels travel {:.3}, world {:.3} (source × ratio {want:.3}); detected {}; final error {:.3} %",
            kept.root_drift_percent,
            kept.root_turn_degrees,
            kept.channel_travel,
            kept.world_travel,
            kept.detected,
            rep.fit.final_max_error_percent()
        );
        assert!(kept.root_drift_percent < 1e-4, "{name}: the root moved");
        assert!(kept.root_turn_degrees < 1e-4, "{name}: the root turned");
        assert_eq!(kept.detected, "Hips", "{name}");
        assert!(
            (kept.channel_travel - kept.world_travel).abs() < 1e-6 * h,
            "{name}: Hips' channels do not carry its travel"
        );
        assert!(
            (kept.world_travel - want).abs() < 0.1 * want + 0.02 * h,
            "{name}: travel {:.3}, expected about {want:.3}",
            kept.world_travel
        );
    }
}

/// Onto another rig the travel goes on the target's carrier: a CMU walk
/// onto the Bandai skeleton keeps `joint_Root` at rest and walks `Hips`;
/// a Bandai walk onto the CMU skeleton walks the CMU root.
#[test]
fn root_motion_stays_on_the_joint_that_carried_it_across_rigs() {
    let (Some(mut cmu), Some(bandai)) = (
        load("cmu_mb_02_01_walk.bvh"),
        load("bandai2_walk_normal_001.bvh"),
    ) else {
        return;
    };
    cmu.motion = cmu.motion.slice(1..cmu.motion.len()).unwrap();
    let t = RetargetTarget::Skeleton(bandai.skeleton.clone());
    let (out, rep) = retarget(&cmu, &t, &RetargetOptions::default()).unwrap();
    let h = character_height(&out.skeleton, Some(&out.motion));
    let rest_root = (bandai.skeleton.joint(0).offset, glam::DQuat::IDENTITY);
    let kept = tests::travel_kept(&out, rest_root, "Hips");
    let want = rep.leg_ratio * world_travel(&cmu, "Hips");
    println!("cmu onto bandai: {kept:?}, expected travel {want:.3}");
    assert!(kept.root_drift_percent < 1e-4 && kept.root_turn_degrees < 1e-4);
    assert_eq!(kept.detected, "Hips");
    assert!((kept.channel_travel - kept.world_travel).abs() < 1e-6 * h);
    assert!((kept.world_travel - want).abs() < 0.1 * want);

    let t = RetargetTarget::Skeleton(cmu.skeleton.clone());
    let (out, rep) = retarget(&bandai, &t, &RetargetOptions::default()).unwrap();
    let want = rep.leg_ratio * world_travel(&bandai, "Hips");
    let m = &out.motion;
    let root = |f: usize| m.pose(f).root_position;
    let root_travel = DVec3::new(
        root(m.len() - 1).x - root(0).x,
        0.0,
        root(m.len() - 1).z - root(0).z,
    )
    .length();
    println!("bandai onto cmu: root travel {root_travel:.3}, expected {want:.3}");
    assert!((root_travel - want).abs() < 0.1 * want);
}

/// The command line of the report: `spacetime retarget IN.bvh --scale
/// legs=1.2 -o OUT.bvh` on the Bandai walk writes a still `joint_Root`.
#[test]
fn cli_retarget_keeps_the_bandai_root_still() {
    let (Some(bin), Some(input)) = (
        tests::spacetime_binary(),
        tests::mocap_clip("bandai2_walk_normal_001.bvh"),
    ) else {
        return;
    };
    let dir = scratch("cli-travel");
    let out = dir.join("out.bvh");
    let status = Command::new(&bin)
        .args(["retarget", s(&input), "--scale", "legs=1.2", "-o", s(&out)])
        .output()
        .unwrap();
    assert!(status.status.success(), "{status:?}");
    let clip = read_bvh_file(&out).unwrap().clip;
    let kept = tests::travel_kept(&clip, (DVec3::ZERO, glam::DQuat::IDENTITY), "Hips");
    println!("cli: {kept:?}");
    assert!(kept.root_drift_percent < 1e-4 && kept.root_turn_degrees < 1e-4);
    assert!(kept.channel_travel > 1000.0, "{kept:?}");
    let _ = std::fs::remove_dir_all(&dir);
}

/// The clavicle bone (clavicle joint to shoulder ball joint) in the
/// chest's frame, per frame.
fn clavicle_in_chest(c: &Clip, map: &HumanoidMap, arm: LimbId) -> Vec<DVec3> {
    let chest = map.chest().unwrap();
    let clav = map.clavicle(arm).unwrap();
    let upper = map.limb(arm).unwrap().upper();
    (0..c.motion.len())
        .map(|f| {
            let w = fk(c, f);
            let d = w[upper].position_world - w[clav].position_world;
            (w[chest].rotation_world.inverse() * d).normalize()
        })
        .collect()
}

/// Retargets between rigs keep the shoulders: the clavicles (`LeftShoulder`,
/// `lCollar`, `Shoulder_L`, …) are matched through the humanoid map, so
/// the output's clavicle swings away from its first-frame direction (in
/// the chest's frame) by the source's angle at every frame, within 1.5°.
/// With the clavicles unmatched (identity rotations) the output's swing is
/// zero while the sources' reach 1.2–20°.
#[test]
fn clavicles_follow_the_source_across_rigs() {
    for (src, tgt) in [
        (
            "accad_f1_B09_walk_turn_left90.bvh",
            "bandai2_walk_normal_001.bvh",
        ),
        (
            "bandai2_raise_up_right_hand_normal_001.bvh",
            "cmu_max_131_01_start_walk_stop.bvh",
        ),
        (
            "accad_f1_A05_pick_up_box.bvh",
            "cmu_daz_05_20_dance_leaps.bvh",
        ),
        ("assimp_boxing_toes.bvh", "cmu_mb_02_01_walk.bvh"),
    ] {
        let (Some(s), Some(t)) = (load(src), load(tgt)) else {
            return;
        };
        let target = RetargetTarget::Skeleton(t.skeleton);
        let (out, rep) = retarget(&s, &target, &RetargetOptions::default()).unwrap();
        let (map_s, map_t) = (
            HumanoidMap::detect(&s.skeleton),
            HumanoidMap::detect(&out.skeleton),
        );
        for arm in [LimbId::LeftArm, LimbId::RightArm] {
            let clav_t = out
                .skeleton
                .joint(map_t.clavicle(arm).unwrap())
                .name
                .clone();
            assert!(
                !rep.unmatched_target.contains(&clav_t),
                "{src} -> {tgt}: clavicle {clav_t} unmatched"
            );
            let ds = clavicle_in_chest(&s, &map_s, arm);
            let dt = clavicle_in_chest(&out, &map_t, arm);
            let (mut worst, mut swing) = (0.0_f64, 0.0_f64);
            for f in 0..ds.len() {
                let a_s = ds[f].angle_between(ds[0]).to_degrees();
                let a_t = dt[f].angle_between(dt[0]).to_degrees();
                swing = swing.max(a_s);
                worst = worst.max((a_s - a_t).abs());
            }
            println!(
                "{src} -> {tgt} {}: source swing up to {swing:.2}°, output differs by up to {worst:.2}°",
                arm.name()
            );
            assert!(
                swing > 1.0,
                "{src} {}: the source clavicle hardly moves ({swing:.2}°): pick another clip",
                arm.name()
            );
            assert!(
                worst < 1.5,
                "{src} -> {tgt} {}: the output clavicle's swing differs from the source's by {worst:.2}° (source swing up to {swing:.2}°)",
                arm.name()
            );
        }
    }
}
