//! The humanoid map and character height on every real clip of the shared
//! folder (all of them are humanoid).
#![allow(clippy::unwrap_used)] // tests may unwrap: a failure is the report

use spacetime::{HumanoidMap, LimbId, forward_kinematics, measure_height, read_bvh_file};

#[test]
fn humanoid_map_finds_head_and_limbs_on_every_clip() {
    for path in tests::mocap_clips() {
        let name = tests::clip_name(&path);
        let clip = read_bvh_file(&path).unwrap().clip;
        let s = &clip.skeleton;
        let map = HumanoidMap::detect(s);
        assert!(
            map.has_head_and_limbs(),
            "{name}: missing {:?}",
            map.missing()
        );
        // Limb bones have length in the rest pose and in frame 1.
        let f = 1.min(clip.motion.len() - 1);
        let world = forward_kinematics(s, clip.motion.pose(f), clip.motion.frame_translations(f));
        for id in LimbId::ALL {
            let l = map.limb(id).unwrap();
            for (a, b) in [(l.upper(), l.middle()), (l.middle(), l.lower())] {
                let len = world[a].position_world.distance(world[b].position_world);
                assert!(
                    len > 1e-3,
                    "{name}: {} bone {}–{} has length {len}",
                    id.name(),
                    s.joint(a).name,
                    s.joint(b).name
                );
            }
            // Left limbs are on the left (+X in the figure's own frame
            // would need a heading; compare with the other side instead):
            // the two upper joints differ.
            let other = map.limb(id.mirrored()).unwrap();
            assert_ne!(
                l.upper(),
                other.upper(),
                "{name}: {} shares its upper joint",
                id.name()
            );
        }
        let names = map.names(s);
        let show = |v: &Option<Vec<String>>| v.clone().unwrap_or_default().join(">");
        eprintln!(
            "{name}: pelvis {} spine [{}] neck {:?} head {:?} | LA {} | RA {} | LL {} | RL {}",
            names.pelvis.clone().unwrap_or_default(),
            show(&names.spine),
            names.neck,
            names.head,
            show(&names.left_arm),
            show(&names.right_arm),
            show(&names.left_leg),
            show(&names.right_leg),
        );
    }
}

#[test]
fn character_height_is_plausible_on_every_clip() {
    for path in tests::mocap_clips() {
        let name = tests::clip_name(&path);
        let clip = read_bvh_file(&path).unwrap().clip;
        let s = &clip.skeleton;
        let h = measure_height(s, Some(&clip.motion));
        let map = HumanoidMap::detect(s);
        // Hip height: pelvis above the lowest foot point in the same pose
        // the height was measured in.
        let pose_frame = match h.source {
            spacetime::HeightSource::FirstFrame => Some(0),
            _ => None,
        };
        let world = match pose_frame {
            Some(f) => {
                forward_kinematics(s, clip.motion.pose(f), clip.motion.frame_translations(f))
            }
            None => {
                let mut pose = spacetime::Pose::identity(s.len());
                pose.root_position = s.joint(0).offset;
                let tr: Vec<_> = s
                    .translated_joints()
                    .iter()
                    .map(|&i| s.joint(i).offset)
                    .collect();
                forward_kinematics(s, &pose, &tr)
            }
        };
        let mut lowest = f64::INFINITY;
        for id in [LimbId::LeftLeg, LimbId::RightLeg] {
            let l = map.limb(id).unwrap();
            for j in l.joints() {
                lowest = lowest.min(world[j].position_world.y);
                if let Some(e) = spacetime::end_site_world(s, &world, j) {
                    lowest = lowest.min(e.y);
                }
            }
        }
        let hip = if h.source == spacetime::HeightSource::BoneLengths {
            // Along the bones, pelvis to ankle.
            let l = map.limb(LimbId::LeftLeg).unwrap();
            let mut len = 0.0;
            let mut j = l.lower();
            while j != map.pelvis() {
                len += s.joint(j).offset.length();
                j = s.parent(j).unwrap();
            }
            len
        } else {
            world[map.pelvis()].position_world.y - lowest
        };
        let ratio = h.value / hip;
        eprintln!(
            "{name}: height {:.2} ({:?}), hip height {hip:.2}, ratio {ratio:.2}",
            h.value, h.source
        );
        assert!(
            h.value.is_finite() && h.value > 0.0,
            "{name}: height {}",
            h.value
        );
        // The extent stops at the head End Site, which in the cgspeed CMU
        // rigs sits well below the top of the skull (ratio ≈ 1.5) and in
        // the Daz rig at the eyes; stature/hip height is ≈ 1.9 for people.
        assert!(
            (1.4..=2.2).contains(&ratio),
            "{name}: height {} is {ratio} × the hip height {hip}",
            h.value
        );
    }
}
