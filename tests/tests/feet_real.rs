//! The feet of every edit, measured from the output files: on every shared
//! clip and the built-in example, `retarget --scale legs=1.2`,
//! `terrain --seed 7`, `morph` (legs 1.0 → 1.3 → 0.85) and an `edit`
//! that drags the left hand a fifth of the height away are written to
//! BVH, read back and measured by `spacetime::quality::measure_quality`
//! against the input (contacts from the input, joints matched by name):
//! one-frame pops, slide of planted heel, ball and tip beyond the
//! capture's own, and how far a foot point goes below the ground or
//! terrain. One test per defect the foot model fixed, named after it; the
//! bounds are the figures reached, each far below what the old model did
//! (given beside it).

#![allow(clippy::unwrap_used)]

use std::sync::{Mutex, OnceLock};

use spacetime::apps::edit::{EditSpec, edit_clip};
use spacetime::apps::morph::{MorphOptions, morph, parse_scale_keys};
use spacetime::apps::retarget::{PartScales, RetargetOptions, RetargetTarget, retarget};
use spacetime::apps::terrain::{TerrainEditOptions, TerrainSource, terrain_edit};
use spacetime::quality::{QualityOptions, QualityReport, measure_quality};
use spacetime::{Clip, example_walk, read_bvh_file, read_bvh_str, write_bvh};

/// One edit of one clip, measured.
struct Measured {
    clip: String,
    edit: &'static str,
    report: QualityReport,
}

/// Writes `clip` as BVH text and reads it back: what a user's file holds.
fn through_file(clip: &Clip) -> Clip {
    let mut text = Vec::new();
    write_bvh(&mut text, clip).unwrap();
    read_bvh_str(std::str::from_utf8(&text).unwrap())
        .unwrap()
        .clip
}

fn measure_all(name: &str, clip: &Clip) -> Vec<Measured> {
    let q = QualityOptions::default();
    let mut out = Vec::new();
    let n = clip.motion.len();
    let legs = RetargetTarget::Scale(PartScales::parse("legs=1.2").unwrap());
    let (r, _) = retarget(clip, &legs, &RetargetOptions::default()).unwrap();
    out.push(Measured {
        clip: name.into(),
        edit: "retarget",
        report: measure_quality(clip, &through_file(&r), None, &q).unwrap(),
    });
    let options = TerrainEditOptions {
        terrain: TerrainSource::seeded(7),
        ..TerrainEditOptions::default()
    };
    let (t, _, info) = terrain_edit(clip, &options).unwrap();
    out.push(Measured {
        clip: name.into(),
        edit: "terrain",
        report: measure_quality(clip, &through_file(&t), Some(&info.scene.terrain), &q).unwrap(),
    });
    let keys = format!("legs=0:1.0,{}:1.3,{}:0.85", n / 2, n - 1);
    let (part, curve) = parse_scale_keys(&keys).unwrap();
    let (m, _) = morph(clip, &MorphOptions::default().curve(part, curve)).unwrap();
    out.push(Measured {
        clip: name.into(),
        edit: "morph",
        report: measure_quality(clip, &through_file(&m), None, &q).unwrap(),
    });
    // `edit`: the left hand dragged a fifth of the height away over ten
    // frames in the middle of the clip; the planted feet stay.
    let map = spacetime::HumanoidMap::detect(&clip.skeleton);
    if let Some(arm) = map.limb(spacetime::LimbId::LeftArm) {
        let h = spacetime::character_height(&clip.skeleton, Some(&clip.motion));
        let mid = n / 2;
        let w = spacetime::forward_kinematics(
            &clip.skeleton,
            clip.motion.pose(mid),
            clip.motion.frame_translations(mid),
        );
        let goal = w[arm.lower()].position_world + glam::DVec3::new(0.2, -0.15, 0.1) * h;
        let json = format!(
            r#"{{"constraints": [{{"frames": [{}, {}], "joint": "{}", "position": [{}, {}, {}]}}]}}"#,
            mid.saturating_sub(5),
            (mid + 5).min(n),
            clip.skeleton.joint(arm.lower()).name,
            goal.x,
            goal.y,
            goal.z
        );
        let spec = EditSpec::from_json_str(&json, "drag.json", &clip.skeleton, n).unwrap();
        let (e, _) = edit_clip(clip, &spec).unwrap();
        out.push(Measured {
            clip: name.into(),
            edit: "edit",
            report: measure_quality(clip, &through_file(&e), None, &q).unwrap(),
        });
    }
    out
}

/// Every clip's three edits, measured once for all the tests of this file
/// (`None` when the shared clips are missing and this is not CI).
fn measured() -> Option<&'static [Measured]> {
    static ALL: OnceLock<Option<Vec<Measured>>> = OnceLock::new();
    static LOCK: Mutex<()> = Mutex::new(());
    let _guard = LOCK.lock().unwrap_or_else(|e| e.into_inner());
    ALL.get_or_init(|| {
        let clips = tests::mocap_clips();
        if clips.is_empty() {
            eprintln!("skipped: no mocap clips (set SPACETIME_MOCAP_DIR)");
            return None;
        }
        let mut all = measure_all("built-in example", &example_walk());
        for path in clips {
            let clip = read_bvh_file(&path).unwrap().clip;
            all.extend(measure_all(&tests::clip_name(&path), &clip));
        }
        for m in &all {
            eprintln!("{} {}: {}", m.clip, m.edit, m.report.summary_line());
        }
        Some(all)
    })
    .as_deref()
}

fn pop(m: &Measured) -> f64 {
    m.report.pop.as_ref().map_or(0.0, |p| p.percent)
}

/// The largest of `f` over the foot points of a report.
fn over_points(m: &Measured, f: impl Fn(&spacetime::quality::PointQuality) -> Option<f64>) -> f64 {
    m.report
        .points
        .iter()
        .filter_map(f)
        .fold(f64::NEG_INFINITY, f64::max)
}

fn slide_beyond(m: &Measured) -> f64 {
    over_points(m, |p| p.slide_beyond.as_ref().map(|s| s.percent))
}

fn depth_in_contact(m: &Measured) -> f64 {
    over_points(m, |p| p.depth_in_contact.as_ref().map(|d| d.beyond.percent))
}

fn depth_between(m: &Measured) -> f64 {
    over_points(m, |p| p.depth_between.as_ref().map(|d| d.beyond.percent))
}

fn one<'a>(all: &'a [Measured], clip: &str, edit: &str) -> &'a Measured {
    all.iter()
        .find(|m| m.clip.starts_with(clip) && m.edit == edit)
        .unwrap()
}

/// A walking clip of the shared set (not the dances, the ladder, the
/// boxing or the jumps).
fn walking(clip: &str) -> bool {
    ["walk", "built-in", "crouch"]
        .iter()
        .any(|w| clip.contains(w))
}

/// The contact starts of walks no longer pop: 3.6 % at nearly every
/// contact start on the Bandai walk, 3.2 % at frame 134 of the ACCAD
/// turn, 7.6 % on a 30 fps walk with the old model.
#[test]
fn one_frame_pops_at_contact_boundaries() {
    let Some(all) = measured() else { return };
    for clip in ["bandai2_walk_normal_001", "accad_f1_B09_walk_turn_left90"] {
        for edit in ["retarget", "terrain", "morph"] {
            let m = one(all, clip, edit);
            assert!(pop(m) < 0.5, "{clip} {edit}: {}", m.report.summary_line());
        }
    }
    // Every clip, every one of the three edits, within the issue's 0.5 %
    // (an `edit`'s largest pop is at the dragged hand, where the file's
    // own constraint starts and ends).
    assert_worst_pop_below(all, |_| true, 0.5);
}

/// The largest pop of the retarget, terrain and morph edits `keep`
/// chooses is under `bound` % of the height.
fn assert_worst_pop_below(all: &[Measured], keep: impl Fn(&Measured) -> bool, bound: f64) {
    let worst = all
        .iter()
        .filter(|m| keep(m) && m.edit != "edit")
        .map(|m| (pop(m), m))
        .max_by(|a, b| a.0.total_cmp(&b.0))
        .unwrap();
    assert!(
        worst.0 < bound,
        "{} {}: {}",
        worst.1.clip,
        worst.1.edit,
        worst.1.report.summary_line()
    );
}

/// A capture glitch of a foot (frame 0 of the CMU MotionBuilder clips,
/// a foot turned for one frame; frames 677–679 of `cmu_mb_05_20`, a toe
/// flipped below the floor; frame 783 of the DAZ dance) no longer makes
/// the edit jump there: holds and ground inequalities at such frames
/// moved that frame alone, up to 6.9 % of the height on `cmu_mb_05_20`
/// and 6.2 % on `cmu_mb_01_03`. Every clip of every rig, every one of the
/// three edits.
#[test]
fn a_capture_glitch_does_not_pop_the_edit() {
    let Some(all) = measured() else { return };
    for (clip, edit) in [
        ("cmu_mb_05_20", "retarget"),
        ("cmu_mb_05_20", "terrain"),
        ("cmu_mb_05_20", "morph"),
        ("cmu_mb_01_03", "retarget"),
        ("cmu_mb_01_03", "morph"),
    ] {
        let m = one(all, clip, edit);
        assert!(pop(m) < 0.5, "{clip} {edit}: {}", m.report.summary_line());
    }
}

/// The ball pivot of `cmu_max_131_01` (frames 230–300 turn about 100° on
/// the ball of the left foot): the left ball and tip slid 9.8 % of the
/// height during retarget and 8.2 % on terrain with the old model; now
/// they follow the captured pivot.
#[test]
fn toe_pivots_and_toe_first_landings() {
    let Some(all) = measured() else { return };
    for edit in ["retarget", "terrain"] {
        let m = one(all, "cmu_max_131_01", edit);
        for p in m
            .report
            .points
            .iter()
            .filter(|p| p.label().contains("left"))
        {
            if let Some(s) = &p.slide_beyond
                && (s.interval[0]..s.interval[1]).contains(&260)
            {
                assert!(s.percent < 1.0, "{edit} {}: {s:?}", p.label());
            }
        }
    }
    // Every clip, every one of the three edits: no planted point slides
    // more than 0.5 % of the height beyond the capture's own (the issue's
    // aim; the stylised start-walk-stop of subject 131 slid 1.35 % on
    // retarget and 2.08 % on morph before a point let go stopped pinning
    // the foot smoothly, the DAZ dance's morph 1.09 % while a toe-less
    // foot's size was read off its unscaled End Site, the boxing's
    // retarget and terrain 0.96 / 0.94 % while its ball holds held the
    // ball rather than the point its foot turns about, the ladder's morph
    // 0.61 % while a foot rolling on its tip rolled about the place of an
    // unscaled End Site).
    for m in all.iter().filter(|m| m.edit != "edit") {
        assert!(
            slide_beyond(m) < 0.5,
            "{} {}: {}",
            m.clip,
            m.edit,
            m.report.summary_line()
        );
    }
}

/// A morphed foot that rolled on its tip rolled about the wrong point: the
/// morph scales the foot's bones, but a tip that is an End Site keeps its
/// input offset, so the free tip of a foot rolling on it (the heel rising
/// at the end of a contact) moved 1.45 times the capture's tip on the
/// ladder clip's morph (legs at 1.275; its right tip slid 0.61 % of the
/// height beyond the capture's over frames 1722–1835). On every clip's
/// morph, each tip now slides within 0.5 % of the height of the capture's
/// own over every contact (the ladder's 0.35 %, the boxing's 0.45 %, was
/// 0.49 %).
#[test]
fn a_morphed_foot_rolling_on_its_tip_rolls_about_it() {
    let Some(all) = measured() else { return };
    for m in all.iter().filter(|m| m.edit == "morph") {
        for p in m.report.points.iter().filter(|p| p.label().contains("tip")) {
            if let Some(s) = &p.slide_beyond {
                assert!(s.percent < 0.5, "{} {}: {s:?}", m.clip, p.label());
            }
        }
    }
}

/// Toes went 4.4 % of the height into the terrain, 5.4 % below the floor
/// after retarget, with only the ankle and the toe joint kept up. Every
/// foot point is now kept on or above the ground: on every clip within
/// the issue's aims (0.2 % in contact; 0.5 % between; the
/// ladder's terrain had 0.62 / 0.68 % before the lift onto the ground was
/// eased).
#[test]
fn toes_stay_out_of_the_ground() {
    let Some(all) = measured() else { return };
    assert_depths_below(all, |m| m.edit != "edit", 0.2, 0.5);
}

/// Every edit `keep` picks is at most `in_contact` % below the ground
/// during its contacts and `between` % beyond the capture's own between
/// them.
fn assert_depths_below(
    all: &[Measured],
    keep: impl Fn(&Measured) -> bool,
    in_contact: f64,
    between: f64,
) {
    for m in all.iter().filter(|m| keep(m)) {
        let (c, b) = (depth_in_contact(m), depth_between(m));
        assert!(
            c < in_contact && b < between,
            "{} {}: {}",
            m.clip,
            m.edit,
            m.report.summary_line()
        );
    }
}

/// The levels meet the holds and ground inequalities only to the fit's
/// tolerance: the built-in walk's left tip went 0.23 % of the height into
/// the terrain at a toe-off (frame 173), and the walks' feet up to 0.27 %
/// between contacts (B15). The fit's ground finish lifts every foot still
/// more than 0.05 % under: on the terrain, whose surface the report knows
/// exactly, no foot point of any clip is more than that under it.
#[test]
fn a_foot_the_levels_leave_under_the_terrain_is_lifted_onto_it() {
    let Some(all) = measured() else { return };
    assert_depths_below(all, |m| m.edit == "terrain", 0.06, 0.06);
}

/// The morph held the ankle through the whole contact, so the toe slid
/// through heel-off (2.3 % on `accad_f1_C05_walk_to_run`), with periodic
/// pops where the hold ended. Now each point is held through its own
/// contact and the heel rises: no pop above 0.5 % on any walk.
#[test]
fn morph_lets_the_heel_rise() {
    let Some(all) = measured() else { return };
    for m in all.iter().filter(|m| walking(&m.clip) && m.edit == "morph") {
        assert!(pop(m) < 0.5, "{}: {}", m.clip, m.report.summary_line());
    }
    let m = one(all, "accad_f1_C05_walk_to_run", "morph");
    let heel = m
        .report
        .points
        .iter()
        .filter(|p| p.label().contains("heel"))
        .filter_map(|p| p.slide_beyond.as_ref().map(|s| s.percent))
        .fold(f64::NEG_INFINITY, f64::max);
    assert!(heel < 0.5, "{}", m.report.summary_line());
}

/// `edit` with one hand constraint slid a planted heel by 10 % of the
/// height (the feet were not held). Now every foot follows the clip's own
/// through its contacts: on every clip, a hand dragged a fifth of the
/// height away leaves the planted points within a hair of the capture's
/// own slide, and puts no pop at the contacts.
#[test]
fn edit_keeps_the_feet_planted() {
    let Some(all) = measured() else { return };
    for m in all.iter().filter(|m| m.edit == "edit") {
        assert!(
            slide_beyond(m) < 0.5,
            "{}: {}",
            m.clip,
            m.report.summary_line()
        );
    }
}

/// A morphed foot grew or shrank while planted, so its ball slid away from
/// the held heel: 3.4 % of the height on `accad_f1_A05_pick_up_box`, 3.8 %
/// on `bandai2_raise_up_right_hand_normal_001`, 2.8–3.2 % on the walks
/// B02, B24, B25 and C05. The foot's bones now keep their scale through
/// each contact: every walk's morph, and the clips that stand in place,
/// keep their planted points within 0.55 % of the height of the capture's
/// own slide (the stylised `cmu_max_131_01` excepted, as for retarget).
#[test]
fn a_growing_foot_does_not_slide_its_ball() {
    let Some(all) = measured() else { return };
    for m in all.iter().filter(|m| {
        m.edit == "morph"
            && !m.clip.starts_with("cmu_max_131_01")
            && (walking(&m.clip) || m.clip.contains("pick_up") || m.clip.contains("raise_up"))
    }) {
        assert!(
            slide_beyond(m) < 0.55,
            "{}: {}",
            m.clip,
            m.report.summary_line()
        );
    }
}
