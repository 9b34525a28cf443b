//! Mutation test of the BVH reader: real clips, cut to their first 30
//! frames, with bytes flipped, deleted and duplicated thousands of times
//! (seeded, so failures reproduce). The reader must never panic, and
//! whatever it accepts must be a consistent motion: finite values, unit
//! quaternions, the frame count the (mutated) file declares, finite FK.
#![allow(clippy::unwrap_used)] // tests may unwrap: a failure is the report

use std::panic::{AssertUnwindSafe, catch_unwind};
use std::path::Path;

use spacetime::{end_site_world, forward_kinematics, read_bvh};
use tests::mocap_clips;

/// xorshift64*: small, seeded, good enough to pick bytes.
struct Rng(u64);

impl Rng {
    fn next(&mut self) -> u64 {
        self.0 ^= self.0 >> 12;
        self.0 ^= self.0 << 25;
        self.0 ^= self.0 >> 27;
        self.0.wrapping_mul(0x2545_F491_4F6C_DD1D)
    }

    fn below(&mut self, n: usize) -> usize {
        (self.next() % n.max(1) as u64) as usize
    }
}

/// The clip's hierarchy and its first `frames` data lines, with `Frames:`
/// rewritten to match.
fn prefix(path: &Path, frames: usize) -> Vec<u8> {
    let text = std::fs::read(path).expect("the clip reads");
    let text = String::from_utf8_lossy(&text);
    let mut out = String::new();
    let mut data_lines = None;
    for line in text.split_inclusive('\n') {
        match data_lines {
            Some(n) if n >= frames => break,
            Some(n) => {
                out.push_str(line);
                data_lines = Some(n + 1);
            }
            None => {
                if line.trim_start().starts_with("Frames:") {
                    out.push_str(&format!("Frames: {frames}\n"));
                } else {
                    out.push_str(line);
                }
                if line.trim_start().starts_with("Frame Time:") {
                    data_lines = Some(0);
                }
            }
        }
    }
    out.into_bytes()
}

/// Bytes that make interesting mutations in BVH text.
const ALPHABET: &[u8] = b"0123456789.-+eE \t\r\n{}:nNaIi#xX";

fn mutate(rng: &mut Rng, text: &mut Vec<u8>) {
    let edits = 1 + rng.below(3);
    for _ in 0..edits {
        if text.is_empty() {
            text.push(b'{');
        }
        let at = rng.below(text.len());
        match rng.below(6) {
            // Flip one bit.
            0 => text[at] ^= 1 << rng.below(8),
            // Replace with an interesting byte.
            1 => text[at] = ALPHABET[rng.below(ALPHABET.len())],
            // Delete a byte or a short run.
            2 | 3 => {
                let max = if rng.below(4) == 0 { 40 } else { 2 };
                let n = 1 + rng.below(max);
                let end = (at + n).min(text.len());
                text.drain(at..end);
            }
            // Duplicate a byte or a short run.
            _ => {
                let max = if rng.below(4) == 0 { 40 } else { 2 };
                let n = 1 + rng.below(max);
                let end = (at + n).min(text.len());
                let run: Vec<u8> = text[at..end].to_vec();
                text.splice(at..at, run);
            }
        }
    }
}

/// The number after the first `Frames:` of the text, if it reads as one.
fn declared_frames(text: &[u8]) -> Option<usize> {
    let s = String::from_utf8_lossy(text);
    let i = s.find("Frames:")?;
    s[i + 7..].split_whitespace().next()?.parse().ok()
}

#[test]
fn mutated_clips_never_panic_and_accepted_ones_are_consistent() {
    let clips = mocap_clips();
    // One clip of each skeleton family (the quirks differ by family).
    let picks: Vec<&Path> = [
        "accad_", "assimp_", "bandai2_", "cmu_daz_", "cmu_max_", "cmu_mb_",
    ]
    .iter()
    .filter_map(|family| {
        clips
            .iter()
            .find(|p| p.file_name().unwrap().to_string_lossy().starts_with(family))
            .map(|p| p.as_path())
    })
    .collect();
    if picks.is_empty() {
        return;
    }
    let per_clip = 1500;
    let (mut accepted, mut rejected) = (0, 0);
    for (c, path) in picks.iter().enumerate() {
        let base = prefix(path, 30);
        assert!(
            read_bvh(&base[..], "base").is_ok(),
            "{}: the prefix parses",
            path.display()
        );
        for k in 0..per_clip {
            let seed = 0x5EED_0000 + (c * per_clip + k) as u64;
            let mut rng = Rng(seed | 1);
            let mut text = base.clone();
            mutate(&mut rng, &mut text);
            let result = catch_unwind(AssertUnwindSafe(|| read_bvh(&text[..], "mutated")));
            let Ok(result) = result else {
                panic!(
                    "reader panicked on {} mutated with seed {seed:#x}",
                    path.display()
                );
            };
            let Ok(read) = result else {
                let e = result.unwrap_err();
                let msg = e.to_string();
                assert!(
                    msg.starts_with("mutated:"),
                    "seed {seed:#x}: error without position: {msg}"
                );
                rejected += 1;
                continue;
            };
            accepted += 1;
            let (sk, m) = (&read.clip.skeleton, &read.clip.motion);
            if let Some(n) = declared_frames(&text) {
                assert_eq!(m.len(), n, "seed {seed:#x}: frame count");
            }
            assert!(m.frame_time().is_finite() && m.frame_time() > 0.0);
            for f in 0..m.len() {
                let pose = m.pose(f);
                assert!(pose.is_finite(), "seed {seed:#x} frame {f}");
                for q in &pose.rotations {
                    assert!(
                        (q.length() - 1.0).abs() < 1e-9,
                        "seed {seed:#x}: |q| = {}",
                        q.length()
                    );
                }
                let world = forward_kinematics(sk, pose, m.frame_translations(f));
                for (i, w) in world.iter().enumerate() {
                    assert!(
                        w.position_world.is_finite(),
                        "seed {seed:#x} frame {f} joint {i}"
                    );
                    assert!(end_site_world(sk, &world, i).is_none_or(|p| p.is_finite()));
                }
            }
        }
    }
    eprintln!(
        "{} mutants of {} clips: {accepted} accepted, {rejected} rejected",
        accepted + rejected,
        picks.len()
    );
}
