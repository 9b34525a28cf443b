//! The BVH writer: a [`Clip`] back to BVH text, and an atomic file write.

use std::fmt::Write as _;
use std::fs;
use std::io::{self, Write};
use std::path::{Path, PathBuf};

use glam::DVec3;

use super::euler::EulerTrack;
use crate::atomic::io_error;
use crate::{Clip, Error, Skeleton, end_site_world, forward_kinematics};

/// Decimal places of angles, in degrees. An angle error of `0.5e-6°`
/// (8.7e-9 rad) moves a point one character height away by 8.7e-9
/// heights, so even a chain of a dozen joints, three angles each, stays
/// below 1e-6 of the height.
const ANGLE_DECIMALS: usize = 6;

/// Decimal places of positions: enough that the rounding error
/// (`0.5·10⁻ᵈ`) is at most 1e-8 of the figure's size, at least 6.
fn position_decimals(skeleton: &Skeleton) -> usize {
    let size = rest_size(skeleton);
    if !(size.is_finite() && size > 0.0) {
        return 9;
    }
    let d = (-(size * 2e-8).log10()).ceil();
    d.clamp(6.0, 12.0) as usize
}

/// The largest extent (x, y or z) of the rest pose, End Sites included.
fn rest_size(skeleton: &Skeleton) -> f64 {
    let (pose, translations) = skeleton.rest_pose();
    let world = forward_kinematics(skeleton, &pose, &translations);
    let mut lo = DVec3::splat(f64::INFINITY);
    let mut hi = DVec3::splat(f64::NEG_INFINITY);
    for i in 0..skeleton.len() {
        let p = world[i].position_world;
        lo = lo.min(p);
        hi = hi.max(p);
        if let Some(e) = end_site_world(skeleton, &world, i) {
            lo = lo.min(e);
            hi = hi.max(e);
        }
    }
    (hi - lo).max_element()
}

/// Writes `clip` as BVH text to `w`.
///
/// The hierarchy is written as the skeleton holds it (tab indentation, `\n`
/// line endings, OFFSETs in the shortest text that reads back to the same
/// `f64`). Each frame line holds every joint's channels in that joint's own
/// order:
///
/// * position channels: the root's `root_position`, or a translated
///   joint's per-frame translation (components without a channel are not
///   written: they read back as the OFFSET's);
/// * rotation channels: the joint's rotation as Euler angles in degrees in
///   its channel order, `R = R_c1·R_c2·R_c3`, continuous from frame to frame
///   (of the equivalent triples the one nearest the previous frame's,
///   unwrapped by 360°, so curves may leave ±180°), robust at gimbal lock.
///   A joint with fewer than three rotation channels gets the nearest
///   rotation its channels can represent (the twist about the one axis;
///   for two axes a local nearest found by alternating projections); one
///   without rotation channels writes nothing and reads back unrotated.
///
/// Angles get 6 decimals; positions at least 6, more for small figures, so
/// that reading the file back reproduces every joint's world position to
/// well within 1e-6 of the figure's size.
///
/// # Errors
/// [`Error::Io`] (path `<output>`) when `w` fails;
/// [`Error::InvalidSkeleton`] for a skeleton without a single channel
/// (its frame lines would be empty, and no reader can count them).
pub fn write_bvh<W: Write>(w: W, clip: &Clip) -> Result<(), Error> {
    check_writable(clip)?;
    write_impl(w, clip).map_err(|e| io_error(Path::new("<output>"), e))
}

/// A BVH file needs at least one channel: the frames are counted by their
/// lines of values.
fn check_writable(clip: &Clip) -> Result<(), Error> {
    let sk = &clip.skeleton;
    if sk.channel_count() == 0 {
        return Err(Error::InvalidSkeleton {
            joint: sk.joint(0).name.clone(),
            what: "no joint has a channel, so the BVH frame lines would be empty and \
                   unreadable; give the root its position and rotation channels"
                .into(),
        });
    }
    Ok(())
}

fn write_impl<W: Write>(mut w: W, clip: &Clip) -> io::Result<()> {
    let skeleton = &clip.skeleton;
    let motion = &clip.motion;
    let mut text = String::with_capacity(1 << 14);
    text.push_str("HIERARCHY\n");
    write_hierarchy(skeleton, &mut text);
    // `{}` on f64 is the shortest text that parses back to the same value.
    let _ = write!(
        text,
        "MOTION\nFrames: {}\nFrame Time: {}\n",
        motion.len(),
        motion.frame_time()
    );
    w.write_all(text.as_bytes())?;

    let pos_dec = position_decimals(skeleton);
    let mut tracks: Vec<EulerTrack> = skeleton
        .joints()
        .iter()
        .map(|j| EulerTrack::new(j.rotation_channels().map(|c| c.axis()).collect()))
        .collect();
    let translated = skeleton.translated_joints();
    let mut angles = [0.0; 3];
    for f in 0..motion.len() {
        text.clear();
        let pose = motion.pose(f);
        let frame_translations = motion.frame_translations(f);
        let mut next_translated = 0;
        for (i, joint) in skeleton.joints().iter().enumerate() {
            let position = if i == 0 {
                Some(pose.root_position)
            } else if translated.get(next_translated) == Some(&i) {
                next_translated += 1;
                Some(frame_translations[next_translated - 1])
            } else {
                None
            };
            tracks[i].angles(pose.rotations[i], &mut angles);
            let mut r = 0;
            for &c in &joint.channels {
                if !text.is_empty() {
                    text.push(' ');
                }
                if c.is_rotation() {
                    push_fixed(&mut text, angles[r].to_degrees(), ANGLE_DECIMALS);
                    r += 1;
                } else {
                    let p = position.unwrap_or(joint.offset);
                    push_fixed(&mut text, p[c.axis()], pos_dec);
                }
            }
        }
        text.push('\n');
        w.write_all(text.as_bytes())?;
    }
    w.flush()
}

/// Appends `x` with `decimals` digits after the point, like
/// `format!("{x:.decimals$}")` but several times faster: `|x|·10ᵈ` is
/// rounded to an integer and its digits are written directly. That product
/// carries one rounding, so a value within 1e-16 (relative) of a halfway
/// point may round the other way: an error of at most one unit in the
/// last written place instead of half a unit. Values whose scaled
/// magnitude reaches 2⁵³ go through `format!`. Negative values that round
/// to zero are written without the minus sign.
fn push_fixed(text: &mut String, x: f64, decimals: usize) {
    const SCALE: [f64; 13] = [
        1e0, 1e1, 1e2, 1e3, 1e4, 1e5, 1e6, 1e7, 1e8, 1e9, 1e10, 1e11, 1e12,
    ];
    let Some(&scale) = SCALE.get(decimals) else {
        let _ = write!(text, "{x:.decimals$}");
        return;
    };
    let scaled = (x.abs() * scale).round();
    if !scaled.is_finite() || scaled >= 9.007_199_254_740_992e15 {
        let _ = write!(text, "{x:.decimals$}");
        return;
    }
    let n = scaled as u64;
    if n != 0 && x < 0.0 {
        text.push('-');
    }
    let p = 10u64.pow(decimals as u32);
    let (int, frac) = (n / p, n % p);
    let mut digits = [0u8; 20];
    let mut len = 0;
    let mut v = int;
    loop {
        digits[len] = b'0' + (v % 10) as u8;
        len += 1;
        v /= 10;
        if v == 0 {
            break;
        }
    }
    for &d in digits[..len].iter().rev() {
        text.push(char::from(d));
    }
    if decimals > 0 {
        text.push('.');
        let mut v = frac;
        for k in (0..decimals).rev() {
            digits[k] = b'0' + (v % 10) as u8;
            v /= 10;
        }
        for &d in &digits[..decimals] {
            text.push(char::from(d));
        }
    }
}

fn write_hierarchy(skeleton: &Skeleton, text: &mut String) {
    // Depth-first order: close joints until the parent of the next one is
    // on top of the stack.
    let mut open: Vec<usize> = Vec::new();
    for (i, joint) in skeleton.joints().iter().enumerate() {
        while let Some(&top) = open.last() {
            if Some(top) == joint.parent {
                break;
            }
            close(skeleton, top, open.len() - 1, text);
            open.pop();
        }
        let depth = open.len();
        let indent = "\t".repeat(depth);
        let keyword = if i == 0 { "ROOT" } else { "JOINT" };
        let o = joint.offset;
        let _ = write!(
            text,
            "{indent}{keyword} {}\n{indent}{{\n{indent}\tOFFSET {} {} {}\n{indent}\tCHANNELS {}",
            joint.name,
            o.x,
            o.y,
            o.z,
            joint.channels.len()
        );
        for c in &joint.channels {
            text.push(' ');
            text.push_str(c.name());
        }
        text.push('\n');
        open.push(i);
    }
    while let Some(top) = open.pop() {
        close(skeleton, top, open.len(), text);
    }
}

/// Writes joint `i`'s End Site (if any) and its closing brace.
fn close(skeleton: &Skeleton, i: usize, depth: usize, text: &mut String) {
    let indent = "\t".repeat(depth);
    if let Some(e) = skeleton.joint(i).end_site {
        let _ = write!(
            text,
            "{indent}\tEnd Site\n{indent}\t{{\n{indent}\t\tOFFSET {} {} {}\n{indent}\t}}\n",
            e.x, e.y, e.z
        );
    }
    let _ = writeln!(text, "{indent}}}");
}

/// Writes `clip` to `path` without ever leaving a half-written file there:
/// the text goes to a temporary file in the same folder, is flushed to
/// disk, then renamed onto `path` (atomic on POSIX file systems). On any
/// failure the temporary file is removed and `path` is untouched.
///
/// Refuses to replace an existing file unless `overwrite` is true. (Use
/// [`is_same_file`] first to refuse writing onto the clip's own input.)
///
/// # Errors
/// [`Error::Io`] naming `path` when it exists and `overwrite` is false
/// (kind [`io::ErrorKind::AlreadyExists`]), or when creating, writing or
/// renaming fails; [`Error::InvalidSkeleton`] as [`write_bvh`] (nothing is
/// written).
pub fn write_bvh_file_atomic(
    path: impl AsRef<Path>,
    clip: &Clip,
    overwrite: bool,
) -> Result<(), Error> {
    check_writable(clip)?;
    crate::atomic::write_atomic(path, overwrite, |w| write_impl(w, clip))
}

/// Whether `a` and `b` name the same file (after resolving symbolic links
/// and `..`), so that a tool can refuse to write its output onto its
/// input. A path that does not exist yet is compared by its resolved
/// folder and file name.
#[must_use]
pub fn is_same_file(a: impl AsRef<Path>, b: impl AsRef<Path>) -> bool {
    // `-` is a stream (standard input or output), never a file.
    if a.as_ref() == Path::new("-") || b.as_ref() == Path::new("-") {
        return false;
    }
    fn resolve(p: &Path) -> Option<PathBuf> {
        if let Ok(c) = fs::canonicalize(p) {
            return Some(c);
        }
        let parent = match p.parent() {
            Some(d) if !d.as_os_str().is_empty() => d,
            _ => Path::new("."),
        };
        Some(fs::canonicalize(parent).ok()?.join(p.file_name()?))
    }
    match (resolve(a.as_ref()), resolve(b.as_ref())) {
        (Some(x), Some(y)) => x == y,
        _ => a.as_ref() == b.as_ref(),
    }
}

#[cfg(test)]
mod tests {
    use super::push_fixed;
    use crate::{Clip, Joint, Motion, Skeleton};
    use glam::DVec3;
    use quatmap::Pose;

    /// A skeleton without a single channel has empty frame lines, which no
    /// reader can count: writing it is an error naming the problem, and
    /// no file is left behind. One channel anywhere makes it readable.
    #[test]
    fn a_skeleton_without_channels_is_refused() {
        let joint = |name: &str, parent, channels| Joint {
            name: name.to_owned(),
            parent,
            offset: DVec3::new(0.0, 1.0, 0.0),
            channels,
            end_site: Some(DVec3::Y),
        };
        let clip = |channels: Vec<crate::Channel>| {
            let sk = Skeleton::new(vec![
                joint("Hips", None, vec![]),
                joint("Chest", Some(0), channels),
            ])
            .unwrap();
            let poses = vec![Pose::identity(2); 3];
            let motion = Motion::new(&sk, 1.0 / 30.0, poses, vec![]).unwrap();
            Clip {
                skeleton: sk,
                motion,
            }
        };
        let bare = clip(vec![]);
        let mut out = Vec::new();
        let e = super::write_bvh(&mut out, &bare).unwrap_err().to_string();
        assert!(
            e.contains("Hips") && e.contains("no joint has a channel"),
            "{e}"
        );
        // (What would have been written does not read back.)
        super::write_impl(&mut out, &bare).unwrap();
        assert!(crate::read_bvh_str(std::str::from_utf8(&out).unwrap()).is_err());
        let dir = std::env::temp_dir().join(format!("spacetime-nochan-{}", std::process::id()));
        std::fs::create_dir_all(&dir).unwrap();
        let path = dir.join("bare.bvh");
        assert!(super::write_bvh_file_atomic(&path, &bare, false).is_err());
        assert!(!path.exists());
        let one = clip(vec![crate::Channel::Zrotation]);
        out.clear();
        super::write_bvh(&mut out, &one).unwrap();
        let back = crate::read_bvh_str(std::str::from_utf8(&out).unwrap()).unwrap();
        assert_eq!(back.clip.motion.len(), 3);
        std::fs::remove_dir_all(&dir).unwrap();
    }

    #[test]
    fn fixed_formatting_matches_format_to_the_last_place() {
        let mut x: u64 = 0x0DDB_1A5E_5BAD_5EED;
        let mut s = String::new();
        for k in 0..100_000_i32 {
            x ^= x << 13;
            x ^= x >> 7;
            x ^= x << 17;
            let v = ((x >> 11) as f64 / (1u64 << 53) as f64 - 0.5) * 10f64.powi(k % 12);
            for d in [0, 3, 6, 7, 9, 12] {
                if v.abs() * 10f64.powi(d as i32) > 1e14 {
                    continue; // Beyond what the f64 comparison below resolves.
                }
                s.clear();
                push_fixed(&mut s, v, d);
                let want = format!("{v:.d$}");
                let got: f64 = s.parse().unwrap();
                let want_v: f64 = want.parse().unwrap();
                let ulp = 10f64.powi(-(d as i32));
                let tol = ulp * 1.001 + v.abs() * 4e-16;
                assert!((got - want_v).abs() <= tol, "{v} with {d}: {s} vs {want}");
                assert_eq!(s.contains('.'), d > 0, "{s}");
            }
        }
        for (v, d, want) in [
            (-0.0, 6, "0.000000"),
            (-1e-9, 6, "0.000000"),
            (-2.5, 1, "-2.5"),
            (12.0, 0, "12"),
            (0.1, 6, "0.100000"),
            (-395.1234567, 6, "-395.123457"),
            (1e300, 2, &format!("{:.2}", 1e300)),
        ] {
            s.clear();
            push_fixed(&mut s, v, d);
            assert_eq!(s, want);
        }
    }
}
