//! Walking real clips over rough terrain and under doorways
//! (`apps::terrain::terrain_edit`, paper Sec. 6). Each output is written
//! as BVH, read back and checked with forward kinematics against targets
//! recomputed here; grid files and bad input are checked too.
//!
//! Every check prints the numbers it is about.
#![allow(clippy::unwrap_used)] // tests may unwrap: a failure is the report

use std::path::{Path, PathBuf};
use std::process::Command;

use glam::{DQuat, DVec3};
use spacetime::apps::terrain::{
    Doorway, GridOptions, TerrainEditInfo, TerrainEditOptions, TerrainSource, head_point,
    terrain_edit, terrain_for,
};
use spacetime::ik::{BodyPoint, HeightField};
use spacetime::{
    Clip, ContactOptions, Contacts, Foot, HumanoidMap, Skeleton, Terrain, TerrainOptions, ToePoint,
    WorldTransform, character_height, detect_contacts_with_height, forward_kinematics,
    read_bvh_file, write_bvh_file_atomic,
};

const WALKS: [&str; 3] = [
    "bandai2_walk_normal_001.bvh",
    "accad_f1_B15_walk_turn_around180.bvh",
    "cmu_mb_02_01_walk.bvh",
];

fn scratch(name: &str) -> PathBuf {
    let d = std::env::temp_dir().join(format!("spacetime-terrain-{}-{name}", std::process::id()));
    let _ = std::fs::remove_dir_all(&d);
    std::fs::create_dir_all(&d).unwrap();
    d
}

fn point(w: &[WorldTransform], p: BodyPoint) -> DVec3 {
    w[p.joint].position_world + w[p.joint].rotation_world * p.offset_local
}

fn toe(sk: &Skeleton, t: Option<ToePoint>) -> Option<BodyPoint> {
    match t? {
        ToePoint::Joint(j) => Some(BodyPoint::joint(j)),
        ToePoint::EndSite(a) => sk.joint(a).end_site.map(|e| BodyPoint::at(a, e)),
    }
}

fn fk_all(clip: &Clip) -> Vec<Vec<WorldTransform>> {
    let m = &clip.motion;
    (0..m.len())
        .map(|f| forward_kinematics(&clip.skeleton, m.pose(f), m.frame_translations(f)))
        .collect()
}

/// Writes the output, reads it back.
fn round_trip(clip: &Clip, dir: &Path, name: &str) -> Clip {
    let p = dir.join(name);
    write_bvh_file_atomic(&p, clip, true).unwrap();
    read_bvh_file(&p).unwrap().clip
}

/// What the checks found, % of height.
#[derive(Default, Debug)]
struct Found {
    target: f64,
    slide: f64,
    below: f64,
    door: f64,
    lift_range: f64,
}

/// Checks `out` (read back from BVH) against the contact targets
/// recomputed from `orig`, the terrain and the doorways of `info`.
fn check(orig: &Clip, out: &Clip, info: &TerrainEditInfo, max_tilt_deg: f64) -> Found {
    let sk = &orig.skeleton;
    let h = character_height(sk, Some(&orig.motion));
    let map = HumanoidMap::detect(sk);
    let contacts: Contacts =
        detect_contacts_with_height(sk, &orig.motion, &map, h, &ContactOptions::default()).unwrap();
    let ground = contacts.ground_toe.min(contacts.ground_heel);
    let terrain = &info.scene.terrain;
    let (wo, wn) = (fk_all(orig), fk_all(out));
    let mut f = Found::default();
    let (mut lo, mut hi) = (f64::INFINITY, f64::NEG_INFINITY);
    for foot in Foot::BOTH {
        let c = contacts.foot(foot);
        let ankle = c.heel_joint;
        let tp = toe(sk, c.toe);
        for r in &c.foot {
            let mid = (r.start + r.end - 1) / 2;
            let a = wo[mid][ankle].position_world;
            let piv = tp.map_or(a, |t| 0.5 * (a + point(&wo[mid], t)));
            let p0 = DVec3::new(piv.x, ground, piv.z);
            let y = terrain.height(p0.x, p0.z);
            let (gx, gz) = terrain.gradient(p0.x, p0.z);
            let n = DVec3::new(-gx, 1.0, -gz).normalize();
            let angle = n.y.acos().min(max_tilt_deg.to_radians());
            let axis = DVec3::Y.cross(n);
            let rot = if axis.length() < 1e-12 {
                DQuat::IDENTITY
            } else {
                DQuat::from_axis_angle(axis.normalize(), angle)
            };
            lo = lo.min(y - ground);
            hi = hi.max(y - ground);
            let s = DVec3::new(p0.x, y, p0.z);
            // Planted where the original foot was, moved onto the
            // terrain: at some frame of the contact (its anchor) the ankle
            // is on that place; and the foot does not slide more than the
            // capture did: the heel still, then the toe still
            // (`tests::contact_slide`).
            let target = |fr: usize| s + rot * (wo[fr][ankle].position_world - p0);
            let e = r
                .clone()
                .map(|fr| (wn[fr][ankle].position_world - target(fr)).length())
                .fold(f64::INFINITY, f64::min);
            f.target = f.target.max(e / h * 100.0);
            // The slide beyond the capture's own over the same contact (the
            // same measure): where the captured foot pivots or spins the
            // edit follows it, where it is still the edit holds it.
            let slide_of = |w: &[Vec<WorldTransform>]| {
                let heel: Vec<DVec3> = r.clone().map(|fr| w[fr][ankle].position_world).collect();
                match tp {
                    Some(t) => {
                        let toe: Vec<DVec3> = r.clone().map(|fr| point(&w[fr], t)).collect();
                        tests::contact_slide(&heel, &toe)
                    }
                    None => heel.iter().map(|p| p.distance(heel[0])).fold(0.0, f64::max),
                }
            };
            f.slide = f.slide.max((slide_of(&wn) - slide_of(&wo)) / h * 100.0);
        }
        // Feet above the terrain at every frame, beyond how far the
        // capture itself has them below its own floor there (a T-pose
        // frame 0, a toe flipped through the floor by a marker swap, which
        // the edit leaves as captured): heel (ankle) and toe points, each
        // less its height above the floor when planted.
        let mut pts = vec![(BodyPoint::joint(ankle), contacts.ground_heel - ground)];
        if let Some(t) = tp {
            pts.push((t, contacts.ground_toe - ground));
        }
        for (w, w0) in wn.iter().zip(&wo) {
            for (p, clear) in &pts {
                let q = point(w, *p);
                let depth = terrain.height(q.x, q.z) - (q.y - clear);
                let captured = (ground + clear - point(w0, *p).y).max(0.0);
                f.below = f.below.max((depth - captured) / h * 100.0);
            }
        }
    }
    f.lift_range = (hi - lo) / h * 100.0;
    if let Some(head) = head_point(sk, &map) {
        if !info.scene.doorways.is_empty() {
            f.door = f64::NEG_INFINITY;
        }
        for w in &wn {
            let q = point(w, head);
            for d in &info.scene.doorways {
                if d.contains(q.x, q.z, 0.0) {
                    f.door = f.door.max((q.y - d.height()) / h * 100.0);
                }
            }
        }
    }
    f
}

fn load(name: &str) -> Option<Clip> {
    Some(read_bvh_file(&tests::mocap_clip(name)?).unwrap().clip)
}

#[test]
fn walks_over_random_terrain_and_under_a_doorway() {
    let dir = scratch("random");
    let mut bad = Vec::new();
    for name in WALKS {
        let Some(clip) = load(name) else { return };
        let (sk, m) = (&clip.skeleton, &clip.motion);
        let h = character_height(sk, Some(m));
        let opts = TerrainEditOptions::default();
        let (out, report, info) = terrain_edit(&clip, &opts).unwrap();
        let back = round_trip(&out, &dir, name);
        let f = check(&clip, &back, &info, opts.max_tilt_degrees);
        eprintln!(
            "{name}: terrain only: {} levels, {:.2} s, fit {:.4}% | targets {:.3}% slide {:.3}% below {:.3}% | lifts span {:.1}% of h",
            report.levels.len(),
            report.levels.iter().map(|l| l.seconds).sum::<f64>(),
            report.final_max_error_percent(),
            f.target,
            f.slide,
            f.below,
            f.lift_range
        );
        if f.target > 1.0 || f.slide > 1.0 || f.below > 1.0 || f.lift_range < 5.0 {
            bad.push(format!("{name} (terrain): {f:?}"));
        }

        // A doorway over the middle of the walk, its ceiling 8 % of the
        // height below the head's top there (on the new ground).
        let map = HumanoidMap::detect(sk);
        let head = head_point(sk, &map).unwrap();
        let mid = m.len() / 2;
        let wmid = forward_kinematics(sk, out.motion.pose(mid), out.motion.frame_translations(mid));
        let hp = point(&wmid, head);
        let door = Doorway::new(
            hp.x - 0.25 * h,
            hp.z - 0.25 * h,
            hp.x + 0.25 * h,
            hp.z + 0.25 * h,
            hp.y - 0.08 * h,
        )
        .unwrap();
        let opts = TerrainEditOptions {
            terrain: TerrainSource::Given {
                terrain: info
                    .scene
                    .terrain
                    .translated(0.0, -info.ground, 0.0)
                    .unwrap(),
                centre: false,
            },
            doorways: vec![door],
            ..TerrainEditOptions::default()
        };
        let (out, report, info) = terrain_edit(&clip, &opts).unwrap();
        let back = round_trip(&out, &dir, &format!("door-{name}"));
        let f = check(&clip, &back, &info, opts.max_tilt_degrees);
        eprintln!(
            "{name}: with doorway ({} frames): fit {:.4}% | targets {:.3}% slide {:.3}% below {:.3}% | head's top above the ceiling by at most {:.3}% of h (negative: below)",
            info.doorway_frames,
            report.final_max_error_percent(),
            f.target,
            f.slide,
            f.below,
            f.door
        );
        if info.doorway_frames == 0
            || f.target > 1.0
            || f.slide > 1.0
            || f.below > 1.0
            || f.door > 1.0
        {
            bad.push(format!("{name} (doorway): {f:?}"));
        }
    }
    assert!(bad.is_empty(), "{}", bad.join("\n"));
}

fn write_csv_grid(path: &Path, nx: usize, nz: usize, amp: f64) {
    let mut s = String::from("# test grid\n");
    for k in 0..nz {
        let row: Vec<String> = (0..nx)
            .map(|i| {
                format!(
                    "{:.4}",
                    amp * ((i as f64 * 1.3).sin() * (k as f64 * 0.7).cos())
                )
            })
            .collect();
        s += &row.join(", ");
        s += "\n";
    }
    std::fs::write(path, s).unwrap();
}

#[test]
fn walks_over_a_csv_grid() {
    let Some(clip) = load(WALKS[0]) else { return };
    let dir = scratch("csv");
    let h = character_height(&clip.skeleton, Some(&clip.motion));
    let grid = dir.join("grid.csv");
    write_csv_grid(&grid, 30, 8, 0.3 * h);
    let terrain = Terrain::read_grid_file(&grid, &GridOptions::new(0.8 * h)).unwrap();
    assert_eq!(terrain.grid_size(), (30, 8));
    let opts = TerrainEditOptions {
        terrain: TerrainSource::Given {
            terrain,
            centre: true,
        },
        ..TerrainEditOptions::default()
    };
    let (out, report, info) = terrain_edit(&clip, &opts).unwrap();
    let back = round_trip(&out, &dir, "out.bvh");
    let f = check(&clip, &back, &info, opts.max_tilt_degrees);
    eprintln!(
        "{}: CSV grid: fit {:.4}% | targets {:.3}% slide {:.3}% below {:.3}% | lifts span {:.1}% of h",
        WALKS[0],
        report.final_max_error_percent(),
        f.target,
        f.slide,
        f.below,
        f.lift_range
    );
    assert!(
        f.target <= 1.0 && f.slide <= 1.0 && f.below <= 1.0 && f.lift_range > 3.0,
        "{f:?}"
    );
}

#[test]
fn grid_files_read_and_bad_ones_are_named() {
    let dir = scratch("grids");
    // 16-bit PGM, 3×2, maxval 1000.
    let pgm = dir.join("g.pgm");
    let mut bytes = b"P5\n# made by a test\n3 2\n1000\n".to_vec();
    for s in [0u16, 500, 1000, 250, 750, 100] {
        bytes.extend(s.to_be_bytes());
    }
    std::fs::write(&pgm, &bytes).unwrap();
    let t = Terrain::read_grid_file(&pgm, &GridOptions::new(2.0).scale(10.0).offset(1.0)).unwrap();
    assert_eq!(t.grid_size(), (3, 2));
    let want = [1.0, 6.0, 11.0, 3.5, 8.5, 2.0];
    for (a, b) in t.control_heights().iter().zip(want) {
        assert!((a - b).abs() < 1e-12, "{a} vs {b}");
    }
    // 8-bit PGM.
    let pgm8 = dir.join("g8.pgm");
    std::fs::write(&pgm8, b"P5 2 1 255 \x00\xff").unwrap();
    let t = Terrain::read_grid_file(&pgm8, &GridOptions::new(1.0)).unwrap();
    assert_eq!(t.control_heights(), &[0.0, 1.0]);

    let expect_err = |path: &Path, needles: &[&str]| {
        let e = Terrain::read_grid_file(path, &GridOptions::new(1.0))
            .unwrap_err()
            .to_string();
        for n in needles {
            assert!(
                e.contains(n),
                "error for {}: '{e}' lacks '{n}'",
                path.display()
            );
        }
        eprintln!("{e}");
    };
    expect_err(&dir.join("missing.csv"), &["missing.csv"]);
    let csv = dir.join("bad.csv");
    std::fs::write(&csv, "1, 2, 3\n4, x5, 6\n").unwrap();
    expect_err(&csv, &["bad.csv:2:4", "'x5'"]);
    std::fs::write(&csv, "1, 2, 3\n4, 5\n").unwrap();
    expect_err(&csv, &["bad.csv:2:1", "2 values"]);
    let trunc = dir.join("trunc.pgm");
    std::fs::write(&trunc, b"P5\n4 4\n65535\n\x00\x01\x02").unwrap();
    expect_err(&trunc, &["trunc.pgm:4:1", "truncated"]);
    std::fs::write(&trunc, b"P5\n4 4\n70000\n").unwrap();
    expect_err(&trunc, &["trunc.pgm:3:1", "65535"]);
    assert!(Terrain::read_grid_file(&csv, &GridOptions::new(0.0)).is_err());
}

#[test]
fn cli_bad_input_writes_nothing() {
    let Some(bin) = tests::spacetime_binary() else {
        return;
    };
    let Some(clip) = tests::mocap_clip(WALKS[0]) else {
        return;
    };
    let dir = scratch("cli");
    let out = dir.join("out.bvh");
    let scene = dir.join("scene.json");
    let run = |extra: &[&str]| {
        let o = Command::new(&bin)
            .arg("terrain")
            .arg(&clip)
            .arg("-o")
            .arg(&out)
            .args(extra)
            .output()
            .unwrap();
        (
            o.status.success(),
            String::from_utf8_lossy(&o.stderr).into_owned(),
        )
    };
    let cases: [(&[&str], &[&str]); 4] = [
        (&["--doorway", "1,2,3"], &["doorway", "5 numbers"]),
        (&["--doorway", "0,0,1,1,abc"], &["doorway", "height 'abc'"]),
        (&["--doorway", "0,0,0,1,100"], &["zero width"]),
        (
            &["--grid", "/nonexistent/heights.csv", "--cell", "10"],
            &["/nonexistent/heights.csv"],
        ),
    ];
    for (args, needles) in cases {
        let (ok, err) = run(args);
        eprintln!("{args:?}: {err}");
        assert!(!ok, "{args:?} succeeded");
        for n in needles {
            assert!(err.contains(n), "{args:?}: '{err}' lacks '{n}'");
        }
        assert!(!out.exists() && !scene.exists(), "{args:?} wrote an output");
    }
    // A good run writes the clip and the scene.
    let (ok, err) = run(&["--scene", scene.to_str().unwrap(), "--levels", "2"]);
    assert!(ok, "{err}");
    let json = std::fs::read_to_string(&scene).unwrap();
    let s = spacetime::apps::terrain::TerrainScene::from_json_str(&json, "scene.json").unwrap();
    assert!(s.terrain.grid_size().0 > 3);
    assert!(read_bvh_file(&out).is_ok());
}

/// Both feet's ankle and toe points (the contacts' heel joint and toe
/// point) at every frame of `clip`.
fn foot_points(clip: &Clip, contacts: &Contacts) -> Vec<DVec3> {
    let sk = &clip.skeleton;
    let mut out = Vec::new();
    for w in fk_all(clip) {
        for foot in Foot::BOTH {
            let c = contacts.foot(foot);
            out.push(w[c.heel_joint].position_world);
            if let Some(t) = toe(sk, c.toe) {
                out.push(point(&w, t));
            }
        }
    }
    out
}

/// How far `p` lies inside the terrain's grid of control points
/// horizontally (negative: outside), world units.
fn inside_grid(t: &Terrain, p: DVec3) -> f64 {
    let (x0, z0) = t.origin();
    let (nx, nz) = t.grid_size();
    let s = t.spacing();
    let (x1, z1) = (x0 + (nx - 1) as f64 * s, z0 + (nz - 1) as f64 * s);
    (p.x - x0).min(x1 - p.x).min(p.z - z0).min(z1 - p.z)
}

/// The random terrain covers the feet's whole travel with a character
/// height to spare, on every shared clip: every ankle and toe position of
/// every frame lies inside the grid by at least the height. The old
/// terrain, sized on the root's extent, is measured beside it: on the
/// Bandai rig, whose root stays at the origin, it missed most of the walk.
#[test]
fn terrain_covers_the_feet_whole_travel() {
    let clips = tests::mocap_clips();
    let mut bad = Vec::new();
    for path in &clips {
        let name = tests::clip_name(path);
        let clip = read_bvh_file(path).unwrap().clip;
        let (sk, m) = (&clip.skeleton, &clip.motion);
        let h = character_height(sk, Some(m));
        let map = HumanoidMap::detect(sk);
        let contacts =
            detect_contacts_with_height(sk, m, &map, h, &ContactOptions::default()).unwrap();
        let source = TerrainSource::default();
        let terrain = terrain_for(&clip, &source).unwrap();
        // The root-extent terrain of before, for comparison.
        let TerrainSource::Random {
            amplitude, seed, ..
        } = source
        else {
            unreachable!()
        };
        let ground = contacts.ground_toe.min(contacts.ground_heel);
        let (mut lo, mut hi) = (DVec3::splat(f64::INFINITY), DVec3::splat(f64::NEG_INFINITY));
        for p in m.poses() {
            lo = lo.min(p.root_position);
            hi = hi.max(p.root_position);
        }
        let old = Terrain::random(
            lo.x - h,
            hi.x + h,
            lo.z - h,
            hi.z + h,
            &TerrainOptions::for_height(h, amplitude, ground, seed),
        )
        .unwrap();
        let points = foot_points(&clip, &contacts);
        let per_frame = points.len() / m.len();
        let outside = |t: &Terrain| {
            points
                .chunks(per_frame)
                .filter(|f| f.iter().any(|&p| inside_grid(t, p) < 0.0))
                .count()
        };
        let least = points
            .iter()
            .map(|&p| inside_grid(&terrain, p))
            .fold(f64::INFINITY, f64::min);
        println!(
            "{name}: frames with a foot outside the grid: root-sized {} of {} ({:.1} %), feet-sized {}; least margin {:.2} heights",
            outside(&old),
            m.len(),
            100.0 * outside(&old) as f64 / m.len() as f64,
            outside(&terrain),
            least / h
        );
        if least < h {
            bad.push(format!("{name}: a foot is {:.3} heights inside", least / h));
        }
    }
    assert!(bad.is_empty(), "{}", bad.join("\n"));
}

/// A given terrain with `centre` is centred under the middle of the feet's
/// travel (on Bandai the root's extent is the origin alone).
#[test]
fn given_terrain_is_centred_under_the_feet() {
    let Some(clip) = load("bandai2_walk_normal_001.bvh") else {
        return;
    };
    let (sk, m) = (&clip.skeleton, &clip.motion);
    let h = character_height(sk, Some(m));
    let map = HumanoidMap::detect(sk);
    let contacts = detect_contacts_with_height(sk, m, &map, h, &ContactOptions::default()).unwrap();
    let points = foot_points(&clip, &contacts);
    let (lo, hi) = points.iter().fold(
        (DVec3::splat(f64::INFINITY), DVec3::splat(f64::NEG_INFINITY)),
        |(lo, hi), p| (lo.min(*p), hi.max(*p)),
    );
    let mid = 0.5 * (lo + hi);
    let given = Terrain::new(0.0, 0.0, h, 4, 4, vec![0.0; 16]).unwrap();
    let t = terrain_for(
        &clip,
        &TerrainSource::Given {
            terrain: given,
            centre: true,
        },
    )
    .unwrap();
    let (cx, cz) = t.grid_centre();
    println!(
        "grid centre ({cx:.2}, {cz:.2}), feet middle ({:.2}, {:.2})",
        mid.x, mid.z
    );
    assert!((cx - mid.x).abs() < 0.05 * h && (cz - mid.z).abs() < 0.05 * h);
}

/// On the Bandai walk the terrain edit keeps `joint_Root` still and the
/// walk on Hips' channels (read back from BVH), and walks over the terrain
/// of [`terrain_for`].
#[test]
fn terrain_root_motion_stays_on_the_joint_that_carried_it() {
    let Some(clip) = load("bandai2_walk_normal_001.bvh") else {
        return;
    };
    let h = character_height(&clip.skeleton, Some(&clip.motion));
    let opts = TerrainEditOptions::default();
    let (out, report, info) = terrain_edit(&clip, &opts).unwrap();
    assert_eq!(
        info.scene.terrain,
        terrain_for(&clip, &opts.terrain).unwrap()
    );
    let p0 = clip.motion.pose(0);
    let kept = tests::travel_kept(&out, (p0.root_position, p0.rotations[0]), "Hips");
    println!("{kept:?}; fit {:.4} %", report.final_max_error_percent());
    assert!(kept.root_drift_percent < 1e-4 && kept.root_turn_degrees < 1e-4);
    assert_eq!(kept.detected, "Hips");
    assert!((kept.channel_travel - kept.world_travel).abs() < 1e-6 * h);
    assert!(kept.world_travel > 900.0, "{kept:?}");
}
