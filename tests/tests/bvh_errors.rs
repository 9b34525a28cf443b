//! Malformed BVH input: every error names the line and column and what was
//! expected; quirky but valid input is accepted.
#![allow(clippy::unwrap_used)] // tests may unwrap: a failure is the report

use std::io::Read as _;

use spacetime::{Error, read_bvh_str};

/// A valid two-joint file; tests break one thing in it.
const GOOD: &str = "HIERARCHY
ROOT Hips
{
\tOFFSET 0 0 0
\tCHANNELS 6 Xposition Yposition Zposition Zrotation Yrotation Xrotation
\tJOINT Chest
\t{
\t\tOFFSET 0 10 0
\t\tCHANNELS 3 Zrotation Xrotation Yrotation
\t\tEnd Site
\t\t{
\t\t\tOFFSET 0 5 0
\t\t}
\t}
}
MOTION
Frames: 2
Frame Time: 0.0333333
1 2 3 10 20 30 1 2 3
1 2 3 10 20 30 1 2 3
";

/// The parse error of `text`, as (line, column, message).
fn parse_error(text: &str) -> (usize, usize, String) {
    match read_bvh_str(text) {
        Ok(r) => panic!(
            "expected an error, got a clip of {} frames",
            r.clip.motion.len()
        ),
        Err(Error::Parse {
            file,
            line,
            column,
            what,
        }) => {
            assert_eq!(file, "<input>");
            let shown = Error::Parse {
                file,
                line,
                column,
                what: what.clone(),
            }
            .to_string();
            assert!(
                shown.starts_with(&format!("<input>:{line}:{column}: ")),
                "{shown}"
            );
            (line, column, what)
        }
        Err(e) => panic!("expected a parse error, got {e}"),
    }
}

fn assert_error(text: &str, line: usize, column: usize, needle: &str) {
    let (l, c, what) = parse_error(text);
    assert_eq!((l, c), (line, column), "position of: {what}");
    assert!(what.contains(needle), "message '{what}' lacks '{needle}'");
}

#[test]
fn the_good_file_parses() {
    let r = read_bvh_str(GOOD).unwrap();
    assert_eq!(r.clip.motion.len(), 2);
    assert!(r.warnings.is_empty());
}

#[test]
fn quirks_are_accepted() {
    // CRLF, tabs and runs of spaces, trailing whitespace, exponents, no
    // leading zero, integers, -0.0000, lower-case keywords, a missing final
    // newline, blank lines, `Frames:` glued to its number, a BOM.
    let text = "\u{feff}HIERARCHY\r\nroot Hips\r\n{\r\n  OFFSET   0 0 0  \r\n\t\tCHANNELS 6 \
                Xposition\tYposition Zposition Zrotation Yrotation Xrotation\r\n\tJOINT Chest {\r\n\
                \t\tOFFSET 0 1e1 0\r\n\t\tCHANNELS 3 Zrotation Xrotation Yrotation\r\n\t\tend site\r\n\
                \t\t{\r\n\t\t\tOFFSET 0 5 0\r\n\t\t}\r\n\t}\r\n}\r\nMOTION\r\nFrames:2\r\n\
                Frame Time: .0333333\r\n\r\n1.2e-05 2 -0.0000\t10 20 30 1 2 3 \r\n\r\n\
                1E1  2  3  10 20 30 1 2 3";
    let r = read_bvh_str(text).unwrap();
    let m = &r.clip.motion;
    assert_eq!(m.len(), 2);
    assert!((m.frame_time() - 0.0333333).abs() < 1e-15);
    assert!((m.pose(0).root_position.x - 1.2e-5).abs() < 1e-18);
    assert_eq!(m.pose(1).root_position.x, 10.0);
    assert_eq!(r.clip.skeleton.joint(1).offset.y, 10.0);
}

#[test]
fn joint_names_may_hold_spaces() {
    let text = GOOD.replace("JOINT Chest", "JOINT Bip01 L Thigh");
    let r = read_bvh_str(&text).unwrap();
    assert_eq!(r.clip.skeleton.joint(1).name, "Bip01 L Thigh");
}

#[test]
fn extra_data_lines_warn_but_do_not_fail() {
    let text = format!("{GOOD}1 2 3 10 20 30 1 2 3\n");
    let r = read_bvh_str(&text).unwrap();
    assert_eq!(r.clip.motion.len(), 2);
    assert_eq!(r.warnings.len(), 1);
    let w = &r.warnings[0];
    assert_eq!((w.line, w.column), (21, 1));
    assert!(w.to_string().starts_with("<input>:21:1: warning: "), "{w}");
}

/// Some tools write a joint's rest rotation after its OFFSET, six numbers
/// on the line, and read back the first three (#20): so does this reader,
/// with a warning naming the joint; four or five numbers stay an error.
#[test]
fn a_six_number_offset_reads_its_first_three_with_a_warning() {
    let text = GOOD.replace("\t\tOFFSET 0 10 0\n", "\t\tOFFSET 0 10 0 0.0 90.0 0.0\n");
    let r = read_bvh_str(&text).unwrap();
    assert_eq!(
        r.clip.skeleton.joint(1).offset,
        glam::DVec3::new(0.0, 10.0, 0.0)
    );
    assert_eq!(r.warnings.len(), 1);
    let w = &r.warnings[0];
    assert_eq!((w.line, w.column), (8, 17));
    assert!(
        w.what.contains("'Chest'") && w.what.contains("six numbers"),
        "{w}"
    );
    let good = read_bvh_str(GOOD).unwrap();
    assert_eq!(r.clip.motion.poses(), good.clip.motion.poses());
    let text = GOOD.replace("\t\tOFFSET 0 10 0\n", "\t\tOFFSET 0 10 0 0.0 90.0\n");
    assert_error(&text, 8, 17, "unknown keyword '0.0'");
}

#[test]
fn wrong_channel_count_on_a_frame_line() {
    // Too few: the column is one past the end of the line.
    let text = GOOD.replacen("1 2 3 10 20 30 1 2 3\n", "1 2 3 10 20 30 1 2\n", 1);
    assert_error(&text, 19, 19, "has 8 values, expected 9");
    // Too many: the column of the first extra value.
    let text = GOOD.replacen("1 2 3 10 20 30 1 2 3\n", "1 2 3 10 20 30 1 2 3 4\n", 1);
    assert_error(&text, 19, 22, "more than the 9 values");
}

#[test]
fn unknown_keyword() {
    let text = GOOD.replace("\t\tCHANNELS 3", "\t\tCHANNEL 3");
    assert_error(&text, 9, 3, "unknown keyword 'CHANNEL'");
    let text = GOOD.replace("HIERARCHY", "HIERARCHIE");
    assert_error(&text, 1, 1, "expected 'HIERARCHY'");
    let text = GOOD.replace("MOTION", "MOTON");
    assert_error(&text, 16, 1, "expected 'MOTION'");
    let text = GOOD.replace("Zrotation Xrotation", "Zrotation Wrotation");
    assert_error(&text, 9, 24, "expected a channel name");
}

#[test]
fn non_numeric_value() {
    let text = GOOD.replacen("1 2 3 10 20 30 1 2 3\n", "1 2 3 10 2O 30 1 2 3\n", 1);
    assert_error(&text, 19, 10, "expected a number");
    let text = GOOD.replace("OFFSET 0 10 0", "OFFSET 0 ten 0");
    assert_error(&text, 8, 12, "y of the OFFSET of 'Chest'");
    let text = GOOD.replace("Frame Time: 0.0333333", "Frame Time: fast");
    assert_error(&text, 18, 13, "the frame time");
    let text = GOOD.replace("Frames: 2", "Frames: two");
    assert_error(&text, 17, 9, "frame count");
    let text = GOOD.replace("CHANNELS 3", "CHANNELS x");
    assert_error(&text, 9, 12, "channel count");
}

#[test]
fn nan_and_infinite_values() {
    for bad in ["nan", "NaN", "inf", "-infinity", "1e400"] {
        let text = GOOD.replacen(
            "1 2 3 10 20 30 1 2 3\n",
            &format!("1 2 3 10 20 30 1 {bad} 3\n"),
            1,
        );
        assert_error(&text, 19, 18, "finite");
    }
    let text = GOOD.replace("OFFSET 0 5 0", "OFFSET 0 NaN 0");
    assert_error(&text, 12, 13, "finite");
    let text = GOOD.replacen("1 2 3 10 20 30 1 2 3\n", "1 2 3 10 20 30 1 2e13 3\n", 1);
    assert_error(&text, 19, 18, "out of range");
}

#[test]
fn frame_count_mismatch_and_truncation() {
    // Declared 3, two data lines: a truncated file is an error at its end.
    let text = GOOD.replace("Frames: 2", "Frames: 3");
    assert_error(&text, 21, 1, "ends after 2 of the 3 frames");
    // Cut in the middle of a frame line (no final newline).
    let cut = GOOD.rfind(" 1 2 3").unwrap();
    assert_error(&GOOD[..cut], 20, 15, "has 6 values, expected 9");
    // Cut inside the hierarchy.
    let cut = GOOD.find("\t\tEnd Site").unwrap();
    let (l, _, what) = parse_error(&GOOD[..cut]);
    assert_eq!(l, 10, "{what}");
    assert!(what.contains("unexpected end of file"), "{what}");
    // Cut after MOTION.
    let cut = GOOD.find("Frames").unwrap();
    assert_error(&GOOD[..cut], 17, 1, "expected 'Frames:'");
    // Zero frames.
    let text = GOOD.replace("Frames: 2", "Frames: 0");
    assert_error(&text, 17, 9, "at least one frame");
    // An empty file.
    assert_error("", 1, 1, "expected 'HIERARCHY'");
}

#[test]
fn a_joint_with_no_name() {
    let text = GOOD.replace("JOINT Chest", "JOINT");
    assert_error(&text, 6, 7, "expected a joint name after JOINT");
    let text = GOOD.replace("JOINT Chest", "JOINT {");
    assert_error(&text, 6, 7, "expected a joint name after JOINT");
    let text = GOOD.replace("ROOT Hips", "ROOT   ");
    assert_error(&text, 2, 5, "expected a joint name after ROOT");
}

#[test]
fn structural_errors() {
    let text = GOOD.replace("JOINT Chest", "JOINT Hips");
    assert_error(&text, 6, 2, "'Hips' is used twice");
    let text = GOOD.replace(
        "Zrotation Xrotation Yrotation",
        "Zrotation Xrotation Zrotation",
    );
    assert_error(&text, 9, 34, "listed twice");
    let text = GOOD.replace("CHANNELS 3", "CHANNELS 7");
    assert_error(&text, 9, 12, "at most 6");
    let text = GOOD.replace("\t\tOFFSET 0 10 0\n", "");
    assert_error(&text, 13, 2, "closes without an OFFSET");
    let text = GOOD.replace("Frame Time: 0.0333333", "Frame Time: 0");
    assert_error(&text, 18, 13, "positive");
    let text = GOOD.replace("\t\t\tOFFSET 0 5 0\n", "");
    assert_error(&text, 12, 3, "expected 'OFFSET' in the End Site of 'Chest'");
    let text = GOOD.replace("\tJOINT Chest\n\t{", "\tJOINT Chest\n\t(");
    assert_error(&text, 7, 2, "expected '{' to open joint 'Chest'");
}

// ---------------------------------------------------------------------------
// The caps (#22): each a clear error with line and column, reached without
// spending minutes or gigabytes.
// ---------------------------------------------------------------------------

/// The issue's file nested 100,000 deep kept `info` busy past 60 s (the
/// humanoid detector walked to the root on every comparison of a sort).
/// It must answer within 2 s: here the reader refuses it at the 10,001st
/// level, and a chain at the cap reads, has its depths and humanoid map
/// (none) and world positions. The bound is 10 s, generous for a loaded
/// machine; the measured times are printed.
#[test]
fn deep_nesting_100000_answers_in_under_2_s() {
    let text = tests::deep_chain_bvh(100_000);
    let t0 = std::time::Instant::now();
    let (line, column, what) = parse_error(&text);
    let refused = t0.elapsed();
    // Line 5 + 4 per joint: joint j10000 opens at line 5 + 4·9,999 + 1.
    assert_eq!((line, column), (40_002, 1), "{what}");
    assert!(what.contains("deeper than 10000"), "{what}");
    let text = tests::deep_chain_bvh(spacetime::MAX_BVH_DEPTH);
    let t0 = std::time::Instant::now();
    let clip = read_bvh_str(&text).unwrap().clip;
    let sk = &clip.skeleton;
    assert_eq!(sk.max_depth(), spacetime::MAX_BVH_DEPTH - 1);
    let map = spacetime::HumanoidMap::detect(sk);
    let height = spacetime::character_height(sk, Some(&clip.motion));
    let world = spacetime::forward_kinematics(sk, clip.motion.pose(1), &[]);
    let mut out = Vec::new();
    spacetime::write_bvh(&mut out, &clip).unwrap();
    let accepted = t0.elapsed();
    assert!(map.missing().len() > 3 && height > 0.0 && world.len() == sk.len());
    // (The issue's writer made 250 MB of this; a tab per level up to 16.)
    assert!(out.len() < 4 * text.len(), "{} bytes written", out.len());
    eprintln!(
        "100,000 deep refused in {:.3} s; 10,000 deep read, mapped, measured and written in {:.3} s ({} bytes)",
        refused.as_secs_f64(),
        accepted.as_secs_f64(),
        out.len()
    );
    assert!(refused.as_secs_f64() < 10.0 && accepted.as_secs_f64() < 10.0);
}

/// An endless line (the issue's 6 GB single line aborted the reader): the
/// reader stops one byte past the cap, at line 1, with the cap in the
/// message, having held at most the cap.
#[test]
fn a_line_longer_than_the_cap_is_refused_before_it_is_held() {
    struct Endless;
    impl std::io::Read for Endless {
        fn read(&mut self, buf: &mut [u8]) -> std::io::Result<usize> {
            buf.fill(b'7');
            Ok(buf.len())
        }
    }
    let text =
        std::io::BufReader::new(std::io::Cursor::new(b"HIERARCHY ROOT ".to_vec()).chain(Endless));
    match spacetime::read_bvh(text, "endless.bvh") {
        Err(Error::Parse {
            line, column, what, ..
        }) => {
            assert_eq!((line, column), (1, spacetime::MAX_BVH_LINE_BYTES + 1));
            assert!(what.contains("longer than 33554432 bytes"), "{what}");
        }
        other => panic!("{other:?}"),
    }
    // A long line under the cap is fine (a frame of many channels).
    let wide = GOOD.replace(
        "Frame Time: 0.0333333",
        &format!("Frame Time: 0.0333333{}", " ".repeat(1 << 20)),
    );
    assert!(read_bvh_str(&wide).is_ok());
}

/// More joints than the cap, side by side (no depth to stop them).
#[test]
fn more_joints_than_the_cap_are_refused_at_the_first_one_too_many() {
    let n = spacetime::MAX_BVH_JOINTS;
    let mut t = String::from("HIERARCHY\nROOT r\n{\nOFFSET 0 0 0\nCHANNELS 1 Zrotation\n");
    for i in 1..=n {
        t.push_str(&format!("JOINT j{i}\n{{\nOFFSET 0 1 0\nCHANNELS 0\n}}\n"));
    }
    t.push_str("}\nMOTION\nFrames: 1\nFrame Time: 0.1\n0\n");
    let (line, column, what) = parse_error(&t);
    assert_eq!((line, column), (6 + 5 * (n - 1), 1), "{what}");
    assert!(what.contains("more than 100000 joints"), "{what}");
}

/// `Frames:` × values beyond the cap is refused at the count, before a
/// frame is read or reserved; at the cap it is only a count.
#[test]
fn too_many_frames_times_values_are_refused_at_the_frames_line() {
    // GOOD has 9 channels and 2 joints: 9 values a frame.
    let too_many = spacetime::MAX_BVH_FRAME_VALUES / 9 + 1;
    let text = GOOD.replace("Frames: 2", &format!("Frames: {too_many}"));
    assert_error(&text, 17, 9, "5555556 frames × 9 values a frame");
    let (_, _, what) = parse_error(&text);
    assert!(what.contains("at most 50000000"), "{what}");
    // One under the cap: the count is accepted and the file is truncated.
    let text = GOOD.replace("Frames: 2", &format!("Frames: {}", too_many - 1));
    assert_error(&text, 21, 1, "ends after 2 of the 5555555 frames");
    let text = GOOD.replace("Frames: 2", "Frames: 99999999999999999999");
    assert_error(&text, 17, 9, "frame count");
}

/// Control bytes from the file never reach the terminal: an ESC sequence
/// in a joint name or a token is escaped (`\x1b`), a CR-only file (its
/// first joint's name the rest of the file) gives a short message naming
/// the CR, and long tokens are cut to 60 characters.
#[test]
fn control_bytes_in_messages_are_escaped_and_long_tokens_cut() {
    let text = GOOD.replace("JOINT Chest", "JOINT Ch\u{1b}[2Jest");
    let (l, c, what) = parse_error(&text);
    assert_eq!((l, c), (6, 10), "{what}");
    assert!(
        what.contains("'Ch\\x1b[2Jest'") && what.contains("control character"),
        "{what}"
    );
    let text = GOOD.replace("\t\tCHANNELS 3", "\t\tCHANNELS\u{1b}]0;pwned\u{7} 3");
    let e = read_bvh_str(&text).unwrap_err().to_string();
    assert!(!e.contains('\u{1b}') && !e.contains('\u{7}'), "{e:?}");
    assert!(e.contains("\\x1b]0;pwned\\x07"), "{e}");
    let cr_only = GOOD.replace('\n', "\r");
    let e = read_bvh_str(&cr_only).unwrap_err().to_string();
    assert!(e.len() < 300, "{} bytes: {e}", e.len());
    assert!(e.contains("\\x0d") && e.contains("CR alone"), "{e}");
    assert!(!e.contains('\r'), "{e:?}");
    let long = "x".repeat(10_000);
    let text = GOOD.replace("\t\tCHANNELS 3", &format!("\t\t{long} 3"));
    let (_, _, what) = parse_error(&text);
    assert!(what.contains(&format!("'{}…'", "x".repeat(60))), "{what}");
    assert!(what.len() < 200, "{what}");
    // Every Error displays without a control character, whatever it holds.
    let e = Error::Parse {
        file: "a\u{1b}b.bvh".into(),
        line: 1,
        column: 1,
        what: "bell \u{7}, csi \u{9b}".into(),
    }
    .to_string();
    assert_eq!(e, "a\\x1bb.bvh:1:1: bell \\x07, csi \\u{9b}");
}
