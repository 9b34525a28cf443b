//! BVH reader conventions and read → write → read round trips on every
//! shared clip: world positions of every joint and End Site at every frame
//! agree within 1e-6 of the character's height.
#![allow(clippy::unwrap_used)] // tests may unwrap: a failure is the report

use std::io::{BufRead, Read};

use glam::{DQuat, DVec3};
use spacetime::{
    Clip, Pose, end_site_world, forward_kinematics, read_bvh, read_bvh_file, read_bvh_str,
    write_bvh, write_bvh_file_atomic,
};
use tests::mocap_clips;

/// World positions of every joint then every End Site at frame `f`.
fn world_points(clip: &Clip, f: usize) -> Vec<DVec3> {
    let sk = &clip.skeleton;
    let world = forward_kinematics(sk, clip.motion.pose(f), clip.motion.frame_translations(f));
    let mut out: Vec<DVec3> = world.iter().map(|w| w.position_world).collect();
    out.extend((0..sk.len()).filter_map(|i| end_site_world(sk, &world, i)));
    out
}

/// The rest pose's y-extent (End Sites included): the character's height.
fn rest_height(clip: &Clip) -> f64 {
    let sk = &clip.skeleton;
    let pose = Pose::new(sk.joint(0).offset, vec![DQuat::IDENTITY; sk.len()]);
    let t: Vec<DVec3> = sk
        .translated_joints()
        .iter()
        .map(|&i| sk.joint(i).offset)
        .collect();
    let world = forward_kinematics(sk, &pose, &t);
    let mut ys: Vec<f64> = world.iter().map(|w| w.position_world.y).collect();
    ys.extend((0..sk.len()).filter_map(|i| end_site_world(sk, &world, i).map(|p| p.y)));
    let lo = ys.iter().copied().fold(f64::INFINITY, f64::min);
    let hi = ys.iter().copied().fold(f64::NEG_INFINITY, f64::max);
    hi - lo
}

fn assert_close(got: DVec3, want: DVec3, tol: f64, what: &str) {
    let d = (got - want).length();
    assert!(
        d <= tol,
        "{what}: got {got}, want {want}, |diff| {d:e} > {tol:e}"
    );
}

/// The hand-derived positions of `shared/tools/data/tiny3.bvh` (copied
/// here so the test does not depend on the tool).
const TINY3: &str = "HIERARCHY
ROOT Hips
{
\tOFFSET 0.0 0.0 0.0
\tCHANNELS 6 Xposition Yposition Zposition Zrotation Xrotation Yrotation
\tJOINT A
\t{
\t\tOFFSET 0.0 10.0 0.0
\t\tCHANNELS 3 Zrotation Xrotation Yrotation
\t\tJOINT B
\t\t{
\t\t\tOFFSET 0.0 0.0 5.0
\t\t\tCHANNELS 3 Xrotation Yrotation Zrotation
\t\t\tEnd Site
\t\t\t{
\t\t\t\tOFFSET 3.0 0.0 0.0
\t\t\t}
\t\t}
\t}
}
MOTION
Frames: 4
Frame Time: 0.0333333
1.0 2.0 3.0   0.0 0.0 0.0   0.0 0.0 0.0   0.0 0.0 0.0
1.0 2.0 3.0  90.0 0.0 0.0   0.0 0.0 0.0   0.0 0.0 0.0
1.0 2.0 3.0   0.0 0.0 0.0   0.0 90.0 0.0  0.0 0.0 0.0
1.0 2.0 3.0   0.0 0.0 0.0   0.0 0.0 0.0   90.0 90.0 0.0
";

#[test]
fn hand_derived_positions_of_tiny3() {
    let clip = read_bvh_str(TINY3).unwrap().clip;
    // Hips, A, B, B_end per frame.
    let want = [
        [[1., 2., 3.], [1., 12., 3.], [1., 12., 8.], [4., 12., 8.]],
        [[1., 2., 3.], [-9., 2., 3.], [-9., 2., 8.], [-9., 5., 8.]],
        [[1., 2., 3.], [1., 12., 3.], [1., 7., 3.], [4., 7., 3.]],
        [[1., 2., 3.], [1., 12., 3.], [1., 12., 8.], [1., 15., 8.]],
    ];
    for (f, w) in want.iter().enumerate() {
        let got = world_points(&clip, f);
        for (k, p) in w.iter().enumerate() {
            assert_close(
                got[k],
                DVec3::from_array(*p),
                1e-12,
                &format!("frame {f} point {k}"),
            );
        }
    }
}

#[test]
fn root_position_channels_are_absolute_and_offset_fills_missing_ones() {
    // Root OFFSET (10, 20, 30) with only X and Y position channels: x, y
    // from the channels, z from the OFFSET.
    let text = "HIERARCHY\nROOT R\n{\n OFFSET 10 20 30\n CHANNELS 2 Xposition Yposition\n \
                End Site\n {\n OFFSET 0 1 0\n }\n}\nMOTION\nFrames: 1\nFrame Time: 0.5\n1 2\n";
    let clip = read_bvh_str(text).unwrap().clip;
    assert_eq!(
        clip.motion.pose(0).root_position,
        DVec3::new(1.0, 2.0, 30.0)
    );
    // No position channels at all: the root stands at its OFFSET.
    let text = "HIERARCHY\nROOT R\n{\n OFFSET 10 20 30\n CHANNELS 1 Yrotation\n}\nMOTION\n\
                Frames: 2\nFrame Time: 0.5\n0\n90\n";
    let clip = read_bvh_str(text).unwrap().clip;
    for f in 0..2 {
        assert_eq!(
            clip.motion.pose(f).root_position,
            DVec3::new(10.0, 20.0, 30.0)
        );
    }
    let r = clip.motion.pose(1).rotations[0] * DVec3::X;
    assert_close(
        r,
        DVec3::new(0.0, 0.0, -1.0),
        1e-12,
        "Yrotation 90 turns X to -Z",
    );
}

#[test]
fn non_root_position_channels_replace_the_offset() {
    // B's OFFSET is (0, 0, 5); its channels say (0, 0, 7) at frame 1, and
    // it has no Yposition channel, so y keeps the OFFSET's 0.5.
    let text = "HIERARCHY\nROOT Hips\n{\n\tOFFSET 0 0 0\n\tCHANNELS 6 Xposition Yposition \
                Zposition Zrotation Xrotation Yrotation\n\tJOINT A\n\t{\n\t\tOFFSET 0 10 0\n\
                \t\tCHANNELS 3 Zrotation Xrotation Yrotation\n\t\tJOINT B\n\t\t{\n\t\t\tOFFSET 0 0.5 5\n\
                \t\t\tCHANNELS 5 Xposition Zposition Xrotation Yrotation Zrotation\n\t\t\tEnd Site\n\
                \t\t\t{\n\t\t\t\tOFFSET 3 0 0\n\t\t\t}\n\t\t}\n\t}\n}\nMOTION\nFrames: 2\n\
                Frame Time: 0.0333333\n1 2 3 0 0 0 0 0 0 0 5 0 0 0\n1 2 3 0 0 0 0 0 0 0 7 0 0 0\n";
    let clip = read_bvh_str(text).unwrap().clip;
    assert_eq!(clip.skeleton.translated_joints(), &[2]);
    let p = world_points(&clip, 1);
    assert_close(p[2], DVec3::new(1.0, 12.5, 10.0), 1e-12, "B at frame 1");
    // And it survives a write.
    let mut out = Vec::new();
    write_bvh(&mut out, &clip).unwrap();
    let back = read_bvh(&out[..], "<written>").unwrap().clip;
    assert_close(
        world_points(&back, 1)[2],
        p[2],
        1e-9,
        "B after a round trip",
    );
}

/// Reads `text` from a generator without ever holding it: a 100,000-frame
/// clip parses from a reader that produces its lines on the fly.
struct GeneratedBvh {
    header: Vec<u8>,
    frames: usize,
    next_frame: usize,
    pending: Vec<u8>,
    pos: usize,
}

impl Read for GeneratedBvh {
    fn read(&mut self, buf: &mut [u8]) -> std::io::Result<usize> {
        let data = self.fill_buf()?;
        let n = data.len().min(buf.len());
        buf[..n].copy_from_slice(&data[..n]);
        self.consume(n);
        Ok(n)
    }
}

impl BufRead for GeneratedBvh {
    fn fill_buf(&mut self) -> std::io::Result<&[u8]> {
        if self.pos == self.pending.len() {
            self.pending.clear();
            self.pos = 0;
            if !self.header.is_empty() {
                std::mem::swap(&mut self.pending, &mut self.header);
            } else if self.next_frame < self.frames {
                let f = self.next_frame as f64;
                self.pending.extend_from_slice(
                    format!(
                        "{} 1.5e1 0 {} {} -0.0\n",
                        f * 0.01,
                        f * 0.1 % 360.0,
                        -f * 0.07 % 90.0
                    )
                    .as_bytes(),
                );
                self.next_frame += 1;
            }
        }
        Ok(&self.pending[self.pos..])
    }

    fn consume(&mut self, amt: usize) {
        self.pos += amt;
    }
}

#[test]
fn a_100k_frame_clip_streams_from_a_generated_reader() {
    let frames = 100_000;
    let header = format!(
        "HIERARCHY\r\nROOT Hips\r\n{{\r\n\tOFFSET 0 0 0\r\n\tCHANNELS 6 Xposition Yposition \
         Zposition Zrotation Xrotation Yrotation\r\n\tEnd Site\r\n\t{{\r\n\t\tOFFSET 0 1 0\r\n\
         \t}}\r\n}}\r\nMOTION\r\nFrames: {frames}\r\nFrame Time: .0083333\r\n"
    );
    let reader = GeneratedBvh {
        header: header.into_bytes(),
        frames,
        next_frame: 0,
        pending: Vec::new(),
        pos: 0,
    };
    let read = read_bvh(reader, "<generated>").unwrap();
    assert!(read.warnings.is_empty());
    assert_eq!(read.clip.motion.len(), frames);
    let last = read.clip.motion.pose(frames - 1);
    assert!((last.root_position.x - (frames - 1) as f64 * 0.01).abs() < 1e-9);
    assert_eq!(last.root_position.y, 15.0);
}

/// Per-clip round trip: parse, FK, write, re-parse, compare every joint and
/// End Site at every frame.
#[test]
fn every_shared_clip_round_trips_within_1e6_of_height() {
    let clips = mocap_clips();
    for path in &clips {
        let name = path.file_name().unwrap().to_string_lossy().into_owned();
        let read = read_bvh_file(path).unwrap_or_else(|e| panic!("{name}: {e}"));
        for w in &read.warnings {
            eprintln!("{name}: {w}");
        }
        let clip = read.clip;
        let height = rest_height(&clip);
        assert!(height > 0.0, "{name}: rest height {height}");
        let mut text = Vec::new();
        write_bvh(&mut text, &clip).unwrap();
        let back = read_bvh(&text[..], &name).unwrap();
        assert!(back.warnings.is_empty(), "{name}: {:?}", back.warnings);
        let back = back.clip;
        assert_eq!(back.motion.len(), clip.motion.len(), "{name}: frame count");
        assert_eq!(back.skeleton, clip.skeleton, "{name}: skeleton");
        assert_eq!(back.motion.frame_time(), clip.motion.frame_time(), "{name}");
        let mut worst = 0.0_f64;
        for f in 0..clip.motion.len() {
            let a = world_points(&clip, f);
            let b = world_points(&back, f);
            for (k, (p, q)) in a.iter().zip(&b).enumerate() {
                let d = (*p - *q).length() / height;
                assert!(
                    d <= 1e-6,
                    "{name}: frame {f} point {k}: {p} vs {q}, |diff| {:e} = {d:e} heights",
                    (*p - *q).length()
                );
                worst = worst.max(d);
            }
        }
        eprintln!(
            "{name}: {} frames, height {height:.3}, written {} bytes (read {} bytes), \
             worst round-trip error {worst:.2e} heights",
            clip.motion.len(),
            text.len(),
            std::fs::metadata(path).map_or(0, |m| m.len()),
        );
        // Written angle curves are continuous: never a jump of 180° or more
        // between frames (no ±180° wraps, no flips to the other equivalent
        // Euler triple), and per joint the total variation is no larger than
        // the input's with its wraps removed (the Bandai Hips yaw wraps at
        // ±180° in the input).
        let written = frame_rows(&String::from_utf8(text).unwrap());
        let original = frame_rows(&std::fs::read_to_string(path).unwrap());
        let mut column = 0;
        for j in clip.skeleton.joints() {
            let cols: Vec<usize> = (column..column + j.channels.len())
                .filter(|&k| j.channels[k - column].is_rotation())
                .collect();
            column += j.channels.len();
            let (mut ours, mut theirs) = (0.0, 0.0);
            for f in 1..clip.motion.len() {
                for &k in &cols {
                    let jump = (written[f][k] - written[f - 1][k]).abs();
                    assert!(
                        jump < 180.0,
                        "{name}: joint {} frame {f}: column {k} jumps {} -> {}",
                        j.name,
                        written[f - 1][k],
                        written[f][k]
                    );
                    ours += jump;
                    let d = original[f][k] - original[f - 1][k];
                    theirs += (d - 360.0 * (d / 360.0).round()).abs();
                }
            }
            assert!(
                ours <= theirs * 1.01 + 1e-3,
                "{name}: joint {}: written curves vary by {ours}°, the input's by {theirs}°",
                j.name
            );
        }
    }
    eprintln!("round-tripped {} clips", clips.len());
}

/// The values of each frame line of BVH text (after `Frame Time:`).
fn frame_rows(text: &str) -> Vec<Vec<f64>> {
    text.lines()
        .skip_while(|l| !l.trim_start().starts_with("Frame Time:"))
        .skip(1)
        .filter(|l| !l.trim().is_empty())
        .map(|l| {
            l.split_whitespace()
                .map(|v| v.parse().expect("a number"))
                .collect()
        })
        .collect()
}

#[test]
fn the_boxing_clip_warns_about_its_extra_data_line() {
    let Some(path) = tests::mocap_clip("assimp_boxing_toes.bvh") else {
        return;
    };
    let read = read_bvh_file(&path).unwrap();
    assert_eq!(read.clip.motion.len(), 3069);
    assert_eq!(read.warnings.len(), 1, "{:?}", read.warnings);
    assert!(
        read.warnings[0].what.contains("3069"),
        "{}",
        read.warnings[0]
    );
}

#[test]
fn atomic_write_refuses_to_overwrite_and_leaves_no_temp_file() {
    let dir = std::env::temp_dir().join(format!("spacetime-bvh-test-{}", std::process::id()));
    std::fs::create_dir_all(&dir).unwrap();
    let out = dir.join("out.bvh");
    let _ = std::fs::remove_file(&out);
    let clip = read_bvh_str(TINY3).unwrap().clip;
    write_bvh_file_atomic(&out, &clip, false).unwrap();
    let first = std::fs::read(&out).unwrap();
    let err = write_bvh_file_atomic(&out, &clip, false).unwrap_err();
    assert!(err.to_string().contains("out.bvh"), "{err}");
    assert!(
        matches!(err, spacetime::Error::Io { ref source, .. } if source.kind() == std::io::ErrorKind::AlreadyExists)
    );
    write_bvh_file_atomic(&out, &clip, true).unwrap();
    assert_eq!(std::fs::read(&out).unwrap(), first);
    assert!(spacetime::is_same_file(&out, dir.join(".").join("out.bvh")));
    assert!(!spacetime::is_same_file(&out, dir.join("other.bvh")));
    let leftovers: Vec<_> = std::fs::read_dir(&dir)
        .unwrap()
        .filter_map(Result::ok)
        .filter(|e| e.file_name() != "out.bvh")
        .collect();
    assert!(leftovers.is_empty(), "temporary files left: {leftovers:?}");
    // A folder that does not exist: an error naming the path, nothing written.
    let missing = dir.join("no-such-dir").join("x.bvh");
    let err = write_bvh_file_atomic(&missing, &clip, false).unwrap_err();
    assert!(err.to_string().contains("no-such-dir"), "{err}");
    std::fs::remove_dir_all(&dir).unwrap();
}

/// A chain with all six rotation orders (mixed in one file), one- and
/// two-channel joints and a translated joint, driven by random smooth
/// rotations that no file's digits produced: the writer's Euler
/// extraction alone must reproduce the world positions.
#[test]
fn random_rotations_in_all_six_orders_round_trip() {
    let orders = ["X Y Z", "X Z Y", "Y X Z", "Y Z X", "Z X Y", "Z Y X"];
    let mut text = String::from(
        "HIERARCHY\nROOT J0\n{\nOFFSET 1 2 3\nCHANNELS 6 Xposition Yposition Zposition Zrotation Yrotation Xrotation\n",
    );
    for (k, o) in orders.iter().enumerate() {
        let chans: Vec<String> = o.split(' ').map(|a| format!("{a}rotation")).collect();
        text.push_str(&format!(
            "JOINT J{}\n{{\nOFFSET 0 {} 0.5\nCHANNELS 3 {}\n",
            k + 1,
            3 + k,
            chans.join(" ")
        ));
    }
    text.push_str("JOINT Two\n{\nOFFSET 1 0 0\nCHANNELS 2 Yrotation Xrotation\nJOINT One\n{\nOFFSET 0 1 0\n\
                   CHANNELS 1 Zrotation\nJOINT Slide\n{\nOFFSET 0 0 2\nCHANNELS 4 Xposition Zposition Xrotation Zrotation\n\
                   End Site\n{\nOFFSET 0 0 1\n}\n}\n}\n}\n");
    for _ in 0..orders.len() {
        text.push_str("}\n");
    }
    text.push_str("}\nMOTION\nFrames: 400\nFrame Time: 0.01\n");
    // Smooth pseudo-random angles (sums of sines), large enough to pass
    // through ±180° and gimbal lock.
    let n_values = 6 + 3 * orders.len() + 2 + 1 + 4;
    for f in 0..400 {
        let t = f as f64 * 0.05;
        let row: Vec<String> = (0..n_values)
            .map(|k| {
                let k = k as f64;
                let v =
                    170.0 * (t * (0.3 + 0.07 * k)).sin() + 60.0 * (t * 1.7 + k).cos() + 20.0 * k;
                // Position channels (the root's first three and Slide's
                // first two) move within the figure's size.
                let is_position = k < 3.0 || (n_values - 4..n_values - 2).contains(&(k as usize));
                let v = if is_position { v / 50.0 } else { v };
                format!("{v:.9}")
            })
            .collect();
        text.push_str(&row.join(" "));
        text.push('\n');
    }
    let clip = read_bvh_str(&text).unwrap().clip;
    let mut out = Vec::new();
    write_bvh(&mut out, &clip).unwrap();
    let back = read_bvh(&out[..], "<written>").unwrap().clip;
    let height = rest_height(&clip);
    for f in 0..clip.motion.len() {
        for (k, (p, q)) in world_points(&clip, f)
            .iter()
            .zip(world_points(&back, f))
            .enumerate()
        {
            assert!(
                (*p - q).length() <= 1e-6 * height,
                "frame {f} point {k}: {p} vs {q}"
            );
        }
    }
}
