//! Cross-check of our BVH reader against the independent `bvh_anim` parser
//! on every shared clip: the skeleton (names, parents, channels, offsets)
//! must match, and joint world positions computed by a small, separate FK
//! here from `bvh_anim`'s raw channel values (rotation matrices, not
//! quaternions) must match ours.
//!
//! `bvh_anim` stores `f32`, so the tolerance is 1e-4 of the character's
//! height. Where `bvh_anim` cannot read a clip, the test prints that and
//! goes on; it must read most of them.
#![allow(clippy::unwrap_used)] // tests may unwrap: a failure is the report

use bvh_anim::ChannelType;
use glam::{DMat3, DVec3};
use spacetime::{Channel, forward_kinematics, read_bvh_file};
use tests::mocap_clips;

fn channel_of(t: ChannelType) -> Channel {
    match t {
        ChannelType::PositionX => Channel::Xposition,
        ChannelType::PositionY => Channel::Yposition,
        ChannelType::PositionZ => Channel::Zposition,
        ChannelType::RotationX => Channel::Xrotation,
        ChannelType::RotationY => Channel::Yrotation,
        ChannelType::RotationZ => Channel::Zrotation,
    }
}

/// A joint as `bvh_anim` sees it.
struct PeerJoint {
    name: String,
    parent: Option<usize>,
    offset: DVec3,
    end_site: Option<DVec3>,
    /// (channel, index into the frame's values).
    channels: Vec<(Channel, usize)>,
}

/// World positions of every joint from raw channel values, by matrices:
/// `R_local = Π R_axis(value°)` in listed order, root position channels
/// absolute, non-root position channels replacing the OFFSET.
fn peer_fk(joints: &[PeerJoint], values: &[f32]) -> Vec<DVec3> {
    let mut pos: Vec<DVec3> = Vec::with_capacity(joints.len());
    let mut rot: Vec<DMat3> = Vec::with_capacity(joints.len());
    for j in joints {
        let mut local = j.offset;
        let mut r = DMat3::IDENTITY;
        for &(c, k) in &j.channels {
            let v = f64::from(values[k]);
            match c {
                Channel::Xposition => local.x = v,
                Channel::Yposition => local.y = v,
                Channel::Zposition => local.z = v,
                Channel::Xrotation => r *= DMat3::from_rotation_x(v.to_radians()),
                Channel::Yrotation => r *= DMat3::from_rotation_y(v.to_radians()),
                Channel::Zrotation => r *= DMat3::from_rotation_z(v.to_radians()),
            }
        }
        match j.parent {
            None => {
                pos.push(local);
                rot.push(r);
            }
            Some(p) => {
                pos.push(pos[p] + rot[p] * local);
                rot.push(rot[p] * r);
            }
        }
    }
    pos
}

#[test]
fn our_reader_agrees_with_bvh_anim() {
    let clips = mocap_clips();
    let mut failed: Vec<String> = Vec::new();
    let mut checked = 0;
    for path in &clips {
        let name = path.file_name().unwrap().to_string_lossy().into_owned();
        let ours = read_bvh_file(path)
            .unwrap_or_else(|e| panic!("{name}: {e}"))
            .clip;
        let bytes = std::fs::read(path).unwrap();
        let peer = match bvh_anim::from_bytes(&bytes[..]) {
            Ok(b) => b,
            Err(e) => {
                eprintln!("bvh_anim cannot read {name}: {e}");
                failed.push(format!("{name}: {e}"));
                continue;
            }
        };
        let sk = &ours.skeleton;
        let peer_joints: Vec<PeerJoint> = peer
            .joints()
            .map(|j| {
                let d = j.data();
                let o = d.offset();
                PeerJoint {
                    name: d.name().to_string(),
                    parent: d.parent_index(),
                    offset: DVec3::new(o.x.into(), o.y.into(), o.z.into()),
                    end_site: d
                        .end_site()
                        .map(|e| DVec3::new(e.x.into(), e.y.into(), e.z.into())),
                    channels: d
                        .channels()
                        .iter()
                        .map(|c| (channel_of(c.channel_type()), c.motion_index()))
                        .collect(),
                }
            })
            .collect();
        assert_eq!(peer_joints.len(), sk.len(), "{name}: joint count");
        let height = {
            // The rest pose: OFFSETs only, no channel values.
            let rest: Vec<PeerJoint> = peer_joints
                .iter()
                .map(|j| PeerJoint {
                    name: j.name.clone(),
                    parent: j.parent,
                    offset: j.offset,
                    end_site: j.end_site,
                    channels: Vec::new(),
                })
                .collect();
            let ys: Vec<f64> = peer_fk(&rest, &[]).iter().map(|p| p.y).collect();
            ys.iter().copied().fold(f64::MIN, f64::max)
                - ys.iter().copied().fold(f64::MAX, f64::min)
        };
        for (i, (pj, j)) in peer_joints.iter().zip(sk.joints()).enumerate() {
            assert_eq!(pj.name, j.name, "{name}: joint {i} name");
            assert_eq!(pj.parent, j.parent, "{name}: joint {i} parent");
            let chans: Vec<Channel> = pj.channels.iter().map(|c| c.0).collect();
            assert_eq!(chans, j.channels, "{name}: joint {} channels", j.name);
            assert!((pj.offset - j.offset).length() <= 1e-5 * (1.0 + j.offset.length()));
            match (pj.end_site, j.end_site) {
                (None, None) => {}
                (Some(a), Some(b)) => assert!((a - b).length() <= 1e-5 * (1.0 + b.length())),
                (a, b) => panic!("{name}: joint {} End Site {a:?} vs {b:?}", j.name),
            }
        }
        assert_eq!(peer.num_frames(), ours.motion.len(), "{name}: frame count");
        let tol = 1e-4 * height.max(1.0);
        let mut worst = 0.0_f64;
        for (f, frame) in peer.frames().enumerate() {
            let want = peer_fk(&peer_joints, frame.as_slice());
            let got =
                forward_kinematics(sk, ours.motion.pose(f), ours.motion.frame_translations(f));
            for (k, (w, g)) in want.iter().zip(&got).enumerate() {
                let d = (*w - g.position_world).length();
                assert!(
                    d <= tol,
                    "{name}: frame {f} joint {}: bvh_anim {w} vs ours {}, |diff| {d:e} > {tol:e}",
                    sk.joint(k).name,
                    g.position_world
                );
                worst = worst.max(d / height);
            }
        }
        eprintln!("{name}: agrees with bvh_anim, worst {worst:.2e} heights");
        checked += 1;
    }
    eprintln!(
        "bvh_anim read {checked} of {} clips; failed on {}: {failed:#?}",
        clips.len(),
        failed.len()
    );
    assert!(
        clips.is_empty() || checked * 2 > clips.len(),
        "bvh_anim read only {checked} of {} clips",
        clips.len()
    );
}
