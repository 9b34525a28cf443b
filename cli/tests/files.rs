//! The binary and the file system around it: outputs into a missing, a
//! read-only or a full folder fail with an error naming the path (exit
//! code 1, no panic, no file left behind); inputs are never modified; a
//! killed writer's temporary file is removed by the next write.
#![allow(clippy::unwrap_used)] // tests may unwrap: a failure is the report

mod common;

use std::collections::BTreeMap;
use std::path::{Path, PathBuf};
use std::time::SystemTime;

use common::{
    assert_clean_failure, assert_ok, bin, is_root, kill_after, listing, mocap_dir, run, s, scratch,
    text, tool,
};

/// The files the commands read, made in `d`.
struct Inputs {
    /// The example walk, 265 frames.
    walk: PathBuf,
    /// A 60-joint version of the example figure (a retarget target).
    target: PathBuf,
    /// A constraint file for `edit`.
    constraints: PathBuf,
    /// A folder of two clips for `--batch`.
    batch: PathBuf,
}

fn make_inputs(d: &Path) -> Inputs {
    let walk = d.join("walk.bvh");
    assert_ok(&run(&["example", "-o", s(&walk)]), "example");
    let target = d.join("target.bvh");
    assert_ok(
        &run(&[
            "example",
            "-o",
            s(&target),
            "--joints",
            "60",
            "--frames",
            "2",
        ]),
        "example --joints",
    );
    let constraints = d.join("constraints.json");
    std::fs::write(
        &constraints,
        r#"{"levels": 3, "constraints": [{"frame": 100, "joint": "Head", "below_height": 150}]}"#,
    )
    .unwrap();
    let batch = d.join("batch");
    std::fs::create_dir_all(&batch).unwrap();
    for (name, frames) in [("a.bvh", "120"), ("b.bvh", "150")] {
        let p = batch.join(name);
        assert_ok(
            &run(&["example", "-o", s(&p), "--frames", frames]),
            "example",
        );
    }
    Inputs {
        walk,
        target,
        constraints,
        batch,
    }
}

/// Every command that writes a file, writing `out` (a BVH path; the
/// scene and picture names are derived from it), as (label, arguments).
fn file_writers(i: &Inputs, out: &Path) -> Vec<(&'static str, Vec<String>)> {
    let w = s(&i.walk).to_owned();
    let o = s(out).to_owned();
    let with_ext = |ext: &str| s(&out.with_extension(ext)).to_owned();
    let v = |a: &[&str]| a.iter().map(|x| (*x).to_owned()).collect::<Vec<_>>();
    vec![
        ("example", v(&["example", "-o", &o])),
        ("convert", v(&["convert", &w, &o])),
        (
            "retarget --scale",
            v(&[
                "retarget", &w, "--scale", "legs=1.2", "--levels", "2", "-o", &o,
            ]),
        ),
        (
            "retarget --target",
            v(&[
                "retarget",
                &w,
                "--target",
                s(&i.target),
                "--levels",
                "2",
                "-o",
                &o,
            ]),
        ),
        ("terrain", v(&["terrain", &w, "--levels", "3", "-o", &o])),
        (
            "terrain --scene",
            v(&[
                "terrain",
                &w,
                "--levels",
                "3",
                "-o",
                &o,
                "--scene",
                &with_ext("json"),
            ]),
        ),
        (
            "morph",
            v(&[
                "morph",
                &w,
                "--keys",
                "legs=0:1.0,264:1.2",
                "--levels",
                "2",
                "-o",
                &o,
            ]),
        ),
        (
            "transition",
            v(&["transition", &w, &w, "--levels", "2", "-o", &o]),
        ),
        (
            "edit",
            v(&["edit", &w, "--constraints", s(&i.constraints), "-o", &o]),
        ),
        ("render", v(&["render", &w, "-o", &with_ext("png")])),
    ]
}

/// The commands that write into a folder (`-o DIR`).
fn folder_writers(i: &Inputs, out_dir: &Path) -> Vec<(&'static str, Vec<String>)> {
    let b = s(&i.batch).to_owned();
    let o = s(out_dir).to_owned();
    let v = |a: &[&str]| a.iter().map(|x| (*x).to_owned()).collect::<Vec<_>>();
    vec![
        (
            "retarget --batch",
            v(&[
                "retarget", "--batch", &b, "--scale", "legs=1.2", "--levels", "2", "-o", &o,
            ]),
        ),
        (
            "terrain --batch",
            v(&["terrain", "--batch", &b, "--levels", "3", "-o", &o]),
        ),
        ("demo", v(&["demo", "-o", &o])),
    ]
}

fn run_args(args: &[String]) -> std::process::Output {
    bin().args(args).output().unwrap()
}

#[test]
fn every_writer_succeeds_on_the_test_inputs() {
    // The failure tests below prove something only if the same commands
    // succeed where the folder is fine.
    let d = scratch("files-ok");
    let i = make_inputs(&d);
    let out_dir = d.join("out");
    std::fs::create_dir_all(&out_dir).unwrap();
    for (k, (what, args)) in file_writers(&i, &out_dir.join("x.bvh"))
        .into_iter()
        .enumerate()
    {
        // A fresh name per command (they share the derived names).
        let args: Vec<String> = args
            .iter()
            .map(|a| a.replace("x.", &format!("x{k}.")))
            .collect();
        assert_ok(&run_args(&args), what);
    }
    for (what, args) in folder_writers(&i, &out_dir.join("dir")) {
        let args: Vec<String> = args
            .iter()
            .map(|a| a.replace("/dir", &format!("/dir-{}", what.replace(' ', ""))))
            .collect();
        assert_ok(&run_args(&args), what);
    }
    assert!(!listing(&out_dir).iter().any(|n| n.ends_with(".tmp")));
    let _ = std::fs::remove_dir_all(&d);
}

#[test]
fn an_output_in_a_missing_folder_is_an_error_naming_the_path() {
    let d = scratch("files-missing");
    let i = make_inputs(&d);
    let missing = d.join("no").join("such").join("folder");
    let out = missing.join("out.bvh");
    for (what, args) in file_writers(&i, &out) {
        let o = run_args(&args);
        // The BVH (or, for render, the picture) is the first file written.
        let named = if what == "render" {
            out.with_extension("png")
        } else {
            out.clone()
        };
        assert_clean_failure(&o, what, &[s(&named), "No such file or directory"]);
        assert!(!d.join("no").exists(), "{what} created the folder");
    }
    // The folder commands create their output folder (documented), so a
    // missing one is not an error for them.
    let o = run_args(&folder_writers(&i, &missing)[0].1);
    assert_ok(&o, "retarget --batch into a new folder");
    assert_eq!(listing(&missing), vec!["a.bvh", "b.bvh"]);
    let _ = std::fs::remove_dir_all(&d);
}

/// A folder nothing can be written into, even by root: mode 555, and
/// the immutable attribute where the mode alone does not stop this
/// process (root). Undone on drop.
struct ReadOnlyDir {
    path: PathBuf,
    immutable: bool,
}

impl ReadOnlyDir {
    /// `None` (with the reason) when no way of making it read-only works.
    fn new(path: PathBuf) -> Result<Self, String> {
        use std::os::unix::fs::PermissionsExt;
        std::fs::create_dir_all(&path).unwrap();
        std::fs::set_permissions(&path, std::fs::Permissions::from_mode(0o555)).unwrap();
        let mut dir = ReadOnlyDir {
            path,
            immutable: false,
        };
        if dir.writable() {
            // Root ignores the mode; the immutable attribute stops it.
            dir.immutable = tool("chattr", &["+i", s(&dir.path)]);
            if !dir.writable() {
                return Ok(dir);
            }
            return Err(format!(
                "{} stays writable (root, and chattr +i {})",
                dir.path.display(),
                if dir.immutable {
                    "did not stop it"
                } else {
                    "failed"
                }
            ));
        }
        Ok(dir)
    }

    fn writable(&self) -> bool {
        let probe = self.path.join(".probe");
        let ok = std::fs::write(&probe, b"x").is_ok();
        let _ = std::fs::remove_file(&probe);
        ok
    }
}

impl Drop for ReadOnlyDir {
    fn drop(&mut self) {
        use std::os::unix::fs::PermissionsExt;
        if self.immutable {
            let _ = tool("chattr", &["-i", s(&self.path)]);
        }
        let _ = std::fs::set_permissions(&self.path, std::fs::Permissions::from_mode(0o755));
    }
}

#[test]
fn an_output_in_a_read_only_folder_is_an_error_naming_the_path() {
    let d = scratch("files-readonly");
    let i = make_inputs(&d);
    let ro = match ReadOnlyDir::new(d.join("read-only")) {
        Ok(r) => r,
        Err(why) => {
            eprintln!("SKIPPED: cannot make a read-only folder: {why}");
            let _ = std::fs::remove_dir_all(&d);
            return;
        }
    };
    let out = ro.path.join("out.bvh");
    for (what, args) in file_writers(&i, &out) {
        let named = if what == "render" {
            out.with_extension("png")
        } else {
            out.clone()
        };
        assert_clean_failure(&run_args(&args), what, &[s(&named), "os error"]);
        assert!(listing(&ro.path).is_empty(), "{what} left files behind");
    }
    let out_dir = ro.path.join("outdir");
    for (what, args) in folder_writers(&i, &out_dir) {
        assert_clean_failure(&run_args(&args), what, &[s(&out_dir), "os error"]);
        assert!(listing(&ro.path).is_empty(), "{what} left files behind");
    }
    drop(ro);
    let _ = std::fs::remove_dir_all(&d);
}

/// A 64 KiB tmpfs mounted for one test (root only); unmounted on drop.
struct TinyDisk {
    path: PathBuf,
}

impl TinyDisk {
    fn new(path: PathBuf) -> Result<Self, String> {
        std::fs::create_dir_all(&path).unwrap();
        let o = std::process::Command::new("mount")
            .args(["-t", "tmpfs", "-o", "size=64k", "tmpfs", s(&path)])
            .output()
            .map_err(|e| format!("mount: {e}"))?;
        if o.status.success() {
            Ok(TinyDisk { path })
        } else {
            Err(format!("mount -t tmpfs failed: {}", text(&o.stderr).trim()))
        }
    }
}

impl Drop for TinyDisk {
    fn drop(&mut self) {
        let _ = tool("umount", &[s(&self.path)]);
    }
}

#[test]
fn a_full_disk_is_an_error_naming_the_path_and_leaves_no_temporary_file() {
    let d = scratch("files-full");
    let i = make_inputs(&d);
    let disk = match TinyDisk::new(d.join("tiny")) {
        Ok(t) => t,
        Err(why) => {
            eprintln!("SKIPPED: no small file system to fill: {why}");
            let _ = std::fs::remove_dir_all(&d);
            return;
        }
    };
    let out = disk.path.join("out.bvh");
    // Every BVH output of the 265-frame walk is well over 64 KiB.
    for (what, args) in file_writers(&i, &out) {
        if what == "render" {
            continue; // a picture may fit
        }
        assert_clean_failure(
            &run_args(&args),
            what,
            &[s(&out), "No space left on device"],
        );
        assert!(listing(&disk.path).is_empty(), "{what} left files behind");
    }
    // A small output fits: the failures above were about space.
    assert_ok(
        &run(&["convert", s(&i.walk), s(&out), "--frames", "0..2"]),
        "a small convert",
    );
    assert_eq!(listing(&disk.path), vec!["out.bvh"]);
    // Replacing it with a big one fails and keeps the small one whole.
    let small = std::fs::read(&out).unwrap();
    let o = run(&["convert", s(&i.walk), s(&out), "--force"]);
    assert_clean_failure(&o, "convert --force", &[s(&out), "No space left on device"]);
    assert_eq!(std::fs::read(&out).unwrap(), small);
    assert_eq!(listing(&disk.path), vec!["out.bvh"]);
    drop(disk);
    let _ = std::fs::remove_dir_all(&d);
}

/// A character device that reports a full disk on every write: a
/// private `mknod` copy of `/dev/full` where that works (root: a
/// regression could otherwise replace the real one), else `/dev/full`
/// itself when not root.
fn full_device(d: &Path) -> Option<PathBuf> {
    let private = d.join("full");
    if tool("mknod", &[s(&private), "c", "1", "7"]) {
        return Some(private);
    }
    let real = PathBuf::from("/dev/full");
    if !is_root() && real.exists() {
        return Some(real);
    }
    eprintln!("SKIPPED: cannot make a private full device, and running as root");
    None
}

#[test]
fn a_full_device_as_output_is_an_error_and_stays_a_device() {
    use std::os::unix::fs::FileTypeExt;
    let d = scratch("files-devfull");
    let i = make_inputs(&d);
    let Some(full) = full_device(&d) else {
        return;
    };
    // A device is written to with or without --force (there is no file to
    // keep): the full one reports its full disk either way.
    for (what, args) in [
        (
            "convert without --force",
            vec!["convert", s(&i.walk), s(&full)],
        ),
        ("convert", vec!["convert", s(&i.walk), s(&full), "--force"]),
        ("example", vec!["example", "-o", s(&full), "--force"]),
    ] {
        assert_clean_failure(&run(&args), what, &[s(&full), "No space left on device"]);
        assert!(
            std::fs::metadata(&full)
                .unwrap()
                .file_type()
                .is_char_device(),
            "{what} replaced the device"
        );
    }
    if let Some(dir) = full.parent() {
        assert!(
            !listing(dir).iter().any(|n| n.ends_with(".tmp")),
            "{:?}",
            listing(dir)
        );
    }
    let _ = std::fs::remove_dir_all(&d);
}

/// Bytes, modification time and permissions of every file under `dir`.
fn snapshot(dir: &Path) -> BTreeMap<PathBuf, (Vec<u8>, SystemTime, std::fs::Permissions)> {
    let mut out = BTreeMap::new();
    let mut stack = vec![dir.to_owned()];
    while let Some(d) = stack.pop() {
        for e in std::fs::read_dir(&d).unwrap() {
            let p = e.unwrap().path();
            let m = std::fs::symlink_metadata(&p).unwrap();
            if m.is_dir() {
                stack.push(p);
            } else {
                let bytes = std::fs::read(&p).unwrap();
                out.insert(p, (bytes, m.modified().unwrap(), m.permissions()));
            }
        }
    }
    out
}

#[test]
fn inputs_are_never_modified() {
    let d = scratch("files-inputs");
    let input_dir = d.join("in");
    std::fs::create_dir_all(&input_dir).unwrap();
    let i = make_inputs(&input_dir);
    let humanoid = input_dir.join("humanoid.json");
    std::fs::write(
        &humanoid,
        r#"{"left_leg": ["LeftUpLeg", "LeftLeg", "LeftFoot", "LeftToeBase"]}"#,
    )
    .unwrap();
    let map = input_dir.join("map.json");
    std::fs::write(&map, r#"{"Hips": "Hips", "Head": "Head"}"#).unwrap();
    let grid = input_dir.join("grid.csv");
    let row = ["0.0"; 12].join(",");
    std::fs::write(&grid, [row.as_str(); 12].join("\n") + "\n").unwrap();
    // A real clip too, where the shared data is present.
    let real = mocap_dir().map(|m| {
        let p = input_dir.join("real.bvh");
        std::fs::copy(m.join("cmu_mb_02_01_walk.bvh"), &p).unwrap();
        p
    });
    let out = d.join("out");
    std::fs::create_dir_all(&out).unwrap();
    let existing = out.join("existing.bvh");
    std::fs::write(&existing, b"not a clip").unwrap();

    let before = snapshot(&input_dir);
    let w = s(&i.walk);
    let o = |name: &str| s(&out.join(name)).to_owned();
    let mut commands: Vec<(bool, Vec<String>)> = Vec::new();
    let mut add = |ok: bool, a: &[&str]| {
        commands.push((ok, a.iter().map(|x| (*x).to_owned()).collect()));
    };
    add(true, &["info", w]);
    add(true, &["info", w, "--json", "--humanoid", s(&humanoid)]);
    add(true, &["positions", w, "--frames", "0..5"]);
    add(true, &["convert", w, &o("c.bvh"), "--fps", "30"]);
    add(
        true,
        &[
            "retarget",
            w,
            "--target",
            s(&i.target),
            "--map",
            s(&map),
            "--levels",
            "2",
            "-o",
            &o("r.bvh"),
        ],
    );
    add(
        true,
        &["retarget", w, "--scale", "legs=1.2", "-o", &o("r2.bvh")],
    );
    add(
        true,
        &[
            "terrain",
            w,
            "--grid",
            s(&grid),
            "--cell",
            "60",
            "-o",
            &o("t.bvh"),
            "--scene",
            &o("t.json"),
        ],
    );
    add(
        true,
        &[
            "edit",
            w,
            "--constraints",
            s(&i.constraints),
            "-o",
            &o("e.bvh"),
        ],
    );
    add(
        true,
        &["morph", w, "--keys", "legs=0:1,264:1.1", "-o", &o("m.bvh")],
    );
    add(true, &["transition", w, w, "-o", &o("tr.bvh")]);
    add(true, &["render", w, s(&i.target), "-o", &o("p.png")]);
    let b = s(&i.batch);
    add(
        true,
        &[
            "retarget",
            "--batch",
            b,
            "--scale",
            "all=0.9",
            "-o",
            &o("rb"),
        ],
    );
    add(true, &["terrain", "--batch", b, "-o", &o("tb")]);
    // Refusals: onto an input (with --force), onto an existing output.
    add(false, &["convert", w, w, "--force"]);
    add(
        false,
        &["retarget", w, "--scale", "legs=1.2", "-o", w, "--force"],
    );
    add(
        false,
        &[
            "retarget",
            w,
            "--target",
            s(&i.target),
            "-o",
            s(&i.target),
            "--force",
        ],
    );
    add(false, &["terrain", w, "-o", w, "--force"]);
    add(
        false,
        &[
            "edit",
            w,
            "--constraints",
            s(&i.constraints),
            "-o",
            w,
            "--force",
        ],
    );
    add(
        false,
        &["morph", w, "--keys", "legs=0:1,264:1.1", "-o", w, "--force"],
    );
    add(false, &["transition", w, w, "-o", w, "--force"]);
    add(false, &["render", w, "-o", w, "--force"]);
    add(
        false,
        &[
            "retarget", "--batch", b, "--scale", "all=0.9", "-o", b, "--force",
        ],
    );
    add(false, &["terrain", "--batch", b, "-o", b, "--force"]);
    add(false, &["convert", w, s(&existing)]);
    if let Some(r) = &real {
        let r = s(r);
        add(true, &["info", r]);
        add(true, &["convert", r, &o("rc.bvh"), "--frames", "10..100"]);
        add(
            true,
            &["retarget", r, "--scale", "arms=1.1", "-o", &o("rr.bvh")],
        );
        add(true, &["terrain", r, "-o", &o("rt.bvh")]);
        add(false, &["convert", r, r, "--force"]);
    }
    for (should_succeed, args) in &commands {
        let out = run_args(args);
        let what = args.join(" ");
        if *should_succeed {
            assert_ok(&out, &what);
        } else {
            assert_eq!(out.status.code(), Some(1), "{what}: {}", text(&out.stderr));
            assert!(!text(&out.stderr).contains("panicked"), "{what}");
        }
        let after = snapshot(&input_dir);
        assert_eq!(
            after.keys().collect::<Vec<_>>(),
            before.keys().collect::<Vec<_>>(),
            "{what} added or removed files among the inputs"
        );
        for (p, (bytes, mtime, perms)) in &before {
            let (b2, m2, p2) = &after[p];
            assert!(bytes == b2, "{what} changed {}", p.display());
            assert_eq!(mtime, m2, "{what} rewrote {}", p.display());
            assert_eq!(perms, p2, "{what} changed the mode of {}", p.display());
        }
    }
    assert_eq!(std::fs::read(&existing).unwrap(), b"not a clip");
    let _ = std::fs::remove_dir_all(&d);
}

#[test]
fn the_next_write_removes_a_killed_writers_temporary_file() {
    let d = scratch("files-stale");
    let walk = d.join("walk.bvh");
    assert_ok(&run(&["example", "-o", s(&walk)]), "example");
    let out = d.join("out.bvh");
    // A temporary file of this output left by a process that is gone.
    let mut child = std::process::Command::new("true").spawn().unwrap();
    let dead = child.id();
    child.wait().unwrap();
    if !Path::new("/proc/self").exists() || Path::new(&format!("/proc/{dead}")).exists() {
        eprintln!("SKIPPED: cannot tell dead processes here (no /proc, or pid reused)");
        return;
    }
    let stale = d.join(format!(".out.bvh.{dead}.0.tmp"));
    std::fs::write(&stale, b"HIERARCHY\nROOT Hi").unwrap();
    // Another output's temporary file is not this write's business.
    let other = d.join(format!(".other.bvh.{dead}.0.tmp"));
    std::fs::write(&other, b"partial").unwrap();
    assert_ok(&run(&["convert", s(&walk), s(&out)]), "convert");
    assert!(!stale.exists(), "the stale temporary file is still there");
    assert!(other.exists());
    std::fs::remove_file(&other).unwrap();

    // The real thing: kill a writer of a big output until a kill lands
    // mid-write, then write again.
    let big = d.join("big.bvh");
    assert_ok(
        &run(&["example", "-o", s(&big), "--frames", "30000"]),
        "example --frames",
    );
    let mut left = None;
    for delay_ms in [50u64, 100, 200, 300, 400, 600, 800, 1200, 1600] {
        kill_after(&["convert", s(&big), s(&out), "--force"], delay_ms);
        left = listing(&d).into_iter().find(|n| n.ends_with(".tmp"));
        if left.is_some() {
            break;
        }
    }
    match left {
        Some(name) => {
            assert_ok(&run(&["convert", s(&walk), s(&out), "--force"]), "convert");
            assert!(
                !d.join(&name).exists(),
                "{name} survived the next successful write"
            );
        }
        None => eprintln!("note: no kill landed mid-write; the real-kill half proved nothing"),
    }
    assert!(
        !listing(&d).iter().any(|n| n.ends_with(".tmp")),
        "{:?}",
        listing(&d)
    );
    let _ = std::fs::remove_dir_all(&d);
}
