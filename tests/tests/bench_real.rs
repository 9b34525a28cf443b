//! The Table 1 terrain scenario as `spacetime bench` runs it, on the real
//! walk of at least 400 frames from the shared data: its table is right
//! (frames, constraints, the reduced parameter count of the hybrid IK) and
//! its errors are the paper's: falling level by level, within the paper's
//! 1.06 % of the height after 4 levels. Timing is the benchmark's, not
//! asserted here.
#![allow(clippy::unwrap_used)] // tests may unwrap: a failure is the report

use spacetime::read_bvh_file;
use spacetime::{BenchOptions, terrain_walk};

const WALK: &str = "cmu_max_131_01_start_walk_stop.bvh";

#[test]
fn terrain_scenario_on_a_real_walk_meets_table1() {
    let Some(path) = tests::mocap_clip(WALK) else {
        return;
    };
    let clip = read_bvh_file(&path).unwrap().clip;
    let options = BenchOptions {
        runs: 1,
        baseline: false,
        ..BenchOptions::default()
    };
    let s = terrain_walk(&clip, WALK, &options).unwrap();
    eprintln!(
        "{WALK}: {} frames, {} constraints on {} frames, parameters {} ({}), levels {:?}",
        s.frames,
        s.constraints,
        s.constrained_frames,
        s.parameters,
        s.reduced_parameters,
        s.levels
            .iter()
            .map(|l| (l.frames_per_knot, l.max_error_percent, l.iterated_frames))
            .collect::<Vec<_>>()
    );
    assert!(s.frames >= 400, "{} frames", s.frames);
    assert_eq!(s.frames, clip.motion.len());
    assert_eq!(s.parameters, 3 * (clip.skeleton.len() + 1));
    // Feet only: the root's 6 unknowns, the joints between the pelvis and
    // the hips, and a swivel per closed-form leg; far fewer than the
    // figure's.
    assert!(
        (6..=s.parameters / 2).contains(&s.reduced_parameters),
        "reduced {} of {}",
        s.reduced_parameters,
        s.parameters
    );
    assert!(s.constrained_frames > 0 && s.constraints >= s.constrained_frames);
    let fpk: Vec<f64> = s.levels.iter().map(|l| l.frames_per_knot).collect();
    assert_eq!(fpk, [16.0, 8.0, 4.0, 2.0]);
    for w in s.levels.windows(2) {
        assert!(
            w[1].max_error_percent < w[0].max_error_percent,
            "max error rose: {} -> {}",
            w[0].max_error_percent,
            w[1].max_error_percent
        );
    }
    let last = s.levels.last().unwrap();
    assert!(
        last.max_error_percent <= 1.06,
        "after 4 levels: {} % (Table 1: 1.06 %)",
        last.max_error_percent
    );
    // Most contact frames are answered in closed form at every level.
    for l in &s.levels {
        assert!(2 * l.iterated_frames < s.constrained_frames);
    }
}

/// The Table 1 terrain walk on every walking clip of the shared set (the
/// names that say walk or crouch) and the built-in example: within the
/// paper's 1.06 % of the height after 4 levels. On a walk the fitter had
/// not been tuned on it was 1.72 % (a 464-frame 30 fps walk), and 1.29 %
/// on B02 (its third frame, the clip's jerky start) before the lift onto
/// the ground was eased.
#[test]
fn table1_on_every_walk_of_the_shared_set() {
    let options = BenchOptions {
        runs: 1,
        baseline: false,
        ..BenchOptions::default()
    };
    let mut clips: Vec<(String, spacetime::Clip)> =
        vec![("built-in example".into(), spacetime::example_walk())];
    for path in tests::mocap_clips() {
        let name = tests::clip_name(&path);
        if name.contains("walk") || name.contains("crouch") {
            clips.push((name, read_bvh_file(&path).unwrap().clip));
        }
    }
    if clips.len() == 1 && std::env::var_os("CI").is_none() {
        eprintln!("only the built-in example: no mocap clips (set SPACETIME_MOCAP_DIR)");
    }
    for (name, clip) in &clips {
        let s = terrain_walk(clip, name, &options).unwrap();
        let last = s.levels.last().unwrap();
        eprintln!(
            "{name}: level {} max {:.4} % at frame {:?}",
            s.levels.len(),
            last.max_error_percent,
            last.max_error_frame
        );
        assert_eq!(s.levels.len(), 4, "{name}");
        assert!(
            last.max_error_percent <= 1.06,
            "{name}: {} % after 4 levels (Table 1: 1.06 %)",
            last.max_error_percent
        );
    }
    if std::env::var_os("CI").is_some() {
        assert!(clips.len() >= 12, "{} walks", clips.len());
    }
}
