//! The fitter on the built-in example walk (no external data): exact
//! finish, early stop, no-op without constraints, bad input.
#![allow(clippy::unwrap_used)] // tests may unwrap: a failure is the report

use glam::DVec3;
use spacetime::ik::{BodyPoint, Constraint, HybridOptions};
use spacetime::{
    ContactOptions, FitOptions, FrameConstraints, HumanoidMap, IkBackend, Terrain, TerrainOptions,
    apps, character_height, detect_contacts_with_height, example_walk,
};

fn terrain_problem() -> (spacetime::Clip, FrameConstraints, f64) {
    let clip = example_walk();
    let (sk, m) = (&clip.skeleton, &clip.motion);
    let h = character_height(sk, Some(m));
    let map = HumanoidMap::detect(sk);
    let contacts = detect_contacts_with_height(sk, m, &map, h, &ContactOptions::default()).unwrap();
    let terrain = Terrain::random(
        -200.0,
        200.0,
        -100.0,
        700.0,
        &TerrainOptions::for_height(h, 0.1, 0.0, 5),
    )
    .unwrap();
    let (fc, lifts) = apps::terrain::contacts_on_surface(
        sk,
        m,
        &contacts,
        std::sync::Arc::new(terrain.clone()),
        0.0,
    )
    .unwrap();
    assert!(
        lifts.iter().any(|l| l.lift.abs() > 0.01 * h),
        "the terrain should move some contact"
    );
    (clip, fc, h)
}

#[test]
fn exact_finish_meets_every_constraint() {
    let (clip, fc, h) = terrain_problem();
    let (sk, m) = (&clip.skeleton, &clip.motion);
    for ik in [
        IkBackend::default(),
        IkBackend::Hybrid(HybridOptions::default()),
        IkBackend::Hybrid(
            HybridOptions::default()
                .iterate_numerically(true)
                .stop_when_reached(true),
        ),
    ] {
        let (_, plain) =
            spacetime::fit_motion(sk, m, &fc, &[], h, &FitOptions::default().ik(ik)).unwrap();
        for l in &plain.levels {
            assert!(l.iterated_frames <= plain.constrained_frames);
            assert!(l.ik_iterations >= l.iterated_frames);
            assert_eq!(l.ik_iterations == 0, l.iterated_frames == 0);
            if matches!(ik, IkBackend::Hybrid(_)) {
                // Most contact frames are answered in closed form.
                assert!(
                    2 * l.iterated_frames < plain.constrained_frames,
                    "{ik:?}: {} of {} frames iterated",
                    l.iterated_frames,
                    plain.constrained_frames
                );
            }
        }
        let (_, exact) = spacetime::fit_motion(
            sk,
            m,
            &fc,
            &[],
            h,
            &FitOptions::default().ik(ik).exact_finish(true),
        )
        .unwrap();
        assert_eq!(exact.levels.len(), plain.levels.len() + 1);
        let last = exact.levels.last().unwrap();
        assert_eq!(last.frames_per_knot, 0.25);
        assert!(
            last.max_error_percent < 1e-3
                && last.max_error_percent < 0.05 * plain.final_max_error_percent(),
            "{ik:?}: exact finish left {}% (4 levels: {}%)",
            last.max_error_percent,
            plain.final_max_error_percent()
        );
    }
}

#[test]
fn tolerance_stops_early() {
    let (clip, fc, h) = terrain_problem();
    let (sk, m) = (&clip.skeleton, &clip.motion);
    let (_, full) =
        spacetime::fit_motion(sk, m, &fc, &[], h, &FitOptions::default().levels(6)).unwrap();
    assert_eq!(full.levels.len(), 6);
    let tol = full.levels[2].max_error_percent * 1.0001;
    let (_, early) = spacetime::fit_motion(
        sk,
        m,
        &fc,
        &[],
        h,
        &FitOptions::default().levels(6).tolerance_percent(tol),
    )
    .unwrap();
    assert!(
        early.levels.len() <= 3,
        "stopped after {} levels",
        early.levels.len()
    );
    assert!(early.final_max_error_percent() <= tol);
}

/// The largest position and orientation violations of `fc` on `motion`,
/// with their frames, from this test's own forward kinematics and
/// violation formulas (|p − target| and the angle of q_target⁻¹·q), over
/// the constraints in full (ease 1).
fn worst_by_fk(
    sk: &spacetime::Skeleton,
    motion: &spacetime::Motion,
    fc: &FrameConstraints,
) -> ((f64, usize), (f64, usize)) {
    use spacetime::ik::ConstraintKind;
    let (mut pos, mut ori) = ((0.0f64, usize::MAX), (0.0f64, usize::MAX));
    for (f, cs) in fc.iter() {
        let w = spacetime::forward_kinematics(sk, motion.pose(f), motion.frame_translations(f));
        // Eased constraints (a hold easing in or out) guide the fit and
        // are not errors.
        for c in cs.iter().filter(|c| c.ease() >= 1.0) {
            match c.kind() {
                ConstraintKind::Position {
                    point,
                    target_world,
                } => {
                    let t = &w[point.joint];
                    let p = t.position_world + t.rotation_world * point.offset_local;
                    let e = (p - *target_world).length();
                    if e > pos.0 {
                        pos = (e, f);
                    }
                }
                ConstraintKind::Orientation {
                    joint,
                    target_world,
                } => {
                    let d = target_world.conjugate() * w[*joint].rotation_world;
                    let e = 2.0 * d.xyz().length().atan2(d.w.abs());
                    if e > ori.0 {
                        ori = (e, f);
                    }
                }
                other => panic!("the terrain problem has no {other:?}"),
            }
        }
    }
    (pos, ori)
}

#[test]
fn reports_name_the_frames_of_the_largest_errors() {
    let (clip, fc, h) = terrain_problem();
    let (sk, m) = (&clip.skeleton, &clip.motion);
    // Without the initial guess the errors before level 1 are the clip's.
    let opts = FitOptions::default().initial_guess(false);
    let (_, r0) = spacetime::fit_motion(sk, m, &fc, &[], h, &opts.clone().levels(1)).unwrap();
    let ((e0, f0), _) = worst_by_fk(sk, m, &fc);
    assert_eq!(r0.initial_max_error_frame, Some(f0));
    assert!((r0.initial_max_error_percent - 100.0 * e0 / h).abs() < 1e-9);
    // After each level: the levels' worst frames move as the fit goes on
    // (so the frame is not just the first level's carried along).
    let mut frames = Vec::new();
    for n in 1..=4 {
        let (out, r) =
            spacetime::fit_motion(sk, &m.clone(), &fc, &[], h, &opts.clone().levels(n)).unwrap();
        let ((ep, fp), (eo, fo)) = worst_by_fk(sk, &out, &fc);
        let last = r.levels.last().unwrap();
        assert_eq!(last.max_error_frame, Some(fp), "level {n}");
        assert_eq!(last.max_orientation_error_frame, Some(fo), "level {n}");
        assert!(
            (last.max_error_percent - 100.0 * ep / h).abs() < 1e-9,
            "level {n}"
        );
        assert!(
            (last.max_orientation_error_degrees - eo.to_degrees()).abs() < 1e-7,
            "level {n}"
        );
        frames.push(fp);
        // The deferred errors of the inner levels are those of the fits
        // that stop there.
        if n == 4 {
            for (k, l) in r.levels.iter().enumerate() {
                assert_eq!(l.max_error_frame, Some(frames[k]), "level {} of 4", k + 1);
            }
        }
    }
    assert!(
        frames.windows(2).any(|w| w[0] != w[1]) || frames[0] != f0,
        "worst frames {frames:?} never move"
    );
}

#[test]
fn no_constraints_leave_the_motion_unchanged() {
    let clip = example_walk();
    let (sk, m) = (&clip.skeleton, &clip.motion);
    let (out, rep) = spacetime::fit_motion(
        sk,
        m,
        &FrameConstraints::new(),
        &[],
        170.0,
        &FitOptions::default(),
    )
    .unwrap();
    assert!(out == *m, "the motion changed without constraints");
    assert!(rep.levels.is_empty());
}

#[test]
fn bad_input_is_an_error_naming_it() {
    let clip = example_walk();
    let (sk, m) = (&clip.skeleton, &clip.motion);
    let mut fc = FrameConstraints::new();
    fc.add(
        m.len() + 5,
        Constraint::position(BodyPoint::joint(1), DVec3::ZERO).unwrap(),
    );
    let e = spacetime::fit_motion(sk, m, &fc, &[], 170.0, &FitOptions::default())
        .unwrap_err()
        .to_string();
    assert!(e.contains(&format!("frame {}", m.len() + 5)), "{e}");
    let mut fc = FrameConstraints::new();
    fc.add(
        3,
        Constraint::position(BodyPoint::joint(999), DVec3::ZERO).unwrap(),
    );
    let e = spacetime::fit_motion(sk, m, &fc, &[], 170.0, &FitOptions::default())
        .unwrap_err()
        .to_string();
    assert!(e.contains("joint 999"), "{e}");
    for bad in [
        FitOptions::default().levels(0),
        FitOptions::default().coarsest_spacing(0.0),
        FitOptions::default().tolerance_percent(f64::NAN),
    ] {
        assert!(spacetime::fit_motion(sk, m, &FrameConstraints::new(), &[], 170.0, &bad).is_err());
    }
    assert!(
        spacetime::fit_motion(
            sk,
            m,
            &FrameConstraints::new(),
            &[],
            0.0,
            &FitOptions::default()
        )
        .is_err()
    );
}

#[test]
fn incremental_refits_equal_fresh_fits_and_reuse_untouched_frames() {
    let (clip, fc, h) = terrain_problem();
    let (sk, m) = (&clip.skeleton, &clip.motion);
    let opts = FitOptions::default().coarsest_spacing(8.0);
    let mut inc =
        spacetime::IncrementalFitter::new(sk.clone(), m.clone(), h, opts.clone()).unwrap();
    *inc.constraints_mut() = fc.clone();
    let (first, r0) = inc.refit().unwrap();
    let first = first.clone();
    let r0 = r0.clone();
    assert!(r0.levels.iter().all(|l| l.reused_frames == 0));
    // Drag the right hand at one frame.
    let hand = sk.find("RightHand").unwrap();
    let f = 120;
    let w = spacetime::forward_kinematics(sk, first.pose(f), &[]);
    let pin = Constraint::position(
        BodyPoint::joint(hand),
        w[hand].position_world + DVec3::new(0.0, 0.1 * h, 0.05 * h),
    )
    .unwrap();
    inc.constraints_mut().add(f, pin.clone());
    let (edited, r1) = inc.refit().unwrap();
    let edited = edited.clone();
    let r1 = r1.clone();
    let mut fresh_c = fc.clone();
    fresh_c.add(f, pin);
    let (fresh, fresh_r) = spacetime::fit_motion(sk, m, &fresh_c, &[], h, &opts).unwrap();
    assert!(
        edited == fresh,
        "an incremental refit must equal a fresh fit"
    );
    // And report the same errors, bit for bit: those of reused frames come
    // from the cache, the others are measured again.
    assert_eq!(error_bits(&r1), error_bits(&fresh_r));
    for l in &r1.levels {
        assert!(
            l.reused_frames > 0,
            "level at {} frames/knot reused nothing",
            l.frames_per_knot
        );
    }
    // The edit moved the motion near frame f, not far from it.
    let moved = |a: &spacetime::Motion, b: &spacetime::Motion, g: usize| {
        quatmap::pose_distance(a.pose(g), b.pose(g))
    };
    assert!(moved(&first, &edited, f) > 1e-3);
    // Bitwise: pose_distance(q, q) can be ~1e-18 from rounding in q⁻¹·q.
    let changed: Vec<usize> = (0..m.len())
        .filter(|&g| first.pose(g) != edited.pose(g))
        .collect();
    // Level k (spacing s/2^k) moves frames within 4 of its spacings of a
    // changed IK answer, and changed references feed the next level:
    // the edit reaches at most 4·s·(1 + ½ + ¼ + ⅛) < 8·s frames.
    let reach = 4.0 * opts.coarsest_spacing * (1.0 + 0.5 + 0.25 + 0.125);
    assert!(
        changed.iter().all(|&g| (g as f64 - f as f64).abs() < reach),
        "frames changed farther than {reach} from the edit at {f}: {:?}..{:?}",
        changed.first(),
        changed.last()
    );
    // Removing the pin gives the first fit back.
    inc.constraints_mut().set_frame(f, fc.at(f).to_vec());
    let (back, r2) = inc.refit().unwrap();
    assert!(
        *back == first,
        "removing the edit must restore the first fit"
    );
    assert!(r2.levels[0].reused_frames > 0);
    assert_eq!(error_bits(r2), error_bits(&r0));
}

/// A report's errors (before the levels and after each), as bits.
fn error_bits(r: &spacetime::FitReport) -> Vec<u64> {
    let mut out = vec![r.initial_max_error_percent.to_bits()];
    for l in &r.levels {
        out.extend(
            [
                l.max_error_percent,
                l.mean_error_percent,
                l.max_orientation_error_degrees,
            ]
            .map(f64::to_bits),
        );
    }
    out
}
