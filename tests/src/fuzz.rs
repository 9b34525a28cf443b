//! Property checks and input generators for fuzzing the library's two text
//! readers: the BVH reader ([`spacetime::read_bvh`]) and the constraint-file
//! reader ([`EditSpec::from_json_str`]).
//!
//! Shared by the deterministic harnesses `tests/tests/fuzz_bvh.rs` and
//! `tests/tests/fuzz_edit.rs` (run by `cargo test`; more cases with
//! `SPACETIME_FUZZ_CASES`) and by the cargo-fuzz targets in `fuzz/`. A check
//! panics with the property it found broken, so libFuzzer and
//! `catch_unwind` both see a violation as a crash; otherwise it says
//! whether the reader accepted the input.
//!
//! The properties:
//!
//! * **BVH.** Never a panic. An error is [`Error::Parse`] naming a line and
//!   column inside the input. An accepted clip is finite everywhere (values,
//!   unit quaternions, forward kinematics, End Sites, frame time and rate),
//!   has the frame count the file declares, and [`write_bvh`] writes it as a
//!   file that reads back without warnings to the same skeleton (bit for
//!   bit), frame time and frame count, and poses within the writer's
//!   rounding (1e-7 rad per joint, 1e-6 units per position).
//! * **Constraint files.** Never a panic. An error is [`Error::Parse`]
//!   with a line inside the input, or [`Error::InFile`] naming a
//!   top-level field or the constraint by index and joint; a named
//!   constraint is really the first bad one (the constraints before it form
//!   a valid file, and it alone gives the same error as constraint 0). An
//!   accepted file has constraints inside the clip with finite, valid
//!   targets, gives valid per-frame constraints (unit plane normals and
//!   quaternions), and written back as JSON reads back to the same spec.

use std::fmt::Write as _;

use glam::{DQuat, DVec3};
use spacetime::apps::edit::{EditSpec, EditTarget};
use spacetime::ik::ConstraintKind;
use spacetime::{Clip, Error, Skeleton, end_site_world, forward_kinematics, read_bvh, write_bvh};

use crate::Rng;

/// What a reader did with one input (a broken property panics instead).
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum Verdict {
    /// The input was read, and the result passed every check.
    Accepted,
    /// The input was rejected with a well-formed error.
    Rejected,
}

/// The file name the BVH check gives the reader (errors must carry it).
pub const BVH_NAME: &str = "fuzz.bvh";

/// The file name the constraint-file check gives the reader.
pub const JSON_NAME: &str = "fuzz.json";

/// Joint rotations read back from a written file are within this angle
/// (radians) of the clip's: three Euler angles rounded to 1e-6° each.
const ROTATION_TOLERANCE: f64 = 1e-7;

/// Positions read back are within this (clip units) plus `4e-16·|x|`: at
/// least 6 decimals, rounded to within one unit of the last place.
const POSITION_TOLERANCE: f64 = 1.01e-6;

// ---------------------------------------------------------------------------
// BVH: the check.
// ---------------------------------------------------------------------------

/// Reads `data` as a BVH file and checks every property of the module docs.
///
/// # Panics
/// When the reader or writer breaks a property (the message says which).
pub fn check_bvh(data: &[u8]) -> Verdict {
    match read_bvh(data, BVH_NAME) {
        Err(e) => {
            check_bvh_error(data, &e);
            Verdict::Rejected
        }
        Ok(read) => {
            let clip = &read.clip;
            check_clip_finite(clip);
            if let Some(n) = declared_frames(data) {
                assert_eq!(
                    clip.motion.len(),
                    n,
                    "the clip has {} frames but the file declares {n}",
                    clip.motion.len()
                );
            }
            for w in &read.warnings {
                assert!(
                    w.file == BVH_NAME && w.line >= 1 && w.column >= 1,
                    "warning without a position: {w}"
                );
            }
            check_bvh_round_trip(clip);
            Verdict::Accepted
        }
    }
}

/// The byte length of each line of `data` (without its `\n`; a final
/// newline starts one more, empty line, where end-of-file errors point).
fn line_lengths(data: &[u8]) -> Vec<usize> {
    data.split(|&b| b == b'\n').map(<[u8]>::len).collect()
}

/// Lines `line − 2 ..= line + 2` of `data`, for failure messages.
fn excerpt(data: &[u8], line: usize) -> String {
    let mut out = String::new();
    for (i, l) in data.split(|&b| b == b'\n').enumerate() {
        let n = i + 1;
        if n + 2 >= line && n <= line + 2 {
            let l = &l[..l.len().min(200)];
            let _ = writeln!(
                out,
                "{n:>6} | {}",
                String::from_utf8_lossy(l).escape_debug()
            );
        }
    }
    out
}

fn check_bvh_error(data: &[u8], e: &Error) {
    let shown = e.to_string();
    let Error::Parse {
        file,
        line,
        column,
        what,
    } = e
    else {
        panic!("the BVH reader failed with something other than a parse error: {shown}");
    };
    let (line, column) = (*line, *column);
    assert_eq!(file, BVH_NAME, "error names another file: {shown}");
    let lines = line_lengths(data);
    assert!(
        line >= 1 && line <= lines.len(),
        "error at line {line} of a {}-line input: {shown}",
        lines.len()
    );
    let len = lines[line - 1];
    assert!(
        column >= 1 && column <= len + 1,
        "error at column {column} of line {line}, which has {len} bytes: {shown}\n{}",
        excerpt(data, line)
    );
    assert!(!what.trim().is_empty(), "error without a message: {shown}");
    assert!(
        shown.starts_with(&format!("{BVH_NAME}:{line}:{column}: ")),
        "error message does not start with its position: {shown}"
    );
}

/// The frame count after the `MOTION` keyword of `data`, when it reads as
/// one (`Frames: N`, `Frames:N` or `Frames : N`).
#[must_use]
pub fn declared_frames(data: &[u8]) -> Option<usize> {
    let text = String::from_utf8_lossy(data);
    // The hierarchy never has MOTION as a line's first token (a joint
    // name follows its keyword), so the first such line is the header.
    let start = text
        .split_inclusive('\n')
        .scan(0usize, |at, l| {
            let here = *at;
            *at += l.len();
            Some((here, l))
        })
        .find(|(_, l)| {
            l.split_ascii_whitespace()
                .next()
                .is_some_and(|t| t.eq_ignore_ascii_case("MOTION"))
        })?
        .0;
    let mut tokens = text[start..].split_ascii_whitespace().skip(1);
    let t = tokens.next()?;
    let count = if t.eq_ignore_ascii_case("Frames:") {
        tokens.next()?
    } else if t.len() > 7 && t.is_char_boundary(7) && t[..7].eq_ignore_ascii_case("Frames:") {
        &t[7..]
    } else if t.eq_ignore_ascii_case("Frames") {
        if tokens.next()? != ":" {
            return None;
        }
        tokens.next()?
    } else {
        return None;
    };
    count.parse().ok()
}

/// Checks that a clip is finite everywhere: frame time and rate, poses
/// (unit quaternions), translations, and the forward kinematics of every
/// frame including End Sites.
///
/// # Panics
/// At the first non-finite or non-unit value.
pub fn check_clip_finite(clip: &Clip) {
    let (sk, m) = (&clip.skeleton, &clip.motion);
    let ft = m.frame_time();
    assert!(
        ft.is_finite() && ft > 0.0 && m.fps().is_finite() && m.duration().is_finite(),
        "frame time {ft} s: fps {} and duration {} must be finite",
        m.fps(),
        m.duration()
    );
    for j in sk.joints() {
        assert!(
            j.offset.is_finite() && j.end_site.is_none_or(|e| e.is_finite()),
            "joint '{}' has a non-finite offset",
            j.name
        );
    }
    assert_eq!(
        m.translations().len(),
        m.len() * sk.translated_joints().len(),
        "translations do not fit the frames and translated joints"
    );
    for (f, pose) in m.poses().iter().enumerate() {
        assert_eq!(pose.len(), sk.len(), "frame {f}: pose size");
        assert!(
            pose.root_position.is_finite(),
            "frame {f}: root position {}",
            pose.root_position
        );
        for (i, q) in pose.rotations.iter().enumerate() {
            assert!(
                q.is_finite() && (q.length() - 1.0).abs() < 1e-9,
                "frame {f} joint {i}: rotation {q} is not a unit quaternion"
            );
        }
        let t = m.frame_translations(f);
        assert!(
            t.iter().all(|v| v.is_finite()),
            "frame {f}: non-finite translation"
        );
        let world = forward_kinematics(sk, pose, t);
        for (i, w) in world.iter().enumerate() {
            assert!(
                w.position_world.is_finite() && w.rotation_world.is_finite(),
                "frame {f} joint {i}: world transform {w:?}"
            );
            assert!(
                end_site_world(sk, &world, i).is_none_or(|p| p.is_finite()),
                "frame {f} joint {i}: End Site"
            );
        }
    }
}

/// The angle (radians) between two rotations, sign-blind.
fn rotation_angle(a: DQuat, b: DQuat) -> f64 {
    let d = a.conjugate() * b;
    2.0 * d.xyz().length().atan2(d.w.abs())
}

fn positions_close(a: DVec3, b: DVec3) -> bool {
    let scale = a.abs().max_element().max(b.abs().max_element());
    (a - b).abs().max_element() <= POSITION_TOLERANCE + 4e-16 * scale
}

/// Writes `clip` with [`write_bvh`], reads it back and checks that it is
/// the same clip: the skeleton bit for bit, frame time and count exactly,
/// poses and translations within the writer's rounding.
///
/// # Panics
/// When the written text does not read back or reads back different.
pub fn check_bvh_round_trip(clip: &Clip) {
    let mut text = Vec::new();
    if let Err(e) = write_bvh(&mut text, clip) {
        panic!("writing to memory failed: {e}");
    }
    let back = match read_bvh(&text[..], "written.bvh") {
        Ok(b) => b,
        Err(e) => {
            let line = match &e {
                Error::Parse { line, .. } => *line,
                _ => 1,
            };
            panic!(
                "the writer's output does not read back: {e}\n{}",
                excerpt(&text, line)
            );
        }
    };
    assert!(
        back.warnings.is_empty(),
        "the writer's output reads back with warnings: {:?}",
        back.warnings
    );
    let (a, b) = (&clip.motion, &back.clip.motion);
    assert!(
        back.clip.skeleton == clip.skeleton,
        "the skeleton changed in a write and read:\n{:?}\nvs\n{:?}",
        clip.skeleton.joints(),
        back.clip.skeleton.joints()
    );
    assert_eq!(a.len(), b.len(), "frame count changed in a write and read");
    assert_eq!(
        a.frame_time().to_bits(),
        b.frame_time().to_bits(),
        "frame time {} read back as {}",
        a.frame_time(),
        b.frame_time()
    );
    for f in 0..a.len() {
        let (pa, pb) = (a.pose(f), b.pose(f));
        assert!(
            positions_close(pa.root_position, pb.root_position),
            "frame {f}: root position {} read back as {}",
            pa.root_position,
            pb.root_position
        );
        for (i, (qa, qb)) in pa.rotations.iter().zip(&pb.rotations).enumerate() {
            let angle = rotation_angle(*qa, *qb);
            assert!(
                angle <= ROTATION_TOLERANCE,
                "frame {f} joint {i} ('{}', channels {:?}): rotation {qa} read back as {qb}, {angle:e} rad off",
                clip.skeleton.joint(i).name,
                clip.skeleton.joint(i).channels
            );
        }
        for (k, (ta, tb)) in a
            .frame_translations(f)
            .iter()
            .zip(b.frame_translations(f))
            .enumerate()
        {
            assert!(
                positions_close(*ta, *tb),
                "frame {f} translated joint {k}: {ta} read back as {tb}"
            );
        }
    }
}

// ---------------------------------------------------------------------------
// BVH: inputs.
// ---------------------------------------------------------------------------

/// The hierarchy of a BVH text and its first `frames` data lines, with its
/// `Frames:` line rewritten to match (for seeds: real clips are long).
#[must_use]
pub fn bvh_prefix(text: &[u8], frames: usize) -> Vec<u8> {
    let mut out = Vec::new();
    let mut data_lines = None;
    for line in text.split_inclusive(|&b| b == b'\n') {
        match data_lines {
            Some(n) if n >= frames => break,
            Some(n) => {
                out.extend_from_slice(line);
                data_lines = Some(n + 1);
            }
            None => {
                let trimmed = line.trim_ascii_start();
                if trimmed.starts_with(b"Frames:") {
                    out.extend_from_slice(format!("Frames: {frames}\n").as_bytes());
                } else {
                    out.extend_from_slice(line);
                }
                if trimmed.starts_with(b"Frame Time:") {
                    data_lines = Some(0);
                }
            }
        }
    }
    out
}

/// Numbers that probe the reader's number and range handling.
const BVH_NUMBERS: &[&str] = &[
    "nan",
    "NaN",
    "inf",
    "-inf",
    "infinity",
    "1e400",
    "-1e400",
    "1e12",
    "-1e12",
    "1000000000000.0001",
    "1.0000000000000002e12",
    "1e-320",
    "5e-324",
    "4.9e-324",
    "2.2250738585072014e-308",
    "1e-12",
    "9.99e-13",
    "0",
    "-0",
    "0.0",
    "-0.0000",
    ".5",
    "5.",
    "+3",
    "1e5",
    "1E-5",
    "90",
    "-90",
    "180",
    "-180",
    "270",
    "360",
    "89.99999999",
    "1e10",
    "123456789012345678",
    "0.000000000000000001",
    "18446744073709551615",
    "18446744073709551616",
    "4294967296",
    "99999999999999999999999",
    "-1",
    "1",
    "2",
    "3",
    "6",
    "7",
    ".",
    "-",
    "+",
    "e5",
    "1e",
    "1..2",
    "0x10",
    "1_0",
    "--1",
    "1-",
];

/// Keywords and punctuation of the BVH grammar.
const BVH_WORDS: &[&str] = &[
    "HIERARCHY",
    "hierarchy",
    "ROOT",
    "JOINT",
    "joint",
    "End",
    "Site",
    "EndSite",
    "End_Site",
    "OFFSET",
    "CHANNELS",
    "MOTION",
    "Frames:",
    "Frames",
    ":",
    "Frame",
    "Time:",
    "{",
    "}",
    "{{",
    "}}",
    "Xposition",
    "Yposition",
    "Zposition",
    "Xrotation",
    "Yrotation",
    "Zrotation",
    "XROTATION",
    "wrotation",
    "\u{feff}",
    "é",
    "\u{0}",
    "\u{b}",
    "\u{c}",
];

/// Bytes that make interesting single-byte edits of BVH text.
const BVH_BYTES: &[u8] = b"0123456789.-+eE \t\r\n{}:nNaIi#xX\x0b\x0c\xff\xc3";

/// The byte ranges of the whitespace-separated tokens of `text`.
fn tokens(text: &[u8]) -> Vec<(usize, usize)> {
    let mut out = Vec::new();
    let mut i = 0;
    while i < text.len() {
        while i < text.len() && text[i].is_ascii_whitespace() {
            i += 1;
        }
        let start = i;
        while i < text.len() && !text[i].is_ascii_whitespace() {
            i += 1;
        }
        if i > start {
            out.push((start, i));
        }
    }
    out
}

/// The byte ranges of the lines of `text`, each with its `\n`.
fn lines(text: &[u8]) -> Vec<(usize, usize)> {
    let mut out = Vec::new();
    let mut start = 0;
    for (i, &b) in text.iter().enumerate() {
        if b == b'\n' {
            out.push((start, i + 1));
            start = i + 1;
        }
    }
    if start < text.len() {
        out.push((start, text.len()));
    }
    out
}

/// A short run `at..end` of `text` (usually 1–2 bytes, sometimes up to 40).
fn run(rng: &mut Rng, text: &[u8], at: usize) -> usize {
    let max = if rng.chance(0.25) { 40 } else { 2 };
    (at + 1 + rng.below(max)).min(text.len())
}

/// Byte edit `kind` (0: flip a bit, 1: replace a byte by one of
/// `alphabet`, 2: delete a short run, 3: duplicate a short run) of the
/// non-empty `text`.
fn byte_edit(rng: &mut Rng, text: &mut Vec<u8>, kind: usize, alphabet: &[u8]) {
    let at = rng.below(text.len());
    match kind {
        0 => text[at] ^= 1 << rng.below(8),
        1 => text[at] = *rng.pick(alphabet),
        2 => {
            let end = run(rng, text, at);
            text.drain(at..end);
        }
        _ => {
            let end = run(rng, text, at);
            let dup = text[at..end].to_vec();
            text.splice(at..at, dup);
        }
    }
}

/// One to four random edits of `text`: byte flips, replacements,
/// deletions and duplications; token replacements (by grammar words,
/// interesting numbers or other tokens of the text), deletions and
/// duplications; line deletions, duplications and swaps; a number scaled
/// by a power of ten. Structure-aware, so most mutants stay close to valid
/// files and reach deep into the reader.
pub fn mutate_bvh(rng: &mut Rng, text: &mut Vec<u8>) {
    let edits = 1 + rng.below(4);
    for _ in 0..edits {
        if text.is_empty() {
            text.extend_from_slice(b"HIERARCHY\n");
        }
        match rng.below(14) {
            k @ 0..=3 => byte_edit(rng, text, k, BVH_BYTES),
            4..=7 => {
                let toks = tokens(text);
                if toks.is_empty() {
                    continue;
                }
                let (s, e) = *rng.pick(&toks);
                let with: Vec<u8> = match rng.below(3) {
                    0 => rng.pick(BVH_NUMBERS).as_bytes().to_vec(),
                    1 => rng.pick(BVH_WORDS).as_bytes().to_vec(),
                    _ => {
                        let (a, b) = *rng.pick(&toks);
                        text[a..b].to_vec()
                    }
                };
                text.splice(s..e, with);
            }
            8 => {
                let toks = tokens(text);
                if toks.is_empty() {
                    continue;
                }
                let (s, e) = *rng.pick(&toks);
                if rng.chance(0.5) {
                    text.drain(s..e);
                } else {
                    let dup: Vec<u8> = [&text[s..e], b" "].concat();
                    text.splice(s..s, dup);
                }
            }
            9 => {
                let ls = lines(text);
                let (s, e) = *rng.pick(&ls);
                text.drain(s..e);
            }
            10 => {
                let ls = lines(text);
                let (s, e) = *rng.pick(&ls);
                let dup = text[s..e].to_vec();
                let (at, _) = *rng.pick(&ls);
                text.splice(at..at, dup);
            }
            11 => {
                let ls = lines(text);
                let (a, b) = (*rng.pick(&ls), *rng.pick(&ls));
                let (first, second) = if a.0 <= b.0 { (a, b) } else { (b, a) };
                if first.1 <= second.0 {
                    let x = text[first.0..first.1].to_vec();
                    let y = text[second.0..second.1].to_vec();
                    text.splice(second.0..second.1, x);
                    text.splice(first.0..first.1, y);
                }
            }
            12 => {
                // A number scaled by a power of ten, keeping its text form.
                let toks = tokens(text);
                let nums: Vec<(usize, usize)> = toks
                    .into_iter()
                    .filter(|&(s, e)| {
                        std::str::from_utf8(&text[s..e]).is_ok_and(|t| t.parse::<f64>().is_ok())
                    })
                    .collect();
                if nums.is_empty() {
                    continue;
                }
                let (s, e) = *rng.pick(&nums);
                let v: f64 = std::str::from_utf8(&text[s..e])
                    .ok()
                    .and_then(|t| t.parse().ok())
                    .unwrap_or(0.0);
                let k = rng.below(31) as i32 - 15;
                let with = format!("{}", v * 10f64.powi(k));
                text.splice(s..e, with.into_bytes());
            }
            _ => {
                // Truncate the file.
                let at = rng.below(text.len());
                text.truncate(at);
            }
        }
    }
}

/// A number as BVH text in a random one of several legal forms.
fn bvh_number(rng: &mut Rng, v: f64) -> String {
    match rng.below(6) {
        0 => format!("{v:e}"),
        1 => format!("{v:.6}"),
        2 if v.fract() == 0.0 && v.abs() < 1e15 => format!("{v:.0}"),
        3 if v.abs() < 1.0 && v != 0.0 => {
            // No leading zero: `.5`, `-.25`.
            let s = format!("{v}");
            s.replacen("0.", ".", 1)
        }
        _ => format!("{v}"),
    }
}

/// A length for an OFFSET or position channel: zero, ordinary, tiny or at
/// the reader's bound of 10¹².
fn random_length(rng: &mut Rng) -> f64 {
    match rng.below(10) {
        0 => 0.0,
        1 => -0.0,
        2 => rng.next_f64() * 1e-9,
        3 => rng.pick(&[1e12, -1e12, 999_999_999_999.9]).to_owned(),
        4 => rng.next_f64() * 1e6,
        5 => (rng.next_f64() * 50.0).round(),
        _ => rng.next_f64() * 100.0,
    }
}

/// An angle in degrees: ordinary, at gimbal lock, exact multiples of 90°,
/// many turns, or at the reader's bound.
fn random_angle(rng: &mut Rng) -> f64 {
    match rng.below(10) {
        0 => rng
            .pick(&[0.0, 90.0, -90.0, 180.0, -180.0, 270.0, 360.0, 720.0])
            .to_owned(),
        1 => 90.0 - rng.next_f64().abs() * 1e-7,
        2 => rng.next_f64() * 1e6,
        3 => rng.pick(&[1e12, -1e12]).to_owned(),
        4 => rng.next_f64() * 1e-9,
        _ => rng.next_f64() * 180.0,
    }
}

/// Joint names: odd but legal (spaces, punctuation, braces inside,
/// keywords, non-ASCII, a tab or a no-break space inside). Not ending in
/// `{` and without control characters but the tab: the reader rejects
/// those (#22: a control character would reach the terminal in messages).
const NAMES: &[&str] = &[
    "Hips",
    "Spine",
    "Left Arm",
    "Bip01 R Thigh",
    "joint_Root",
    "a",
    "é",
    "x{y",
    "}",
    "a}",
    "{a",
    "End",
    "OFFSET",
    "MOTION",
    "Frames: 3",
    "tab\there",
    "mixamorig:Hips",
    "名前",
    "v\u{a0}t",
    "x{ y",
];

/// A random valid BVH file: a random tree (1 to 40 joints, sometimes one
/// chain 60 to 120 deep), random channel layouts (any order; 0–3
/// position and 0–3 rotation channels on any joint), End Sites, odd but
/// legal names, keyword case and whitespace (tabs, CRLF, a byte-order
/// mark, braces on the keyword's line), 1–5 frames of values from ordinary
/// to extreme (±10¹², gimbal lock, many turns).
#[must_use]
pub fn random_bvh(rng: &mut Rng) -> String {
    let n = match rng.below(10) {
        0 => 1,
        1 => 60 + rng.below(61),
        2 | 3 => 9 + rng.below(32),
        _ => 2 + rng.below(7),
    };
    let chain = n > 40;
    // Parents in depth-first order: each joint hangs below a joint on the
    // path from the root to the previous joint.
    let mut parent = vec![usize::MAX; n];
    let mut path = vec![0usize];
    for (i, p) in parent.iter_mut().enumerate().skip(1) {
        if !chain {
            let keep = 1 + rng.below(path.len());
            path.truncate(keep);
        }
        *p = path[path.len() - 1];
        path.push(i);
    }
    let pos = ["Xposition", "Yposition", "Zposition"];
    let rot = ["Xrotation", "Yrotation", "Zrotation"];
    let case = |rng: &mut Rng, s: &str| -> String {
        match rng.below(8) {
            0 => s.to_ascii_uppercase(),
            1 => s.to_ascii_lowercase(),
            _ => s.to_owned(),
        }
    };
    let shuffled = |rng: &mut Rng, items: [&'static str; 3], k: usize| -> Vec<&'static str> {
        let mut v = items.to_vec();
        for i in (1..3).rev() {
            v.swap(i, rng.below(i + 1));
        }
        v.truncate(k);
        v
    };
    let mut channels: Vec<Vec<&'static str>> = Vec::with_capacity(n);
    for i in 0..n {
        let (np, nr) = match rng.below(10) {
            _ if i == 0 && rng.chance(0.7) => (3, 3),
            0 => (rng.below(4), rng.below(4)),
            1 => (0, rng.below(3)),
            2 => (3, 3),
            _ => (0, 3),
        };
        let mut p = shuffled(rng, pos, np);
        let mut r = shuffled(rng, rot, nr);
        let mut ch = Vec::with_capacity(np + nr);
        while !p.is_empty() || !r.is_empty() {
            let from_p = !p.is_empty() && (r.is_empty() || rng.chance(0.5));
            ch.push(if from_p { p.remove(0) } else { r.remove(0) });
        }
        channels.push(ch);
    }
    if channels.iter().all(Vec::is_empty) {
        channels[0] = rot.to_vec();
    }
    let names: Vec<String> = (0..n).map(|i| format!("j{i}{}", rng.pick(NAMES))).collect();
    let has_child: Vec<bool> = (0..n).map(|i| parent.contains(&i)).collect();

    let nl = if rng.chance(0.2) { "\r\n" } else { "\n" };
    let ind_unit = *rng.pick(&["\t", "  ", " ", ""]);
    let mut s = String::new();
    if rng.chance(0.05) {
        s.push('\u{feff}');
    }
    let _ = write!(s, "{}{nl}", case(rng, "HIERARCHY"));
    // Open joints, innermost last.
    let mut open: Vec<usize> = Vec::new();
    let close = |s: &mut String, rng: &mut Rng, j: usize, depth: usize| {
        let ind = ind_unit.repeat(depth);
        if rng.chance(if has_child[j] { 0.1 } else { 0.6 }) {
            let kw = *rng.pick(&["End Site", "end site", "EndSite", "End_Site", "End  Site"]);
            let o = [random_length(rng), random_length(rng), random_length(rng)];
            let _ = write!(
                s,
                "{ind}{ind_unit}{kw}{nl}{ind}{ind_unit}{{{nl}{ind}{ind_unit}{ind_unit}OFFSET {} {} {}{nl}{ind}{ind_unit}}}{nl}",
                bvh_number(rng, o[0]),
                bvh_number(rng, o[1]),
                bvh_number(rng, o[2])
            );
        }
        let _ = write!(s, "{ind}}}{nl}");
    };
    for i in 0..n {
        while let Some(&top) = open.last() {
            if i > 0 && top == parent[i] {
                break;
            }
            open.pop();
            close(&mut s, rng, top, open.len());
        }
        let ind = ind_unit.repeat(open.len());
        let kw = if i == 0 { "ROOT" } else { "JOINT" };
        let kw = case(rng, kw);
        let same_line = rng.chance(0.15);
        if same_line {
            let _ = write!(s, "{ind}{kw} {} {{{nl}", names[i]);
        } else {
            let _ = write!(s, "{ind}{kw} {}{nl}{ind}{{{nl}", names[i]);
        }
        let o = [random_length(rng), random_length(rng), random_length(rng)];
        let _ = write!(
            s,
            "{ind}{ind_unit}{} {} {} {}{nl}",
            case(rng, "OFFSET"),
            bvh_number(rng, o[0]),
            bvh_number(rng, o[1]),
            bvh_number(rng, o[2])
        );
        let _ = write!(
            s,
            "{ind}{ind_unit}{} {}",
            case(rng, "CHANNELS"),
            channels[i].len()
        );
        for c in &channels[i] {
            let c = case(rng, c);
            let _ = write!(s, " {c}");
        }
        s.push_str(nl);
        open.push(i);
    }
    while let Some(top) = open.pop() {
        close(&mut s, rng, top, open.len());
    }
    let frames = 1 + rng.below(5);
    let ft = *rng.pick(&[
        0.0333333,
        1.0 / 120.0,
        0.008333,
        1.0,
        1e-3,
        2.5e-5,
        1e-12,
        1e12,
    ]);
    let _ = write!(s, "{}{nl}", case(rng, "MOTION"));
    match rng.below(3) {
        0 => {
            let _ = write!(s, "Frames:{frames}{nl}");
        }
        1 => {
            let _ = write!(s, "Frames : {frames}{nl}");
        }
        _ => {
            let _ = write!(s, "Frames: {frames}{nl}");
        }
    }
    let ft = if rng.chance(0.5) {
        format!("{ft}")
    } else {
        format!("{ft:e}")
    };
    let _ = write!(s, "Frame Time: {ft}{nl}");
    for f in 0..frames {
        if rng.chance(0.05) {
            s.push_str(nl);
        }
        let mut first = true;
        for ch in &channels {
            for c in ch {
                if !first {
                    let sep: &&str = rng.pick(&[" ", " ", "\t", "  "]);
                    s.push_str(sep);
                }
                first = false;
                let v = if c.ends_with("rotation") {
                    random_angle(rng)
                } else {
                    random_length(rng)
                };
                s.push_str(&bvh_number(rng, v));
            }
        }
        if rng.chance(0.1) {
            s.push(' ');
        }
        // The last line may lack its newline.
        if f + 1 < frames || !rng.chance(0.1) {
            s.push_str(nl);
        }
    }
    if !s.ends_with('\n') {
        // A missing final newline (only after the last frame line).
        return s;
    }
    if rng.chance(0.1) {
        s.push_str(nl);
    }
    s
}

// ---------------------------------------------------------------------------
// Constraint files: the check.
// ---------------------------------------------------------------------------

/// Reads `json` as a constraint file for `skeleton` and a clip of `frames`
/// frames, and checks every property of the module docs.
///
/// # Panics
/// When the reader breaks a property (the message says which).
pub fn check_edit_spec(json: &str, skeleton: &Skeleton, frames: usize) -> Verdict {
    match EditSpec::from_json_str(json, JSON_NAME, skeleton, frames) {
        Ok(spec) => {
            check_spec_valid(&spec, skeleton, frames);
            check_spec_round_trip(&spec, skeleton, frames);
            Verdict::Accepted
        }
        Err(e) => {
            check_edit_error(json, &e, skeleton, frames);
            Verdict::Rejected
        }
    }
}

fn check_spec_valid(spec: &EditSpec, skeleton: &Skeleton, frames: usize) {
    let fit = &spec.fit;
    assert!(
        fit.coarsest_spacing.is_finite() && fit.coarsest_spacing > 0.0,
        "accepted coarsest_spacing {}",
        fit.coarsest_spacing
    );
    assert!(
        (1..=30).contains(&fit.levels),
        "accepted levels {}",
        fit.levels
    );
    assert!(!spec.constraints.is_empty(), "accepted no constraints");
    let mut expected = 0;
    for (i, c) in spec.constraints.iter().enumerate() {
        assert!(
            c.frames.start < c.frames.end && c.frames.end <= frames,
            "constraint {i}: frames {:?} outside 0..{frames}",
            c.frames
        );
        expected += c.frames.len();
        let j = c.point.joint;
        assert!(
            j < skeleton.len() && skeleton.joint(j).name == c.joint_name,
            "constraint {i}: joint {j} is not '{}'",
            c.joint_name
        );
        assert!(
            c.point.offset_local.is_finite(),
            "constraint {i}: offset {}",
            c.point.offset_local
        );
        assert!(
            c.weight.is_finite() && c.weight > 0.0,
            "constraint {i}: weight {}",
            c.weight
        );
        let ok = match c.target {
            EditTarget::Position(p) => p.is_finite(),
            EditTarget::Orientation(q) => {
                c.point.offset_local == DVec3::ZERO
                    && q.is_finite()
                    && (q.length() - 1.0).abs() < 1e-12
            }
            EditTarget::AbovePlane { normal, distance } => {
                normal.is_finite() && normal != DVec3::ZERO && distance.is_finite()
            }
            EditTarget::BelowHeight(h) => h.is_finite(),
        };
        assert!(ok, "constraint {i}: invalid target {:?}", c.target);
    }
    let fc = match spec.frame_constraints() {
        Ok(fc) => fc,
        Err(e) => panic!("an accepted spec gives no frame constraints: {e}"),
    };
    assert_eq!(fc.len(), expected, "one constraint per frame of each range");
    for (f, cs) in fc.iter() {
        assert!(f < frames, "frame constraint at {f} outside 0..{frames}");
        for c in cs {
            assert!(c.joint() < skeleton.len());
            assert!(c.weight().is_finite() && c.weight() > 0.0);
            let ok = match c.kind() {
                ConstraintKind::Position { target_world, .. } => target_world.is_finite(),
                ConstraintKind::Orientation { target_world, .. } => {
                    (target_world.length() - 1.0).abs() < 1e-12
                }
                ConstraintKind::AbovePlane {
                    normal, distance, ..
                } => (normal.length() - 1.0).abs() < 1e-12 && distance.is_finite(),
                ConstraintKind::BelowHeight { max_height, .. } => max_height.is_finite(),
                ConstraintKind::AboveSurface { .. } => true,
            };
            assert!(ok, "frame {f}: degenerate constraint {:?}", c.kind());
        }
    }
}

/// `v` as JSON: the shortest text that reads back to it.
fn json_f64(v: f64) -> String {
    format!("{v:?}")
}

fn json_vec(v: &[f64]) -> String {
    let parts: Vec<String> = v.iter().map(|x| json_f64(*x)).collect();
    format!("[{}]", parts.join(", "))
}

/// A spec written back as a constraint file.
#[must_use]
pub fn spec_to_json(spec: &EditSpec) -> String {
    let mut s = format!(
        "{{\"coarsest_spacing\": {}, \"levels\": {}, \"constraints\": [",
        json_f64(spec.fit.coarsest_spacing),
        spec.fit.levels
    );
    for (i, c) in spec.constraints.iter().enumerate() {
        if i > 0 {
            s.push_str(", ");
        }
        let name = serde_json::to_string(&c.joint_name).unwrap_or_default();
        let _ = write!(
            s,
            "{{\"frames\": [{}, {}], \"joint\": {name}, \"weight\": {}, \"contact\": {}, ",
            c.frames.start,
            c.frames.end,
            json_f64(c.weight),
            c.contact
        );
        if c.point.offset_local != DVec3::ZERO {
            let _ = write!(
                s,
                "\"offset\": {}, ",
                json_vec(&c.point.offset_local.to_array())
            );
        }
        let _ = match c.target {
            EditTarget::Position(p) => write!(s, "\"position\": {}}}", json_vec(&p.to_array())),
            EditTarget::Orientation(q) => write!(
                s,
                "\"orientation\": {{\"quat\": {}}}}}",
                json_vec(&q.to_array())
            ),
            EditTarget::AbovePlane { normal, distance } => write!(
                s,
                "\"above_plane\": {{\"normal\": {}, \"distance\": {}}}}}",
                json_vec(&normal.to_array()),
                json_f64(distance)
            ),
            EditTarget::BelowHeight(h) => write!(s, "\"below_height\": {}}}", json_f64(h)),
        };
    }
    s.push_str("]}");
    s
}

fn close_f64(a: f64, b: f64) -> bool {
    (a - b).abs() <= 4.0 * f64::EPSILON * a.abs().max(b.abs())
}

fn close_slice(a: &[f64], b: &[f64]) -> bool {
    a.len() == b.len() && a.iter().zip(b).all(|(x, y)| close_f64(*x, *y))
}

fn check_spec_round_trip(spec: &EditSpec, skeleton: &Skeleton, frames: usize) {
    let json = spec_to_json(spec);
    let back = match EditSpec::from_json_str(&json, "written.json", skeleton, frames) {
        Ok(b) => b,
        Err(e) => panic!("an accepted spec written back does not read: {e}\n{json}"),
    };
    assert!(
        close_f64(back.fit.coarsest_spacing, spec.fit.coarsest_spacing)
            && back.fit.levels == spec.fit.levels,
        "fit options changed in a write and read"
    );
    assert_eq!(back.constraints.len(), spec.constraints.len());
    for (i, (a, b)) in spec.constraints.iter().zip(&back.constraints).enumerate() {
        let same_target = match (a.target, b.target) {
            (EditTarget::Position(p), EditTarget::Position(q)) => {
                close_slice(&p.to_array(), &q.to_array())
            }
            (EditTarget::Orientation(p), EditTarget::Orientation(q)) => {
                rotation_angle(p, q) <= 1e-15 && p.dot(q) > 0.0
            }
            (
                EditTarget::AbovePlane {
                    normal: n,
                    distance: d,
                },
                EditTarget::AbovePlane {
                    normal: m,
                    distance: e,
                },
            ) => close_slice(&n.to_array(), &m.to_array()) && close_f64(d, e),
            (EditTarget::BelowHeight(h), EditTarget::BelowHeight(k)) => close_f64(h, k),
            _ => false,
        };
        assert!(
            a.frames == b.frames
                && a.joint_name == b.joint_name
                && a.point.joint == b.point.joint
                && close_slice(
                    &a.point.offset_local.to_array(),
                    &b.point.offset_local.to_array()
                )
                && close_f64(a.weight, b.weight)
                && a.contact == b.contact
                && same_target,
            "constraint {i} changed in a write and read:\n{a:?}\n{b:?}\n{json}"
        );
    }
}

fn check_edit_error(json: &str, e: &Error, skeleton: &Skeleton, frames: usize) {
    let shown = e.to_string();
    match e {
        Error::Parse {
            file, line, what, ..
        } => {
            assert_eq!(file, JSON_NAME, "error names another file: {shown}");
            let lines = json.split('\n').count();
            assert!(
                *line >= 1 && *line <= lines,
                "error at line {line} of a {lines}-line input: {shown}"
            );
            assert!(!what.trim().is_empty(), "error without a message: {shown}");
            assert!(
                shown.starts_with(&format!("{JSON_NAME}:{line}:")),
                "error message does not start with its position: {shown}"
            );
        }
        Error::InFile { file, what } => {
            assert_eq!(file, JSON_NAME, "error does not name the file: {shown}");
            let rest = what.as_str();
            if rest.starts_with("constraint ") {
                check_constraint_error(json, rest, skeleton, frames);
            } else {
                assert!(
                    [
                        "coarsest_spacing ",
                        "levels ",
                        "the file has no constraints"
                    ]
                    .iter()
                    .any(|f| rest.starts_with(f)),
                    "error names neither a constraint nor a top-level field: {shown}"
                );
            }
        }
        _ => panic!("unexpected kind of error: {shown}"),
    }
}

/// An error naming constraint `i`: `i` exists, the joint is its joint, the
/// constraints before it are valid, and it alone fails the same way.
fn check_constraint_error(json: &str, rest: &str, skeleton: &Skeleton, frames: usize) {
    let digits: String = rest["constraint ".len()..]
        .chars()
        .take_while(char::is_ascii_digit)
        .collect();
    let Ok(i) = digits.parse::<usize>() else {
        panic!("constraint error without an index: {rest}");
    };
    let value: serde_json::Value = match serde_json::from_str(json) {
        Ok(v) => v,
        Err(e) => panic!("a file the reader parsed is not JSON ({e}): {rest}"),
    };
    let Some(list) = value.get("constraints").and_then(|c| c.as_array()) else {
        panic!("constraint error for a file without a constraints array: {rest}");
    };
    assert!(
        i < list.len(),
        "error names constraint {i} of {}: {rest}",
        list.len()
    );
    let name = list[i].get("joint").and_then(|j| j.as_str()).unwrap_or("");
    let head = format!("constraint {i} (joint '{name}'): ");
    let Some(reason) = rest.strip_prefix(&head) else {
        panic!("error does not name constraint {i}'s joint '{name}': {rest}");
    };
    let with = |cs: Vec<serde_json::Value>| {
        let mut v = value.clone();
        v["constraints"] = serde_json::Value::Array(cs);
        v.to_string()
    };
    if i > 0 {
        let before = with(list[..i].to_vec());
        if let Err(e) = EditSpec::from_json_str(&before, JSON_NAME, skeleton, frames) {
            panic!("the error names constraint {i}, but the ones before it fail too: {e}");
        }
    }
    let alone = with(vec![list[i].clone()]);
    match EditSpec::from_json_str(&alone, JSON_NAME, skeleton, frames) {
        Ok(_) => panic!("constraint {i} is named bad ({reason}) but is valid alone"),
        Err(e) => {
            let want =
                format!("invalid argument: {JSON_NAME}: constraint 0 (joint '{name}'): {reason}");
            // Numbers may differ in the last digit: serde_json reads
            // decimals to within an ulp, not exactly, so the constraint
            // rewritten from its parsed value is not bit for bit the same.
            assert_eq!(
                without_numbers(&e.to_string()),
                without_numbers(&want),
                "constraint {i} alone fails differently:\n{e}\n{want}"
            );
        }
    }
}

/// `text` with every run of digits (and the `.`, `e`, `+`, `-` around
/// them) replaced by `#`.
fn without_numbers(text: &str) -> String {
    let mut out = String::with_capacity(text.len());
    let mut in_number = false;
    for c in text.chars() {
        let digit = c.is_ascii_digit();
        if digit || (in_number && matches!(c, '.' | 'e' | 'E' | '+' | '-')) {
            if !in_number {
                out.push('#');
            }
            in_number = true;
        } else {
            in_number = false;
            out.push(c);
        }
    }
    out
}

// ---------------------------------------------------------------------------
// Constraint files: inputs.
// ---------------------------------------------------------------------------

/// Numbers that probe the constraint reader's range checks.
const JSON_NUMBERS: &[&str] = &[
    "0",
    "-0",
    "0.0",
    "-1",
    "1",
    "2",
    "30",
    "31",
    "1e-300",
    "5e-324",
    "1e308",
    "-1e308",
    "1.7976931348623157e308",
    "1e309",
    "-1e400",
    "1e12",
    "1e-12",
    "1e-13",
    "1e160",
    "1e200",
    "1e-170",
    "18446744073709551615",
    "18446744073709551616",
    "-18446744073709551616",
    "4294967296",
    "9007199254740993",
    "0.5",
    "1.5",
    "NaN",
    "Infinity",
    "-Infinity",
    "1e",
    "01",
    "+1",
    ".5",
    "true",
    "null",
    "\"1\"",
    "[]",
    "{}",
    "[0, 0, 0]",
    "[1, 2]",
    "[0, 0, 0, 0]",
];

/// Field names and structural tokens of constraint files.
const JSON_WORDS: &[&str] = &[
    "\"frame\"",
    "\"frames\"",
    "\"joint\"",
    "\"offset\"",
    "\"position\"",
    "\"orientation\"",
    "\"quat\"",
    "\"euler_deg\"",
    "\"order\"",
    "\"above_plane\"",
    "\"normal\"",
    "\"distance\"",
    "\"below_height\"",
    "\"weight\"",
    "\"contact\"",
    "\"constraints\"",
    "\"levels\"",
    "\"coarsest_spacing\"",
    "\"ZXY\"",
    "\"XX\"",
    "\"xyz\"",
    "\"\\u0048ips\"",
    "\"\\ud800\"",
    "\"\"",
    ",",
    ":",
    "{",
    "}",
    "[",
    "]",
];

/// A random number for a constraint file: ordinary, or with probability
/// `odd` a boundary or extreme one (or not a number at all).
fn json_number(rng: &mut Rng, odd: f64) -> String {
    if rng.chance(odd) {
        return rng.pick(JSON_NUMBERS).to_string();
    }
    match rng.below(4) {
        0 => json_f64((rng.next_f64() * 100.0).round()),
        _ => json_f64(rng.next_f64() * 200.0),
    }
}

fn json_array(rng: &mut Rng, n: usize, odd: f64) -> String {
    let parts: Vec<String> = (0..n).map(|_| json_number(rng, odd)).collect();
    format!("[{}]", parts.join(", "))
}

/// A frame index inside the clip, or with probability `slip` at its end or
/// far outside.
fn json_frame(rng: &mut Rng, frames: usize, slip: f64) -> String {
    if rng.chance(slip) {
        rng.pick(&[
            "18446744073709551615",
            "-1",
            "1.5",
            "0",
            &frames.to_string(),
        ])
        .to_string()
    } else {
        rng.below(frames).to_string()
    }
}

/// A random constraint file for `skeleton` and a clip of `frames` frames:
/// constraints of every kind with random targets, and at a rate that
/// differs from file to file (none to often), slips: a wrong joint, frames
/// outside the clip, no or two targets, extreme numbers, unknown fields,
/// bad top-level options.
#[must_use]
pub fn random_edit_json(rng: &mut Rng, skeleton: &Skeleton, frames: usize) -> String {
    let slip = *rng.pick(&[0.0, 0.0, 0.01, 0.05, 0.2]);
    let odd = *rng.pick(&[0.0, 0.02, 0.1]);
    let mut fields: Vec<String> = Vec::new();
    if rng.chance(0.3) {
        let s = if rng.chance(slip + odd) {
            json_number(rng, 1.0)
        } else {
            json_f64(*rng.pick(&[1.0, 2.0, 4.5, 8.0, 16.0, 32.0, 1e-3, 1e6]))
        };
        fields.push(format!("\"coarsest_spacing\": {s}"));
    }
    if rng.chance(0.3) {
        let l = if rng.chance(slip + odd) {
            json_number(rng, 1.0)
        } else {
            (1 + rng.below(30)).to_string()
        };
        fields.push(format!("\"levels\": {l}"));
    }
    if rng.chance(slip * 0.1) {
        fields.push("\"extra\": 1".into());
    }
    let n = if rng.chance(slip) {
        0
    } else if rng.chance(0.1) {
        5 + rng.below(10)
    } else {
        1 + rng.below(3)
    };
    let cs: Vec<String> = (0..n)
        .map(|_| random_constraint_json(rng, skeleton, frames, slip, odd))
        .collect();
    fields.push(format!("\"constraints\": [{}]", cs.join(", ")));
    for i in (1..fields.len()).rev() {
        fields.swap(i, rng.below(i + 1));
    }
    let sep = *rng.pick(&[", ", ",\n  ", ","]);
    format!("{{{}}}", fields.join(sep))
}

fn random_constraint_json(
    rng: &mut Rng,
    skeleton: &Skeleton,
    frames: usize,
    slip: f64,
    odd: f64,
) -> String {
    let mut f: Vec<String> = Vec::new();
    let single = rng.chance(0.6);
    if !single || rng.chance(slip) {
        let a = rng.below(frames);
        let b = (a + 1 + rng.below(6)).min(frames);
        let (a, b) = if rng.chance(slip) {
            (json_frame(rng, frames, 0.5), json_frame(rng, frames, 0.5))
        } else {
            (a.to_string(), b.to_string())
        };
        f.push(format!("\"frames\": [{a}, {b}]"));
    }
    if single && !rng.chance(slip) {
        f.push(format!("\"frame\": {}", json_frame(rng, frames, slip)));
    }
    let name = &skeleton.joint(rng.below(skeleton.len())).name;
    let joint = if rng.chance(slip) {
        rng.pick(&[
            "\"NoSuchJoint\"".to_string(),
            "\"\"".to_string(),
            format!("\"{name} \""),
            format!("\"{}\"", name.to_lowercase()),
        ])
        .clone()
    } else {
        serde_json::to_string(name).unwrap_or_default()
    };
    if !rng.chance(slip * 0.2) {
        f.push(format!("\"joint\": {joint}"));
    }
    let targets = if rng.chance(slip) {
        *rng.pick(&[0, 2])
    } else {
        1
    };
    let mut orientation = false;
    for _ in 0..targets {
        match rng.below(5) {
            0 | 1 => f.push(format!("\"position\": {}", json_array(rng, 3, odd))),
            2 => {
                orientation = true;
                let o = if rng.chance(slip) {
                    match rng.below(4) {
                        0 => "{\"quat\": [0, 0, 0, 0]}".to_string(),
                        1 => format!(
                            "{{\"quat\": {}, \"euler_deg\": [0, 0, 0]}}",
                            json_array(rng, 4, odd)
                        ),
                        2 => format!(
                            "{{\"quat\": {}, \"order\": \"XYZ\"}}",
                            json_array(rng, 4, odd)
                        ),
                        _ => format!(
                            "{{\"euler_deg\": {}, \"order\": {}}}",
                            json_array(rng, 3, odd),
                            rng.pick(&["\"XX\"", "\"ZXYZ\"", "\"\"", "\"ABC\"", "\"Zxy\""])
                        ),
                    }
                } else {
                    match rng.below(3) {
                        0 => format!("{{\"euler_deg\": {}}}", json_array(rng, 3, odd)),
                        1 => format!(
                            "{{\"euler_deg\": {}, \"order\": {}}}",
                            json_array(rng, 3, odd),
                            rng.pick(&["\"ZXY\"", "\"xyz\"", "\"YXZ\"", "\"ZYX\""])
                        ),
                        _ => format!("{{\"quat\": {}}}", json_array(rng, 4, odd)),
                    }
                };
                f.push(format!("\"orientation\": {o}"));
            }
            3 => f.push(format!(
                "\"above_plane\": {{\"normal\": {}, \"distance\": {}}}",
                json_array(rng, 3, odd),
                json_number(rng, odd)
            )),
            _ => f.push(format!("\"below_height\": {}", json_number(rng, odd))),
        }
    }
    if (!orientation && rng.chance(0.3)) || rng.chance(slip) {
        f.push(format!("\"offset\": {}", json_array(rng, 3, odd)));
    }
    if rng.chance(0.3) {
        let w = if rng.chance(slip + odd) {
            json_number(rng, 1.0)
        } else {
            json_f64(10f64.powi(rng.below(13) as i32))
        };
        f.push(format!("\"weight\": {w}"));
    }
    if rng.chance(0.2) {
        f.push(format!("\"contact\": {}", rng.chance(0.5)));
    }
    if rng.chance(slip * 0.1) {
        f.push("\"color\": \"red\"".into());
    }
    for i in (1..f.len()).rev() {
        f.swap(i, rng.below(i + 1));
    }
    format!("{{{}}}", f.join(", "))
}

/// One to three random edits of JSON text: byte edits, token replacements
/// by interesting numbers and field names, deletions, duplications and
/// truncation.
pub fn mutate_json(rng: &mut Rng, text: &mut Vec<u8>) {
    let edits = 1 + rng.below(3);
    for _ in 0..edits {
        if text.is_empty() {
            text.push(b'{');
        }
        match rng.below(8) {
            k @ 0..=3 => byte_edit(rng, text, k, b"0123456789.-+eE ,:[]{}\"\\\n"),
            4 | 5 => {
                // Replace a number (a run of number characters).
                let starts: Vec<usize> = (0..text.len())
                    .filter(|&i| {
                        (text[i].is_ascii_digit() || text[i] == b'-')
                            && (i == 0 || !text[i - 1].is_ascii_alphanumeric())
                    })
                    .collect();
                if starts.is_empty() {
                    continue;
                }
                let s = *rng.pick(&starts);
                let mut e = s + 1;
                while e < text.len()
                    && matches!(text[e], b'0'..=b'9' | b'.' | b'e' | b'E' | b'-' | b'+')
                {
                    e += 1;
                }
                let with = rng.pick(JSON_NUMBERS).as_bytes().to_vec();
                text.splice(s..e, with);
            }
            6 => {
                // Replace a string (a field name or a joint name).
                let quotes: Vec<usize> = (0..text.len()).filter(|&i| text[i] == b'"').collect();
                if quotes.len() < 2 {
                    continue;
                }
                let k = rng.below(quotes.len() / 2) * 2;
                let (s, e) = (quotes[k], quotes[k + 1] + 1);
                let with = rng.pick(JSON_WORDS).as_bytes().to_vec();
                text.splice(s..e, with);
            }
            _ => {
                let at = rng.below(text.len());
                text.truncate(at);
            }
        }
    }
}

/// The BVH reader's error for `data`, or `"(accepted)"`: for failure
/// messages.
#[must_use]
pub fn read_error(data: &[u8]) -> String {
    match read_bvh(data, BVH_NAME) {
        Ok(_) => "(accepted)".into(),
        Err(e) => {
            let line = match &e {
                Error::Parse { line, .. } => *line,
                _ => 1,
            };
            format!("{e}\n{}", excerpt(data, line))
        }
    }
}
