//! Foot contacts on the real clips of the shared folder.
//!
//! The alternation test covers every clip whose name contains `walk` or
//! `run` (found by listing the folder), except:
//!
//! * clips whose name also contains `jump` (ACCAD C20 run-to-jump-to-walk):
//!   the leap lands on both feet at once, so contacts around it do not
//!   alternate;
//! * `cmu_max_131_01_start_walk_stop`: subject 131's "Michael Jackson
//!   styled" start-walk-stop. Its first half is side steps of the right
//!   foot (about 27 units sideways and back) while the left foot pivots on
//!   its toe without lifting, so the true contact pattern does not
//!   alternate; only its second half (frames 500–800) is a walk.
//!
//! For those clips the test only asks for at least two contacts per foot.
//! The crouch clips (B24, B25) and the walk-to-run (C05) are covered.
#![allow(clippy::unwrap_used)] // tests may unwrap: a failure is the report

use spacetime::{ContactOptions, Foot, HumanoidMap, Motion, detect_contacts, read_bvh_file};

/// The motion without a leading synthetic T-pose (cgspeed's frame 0, found
/// as a jump: some joint turns by more than 20° from frame 0 to frame 1).
fn without_tpose(m: &Motion) -> Motion {
    if m.len() < 3 {
        return m.clone();
    }
    let jump = m
        .pose(0)
        .rotations
        .iter()
        .zip(&m.pose(1).rotations)
        .map(|(a, b)| a.angle_between(*b))
        .fold(0.0, f64::max);
    if jump > 20f64.to_radians() {
        m.slice(1..m.len())
            .expect("frames 1.. of a motion of 3 or more frames")
    } else {
        m.clone()
    }
}

/// Why a walk/run clip is exempt from the alternation requirement.
fn exemption(name: &str) -> Option<&'static str> {
    if name.contains("jump") {
        Some("two-footed landing of a leap")
    } else if name.starts_with("cmu_max_131_01") {
        Some("stylised side steps with a pivoting foot")
    } else {
        None
    }
}

#[test]
fn contacts_alternate_on_walks_and_runs() {
    let mut checked = 0;
    for path in tests::mocap_clips() {
        let name = tests::clip_name(&path);
        if !(name.contains("walk") || name.contains("run")) {
            continue;
        }
        let clip = read_bvh_file(&path).unwrap().clip;
        let map = HumanoidMap::detect(&clip.skeleton);
        let motion = without_tpose(&clip.motion);
        let c = detect_contacts(&clip.skeleton, &motion, &map, &ContactOptions::default()).unwrap();
        for f in Foot::BOTH {
            assert!(
                c.foot(f).foot.len() >= 2,
                "{name}: the {} foot has {} contacts: {:?}",
                f.name(),
                c.foot(f).foot.len(),
                c.foot(f).foot
            );
        }
        if let Some(why) = exemption(&name) {
            eprintln!("{name}: alternation not required ({why})");
            continue;
        }
        let faults = c.alternation_faults();
        assert!(
            faults.is_empty(),
            "{name}: contacts do not alternate at {faults:?}; left {:?}, right {:?}",
            c.left.foot,
            c.right.foot
        );
        checked += 1;
    }
    eprintln!("alternation checked on {checked} clips");
}

#[test]
fn contacts_on_every_clip() {
    for path in tests::mocap_clips() {
        let name = tests::clip_name(&path);
        let clip = read_bvh_file(&path).unwrap().clip;
        let map = HumanoidMap::detect(&clip.skeleton);
        let motion = without_tpose(&clip.motion);
        let c = detect_contacts(&clip.skeleton, &motion, &map, &ContactOptions::default()).unwrap();
        let fmt = |f: Foot| {
            c.foot(f)
                .foot
                .iter()
                .map(|r| format!("{}-{}", r.start, r.end))
                .collect::<Vec<_>>()
                .join(" ")
        };
        eprintln!(
            "{name}: H {:.1} frames {} | L {} [{}] | R {} [{}] | faults {:?}",
            c.height,
            c.frames,
            c.left.foot.len(),
            fmt(Foot::Left),
            c.right.foot.len(),
            fmt(Foot::Right),
            c.alternation_faults()
        );
    }
}

/// The kneel of `cmu_max_131_01` (left knee down over frames 370–445, the
/// left foot on its toes, pitched 53° toe-down beyond flat) had its heel
/// planted: 4 cm off the floor, within the height tolerance, so the edits
/// held it as a flat foot. A heel is now planted only while its foot is
/// pitched at most `toe_stand_degrees` (40°) toe-down beyond its flat
/// pitch: on every clip, measured here from the clip's own forward
/// kinematics (2° of slack for the detector's smoothing), and the kneel's
/// heel is let go while its ball stays planted.
#[test]
fn a_foot_on_its_toes_has_no_planted_heel() {
    let clips = tests::mocap_clips();
    let mut released = 0;
    for path in &clips {
        let name = tests::clip_name(path);
        let clip = read_bvh_file(path).unwrap().clip;
        let (sk, m) = (&clip.skeleton, &clip.motion);
        let map = HumanoidMap::detect(sk);
        let options = ContactOptions::default();
        let c = detect_contacts(sk, m, &map, &options).unwrap();
        let off = detect_contacts(sk, m, &map, &options.toe_stand_degrees(180.0)).unwrap();
        let worlds: Vec<_> = (0..m.len())
            .map(|f| spacetime::forward_kinematics(sk, m.pose(f), m.frame_translations(f)))
            .collect();
        for foot in Foot::BOTH {
            let fc = c.foot(foot);
            let (Some(heel), Some(ball)) = (
                fc.point(spacetime::FootPointKind::Heel),
                fc.point(spacetime::FootPointKind::Ball),
            ) else {
                continue;
            };
            let at = |f: usize, p: spacetime::ik::BodyPoint| {
                let w = worlds[f][p.joint];
                w.position_world + w.rotation_world * p.offset_local
            };
            let pitch = |f: usize| {
                let d = at(f, heel.point) - at(f, ball.point);
                d.y.atan2(d.x.hypot(d.z)).to_degrees()
            };
            let mut both: Vec<f64> = (0..m.len())
                .filter(|&f| heel.is_planted(f) && ball.is_planted(f))
                .map(pitch)
                .collect();
            both.sort_by(f64::total_cmp);
            let Some(&flat) = both.get(both.len() / 2) else {
                continue;
            };
            for r in &heel.intervals {
                for f in r.clone() {
                    assert!(
                        pitch(f) - flat <= options.toe_stand_degrees + 2.0,
                        "{name} {} heel planted at frame {f}, its foot {:.0}° beyond flat",
                        foot.name(),
                        pitch(f) - flat
                    );
                }
            }
            let heel_off = off
                .foot(foot)
                .point(spacetime::FootPointKind::Heel)
                .unwrap();
            let frames =
                |p: &spacetime::PointContacts| p.intervals.iter().map(|r| r.len()).sum::<usize>();
            released += frames(heel_off) - frames(heel);
            if name.starts_with("cmu_max_131_01") && foot == Foot::Left {
                assert!((380..425).all(|f| !heel.is_planted(f) && ball.is_planted(f)));
            }
        }
    }
    if !clips.is_empty() {
        assert!(
            released >= 40,
            "{released} heel frames let go: the test checks nothing"
        );
    }
}
