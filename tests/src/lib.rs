//! Shared helpers for the cross-crate integration tests in `tests/tests/`.
//!
//! The real motion-capture clips are not part of this repository. They are
//! found through `$SPACETIME_MOCAP_DIR`, else in `../shared/data/mocap/`
//! beside the project root (located from `CARGO_MANIFEST_DIR`, never the
//! working directory). Where they are missing a test prints that it was
//! skipped and why; under `CI=true` missing data is a failure. The last test
//! binary of the package (`tests/zz_data_summary.rs`) prints, past libtest's
//! capture, how many tests of the run read the clips or skipped
//! ([`data_test_summary`]).

use std::path::PathBuf;

pub mod fuzz;

/// The project README's code blocks as doc-tests: its library example must
/// keep compiling against the current API (it is `no_run`: it reads
/// `walk.bvh`).
#[cfg(doctest)]
#[doc = include_str!("../../README.md")]
pub struct ReadmeExamples;

/// Where the real clips are looked for, and what said so:
/// `$SPACETIME_MOCAP_DIR`, else `../shared/data/mocap` beside the project
/// root.
#[must_use]
pub fn mocap_location() -> (PathBuf, &'static str) {
    match std::env::var_os("SPACETIME_MOCAP_DIR") {
        Some(d) => (PathBuf::from(d), "$SPACETIME_MOCAP_DIR"),
        None => (
            PathBuf::from(env!("CARGO_MANIFEST_DIR")).join("../../shared/data/mocap"),
            "../shared/data/mocap beside the project root",
        ),
    }
}

/// Whether this is a CI run (`CI=true`), where missing data is a failure.
#[must_use]
pub fn is_ci() -> bool {
    std::env::var("CI").is_ok_and(|v| v == "true")
}

/// The folder of real BVH clips, or `None` (after printing why) when it is
/// missing outside CI. Either way the calling test is recorded for the
/// run's closing summary ([`data_test_summary`]).
///
/// # Panics
/// Under `CI=true` when the folder is missing: CI must have the data.
#[must_use]
pub fn mocap_dir() -> Option<PathBuf> {
    let (dir, source) = mocap_location();
    let found = dir.is_dir();
    required_data(dir, found, |p| {
        format!(
            "real mocap clips not found at {} ({source}); set SPACETIME_MOCAP_DIR",
            p.display()
        )
    })
}

/// `path` if `found`; else, after printing `why(path)`, `None`, or a
/// panic under `CI=true`. Either way the calling test is recorded for the
/// run's closing summary.
fn required_data(
    path: PathBuf,
    found: bool,
    why: impl FnOnce(&std::path::Path) -> String,
) -> Option<PathBuf> {
    run_record::record(found);
    if found {
        return Some(path);
    }
    let msg = why(&path);
    if is_ci() {
        panic!("{msg}: under CI=true the real-data tests must run");
    }
    eprintln!("SKIPPED: {msg}");
    None
}

/// The G1 robot model of the shared data (`$SPACETIME_ROBOTS_DIR`, else
/// `../shared/data/robots` beside the project root), or `None` (after
/// printing why) when it is missing outside CI; recorded like
/// [`mocap_dir`].
///
/// # Panics
/// Under `CI=true` when it is missing.
#[must_use]
pub fn g1_urdf() -> Option<PathBuf> {
    let (dir, source) = match std::env::var_os("SPACETIME_ROBOTS_DIR") {
        Some(d) => (PathBuf::from(d), "$SPACETIME_ROBOTS_DIR"),
        None => (
            PathBuf::from(env!("CARGO_MANIFEST_DIR")).join("../../shared/data/robots"),
            "../shared/data/robots beside the project root",
        ),
    };
    let path = dir.join("unitree_g1/g1_29dof_rev_1_0.urdf");
    let found = path.is_file();
    required_data(path, found, |p| {
        format!(
            "robot model not found at {} ({source}); set SPACETIME_ROBOTS_DIR",
            p.display()
        )
    })
}

/// The closing line of a test run about the real-data tests: how many of
/// the run's tests read the clips (or skipped for want of them) and where
/// the clips were looked for. The tests of one `cargo test` run are the
/// test processes of one cargo process; each records itself when it asks
/// for the data ([`mocap_dir`]), and this reads (then clears) the records
/// of the calling process's parent, so it counts only the tests of the run
/// it is part of, and only those that ran before it.
#[must_use]
pub fn data_test_summary() -> String {
    let (dir, source) = mocap_location();
    let (ran, skipped) = run_record::take();
    if dir.is_dir() {
        let clips = std::fs::read_dir(&dir)
            .map(|rd| {
                rd.filter_map(Result::ok)
                    .filter(|e| {
                        e.path()
                            .extension()
                            .is_some_and(|x| x.eq_ignore_ascii_case("bvh"))
                    })
                    .count()
            })
            .unwrap_or(0);
        format!(
            "real-data tests: {ran} ran on the {clips} clips in {} ({source})",
            dir.display()
        )
    } else {
        format!(
            "real-data tests: {skipped} skipped — no mocap clips in {} ({source}); \
             set SPACETIME_MOCAP_DIR to run them (under CI=true they fail instead)",
            dir.display()
        )
    }
}

/// The per-run record of the tests that asked for the real clips.
mod run_record {
    use std::collections::BTreeSet;
    use std::io::Write as _;
    use std::path::PathBuf;

    /// The record file of the current `cargo test` run (the parent process
    /// of every test binary), in the target directory beside the test
    /// executables; `None` where that is unknown.
    fn file() -> Option<PathBuf> {
        #[cfg(unix)]
        let run = std::os::unix::process::parent_id();
        #[cfg(not(unix))]
        let run = 0u32;
        let exe = std::env::current_exe().ok()?;
        // target/<profile>/deps/<test binary>
        let dir = exe.parent()?.parent()?.join("real-data-tests");
        std::fs::create_dir_all(&dir).ok()?;
        Some(dir.join(format!("run-{run}")))
    }

    /// Records the running test (its thread's name, which libtest sets to
    /// the test's path) as having found the data or not. Best effort: a
    /// record that cannot be written only makes the summary undercount.
    pub(crate) fn record(found: bool) {
        let Some(path) = file() else { return };
        let test = std::thread::current()
            .name()
            .unwrap_or("unnamed")
            .to_owned();
        let exe = std::env::current_exe()
            .ok()
            .and_then(|p| p.file_stem().map(|s| s.to_string_lossy().into_owned()))
            .unwrap_or_default();
        let line = format!("{} {exe} {test}\n", if found { "ran" } else { "skipped" });
        if let Ok(mut f) = std::fs::OpenOptions::new()
            .create(true)
            .append(true)
            .open(path)
        {
            // One short write per line: appends do not interleave.
            let _ = f.write_all(line.as_bytes());
        }
    }

    /// The number of distinct tests that ran on the data and that skipped,
    /// and clears the run's record.
    pub(crate) fn take() -> (usize, usize) {
        let Some(path) = file() else { return (0, 0) };
        let text = std::fs::read_to_string(&path).unwrap_or_default();
        let _ = std::fs::remove_file(&path);
        let mut ran = BTreeSet::new();
        let mut skipped = BTreeSet::new();
        for line in text.lines() {
            match line.split_once(' ') {
                Some(("ran", test)) => {
                    ran.insert(test);
                }
                Some(("skipped", test)) => {
                    skipped.insert(test);
                }
                _ => {}
            }
        }
        (ran.len(), skipped.len())
    }
}

/// The `spacetime` binary beside the running test executable (built by
/// `cargo test --workspace`, which builds the CLI for its own tests), or
/// `None` (after printing why) when it is not there.
///
/// # Panics
/// Under `CI=true` when the binary is missing: CI must run these tests.
#[must_use]
pub fn spacetime_binary() -> Option<PathBuf> {
    let exe = std::env::current_exe().ok()?;
    let p = exe
        .parent()?
        .parent()?
        .join(format!("spacetime{}", std::env::consts::EXE_SUFFIX));
    if p.is_file() {
        return Some(p);
    }
    let msg = format!("the spacetime binary is not built at {}", p.display());
    assert!(!std::env::var("CI").is_ok_and(|v| v == "true"), "{msg}");
    eprintln!("SKIPPED: {msg} (run cargo test --workspace)");
    None
}

/// Every `.bvh` file in the mocap folder, sorted by name (found by listing
/// the folder, not from a fixed list). Empty when the folder is missing
/// outside CI.
///
/// # Panics
/// Under `CI=true` when the folder is missing or holds no clip.
#[must_use]
pub fn mocap_clips() -> Vec<PathBuf> {
    let Some(dir) = mocap_dir() else {
        return Vec::new();
    };
    let mut clips: Vec<PathBuf> = std::fs::read_dir(&dir)
        .map(|rd| {
            rd.filter_map(Result::ok)
                .map(|e| e.path())
                .filter(|p| p.extension().is_some_and(|e| e.eq_ignore_ascii_case("bvh")))
                .collect()
        })
        .unwrap_or_default();
    clips.sort();
    assert!(
        !clips.is_empty() || !is_ci(),
        "no .bvh clip in {}",
        dir.display()
    );
    clips
}

/// A clip's file name, for messages.
#[must_use]
pub fn clip_name(path: &std::path::Path) -> String {
    path.file_name()
        .unwrap_or_default()
        .to_string_lossy()
        .into_owned()
}

/// One named clip from the mocap folder, or `None` when the folder is
/// missing outside CI.
///
/// # Panics
/// When the folder exists but the clip is not in it.
#[must_use]
pub fn mocap_clip(name: &str) -> Option<PathBuf> {
    let p = mocap_dir()?.join(name);
    assert!(
        p.is_file(),
        "clip {} missing from the mocap folder",
        p.display()
    );
    Some(p)
}

/// Deterministic pseudo-random numbers (a 64-bit LCG), for reproducible
/// perturbations in tests.
#[derive(Clone, Debug)]
pub struct Rng(pub u64);

impl Rng {
    /// The next number, uniform in `[-1, 1)`.
    pub fn next_f64(&mut self) -> f64 {
        self.0 = self
            .0
            .wrapping_mul(6364136223846793005)
            .wrapping_add(1442695040888963407);
        ((self.0 >> 11) as f64 / (1u64 << 53) as f64) * 2.0 - 1.0
    }

    /// A vector with components uniform in `[-r, r)`.
    pub fn vec3(&mut self, r: f64) -> glam::DVec3 {
        glam::DVec3::new(self.next_f64(), self.next_f64(), self.next_f64()) * r
    }

    /// The next 32 random bits (the LCG's high half; its low bits are
    /// weak).
    pub fn next_u32(&mut self) -> u32 {
        self.0 = self
            .0
            .wrapping_mul(6364136223846793005)
            .wrapping_add(1442695040888963407);
        (self.0 >> 32) as u32
    }

    /// A number uniform in `0..n` (0 when `n` is 0).
    pub fn below(&mut self, n: usize) -> usize {
        if n == 0 {
            return 0;
        }
        let wide = (u64::from(self.next_u32()) << 32) | u64::from(self.next_u32());
        ((u128::from(wide) * n as u128) >> 64) as usize
    }

    /// True with probability `p`.
    pub fn chance(&mut self, p: f64) -> bool {
        (self.next_f64() + 1.0) * 0.5 < p
    }

    /// One element of a non-empty slice.
    ///
    /// # Panics
    /// If `items` is empty.
    pub fn pick<'a, T>(&mut self, items: &'a [T]) -> &'a T {
        &items[self.below(items.len())]
    }
}

/// Reachable IK goals on a real pose: the pose perturbed randomly (root by
/// up to 2 % of `height`, every joint by up to 0.15 rad per axis), and the
/// perturbed pose's own positions of `ends` (hands then feet) as goals,
/// plus orientations for `ends[2..]` (the feet). Returns the goals and the
/// perturbed pose's world transforms.
#[must_use]
pub fn perturbed_goals(
    skeleton: &spacetime::Skeleton,
    reference: &spacetime::Pose,
    translations: &[glam::DVec3],
    ends: &[usize],
    height: f64,
    rng: &mut Rng,
) -> (
    Vec<spacetime::ik::Constraint>,
    Vec<spacetime::WorldTransform>,
) {
    use spacetime::ik::{BodyPoint, Constraint};
    let mut d = vec![rng.vec3(0.02 * height)];
    d.extend((0..skeleton.len()).map(|_| rng.vec3(0.15)));
    let target = reference.oplus(&spacetime::Displacement::new(d));
    let w = spacetime::forward_kinematics(skeleton, &target, translations);
    let mut cs = Vec::new();
    for (k, &j) in ends.iter().enumerate() {
        // Goals taken from forward kinematics are finite, so these succeed.
        if let Ok(c) = Constraint::position(BodyPoint::joint(j), w[j].position_world) {
            cs.push(c);
        }
        if k >= 2 {
            if let Ok(c) = Constraint::orientation(j, w[j].rotation_world) {
                cs.push(c);
            }
        }
    }
    (cs, w)
}

/// How far a planted foot slides over one contact, in world units: the
/// least, over the frames `k` where the foot could change its pivot from
/// the heel to the toe, of the larger of the heel's travel before `k` and
/// the toe's travel after it (each the largest distance from its own
/// position at `k`). A foot that rolls from heel to toe without sliding
/// scores 0; one that slides scores the slide. `heel[i]`, `toe[i]` are the
/// points at the contact's `i`-th frame.
#[must_use]
pub fn contact_slide(heel: &[glam::DVec3], toe: &[glam::DVec3]) -> f64 {
    (0..heel.len().min(toe.len()))
        .map(|k| {
            let h = heel[..=k]
                .iter()
                .map(|p| p.distance(heel[k]))
                .fold(0.0, f64::max);
            let t = toe[k..]
                .iter()
                .map(|p| p.distance(toe[k]))
                .fold(0.0, f64::max);
            h.max(t)
        })
        .fold(f64::INFINITY, f64::min)
}

/// What [`travel_kept`] measured on an edited clip (read back from BVH)
/// whose input keeps its root still and carries the travel on a child.
#[derive(Clone, Debug)]
pub struct TravelKept {
    /// The largest distance of the output root from where the still root
    /// should stay, % of the output's character height.
    pub root_drift_percent: f64,
    /// The largest angle of the output root's rotation from the still
    /// root's, degrees.
    pub root_turn_degrees: f64,
    /// The carrier's translation channels, first to last frame,
    /// horizontally (world units).
    pub channel_travel: f64,
    /// The carrier's world position, first to last frame, horizontally.
    pub world_travel: f64,
    /// The travel joint detected on the output ([`spacetime::TravelJoint`]).
    pub detected: String,
}

/// Writes `out` as BVH, reads it back and measures how its travel is
/// carried: the root against `still_root` (position, rotation) at every
/// frame, and the joint named `carrier` (its translation channels and its
/// world position).
///
/// # Panics
/// When `out` cannot be written or read back, or has no joint `carrier`
/// with position channels.
#[must_use]
pub fn travel_kept(
    out: &spacetime::Clip,
    still_root: (glam::DVec3, glam::DQuat),
    carrier: &str,
) -> TravelKept {
    let mut text = Vec::new();
    spacetime::write_bvh(&mut text, out).expect("write the output");
    let back = spacetime::read_bvh_str(std::str::from_utf8(&text).expect("BVH text is UTF-8"))
        .expect("read the output back")
        .clip;
    let (sk, m) = (&back.skeleton, &back.motion);
    let h = spacetime::character_height(sk, Some(m));
    let j = sk.find(carrier).expect("the carrier joint");
    let k = sk
        .translated_joints()
        .iter()
        .position(|&t| t == j)
        .expect("the carrier has position channels");
    let flat = |v: glam::DVec3| glam::DVec2::new(v.x, v.z);
    let (mut drift, mut turn) = (0.0f64, 0.0f64);
    for p in m.poses() {
        drift = drift.max(p.root_position.distance(still_root.0));
        turn = turn.max(p.rotations[0].angle_between(still_root.1).to_degrees());
    }
    let last = m.len() - 1;
    let world = |f: usize| {
        spacetime::forward_kinematics(sk, m.pose(f), m.frame_translations(f))[j].position_world
    };
    TravelKept {
        root_drift_percent: 100.0 * drift / h,
        root_turn_degrees: turn,
        channel_travel: flat(m.frame_translations(last)[k])
            .distance(flat(m.frame_translations(0)[k])),
        world_travel: flat(world(last)).distance(flat(world(0))),
        detected: sk
            .joint(spacetime::TravelJoint::detect(sk, m, h).joint())
            .name
            .clone(),
    }
}

/// A chain of `n` joints, the root with six channels, the others with
/// none, written without indentation (as the 2.8 MB file).
#[must_use]
pub fn deep_chain_bvh(n: usize) -> String {
    let mut t = String::from(
        "HIERARCHY\nROOT j0\n{\nOFFSET 0 0 0\nCHANNELS 6 Xposition Yposition Zposition Zrotation Xrotation Yrotation\n",
    );
    for i in 1..n {
        t.push_str(&format!("JOINT j{i}\n{{\nOFFSET 0 1 0\nCHANNELS 0\n"));
    }
    t.push_str("End Site\n{\nOFFSET 0 1 0\n}\n");
    t.push_str(&"}\n".repeat(n));
    t.push_str("MOTION\nFrames: 2\nFrame Time: 0.0333333\n0 0 0 0 0 0\n0 0 0 10 20 30\n");
    t
}
