//! The quality report on the real clips of the shared folder: every clip
//! against itself is clean, and a translated joint (Bandai's pelvis under
//! a still root) counts in the pops but is not a bone.
#![allow(clippy::unwrap_used)] // tests may unwrap: a failure is the report

use glam::DVec3;
use spacetime::quality::{QualityOptions, QualityReport, measure_quality};
use spacetime::{Clip, Motion, character_height, read_bvh_file};

fn finite(r: &QualityReport) -> bool {
    let series = [
        &r.series.pop,
        &r.series.slide_speed_edited,
        &r.series.slide_speed_original,
    ];
    series.iter().all(|v| v.iter().all(|x| x.is_finite()))
        && r.points.iter().all(|p| {
            [p.slide_edited, p.slide_original, p.slide_beyond]
                .iter()
                .flatten()
                .all(|s| s.percent.is_finite())
                && [p.depth_in_contact, p.depth_between]
                    .iter()
                    .flatten()
                    .all(|d| d.edited.percent.is_finite() && d.beyond.percent.is_finite())
        })
}

#[test]
fn every_clip_against_itself_is_clean() {
    let mut checked = 0;
    for path in tests::mocap_clips() {
        let name = tests::clip_name(&path);
        let clip = read_bvh_file(&path).unwrap().clip;
        let r = measure_quality(&clip, &clip, None, &QualityOptions::default()).unwrap();
        assert!(finite(&r), "{name}: a non-finite value");
        assert_eq!(r.pop.as_ref().map_or(0.0, |p| p.percent), 0.0, "{name}");
        assert_eq!(
            r.bone_drift.as_ref().map_or(0.0, |b| b.percent),
            0.0,
            "{name}"
        );
        if let Some(a) = &r.accel {
            assert!((a.ratio - 1.0).abs() < 1e-12, "{name}: {a:?}");
        }
        for p in &r.points {
            if let Some(s) = p.slide_beyond {
                assert_eq!(s.percent, 0.0, "{name} {}", p.label());
            }
            if let Some(d) = p.depth_in_contact {
                assert!(d.beyond.percent <= 1e-9, "{name} {}: {d:?}", p.label());
            }
        }
        if r.feet_note.is_none() {
            assert!(!r.points.is_empty(), "{name}: two legs but no foot points");
        }
        eprintln!("{name}: {}", r.summary_line());
        checked += 1;
    }
    if checked > 0 {
        assert!(checked >= 10, "only {checked} clips");
    }
}

#[test]
fn a_translated_pelvis_pops_but_is_not_a_bone() {
    let Some(path) = tests::mocap_clip("bandai2_walk_normal_001.bvh") else {
        return;
    };
    let clip = read_bvh_file(&path).unwrap().clip;
    let sk = &clip.skeleton;
    let hips = sk.find("Hips").unwrap();
    let slot = sk
        .translated_joints()
        .iter()
        .position(|&j| j == hips)
        .expect("Bandai's Hips has position channels");
    let m = &clip.motion;
    let h = character_height(sk, Some(m));
    let k = m.len() / 2;
    let per_frame = sk.translated_joints().len();
    let mut translations = m.translations().to_vec();
    // The walk carried 10 % of the height further sideways by the end, and
    // a one-frame jump of 2 % at frame k.
    for f in 0..m.len() {
        let ramp = 0.1 * h * f as f64 / (m.len() - 1) as f64;
        let jump = if f == k { 0.02 * h } else { 0.0 };
        translations[f * per_frame + slot] += DVec3::new(ramp + jump, 0.0, 0.0);
    }
    let edited = Clip {
        skeleton: sk.clone(),
        motion: Motion::new(sk, m.frame_time(), m.poses().to_vec(), translations).unwrap(),
    };
    let r = measure_quality(&clip, &edited, None, &QualityOptions::default()).unwrap();
    let shown = r.displacement_pop.as_ref().unwrap();
    // The root's rotation turns the translation: the jump's size is kept.
    assert_eq!(shown.frame, k, "{shown:?}");
    assert!((shown.percent - 2.0).abs() < 1e-6, "{shown:?}");
    // Against the capture's own deviation there the edit pops at most by
    // the jump.
    let pop = r.pop.as_ref().unwrap();
    assert!(pop.percent > 1.0 && pop.percent <= 2.0 + 1e-6, "{pop:?}");
    // The root–Hips "bone" stretched by 10 %, but it is no bone.
    assert!(
        r.bone_drift.as_ref().unwrap().percent < 1e-9,
        "{:?}",
        r.bone_drift
    );
}
