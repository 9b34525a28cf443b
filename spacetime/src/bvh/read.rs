//! The BVH reader: a streaming parser from a [`BufRead`] to a [`Clip`].

use std::collections::HashSet;
use std::fs::File;
use std::io::{BufRead, BufReader};
use std::path::Path;

use glam::{DQuat, DVec3};
use quatmap::Pose;

use super::Warning;
use super::euler::axis_quat;
use super::lexer::{Lexer, Token};
use super::limits::{
    MAX_BVH_DEPTH, MAX_BVH_FRAME_VALUES, MAX_BVH_JOINTS, MIN_BVH_FRAME_TIME, too_many_values,
    values_per_frame,
};
use crate::message::shown;
use crate::skeleton::{MAX_JOINT_NAME_BYTES, is_control};
use crate::{Channel, Clip, Error, Joint, Motion, Skeleton};

/// A parsed BVH file: the clip and the warnings about input that was
/// accepted but is suspicious (for example more data lines than `Frames:`
/// declares).
#[derive(Clone, Debug, PartialEq)]
pub struct BvhRead {
    /// The skeleton and its motion.
    pub clip: Clip,
    /// Problems that did not stop the read, in file order.
    pub warnings: Vec<Warning>,
}

/// At most this many frames are reserved up front, whatever `Frames:`
/// declares (a corrupt count must not allocate gigabytes).
const MAX_RESERVED_FRAMES: usize = 1 << 16;

/// Reads a BVH clip from `reader`, streaming: one line is held at a time,
/// never the whole text. `file_name` names the input in errors and
/// warnings.
///
/// Conventions (as Blender, bvhio and pybvh): angles in degrees; a joint's
/// rotation channels compose in the order listed, intrinsically
/// (`Zrotation Xrotation Yrotation` gives `R = R_z·R_x·R_y`); a child's world
/// position is its parent's plus the parent's world rotation applied to its
/// OFFSET; the root's position channels are its absolute position (a
/// non-zero root OFFSET is not added; components without a channel, or a
/// root without position channels, keep the OFFSET's value); position
/// channels on another joint replace its OFFSET and become its per-frame
/// translation ([`Skeleton::translated_joints`]).
///
/// Whitespace of any kind separates tokens (CRLF, tabs, trailing spaces and
/// a missing final newline are fine), numbers may use exponents or omit the
/// leading zero, and keywords match case-insensitively. Data lines beyond
/// the declared `Frames:` are ignored with a [`Warning`].
///
/// # Errors
/// [`Error::Parse`] with the line, column and what was expected, for any
/// malformed input: an unknown keyword, a joint without a name, a
/// non-numeric, NaN, infinite or out-of-range value, a frame line with the
/// wrong number of values, fewer data lines than `Frames:` declares (a
/// truncated file), a frame time that is not positive or below 1e-12 s,
/// a joint name with a control character or longer than
/// [`MAX_JOINT_NAME_BYTES`] bytes; and at the caps: a line longer than
/// [`MAX_BVH_LINE_BYTES`](crate::MAX_BVH_LINE_BYTES) bytes (refused
/// before it is held), joints nested deeper than [`MAX_BVH_DEPTH`], more
/// than [`MAX_BVH_JOINTS`] joints, frames × values beyond
/// [`MAX_BVH_FRAME_VALUES`](crate::MAX_BVH_FRAME_VALUES) (refused at the
/// `Frames:` line, before any frame is read).
/// [`Error::Io`] (naming `file_name`) when reading fails.
pub fn read_bvh<R: BufRead>(reader: R, file_name: &str) -> Result<BvhRead, Error> {
    Reader {
        lex: Lexer::new(reader, file_name),
        warnings: Vec::new(),
    }
    .read()
}

/// Reads the BVH file at `path`. See [`read_bvh`].
///
/// # Errors
/// As [`read_bvh`]; [`Error::Io`] naming `path` when it cannot be opened
/// or read.
pub fn read_bvh_file(path: impl AsRef<Path>) -> Result<BvhRead, Error> {
    let path = path.as_ref();
    let file = File::open(path).map_err(|source| Error::Io {
        path: path.to_owned(),
        source,
    })?;
    read_bvh(
        BufReader::with_capacity(1 << 16, file),
        &path.display().to_string(),
    )
}

/// Reads BVH text held in memory; errors name the file `<input>`. See
/// [`read_bvh`].
///
/// # Errors
/// As [`read_bvh`].
pub fn read_bvh_str(text: &str) -> Result<BvhRead, Error> {
    read_bvh(text.as_bytes(), "<input>")
}

/// How one joint's channels turn into its pose values at each frame.
struct JointPlan {
    /// The channels, in file order.
    channels: Vec<Channel>,
    /// The value a position component has when it has no channel: the
    /// OFFSET.
    offset: DVec3,
    /// Whether the joint's translation is written to the motion (the root
    /// always, others only when they have position channels).
    translated: bool,
}

struct Reader<R> {
    lex: Lexer<R>,
    warnings: Vec<Warning>,
}

/// ASCII-case-insensitive keyword comparison.
fn is(text: &[u8], keyword: &str) -> bool {
    text.eq_ignore_ascii_case(keyword.as_bytes())
}

impl<R: BufRead> Reader<R> {
    fn read(mut self) -> Result<BvhRead, Error> {
        let skeleton = self.hierarchy()?;
        let motion = self.motion(&skeleton)?;
        Ok(BvhRead {
            clip: Clip { skeleton, motion },
            warnings: self.warnings,
        })
    }

    /// A keyword that must come next.
    fn expect_keyword(&mut self, keyword: &str, context: &str) -> Result<Token, Error> {
        let t = self.lex.expect_token(&format!("'{keyword}' {context}"))?;
        if !is(self.lex.text(t), keyword) {
            return Err(self.lex.error(
                t,
                format!(
                    "expected '{keyword}' {context}, found '{}'",
                    self.lex.show(t)
                ),
            ));
        }
        Ok(t)
    }

    /// A joint name: the rest of the keyword's line (names may hold
    /// spaces, but not end in `{`). A trailing `{` on the same line is left
    /// for the caller.
    /// Returns the name and whether a `{` followed it.
    fn joint_name(&mut self, keyword: Token, what: &str) -> Result<(String, bool), Error> {
        let missing = |lex: &Lexer<R>| {
            lex.error_at(
                keyword.line,
                keyword.column + lex.text(keyword).len(),
                format!("expected a joint name after {what}, found the end of the line"),
            )
        };
        let Some(mut tok) = self.lex.rest_of_line() else {
            return Err(missing(&self.lex));
        };
        let mut brace = false;
        if self.lex.text(tok).ends_with(b"{") {
            brace = true;
            tok = Lexer::<R>::shorten(tok, 1);
            let trimmed = self.lex.text(tok).trim_ascii_end().len();
            let cut = self.lex.text(tok).len() - trimmed;
            tok = Lexer::<R>::shorten(tok, cut);
            if Lexer::<R>::is_empty(tok) {
                return Err(missing(&self.lex));
            }
        }
        let name = std::str::from_utf8(self.lex.text(tok)).map_err(|_| {
            self.lex.error(
                tok,
                format!("the joint name '{}' is not valid UTF-8", self.lex.show(tok)),
            )
        })?;
        if name.ends_with('{') {
            // `JOINT x{ {` would name the joint `x{`, which a writer puts
            // back as `JOINT x{`: a joint `x` and its brace.
            return Err(self.lex.error(
                tok,
                format!(
                    "the joint name '{}' ends with '{{', which reads as the joint's opening brace",
                    shown(name)
                ),
            ));
        }
        if let Some((at, c)) = name.char_indices().find(|&(_, c)| is_control(c)) {
            let hint = if c == '\r' {
                " (a file whose lines end in CR alone? end them in LF or CRLF)"
            } else {
                ""
            };
            return Err(self.lex.error_at(
                tok.line,
                tok.column + at,
                format!(
                    "the joint name '{}' holds the control character {}{hint}",
                    shown(name),
                    c.escape_unicode()
                ),
            ));
        }
        if name.len() > MAX_JOINT_NAME_BYTES {
            return Err(self.lex.error(
                tok,
                format!(
                    "the joint name '{}' is {} bytes long; names are at most \
                     {MAX_JOINT_NAME_BYTES} bytes",
                    shown(name),
                    name.len()
                ),
            ));
        }
        Ok((name.to_owned(), brace))
    }

    /// Some tools write a joint's rest rotation after its OFFSET (six
    /// numbers on the line) and their own readers use the first three: so
    /// does this one, with a warning, when exactly three more numbers
    /// follow on the OFFSET's line.
    fn rest_rotation_after_offset(&mut self, joint: &str) {
        let rest = String::from_utf8_lossy(self.lex.line_bytes()).into_owned();
        let words: Vec<&str> = rest.split_ascii_whitespace().collect();
        if words.len() == 3
            && words
                .iter()
                .all(|w| w.parse::<f64>().is_ok_and(f64::is_finite))
        {
            let first = self.lex.next_in_line();
            let _ = self.lex.next_in_line();
            let _ = self.lex.next_in_line();
            if let Some(t) = first {
                self.warnings.push(Warning {
                    file: self.lex.file().to_owned(),
                    line: t.line,
                    column: t.column,
                    what: format!(
                        "the OFFSET of '{joint}' has six numbers; read the first three as the offset and ignored the rest ({})",
                        words.join(" ")
                    ),
                });
            }
        }
    }

    /// Three numbers after OFFSET.
    fn vec3(&mut self, what: &str) -> Result<DVec3, Error> {
        let mut v = [0.0; 3];
        for (k, x) in v.iter_mut().enumerate() {
            let axis = ["x", "y", "z"][k];
            let t = self
                .lex
                .expect_token(&format!("the {axis} value of {what}"))?;
            *x = self.lex.number(t, &format!("{axis} of {what}"))?;
        }
        Ok(DVec3::from_array(v))
    }

    fn open_brace(&mut self, after_name: bool, joint: &str) -> Result<(), Error> {
        if after_name {
            return Ok(());
        }
        let t = self
            .lex
            .expect_token(&format!("'{{' to open joint '{joint}'"))?;
        if self.lex.text(t) != b"{" {
            return Err(self.lex.error(
                t,
                format!(
                    "expected '{{' to open joint '{joint}', found '{}'",
                    self.lex.show(t)
                ),
            ));
        }
        Ok(())
    }

    /// The `HIERARCHY` section, up to the root's closing brace.
    fn hierarchy(&mut self) -> Result<Skeleton, Error> {
        self.expect_keyword("HIERARCHY", "at the start of the file")?;
        let root_kw = self.expect_keyword("ROOT", "after HIERARCHY")?;
        let (name, brace) = self.joint_name(root_kw, "ROOT")?;
        self.open_brace(brace, &shown(&name))?;

        let mut joints: Vec<Joint> = Vec::new();
        let mut names: HashSet<String> = HashSet::new();
        // Per open joint: (index, keyword token, has OFFSET, has CHANNELS).
        let mut stack: Vec<(usize, Token, bool, bool)> = Vec::new();
        names.insert(name.clone());
        joints.push(Joint {
            name,
            parent: None,
            offset: DVec3::ZERO,
            channels: Vec::new(),
            end_site: None,
        });
        stack.push((0, root_kw, false, false));

        while let Some(&(j, kw, has_offset, has_channels)) = stack.last() {
            let t = self.lex.expect_token(&format!(
                "OFFSET, CHANNELS, JOINT, End Site or '}}' in joint '{}'",
                shown(&joints[j].name)
            ))?;
            let text = self.lex.text(t);
            if is(text, "OFFSET") {
                if has_offset {
                    return Err(self.lex.error(
                        t,
                        format!("a second OFFSET in joint '{}'", shown(&joints[j].name)),
                    ));
                }
                let what = format!("the OFFSET of '{}'", shown(&joints[j].name));
                joints[j].offset = self.vec3(&what)?;
                self.rest_rotation_after_offset(&shown(&joints[j].name));
                if let Some(top) = stack.last_mut() {
                    top.2 = true;
                }
            } else if is(text, "CHANNELS") {
                if has_channels {
                    return Err(self.lex.error(
                        t,
                        format!(
                            "a second CHANNELS line in joint '{}'",
                            shown(&joints[j].name)
                        ),
                    ));
                }
                joints[j].channels = self.channels(&shown(&joints[j].name))?;
                if let Some(top) = stack.last_mut() {
                    top.3 = true;
                }
            } else if is(text, "JOINT") {
                if stack.len() >= MAX_BVH_DEPTH {
                    return Err(self.lex.error(
                        t,
                        format!(
                            "joints nest deeper than {MAX_BVH_DEPTH} levels here (in joint \
                             '{}', opened at line {}); a hierarchy is at most {MAX_BVH_DEPTH} \
                             deep",
                            shown(&joints[j].name),
                            kw.line
                        ),
                    ));
                }
                if joints.len() >= MAX_BVH_JOINTS {
                    return Err(self.lex.error(
                        t,
                        format!(
                            "more than {MAX_BVH_JOINTS} joints; a hierarchy has at most \
                             {MAX_BVH_JOINTS}"
                        ),
                    ));
                }
                let (name, brace) = self.joint_name(t, "JOINT")?;
                if !names.insert(name.clone()) {
                    return Err(self.lex.error(
                        t,
                        format!("the joint name '{}' is used twice", shown(&name)),
                    ));
                }
                self.open_brace(brace, &shown(&name))?;
                joints.push(Joint {
                    name,
                    parent: Some(j),
                    offset: DVec3::ZERO,
                    channels: Vec::new(),
                    end_site: None,
                });
                stack.push((joints.len() - 1, t, false, false));
            } else if is(text, "End") || is(text, "EndSite") || is(text, "End_Site") {
                self.end_site(t, &mut joints[j])?;
            } else if text == b"}" {
                if !has_offset {
                    return Err(self.lex.error(
                        t,
                        format!(
                            "joint '{}' (opened at line {}) closes without an OFFSET",
                            shown(&joints[j].name),
                            kw.line
                        ),
                    ));
                }
                if !has_channels {
                    return Err(self.lex.error(
                        t,
                        format!(
                            "joint '{}' (opened at line {}) closes without a CHANNELS line",
                            shown(&joints[j].name),
                            kw.line
                        ),
                    ));
                }
                stack.pop();
            } else {
                return Err(self.lex.error(
                    t,
                    format!(
                        "unknown keyword '{}' in joint '{}': expected OFFSET, CHANNELS, JOINT, End Site or '}}'",
                        self.lex.show(t),
                        shown(&joints[j].name)
                    ),
                ));
            }
        }
        let line = self.lex.line();
        Skeleton::new(joints).map_err(|e| self.lex.error_at(line, 1, e.to_string()))
    }

    /// `n c1 … cn` after CHANNELS.
    fn channels(&mut self, joint: &str) -> Result<Vec<Channel>, Error> {
        let t = self
            .lex
            .expect_token(&format!("the channel count of joint '{joint}'"))?;
        let n: usize = std::str::from_utf8(self.lex.text(t))
            .ok()
            .and_then(|s| s.parse().ok())
            .ok_or_else(|| {
                self.lex.error(
                    t,
                    format!(
                        "expected the channel count (0 to 6) of joint '{joint}', found '{}'",
                        self.lex.show(t)
                    ),
                )
            })?;
        if n > 6 {
            return Err(self.lex.error(
                t,
                format!("joint '{joint}' declares {n} channels; a joint has at most 6"),
            ));
        }
        let mut channels = Vec::with_capacity(n);
        for k in 0..n {
            let c = self
                .lex
                .expect_token(&format!("channel {} of {n} of joint '{joint}'", k + 1))?;
            let name = std::str::from_utf8(self.lex.text(c)).unwrap_or("");
            let Some(ch) = Channel::from_name(name) else {
                return Err(self.lex.error(
                    c,
                    format!(
                        "expected a channel name (Xposition … Zrotation), channel {} of {n} of joint '{joint}', found '{}'",
                        k + 1,
                        self.lex.show(c)
                    ),
                ));
            };
            if channels.contains(&ch) {
                return Err(self.lex.error(
                    c,
                    format!("channel {} listed twice in joint '{joint}'", ch.name()),
                ));
            }
            channels.push(ch);
        }
        Ok(channels)
    }

    /// `End Site { OFFSET x y z }`; `kw` is the `End` token.
    fn end_site(&mut self, kw: Token, joint: &mut Joint) -> Result<(), Error> {
        if is(self.lex.text(kw), "End") {
            self.expect_keyword("Site", "after 'End'")?;
        }
        if joint.end_site.is_some() {
            return Err(self.lex.error(
                kw,
                format!("a second End Site in joint '{}'", shown(&joint.name)),
            ));
        }
        let context = format!("the End Site of '{}'", shown(&joint.name));
        let t = self.lex.expect_token(&format!("'{{' to open {context}"))?;
        if self.lex.text(t) != b"{" {
            return Err(self.lex.error(
                t,
                format!(
                    "expected '{{' to open {context}, found '{}'",
                    self.lex.show(t)
                ),
            ));
        }
        self.expect_keyword("OFFSET", &format!("in {context}"))?;
        joint.end_site = Some(self.vec3(&context)?);
        let t = self.lex.expect_token(&format!("'}}' to close {context}"))?;
        if self.lex.text(t) != b"}" {
            return Err(self.lex.error(
                t,
                format!(
                    "expected '}}' to close {context}, found '{}'",
                    self.lex.show(t)
                ),
            ));
        }
        Ok(())
    }

    /// `Frames: N` and `Frame Time: t` after MOTION.
    fn motion_header(&mut self, skeleton: &Skeleton) -> Result<(usize, f64), Error> {
        self.expect_keyword("MOTION", "after the hierarchy")?;
        let t = self.lex.expect_token("'Frames:'")?;
        let text = self.lex.text(t);
        let count_tok = if is(text, "Frames:") {
            self.lex.expect_token("the frame count after 'Frames:'")?
        } else if text.len() > 7 && is(&text[..7], "Frames:") {
            Lexer::<R>::skip_prefix(t, 7)
        } else if is(text, "Frames") {
            let colon = self.lex.expect_token("':' after 'Frames'")?;
            if self.lex.text(colon) != b":" {
                return Err(self.lex.error(
                    colon,
                    format!(
                        "expected ':' after 'Frames', found '{}'",
                        self.lex.show(colon)
                    ),
                ));
            }
            self.lex.expect_token("the frame count after 'Frames:'")?
        } else {
            return Err(self.lex.error(
                t,
                format!(
                    "expected 'Frames:' after MOTION, found '{}'",
                    self.lex.show(t)
                ),
            ));
        };
        let frames: usize = std::str::from_utf8(self.lex.text(count_tok))
            .ok()
            .and_then(|s| s.parse().ok())
            .ok_or_else(|| {
                self.lex.error(
                    count_tok,
                    format!(
                        "expected the frame count (a whole number) after 'Frames:', found '{}'",
                        self.lex.show(count_tok)
                    ),
                )
            })?;
        if frames == 0 {
            return Err(self
                .lex
                .error(count_tok, "'Frames: 0': a clip needs at least one frame"));
        }
        if let Some(why) = too_many_values(frames as f64, values_per_frame(skeleton)) {
            return Err(self.lex.error(
                count_tok,
                format!(
                    "'Frames: {frames}': {why}; a clip holds at most {MAX_BVH_FRAME_VALUES} \
                     (50 million)"
                ),
            ));
        }
        self.expect_keyword("Frame", "(of 'Frame Time:')")?;
        let t = self.lex.expect_token("'Time:'")?;
        let text = self.lex.text(t);
        let time_tok = if is(text, "Time:") {
            self.lex
                .expect_token("the frame time after 'Frame Time:'")?
        } else if text.len() > 5 && is(&text[..5], "Time:") {
            Lexer::<R>::skip_prefix(t, 5)
        } else {
            return Err(self.lex.error(
                t,
                format!(
                    "expected 'Time:' after 'Frame', found '{}'",
                    self.lex.show(t)
                ),
            ));
        };
        let frame_time = self.lex.number(time_tok, "the frame time in seconds")?;
        if frame_time <= 0.0 {
            return Err(self.lex.error(
                time_tok,
                format!("the frame time must be a positive number of seconds, found {frame_time}"),
            ));
        }
        if frame_time < MIN_BVH_FRAME_TIME {
            return Err(self.lex.error(
                time_tok,
                format!(
                    "the frame time {frame_time:e} s is below {MIN_BVH_FRAME_TIME:e} s \
                     (more than 10¹² frames per second)"
                ),
            ));
        }
        if self.lex.next_in_line().is_some() {
            let line = self.lex.line();
            let col = self.lex.cursor();
            return Err(self.lex.error_at(
                line,
                col,
                "unexpected text after the frame time: frame data starts on the next line",
            ));
        }
        Ok((frames, frame_time))
    }

    /// The MOTION section: header, then `frames` data lines of
    /// `skeleton.channel_count()` values each.
    fn motion(&mut self, skeleton: &Skeleton) -> Result<Motion, Error> {
        let (frames, frame_time) = self.motion_header(skeleton)?;
        let plans: Vec<JointPlan> = skeleton
            .joints()
            .iter()
            .enumerate()
            .map(|(i, j)| JointPlan {
                channels: j.channels.clone(),
                offset: j.offset,
                translated: i == 0 || j.has_position_channels(),
            })
            .collect();
        let n_channels = skeleton.channel_count();
        let n_joints = skeleton.len();
        let n_translated = skeleton.translated_joints().len();
        let reserve = frames.min(MAX_RESERVED_FRAMES);
        let mut poses = Vec::with_capacity(reserve);
        let mut translations = Vec::with_capacity(reserve * n_translated);
        let mut values = vec![0.0_f64; n_channels];

        while poses.len() < frames {
            if !self.lex.next_line()? {
                return Err(self.lex.error_at_eof(format!(
                    "the file ends after {} of the {frames} frames that 'Frames:' declares \
                     (truncated file?)",
                    poses.len()
                )));
            }
            let mut count = 0;
            while let Some(t) = self.lex.next_in_line() {
                if count == n_channels {
                    return Err(self.lex.error(
                        t,
                        format!(
                            "frame {} has more than the {n_channels} values its channels need",
                            poses.len()
                        ),
                    ));
                }
                values[count] = self.lex.number(t, "a channel value")?;
                count += 1;
            }
            if count == 0 {
                continue; // A blank line.
            }
            if count < n_channels {
                let line = self.lex.line();
                let col = self.lex.line_bytes().len() + 1;
                let col = col.max(self.lex.cursor() + 1);
                return Err(self.lex.error_at(
                    line,
                    col,
                    format!(
                        "frame {} has {count} values, expected {n_channels} (one per channel)",
                        poses.len()
                    ),
                ));
            }
            let mut rotations = Vec::with_capacity(n_joints);
            let mut root_position = DVec3::ZERO;
            let mut v = 0;
            for (i, plan) in plans.iter().enumerate() {
                let mut q = DQuat::IDENTITY;
                let mut t = plan.offset;
                for &c in &plan.channels {
                    let x = values[v];
                    v += 1;
                    if c.is_rotation() {
                        q *= axis_quat(c.axis(), x.to_radians());
                    } else {
                        t[c.axis()] = x;
                    }
                }
                rotations.push(q);
                if i == 0 {
                    root_position = t;
                } else if plan.translated {
                    translations.push(t);
                }
            }
            poses.push(Pose::new(root_position, rotations));
        }

        // Anything after the declared frames: blank lines are fine, extra
        // data lines are ignored with a warning.
        let mut extra = 0usize;
        let mut first_extra = 0usize;
        while self.lex.next_line()? {
            if self.lex.next_in_line().is_some() {
                if extra == 0 {
                    first_extra = self.lex.line();
                }
                extra += 1;
            }
        }
        if extra > 0 {
            self.warnings.push(Warning {
                file: self.lex.file().to_owned(),
                line: first_extra,
                column: 1,
                what: format!(
                    "{extra} more non-empty line(s) after the {frames} frames that 'Frames:' \
                     declares; read {frames} frames and ignored the rest"
                ),
            });
        }

        let line = self.lex.line();
        Motion::new(skeleton, frame_time, poses, translations)
            .map_err(|e| self.lex.error_at(line.max(1), 1, e.to_string()))
    }
}
