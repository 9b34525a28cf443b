//! The BVH writer: a [`Clip`] back to BVH text, and an atomic file write.

use std::fmt::Write as _;
use std::fs;
use std::io::{self, Write};
use std::path::{Path, PathBuf};

use glam::DVec3;

use super::euler::EulerTrack;
use super::limits::{
    MAX_BVH_DEPTH, MAX_BVH_FRAME_VALUES, MAX_BVH_JOINTS, MAX_BVH_LINE_BYTES, MAX_BVH_VALUE,
    MIN_BVH_FRAME_TIME, is_frame_time, too_many_values, values_per_frame,
};
use crate::atomic::io_error;
use crate::message::shown;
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

/// Writes `clip` as BVH text to `w`, streaming: the text goes out line by
/// line (through a buffer), never held whole in memory.
///
/// The hierarchy is written as the skeleton holds it, in depth-first order
/// (the skeleton's own order for a clip read from BVH; children in index
/// order), with a tab per level of nesting, at most 16 tabs however deep
/// the joint (readers split lines on whitespace, so indentation carries no
/// meaning, and a line's cost stays constant), `\n` line endings, and
/// OFFSETs in the shortest text that reads back to the same `f64`. Each
/// frame line holds every joint's channels in that joint's own order:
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
/// Every file written reads back with [`crate::read_bvh`]: a clip the
/// reader would refuse is refused before anything is written.
///
/// # Errors
/// [`Error::Io`] (path `<output>`) when `w` fails;
/// [`Error::InvalidSkeleton`] naming the joint for a skeleton without a
/// single channel (its frame lines would be empty, and no reader can count
/// them), one deeper than [`crate::MAX_BVH_DEPTH`] or with more than
/// [`crate::MAX_BVH_JOINTS`] joints, a joint name that would read back
/// otherwise (leading or trailing whitespace, a final `{`), or an OFFSET
/// beyond ±[`crate::MAX_BVH_VALUE`]; [`Error::InvalidMotion`] naming the
/// frame and joint for a position beyond ±`MAX_BVH_VALUE`, a frame time
/// outside [`crate::MIN_BVH_FRAME_TIME`]`..=MAX_BVH_VALUE` seconds, or
/// more frames × values than [`crate::MAX_BVH_FRAME_VALUES`].
pub fn write_bvh<W: Write>(w: W, clip: &Clip) -> Result<(), Error> {
    check_writable(clip)?;
    let mut w = io::BufWriter::with_capacity(1 << 16, w);
    write_impl(&mut w, clip)
        .and_then(|()| w.flush())
        .map_err(|e| io_error(Path::new("<output>"), e))
}

/// The most tabs before a line: deeper joints are indented as deep as
/// this, so a line's indentation costs at most this many bytes (a tab per
/// level would make the file quadratic in the nesting depth).
const MAX_INDENT: usize = 16;

/// The widest value of a frame line with its separator: a sign, 13 digits
/// (10¹²), a point, 12 decimals and a space.
const MAX_VALUE_CHARS: usize = 28;

/// Refuses a clip whose file [`crate::read_bvh`] would refuse, naming the
/// joint or frame and the value, before anything is written.
fn check_writable(clip: &Clip) -> Result<(), Error> {
    let sk = &clip.skeleton;
    let motion = &clip.motion;
    let bad_joint = |i: usize, what: String| Error::InvalidSkeleton {
        joint: sk.joint(i).name.clone(),
        what,
    };
    if sk.channel_count() == 0 {
        return Err(bad_joint(
            0,
            "no joint has a channel, so the BVH frame lines would be empty and \
             unreadable; give the root its position and rotation channels"
                .into(),
        ));
    }
    if sk.len() > MAX_BVH_JOINTS {
        return Err(bad_joint(
            0,
            format!(
                "the skeleton has {} joints; a BVH file holds at most {MAX_BVH_JOINTS}",
                sk.len()
            ),
        ));
    }
    if let Some(deep) = (0..sk.len()).find(|&i| sk.depth(i) >= MAX_BVH_DEPTH) {
        return Err(bad_joint(
            deep,
            format!(
                "the joint is nested {} levels deep; a BVH file holds at most {MAX_BVH_DEPTH}",
                sk.depth(deep) + 1
            ),
        ));
    }
    if sk.channel_count() * MAX_VALUE_CHARS > MAX_BVH_LINE_BYTES {
        return Err(bad_joint(
            0,
            format!(
                "{} channels make frame lines longer than the {MAX_BVH_LINE_BYTES} bytes a \
                 BVH line holds",
                sk.channel_count()
            ),
        ));
    }
    for (i, j) in sk.joints().iter().enumerate() {
        let name = &j.name;
        if name.trim_ascii() != name || name.ends_with('{') {
            return Err(bad_joint(
                i,
                "the name starts or ends with whitespace or ends with '{', so the file \
                 would read it back as another name"
                    .into(),
            ));
        }
        for (what, v) in
            std::iter::once(("OFFSET", j.offset)).chain(j.end_site.map(|e| ("End Site OFFSET", e)))
        {
            if let Some(k) = (0..3).find(|&k| v[k].abs() > MAX_BVH_VALUE) {
                return Err(bad_joint(
                    i,
                    format!(
                        "its {what} {} is {}; a BVH file holds values within ±{MAX_BVH_VALUE:e}",
                        ["x", "y", "z"][k],
                        v[k]
                    ),
                ));
            }
        }
    }
    if !is_frame_time(motion.frame_time()) {
        return Err(Error::InvalidMotion {
            frame: 0,
            what: format!(
                "the frame time {} s is outside the {MIN_BVH_FRAME_TIME:e} to \
                 {MAX_BVH_VALUE:e} s a BVH file holds",
                motion.frame_time()
            ),
        });
    }
    if let Some(why) = too_many_values(motion.len() as f64, values_per_frame(sk)) {
        return Err(Error::InvalidMotion {
            frame: 0,
            what: format!("{why}; a BVH file holds at most {MAX_BVH_FRAME_VALUES} (50 million)"),
        });
    }
    // Positions: the components with a channel (the others are the OFFSET,
    // checked above).
    let translated = sk.translated_joints();
    let position_axes = |i: usize| -> Vec<usize> {
        sk.joint(i)
            .channels
            .iter()
            .filter(|c| !c.is_rotation())
            .map(|c| c.axis())
            .collect()
    };
    let root_axes = position_axes(0);
    let joint_axes: Vec<Vec<usize>> = translated.iter().map(|&i| position_axes(i)).collect();
    for f in 0..motion.len() {
        let root = motion.pose(f).root_position;
        let moved = motion.frame_translations(f);
        let places = std::iter::once((0, root, &root_axes)).chain(
            translated
                .iter()
                .zip(moved)
                .zip(&joint_axes)
                .map(|((&i, &t), a)| (i, t, a)),
        );
        for (i, p, axes) in places {
            if let Some(&k) = axes.iter().find(|&&k| p[k].abs() > MAX_BVH_VALUE) {
                return Err(Error::InvalidMotion {
                    frame: f,
                    what: format!(
                        "joint '{}' has its {} position at {}; a BVH file holds values \
                         within ±{MAX_BVH_VALUE:e}",
                        shown(&sk.joint(i).name),
                        ["x", "y", "z"][k],
                        p[k]
                    ),
                });
            }
        }
    }
    Ok(())
}

/// Tabs to indent with, sliced to the depth (at most [`MAX_INDENT`]).
const TABS: &str = "\t\t\t\t\t\t\t\t\t\t\t\t\t\t\t\t\t\t";

fn indent(depth: usize) -> &'static str {
    &TABS[..depth.min(MAX_INDENT)]
}

fn write_impl(w: &mut dyn Write, clip: &Clip) -> io::Result<()> {
    let skeleton = &clip.skeleton;
    let motion = &clip.motion;
    w.write_all(b"HIERARCHY\n")?;
    write_hierarchy(skeleton, w)?;
    // `{}` on f64 is the shortest text that parses back to the same value.
    write!(
        w,
        "MOTION\nFrames: {}\nFrame Time: {}\n",
        motion.len(),
        motion.frame_time()
    )?;

    let pos_dec = position_decimals(skeleton);
    let mut tracks: Vec<EulerTrack> = skeleton
        .joints()
        .iter()
        .map(|j| EulerTrack::new(j.rotation_channels().map(|c| c.axis()).collect()))
        .collect();
    // Each translated joint's slot in a frame's translations.
    let mut slot = vec![usize::MAX; skeleton.len()];
    for (k, &i) in skeleton.translated_joints().iter().enumerate() {
        slot[i] = k;
    }
    let order = skeleton.depth_first_order();
    let mut angles = [0.0; 3];
    let mut text = String::with_capacity(skeleton.channel_count() * 12 + 1);
    for f in 0..motion.len() {
        text.clear();
        let pose = motion.pose(f);
        let frame_translations = motion.frame_translations(f);
        for &i in order {
            let joint = skeleton.joint(i);
            let position = if i == 0 {
                Some(pose.root_position)
            } else {
                frame_translations.get(slot[i]).copied()
            };
            tracks[i].angles(pose.rotations[i], &mut angles);
            let mut r = 0;
            for &c in &joint.channels {
                if !text.is_empty() {
                    text.push(' ');
                }
                if c.is_rotation() {
                    let degrees = angles[r].to_degrees();
                    // Unwrapped angles move less than a turn a frame, so
                    // they stay far inside the reader's bound (10¹² degrees
                    // is 2.8e9 turns); refuse rather than write an
                    // unreadable file should one not.
                    if degrees.is_nan() || degrees.abs() > MAX_BVH_VALUE {
                        return Err(io::Error::other(format!(
                            "frame {f}: joint '{}' turns {degrees} degrees about {}, beyond \
                             the ±{MAX_BVH_VALUE:e} a BVH file holds",
                            shown(&joint.name),
                            c.name()
                        )));
                    }
                    push_fixed(&mut text, degrees, ANGLE_DECIMALS);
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

/// The `HIERARCHY` section, line by line, the joints in depth-first order.
fn write_hierarchy(skeleton: &Skeleton, w: &mut dyn Write) -> io::Result<()> {
    // Close joints until the parent of the next one is on top of the
    // stack.
    let mut open: Vec<usize> = Vec::new();
    for &i in skeleton.depth_first_order() {
        let joint = skeleton.joint(i);
        while let Some(&top) = open.last() {
            if Some(top) == joint.parent {
                break;
            }
            close(skeleton, top, open.len() - 1, w)?;
            open.pop();
        }
        let depth = open.len();
        let (outer, inner) = (indent(depth), indent(depth + 1));
        let keyword = if i == 0 { "ROOT" } else { "JOINT" };
        let o = joint.offset;
        write!(
            w,
            "{outer}{keyword} {}\n{outer}{{\n{inner}OFFSET {} {} {}\n{inner}CHANNELS {}",
            joint.name,
            o.x,
            o.y,
            o.z,
            joint.channels.len()
        )?;
        for c in &joint.channels {
            write!(w, " {}", c.name())?;
        }
        w.write_all(b"\n")?;
        open.push(i);
    }
    while let Some(top) = open.pop() {
        close(skeleton, top, open.len(), w)?;
    }
    Ok(())
}

/// Writes joint `i`'s End Site (if any) and its closing brace.
fn close(skeleton: &Skeleton, i: usize, depth: usize, w: &mut dyn Write) -> io::Result<()> {
    let (outer, inner, innermost) = (indent(depth), indent(depth + 1), indent(depth + 2));
    if let Some(e) = skeleton.joint(i).end_site {
        write!(
            w,
            "{inner}End Site\n{inner}{{\n{innermost}OFFSET {} {} {}\n{inner}}}\n",
            e.x, e.y, e.z
        )?;
    }
    writeln!(w, "{outer}}}")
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

    /// A chain of `n` joints (the root with six channels, the others with
    /// one), `frames` frames of the identity pose with the root at `root`.
    fn chain(n: usize, frames: usize, frame_time: f64, root: DVec3) -> Clip {
        use crate::Channel::*;
        let joints = (0..n)
            .map(|i| Joint {
                name: format!("j{i}"),
                parent: i.checked_sub(1),
                offset: DVec3::new(0.0, 1.0, 0.0),
                channels: if i == 0 {
                    vec![
                        Xposition, Yposition, Zposition, Zrotation, Xrotation, Yrotation,
                    ]
                } else {
                    vec![Zrotation]
                },
                end_site: (i + 1 == n).then_some(DVec3::Y),
            })
            .collect();
        let sk = Skeleton::new(joints).unwrap();
        let mut pose = Pose::identity(n);
        pose.root_position = root;
        let motion = Motion::new(&sk, frame_time, vec![pose; frames], vec![]).unwrap();
        Clip {
            skeleton: sk,
            motion,
        }
    }

    fn written(clip: &Clip) -> Result<String, crate::Error> {
        let mut out = Vec::new();
        super::write_bvh(&mut out, clip)?;
        Ok(String::from_utf8(out).unwrap())
    }

    /// The extremes the reader accepts are written and read back as they
    /// were: the root at ±10¹², frame times of 10⁻¹² and 10¹² s, and a
    /// chain nested as deep as the reader reads.
    #[test]
    fn largest_accepted_values_round_trip() {
        let max = crate::MAX_BVH_VALUE;
        for (root, dt) in [
            (DVec3::new(max, -max, max), 1e-12),
            (DVec3::new(-max, max, -max), 1e12),
        ] {
            let clip = chain(3, 2, dt, root);
            let text = written(&clip).unwrap();
            let back = crate::read_bvh_str(&text).unwrap().clip;
            assert_eq!(back.motion.frame_time(), dt);
            assert_eq!(back.motion.pose(1).root_position, root);
        }
        let deep = chain(crate::MAX_BVH_DEPTH, 2, 1.0 / 30.0, DVec3::ZERO);
        let text = written(&deep).unwrap();
        // A tab per level up to 16: linear in the depth, not quadratic
        // (one tab per level would be 250 MB).
        let hierarchy = &text[..text.find("MOTION").unwrap()];
        let longest = hierarchy.lines().map(str::len).max().unwrap();
        assert!(longest < 100, "a hierarchy line of {longest} bytes");
        assert!(
            hierarchy.len() < 200 * crate::MAX_BVH_DEPTH,
            "{} bytes",
            hierarchy.len()
        );
        let back = crate::read_bvh_str(&text).unwrap().clip;
        assert_eq!(back.skeleton, deep.skeleton);
        assert_eq!(
            back.skeleton.depth(crate::MAX_BVH_DEPTH - 1),
            crate::MAX_BVH_DEPTH - 1
        );
    }

    /// What the reader would refuse is refused before a byte is written,
    /// with an error naming the joint or frame and the value (#22: an edit
    /// put the root at 1005175918229.78; `--fps 1e-13` wrote a frame time
    /// of 10¹³ s).
    #[test]
    fn the_writer_refuses_what_the_reader_would_refuse() {
        let max = crate::MAX_BVH_VALUE;
        let refused = |clip: &Clip, needles: &[&str]| {
            let mut out = Vec::new();
            let e = super::write_bvh(&mut out, clip).unwrap_err().to_string();
            for n in needles {
                assert!(e.contains(n), "'{e}' lacks '{n}'");
            }
            assert!(out.is_empty(), "{} bytes written", out.len());
        };
        let mut far = chain(3, 5, 0.1, DVec3::ZERO);
        let mut poses = far.motion.poses().to_vec();
        poses[3].root_position.y = 1005175918229.78;
        far.motion = Motion::new(&far.skeleton, 0.1, poses, vec![]).unwrap();
        refused(&far, &["frame 3", "'j0'", "y position", "1005175918229.78"]);
        refused(
            &chain(3, 2, 1e13, DVec3::ZERO),
            &["frame time", "10000000000000"],
        );
        refused(&chain(3, 2, 1e-13, DVec3::ZERO), &["frame time", "1e-12"]);
        refused(
            &chain(crate::MAX_BVH_DEPTH + 1, 1, 0.1, DVec3::ZERO),
            &["'j10000'", "10001 levels deep"],
        );
        let mut bad = chain(3, 1, 0.1, DVec3::ZERO);
        let mut joints = bad.skeleton.joints().to_vec();
        joints[1].offset.z = 2.0 * max;
        let sk = Skeleton::new(joints.clone()).unwrap();
        bad.skeleton = sk;
        refused(&bad, &["'j1'", "OFFSET z is 2000000000000"]);
        joints[1].offset.z = 0.0;
        joints[2].name = "j2 ".into();
        bad.skeleton = Skeleton::new(joints.clone()).unwrap();
        refused(&bad, &["'j2 '", "whitespace"]);
        joints[2].name = "j2{".into();
        bad.skeleton = Skeleton::new(joints).unwrap();
        refused(&bad, &["'j2{'", "'{'"]);
    }

    /// A skeleton built out of depth-first order (allowed: parents before
    /// children) is written in depth-first order, its frame values in the
    /// same order, so the file reads back to the same world positions.
    #[test]
    fn a_skeleton_out_of_depth_first_order_is_written_in_it() {
        use crate::Channel::*;
        let joint = |name: &str, parent, x: f64| Joint {
            name: name.into(),
            parent,
            offset: DVec3::new(x, 1.0, 0.0),
            channels: vec![Zrotation, Xrotation, Yrotation],
            end_site: None,
        };
        let sk = Skeleton::new(vec![
            joint("root", None, 0.0),
            joint("a", Some(0), 1.0),
            joint("side", Some(0), -1.0),
            joint("b", Some(1), 0.5),
        ])
        .unwrap();
        assert_eq!(sk.depth_first_order(), &[0, 1, 3, 2]);
        assert!(sk.is_ancestor_or_self(1, 3) && !sk.is_ancestor_or_self(2, 3));
        let mut pose = Pose::identity(4);
        // A root without position channels stands at its OFFSET.
        pose.root_position = DVec3::Y;
        for (i, q) in pose.rotations.iter_mut().enumerate() {
            *q = glam::DQuat::from_rotation_z(0.2 * i as f64 + 0.1);
        }
        let clip = Clip {
            motion: Motion::new(&sk, 0.1, vec![pose], vec![]).unwrap(),
            skeleton: sk,
        };
        let back = crate::read_bvh_str(&written(&clip).unwrap()).unwrap().clip;
        let names: Vec<&str> = back
            .skeleton
            .joints()
            .iter()
            .map(|j| j.name.as_str())
            .collect();
        assert_eq!(names, ["root", "a", "b", "side"]);
        let w0 = crate::forward_kinematics(&clip.skeleton, clip.motion.pose(0), &[]);
        let w1 = crate::forward_kinematics(&back.skeleton, back.motion.pose(0), &[]);
        for (i, j) in clip.skeleton.joints().iter().enumerate() {
            let k = back.skeleton.find(&j.name).unwrap();
            let d = w0[i].position_world.distance(w1[k].position_world);
            assert!(d < 1e-6, "{}: {d}", j.name);
        }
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
