//! Human clips onto the Unitree G1 (`spacetime robot`), checked from the
//! output files with the test's own URDF forward kinematics (urdf-rs and
//! nalgebra, not the robot crate's model): joint limits on every frame,
//! planted feet on the ground and still, the fit smoother than per-frame
//! IK, CSV/JSON/NPZ/BVH carrying the same numbers, the automatic body map
//! against a hand-written one, and bad URDF files refused without an
//! output.
#![allow(missing_docs, clippy::unwrap_used, clippy::expect_used)]

use std::collections::HashMap;
use std::path::{Path, PathBuf};
use std::process::Command;

use nalgebra::{Isometry3, Point3, Translation3, UnitQuaternion, Vector3};
use spacetime::{Clip, ContactOptions, Foot, FootPointKind, HumanoidMap, LimbId, read_bvh_file};
use spacetime_robot::output::{read_csv, read_json, read_npz};
use spacetime_robot::{RetargetOptions, RobotMap, RobotModel};

/// The test's own robot: per link its parent, joint origin, type, axis,
/// limits, from the URDF text.
struct Urdf {
    links: Vec<String>,
    /// Per link, the joint to its parent.
    parent: HashMap<String, ParentJoint>,
    limits: HashMap<String, (f64, f64, f64)>,
    /// Per link, its collision spheres' lowest points (link frame).
    spheres: HashMap<String, Vec<Point3<f64>>>,
}

/// A link's joint: parent link, origin, joint name, type, axis.
type ParentJoint = (
    String,
    Isometry3<f64>,
    String,
    urdf_rs::JointType,
    Vector3<f64>,
);

impl Urdf {
    fn read(path: &Path) -> Urdf {
        let r = urdf_rs::read_file(path).unwrap();
        let mut parent = HashMap::new();
        let mut limits = HashMap::new();
        for j in &r.joints {
            let o = &j.origin;
            let rot = UnitQuaternion::from_euler_angles(o.rpy.0[0], o.rpy.0[1], o.rpy.0[2]);
            let iso =
                Isometry3::from_parts(Translation3::new(o.xyz.0[0], o.xyz.0[1], o.xyz.0[2]), rot);
            let a = j.axis.xyz.0;
            parent.insert(
                j.child.link.clone(),
                (
                    j.parent.link.clone(),
                    iso,
                    j.name.clone(),
                    j.joint_type.clone(),
                    Vector3::new(a[0], a[1], a[2]).normalize(),
                ),
            );
            if j.joint_type == urdf_rs::JointType::Revolute {
                limits.insert(
                    j.name.clone(),
                    (j.limit.lower, j.limit.upper, j.limit.velocity),
                );
            }
        }
        let mut spheres = HashMap::new();
        for l in &r.links {
            let mut v = Vec::new();
            for c in &l.collision {
                if let urdf_rs::Geometry::Sphere { radius } = c.geometry {
                    let p = c.origin.xyz.0;
                    v.push(Point3::new(p[0], p[1], p[2] - radius));
                }
            }
            spheres.insert(l.name.clone(), v);
        }
        Urdf {
            links: r.links.iter().map(|l| l.name.clone()).collect(),
            parent,
            limits,
            spheres,
        }
    }

    /// World frames of every link for a CSV row's base and joint values.
    fn fk(&self, base: Isometry3<f64>, q: &HashMap<&str, f64>) -> HashMap<String, Isometry3<f64>> {
        let mut out: HashMap<String, Isometry3<f64>> = HashMap::new();
        fn world(
            u: &Urdf,
            l: &str,
            base: &Isometry3<f64>,
            q: &HashMap<&str, f64>,
            out: &mut HashMap<String, Isometry3<f64>>,
        ) -> Isometry3<f64> {
            if let Some(w) = out.get(l) {
                return *w;
            }
            let w = match u.parent.get(l) {
                None => *base,
                Some((p, origin, joint, kind, axis)) => {
                    let pw = world(u, p, base, q, out);
                    let motion = match kind {
                        urdf_rs::JointType::Revolute | urdf_rs::JointType::Continuous => {
                            let angle = q.get(joint.as_str()).copied().unwrap_or(0.0);
                            Isometry3::from_parts(
                                Translation3::identity(),
                                UnitQuaternion::from_axis_angle(
                                    &nalgebra::Unit::new_normalize(*axis),
                                    angle,
                                ),
                            )
                        }
                        _ => Isometry3::identity(),
                    };
                    pw * origin * motion
                }
            };
            out.insert(l.to_string(), w);
            w
        }
        for l in &self.links {
            world(self, l, &base, q, &mut out);
        }
        out
    }
}

/// A CSV trajectory read by the test itself: header names, per frame the
/// base and joint values by name.
struct Trajectory {
    names: Vec<String>,
    rows: Vec<Vec<f64>>,
}

impl Trajectory {
    fn read(path: &Path) -> Trajectory {
        let text = std::fs::read_to_string(path).unwrap();
        let mut lines = text.lines();
        let names: Vec<String> = lines
            .next()
            .unwrap()
            .split(',')
            .map(str::to_string)
            .collect();
        let rows = lines
            .filter(|l| !l.is_empty())
            .map(|l| {
                l.split(',')
                    .map(|x| x.parse::<f64>().unwrap())
                    .collect::<Vec<_>>()
            })
            .collect();
        Trajectory { names, rows }
    }

    fn base(&self, f: usize) -> Isometry3<f64> {
        let r = &self.rows[f];
        Isometry3::from_parts(
            Translation3::new(r[0], r[1], r[2]),
            UnitQuaternion::from_quaternion(nalgebra::Quaternion::new(r[6], r[3], r[4], r[5])),
        )
    }

    fn joints(&self, f: usize) -> HashMap<&str, f64> {
        self.names[7..]
            .iter()
            .map(String::as_str)
            .zip(self.rows[f][7..].iter().copied())
            .collect()
    }
}

fn bin() -> Option<PathBuf> {
    tests::spacetime_binary()
}

/// The G1, the B09 walk and the binary, when all three are there.
fn g1_b09_binary() -> Option<(PathBuf, PathBuf, PathBuf)> {
    Some((
        tests::g1_urdf()?,
        tests::mocap_clip("accad_f1_B09_walk_turn_left90.bvh")?,
        bin()?,
    ))
}

fn out_dir(name: &str) -> PathBuf {
    let d = std::env::temp_dir().join(format!("spacetime-robot-{}-{name}", std::process::id()));
    std::fs::create_dir_all(&d).unwrap();
    d
}

/// `spacetime robot INPUT --urdf URDF -o OUT --force EXTRA…`, which must
/// succeed (`what` names the run if it does not).
fn robot(b: &Path, input: &Path, urdf: &Path, out: &Path, extra: &[&str], what: &str) {
    let s = Command::new(b)
        .arg("robot")
        .arg(input)
        .arg("--urdf")
        .arg(urdf)
        .arg("-o")
        .arg(out)
        .arg("--force")
        .args(extra)
        .output()
        .unwrap();
    assert!(
        s.status.success(),
        "{what}: {}",
        String::from_utf8_lossy(&s.stderr)
    );
}

/// The walking and running clips of the shared set, and the built-in example.
fn walks() -> Vec<(String, PathBuf)> {
    let mut v: Vec<(String, PathBuf)> = tests::mocap_clips()
        .into_iter()
        .filter(|p| {
            let n = tests::clip_name(p);
            n.contains("walk") || n.contains("run")
        })
        .map(|p| (tests::clip_name(&p), p))
        .collect();
    let ex = out_dir("example").join("example.bvh");
    if let Some(b) = bin() {
        let s = Command::new(b)
            .args(["example", "-o"])
            .arg(&ex)
            .arg("--force")
            .output()
            .unwrap();
        assert!(s.status.success(), "{}", String::from_utf8_lossy(&s.stderr));
        v.push(("built-in example".into(), ex));
    }
    v
}

struct Measured {
    clip: String,
    csv: PathBuf,
    per_frame: PathBuf,
    source: Clip,
}

/// Every walk retargeted by the command (fit and per-frame), once.
fn measured() -> Option<&'static [Measured]> {
    static ALL: std::sync::OnceLock<Option<Vec<Measured>>> = std::sync::OnceLock::new();
    ALL.get_or_init(|| {
        let urdf = tests::g1_urdf()?;
        tests::mocap_dir()?;
        let b = bin()?;
        let dir = out_dir("walks");
        let mut out = Vec::new();
        for (name, path) in walks() {
            let csv = dir.join(format!("{name}.csv"));
            let pf = dir.join(format!("{name}.pf.csv"));
            for (o, extra) in [(&csv, &[][..]), (&pf, &["--per-frame"][..])] {
                robot(&b, &path, &urdf, o, extra, &name);
            }
            out.push(Measured {
                clip: name,
                csv,
                per_frame: pf,
                source: read_bvh_file(&path).unwrap().clip,
            });
        }
        Some(out)
    })
    .as_deref()
}

/// Asserts that no frame of the trajectory at `path` (`fps` frames per
/// second) is outside a URDF position limit or moves a joint faster than
/// its velocity limit, by the test's own reading of the URDF.
fn assert_within_limits(u: &Urdf, path: &Path, fps: f64, clip: &str) {
    let t = Trajectory::read(path);
    assert_eq!(t.names.len(), 7 + u.limits.len(), "{clip}");
    for f in 0..t.rows.len() {
        for (j, (name, x)) in t.names[7..].iter().zip(&t.rows[f][7..]).enumerate() {
            let (lo, hi, v) = u.limits[name.as_str()];
            assert!(
                *x >= lo && *x <= hi,
                "{clip} frame {f}: {name} = {x} outside [{lo}, {hi}]"
            );
            if f > 0 {
                let speed = (x - t.rows[f - 1][7 + j]).abs() * fps;
                assert!(
                    speed <= v * (1.0 + 1e-9),
                    "{clip} frame {f}: {name} at {speed} rad/s > {v}"
                );
            }
        }
    }
}

#[test]
fn no_output_frame_exceeds_a_urdf_position_or_velocity_limit() {
    let (Some(all), Some(urdf)) = (measured(), tests::g1_urdf()) else {
        return;
    };
    let u = Urdf::read(&urdf);
    for m in all {
        for path in [&m.csv, &m.per_frame] {
            assert_within_limits(&u, path, m.source.motion.fps(), &m.clip);
        }
    }
}

/// `spacetime robot` on the clip at `path` (read as `source`) resampled
/// to `fps` (`--fps`), its CSV in `dir`: the fit, as [`Measured`] (its
/// per-frame trajectory the same file).
fn robot_at_fps(
    b: &Path,
    (path, source): (&Path, &Clip),
    urdf: &Path,
    dir: &Path,
    fps: f64,
) -> Measured {
    let name = path
        .file_name()
        .map_or_else(String::new, |n| n.to_string_lossy().into_owned());
    let csv = dir.join(format!("{name}.{fps}.csv"));
    robot(b, path, urdf, &csv, &["--fps", &fps.to_string()], &name);
    Measured {
        clip: name,
        csv: csv.clone(),
        per_frame: csv,
        source: source.resample(fps).unwrap(),
    }
}

/// Resampled to 50 or 60 fps (`--fps`, the rates robot controllers run
/// at), `cmu_max_131_01`'s right knee flexes faster than its velocity
/// limit for three frames; the velocity pass cut it and left the foot
/// low: 1.12 cm under the ground at 50 fps, 0.85 at 60. The legs are now
/// lifted again where the pass cut a joint and a sole is under, inside
/// both limits: no frame breaks a limit and no sole is 0.5 cm under.
#[test]
fn a_knee_cut_to_its_velocity_limit_leaves_no_foot_under_the_ground() {
    let (Some(urdf), Some(b)) = (tests::g1_urdf(), bin()) else {
        return;
    };
    let name = "cmu_max_131_01_start_walk_stop.bvh";
    let Some(path) = tests::mocap_clip(name) else {
        return;
    };
    let u = Urdf::read(&urdf);
    let dir = out_dir("velocity");
    let source = read_bvh_file(&path).unwrap().clip;
    for fps in [50.0, 60.0] {
        let m = robot_at_fps(&b, (&path, &source), &urdf, &dir, fps);
        assert_within_limits(&u, &m.csv, fps, name);
        let (_, below, _, _) = feet(&m, &u, &m.csv);
        eprintln!("{name} at {fps} fps: deepest {below:.2} cm below the ground");
        assert!(
            below < 0.5,
            "{name} at {fps} fps: {below:.2} cm below the ground"
        );
    }
}

/// Per human foot contact where heel and ball are both planted (the foot
/// flat): the robot foot's contact points (its collision spheres'
/// bottoms), by the test's FK, stay put and on the ground: the largest
/// slide, depth below the ground and float, cm. And the held slide: per
/// contact, the horizontal extent of the robot's heel points (its
/// rearmost spheres) over the frames the human heel is planted and of its
/// toe points (the frontmost) over the frames the human ball is.
fn feet(m: &Measured, u: &Urdf, path: &Path) -> FeetMeasures {
    let t = Trajectory::read(path);
    let sk = &m.source.skeleton;
    let hmap = HumanoidMap::detect(sk);
    let h = spacetime::character_height(sk, Some(&m.source.motion));
    let contacts = spacetime::detect_contacts_with_height(
        sk,
        &m.source.motion,
        &hmap,
        h,
        &ContactOptions::default(),
    )
    .unwrap();
    let worlds: Vec<_> = (0..t.rows.len())
        .map(|f| u.fk(t.base(f), &t.joints(f)))
        .collect();
    let (mut slide, mut below, mut float, mut held) = (0.0_f64, 0.0_f64, 0.0_f64, 0.0_f64);
    for (foot, link) in [
        (Foot::Left, "left_ankle_roll_link"),
        (Foot::Right, "right_ankle_roll_link"),
    ] {
        let fc = contacts.foot(foot);
        let planted =
            |k: FootPointKind, f: usize| fc.points.iter().any(|p| p.kind == k && p.is_planted(f));
        // The front of the foot: the ball, or the tip on a rig without toes.
        let toe = if fc.points.iter().any(|p| p.kind == FootPointKind::Ball) {
            FootPointKind::Ball
        } else {
            FootPointKind::Tip
        };
        let pts = &u.spheres[link];
        for (f, w) in worlds.iter().enumerate() {
            let low = pts
                .iter()
                .map(|p| (w[link] * p).z)
                .fold(f64::INFINITY, f64::min);
            below = below.max(-100.0 * low);
            if planted(FootPointKind::Heel, f) && planted(toe, f) {
                float = float.max(100.0 * low);
            }
        }
        for r in &fc.foot {
            let flat: Vec<usize> = (r.start..r.end.min(t.rows.len()))
                .filter(|&f| planted(FootPointKind::Heel, f) && planted(toe, f))
                .collect();
            for p in pts {
                let xy: Vec<(f64, f64)> = flat
                    .iter()
                    .map(|&f| {
                        let w = worlds[f][link] * p;
                        (w.x, w.y)
                    })
                    .collect();
                if xy.len() > 1 {
                    let ext = |g: fn(&(f64, f64)) -> f64| {
                        let v: Vec<f64> = xy.iter().map(g).collect();
                        v.iter().copied().fold(f64::NEG_INFINITY, f64::max)
                            - v.iter().copied().fold(f64::INFINITY, f64::min)
                    };
                    slide = slide.max(100.0 * ext(|p| p.0).hypot(ext(|p| p.1)));
                }
            }
            // The rearmost and frontmost spheres (within 1 cm along the
            // foot link's x, the G1's forward), each over its own point's
            // planted frames.
            let xs = || pts.iter().map(|p| p.x);
            let (lo, hi) = (
                xs().fold(f64::INFINITY, f64::min),
                xs().fold(f64::NEG_INFINITY, f64::max),
            );
            for (kind, back) in [(FootPointKind::Heel, true), (toe, false)] {
                let frames: Vec<usize> = (r.start..r.end.min(t.rows.len()))
                    .filter(|&f| planted(kind, f))
                    .collect();
                for p in pts.iter().filter(|p| {
                    if back {
                        p.x <= lo + 0.01
                    } else {
                        p.x >= hi - 0.01
                    }
                }) {
                    let (mut a, mut b) = ([f64::INFINITY; 2], [f64::NEG_INFINITY; 2]);
                    for &f in &frames {
                        let w = worlds[f][link] * p;
                        a = [a[0].min(w.x), a[1].min(w.y)];
                        b = [b[0].max(w.x), b[1].max(w.y)];
                    }
                    if frames.len() > 1 {
                        held = held.max(100.0 * (b[0] - a[0]).hypot(b[1] - a[1]));
                    }
                }
            }
        }
    }
    (slide, below, float, held)
}

/// [`feet`]'s measures: slide, below, float and held slide, cm.
type FeetMeasures = (f64, f64, f64, f64);

/// Every walk's fitted trajectory with its [`feet`] measures (`None`
/// where the data is missing and the tests skip).
fn walks_feet() -> Option<Vec<(&'static Measured, FeetMeasures)>> {
    let (Some(all), Some(urdf)) = (measured(), tests::g1_urdf()) else {
        return None;
    };
    let u = Urdf::read(&urdf);
    Some(all.iter().map(|m| (m, feet(m, &u, &m.csv))).collect())
}

#[test]
fn planted_feet_stay_on_the_ground_and_still() {
    let Some(all) = walks_feet() else { return };
    for (m, (slide, below, float, held)) in all {
        eprintln!(
            "{}: flat-foot slide {slide:.2} cm, deepest {below:.2} cm below, float {float:.2} cm, held points slide {held:.2} cm",
            m.clip
        );
        // The issue's 0.5 cm below the ground on every walk (1.12 cm on
        // `cmu_mb_02_01_walk` and 0.77 on C20 before the finish re-solved
        // a frame whose sole went under without the foot's turn;
        // `cmu_max_131_01`'s kneel 0.76, then 0.53 cm, until the finish
        // moved the base where a held foot's leg cannot reach: 0.28).
        assert!(slide < 0.5, "{}: a flat foot slid {slide:.2} cm", m.clip);
        assert!(below < 0.5, "{}: {below:.2} cm below the ground", m.clip);
        assert!(float < 1.0, "{}: a flat foot floats {float:.2} cm", m.clip);
    }
}

/// `cmu_max_131_01` kneels on its left knee over a foot the G1's ankle
/// cannot keep flat under so low a shank (its pitch and roll at their
/// limits): the held foot was left where the leg could put it, its heel
/// 2–2.5 cm off its anchor for half a second, and its heel and toe slid
/// 1.52 cm over their planted frames (1.25 cm by the bench's measure, a
/// held point 2.65 cm off its anchor). The finish now moves the base
/// where a held foot stays off its anchors that long. On every walk the
/// robot's heel points stay within 1 cm over the frames the human heel
/// is planted, and its toe points over the frames the ball is (the
/// issue's planted-foot slide; the kneel 0.70 cm). With the base left
/// where the levels put it (`RetargetOptions::reach_seconds` off) the
/// kneel slides as before.
#[test]
fn a_kneeling_leg_keeps_its_foot_where_it_was_planted() {
    let Some(all) = walks_feet() else { return };
    for &(m, (_, _, _, held)) in &all {
        assert!(
            held < 1.0,
            "{}: a held foot point slid {held:.2} cm",
            m.clip
        );
    }
    let (Some(urdf), Some(m)) = (
        tests::g1_urdf(),
        all.iter()
            .map(|(m, _)| *m)
            .find(|m| m.clip.starts_with("cmu_max_131_01")),
    ) else {
        panic!("the kneel clip is one of the walks");
    };
    let model = RobotModel::from_urdf_file(&urdf).unwrap();
    let map = RobotMap::detect(&model).unwrap();
    let opts = RetargetOptions {
        reach_seconds: None,
        ..RetargetOptions::default()
    };
    let (motion, _) = spacetime_robot::retarget(&m.source, &model, &map, &opts).unwrap();
    let csv = out_dir("reach").join("kneel_without_reach.csv");
    std::fs::write(&csv, spacetime_robot::output::to_csv(&motion)).unwrap();
    let (_, _, _, held) = feet(m, &Urdf::read(&urdf), &csv);
    assert!(
        held > 1.0,
        "without the base's move the kneel slid {held:.2} cm"
    );
}

/// Joint angular acceleration `(q(f+1) − 2q(f) + q(f−1))·fps²`, its 99th
/// percentile over all joints and frames.
fn jitter_p99(path: &Path, fps: f64) -> f64 {
    let t = Trajectory::read(path);
    let mut a: Vec<f64> = Vec::new();
    for f in 1..t.rows.len().saturating_sub(1) {
        for j in 7..t.names.len() {
            a.push(((t.rows[f + 1][j] - 2.0 * t.rows[f][j] + t.rows[f - 1][j]) * fps * fps).abs());
        }
    }
    a.sort_by(f64::total_cmp);
    a[(a.len() * 99 / 100).min(a.len() - 1)]
}

#[test]
fn the_fit_is_smoother_than_per_frame_ik_on_every_walk() {
    let Some(all) = measured() else { return };
    for m in all {
        let fps = m.source.motion.fps();
        let (fit, pf) = (jitter_p99(&m.csv, fps), jitter_p99(&m.per_frame, fps));
        eprintln!(
            "{}: jitter p99 {fit:.0} rad/s² against per-frame {pf:.0} ({:.2}x)",
            m.clip,
            fit / pf
        );
        // The issue's aim: at most half the per-frame baseline's.
        assert!(
            fit < 0.5 * pf,
            "{}: p99 {fit:.0} vs per-frame {pf:.0}",
            m.clip
        );
    }
}

/// The share of frames, fit and per-frame, where a bent robot knee points
/// away from the human's (more than a right angle apart), and the worst
/// clip and frame: the human's hip, knee and ankle by the library's FK in
/// the robot's axes (directions only, so no scale), the robot's by the
/// test's own.
fn knees_turned_away(m: &Measured, u: &Urdf, path: &Path) -> (usize, usize, Option<usize>) {
    let t = Trajectory::read(path);
    let sk = &m.source.skeleton;
    let hmap = HumanoidMap::detect(sk);
    let c = |p: glam::DVec3| Vector3::new(p.z, p.x, p.y);
    let bend = |hip: Vector3<f64>, knee: Vector3<f64>, ankle: Vector3<f64>| {
        let axis = (ankle - hip).normalize();
        let off = knee - hip;
        // The knee's offset from the hip–ankle line, over the thigh's
        // length: 0 straight, about the sine of half the bend.
        let n = off - axis * off.dot(&axis);
        (n.norm() / off.norm().max(1e-9), n)
    };
    let n = t.rows.len();
    let legs = [(LimbId::LeftLeg, "left"), (LimbId::RightLeg, "right")];
    let human: Vec<[(f64, Vector3<f64>); 2]> = (0..n)
        .map(|f| {
            let hw = spacetime::forward_kinematics(
                sk,
                m.source.motion.pose(f),
                m.source.motion.frame_translations(f),
            );
            legs.map(|(id, _)| {
                let l = hmap.limb(id).unwrap();
                let at = |j: usize| c(hw[j].position_world);
                bend(at(l.upper()), at(l.middle()), at(l.lower()))
            })
        })
        .collect();
    let (mut away, mut bent, mut first) = (0, 0, None);
    for f in 1..n.saturating_sub(1) {
        let w = u.fk(t.base(f), &t.joints(f));
        for (k, (_, side)) in legs.iter().enumerate() {
            let p = |link: &str| w[&format!("{side}_{link}")].translation.vector;
            let (rb, rn) = bend(p("hip_pitch_link"), p("knee_link"), p("ankle_roll_link"));
            // Both bent by more than about 25°, the human's on the frames
            // either side too (a capture's one-frame glitch, which the fit
            // rightly smooths away, is not a pose to follow).
            let held = (f - 1..=f + 1).all(|g| human[g][k].0 > 0.2);
            if held && rb > 0.2 {
                bent += 1;
                if rn.dot(&human[f][k].1) < 0.0 {
                    away += 1;
                    first.get_or_insert(f);
                }
            }
        }
    }
    (away, bent, first)
}

#[test]
fn the_robot_knees_bend_the_way_the_human_knees_do() {
    let (Some(all), Some(urdf)) = (measured(), tests::g1_urdf()) else {
        return;
    };
    let u = Urdf::read(&urdf);
    let mut wrong = Vec::new();
    for m in all {
        for (what, path) in [("fit", &m.csv), ("per-frame", &m.per_frame)] {
            let (away, bent, first) = knees_turned_away(m, &u, path);
            eprintln!(
                "{} ({what}): {away} of {bent} bent knees turned away from the human's (first at {first:?})",
                m.clip
            );
            // Every walk bends its knees (the check is not empty).
            assert!(bent > 20, "{} ({what}): {bent} bent-knee frames", m.clip);
            // A leg that follows a toe-off's toe round past the vertical
            // turns at its hip yaw limit and bends its knee backwards.
            if away > 0 {
                wrong.push(format!(
                    "{} ({what}): {away} of {bent}, first at frame {first:?}",
                    m.clip
                ));
            }
        }
    }
    assert!(
        wrong.is_empty(),
        "bent knees pointing away from the human's: {wrong:?}"
    );
}

/// The built-in walk with its left foot pointed down past the vertical
/// for a few frames of one swing (a toe-off's toe turned under, as the
/// Bandai and ACCAD runs do), written to `path`: the frames changed.
fn walk_with_a_toe_turned_under(path: &Path) -> std::ops::Range<usize> {
    let clip = spacetime::example_walk();
    let sk = &clip.skeleton;
    let m = &clip.motion;
    let hmap = HumanoidMap::detect(sk);
    let h = spacetime::character_height(sk, Some(m));
    let contacts =
        spacetime::detect_contacts_with_height(sk, m, &hmap, h, &ContactOptions::default())
            .unwrap();
    let leg = hmap.limb(LimbId::LeftLeg).unwrap();
    let (knee, ankle) = (leg.middle(), leg.lower());
    let ball = contacts
        .foot(Foot::Left)
        .points
        .iter()
        .find(|p| p.kind == FootPointKind::Ball)
        .unwrap()
        .point;
    // A fifth of a second from the first toe-off of the left foot on.
    let n = m.len();
    let off = (1..n)
        .find(|&f| contacts.is_planted(Foot::Left, f - 1) && !contacts.is_planted(Foot::Left, f))
        .unwrap();
    let frames = off..(off + (0.2 * m.fps()) as usize).min(n);
    let mut poses = m.poses().to_vec();
    for f in frames.clone() {
        let w = spacetime::forward_kinematics(sk, m.pose(f), m.frame_translations(f));
        let b = &w[ball.joint];
        let d = b.position_world + b.rotation_world * ball.offset_local - w[ankle].position_world;
        let lateral = glam::DVec3::Y.cross(d).normalize();
        // A bump to 150° toe-down: past the vertical in the middle frames.
        let i = (f - frames.start) as f64 / (frames.len() - 1) as f64;
        let angle = 150f64.to_radians() * (std::f64::consts::PI * i).sin().powi(2);
        let turn = [angle, -angle]
            .into_iter()
            .map(|a| glam::DQuat::from_axis_angle(lateral, a))
            .min_by(|r, s| (*r * d).y.total_cmp(&(*s * d).y))
            .unwrap();
        let parent = w[knee].rotation_world;
        let local = &mut poses[f].rotations[ankle];
        *local = (parent.conjugate() * turn * parent * *local).normalize();
    }
    let edited = Clip {
        skeleton: sk.clone(),
        motion: m.with_poses(sk, poses).unwrap(),
    };
    spacetime::write_bvh_file_atomic(path, &edited, true).unwrap();
    frames
}

#[test]
fn a_toe_pointing_down_past_the_vertical_does_not_turn_the_leg_round() {
    let (Some(urdf), Some(b)) = (tests::g1_urdf(), bin()) else {
        return;
    };
    let dir = out_dir("toe-under");
    let bvh = dir.join("walk.bvh");
    let frames = walk_with_a_toe_turned_under(&bvh);
    let csv = dir.join("walk.csv");
    robot(&b, &bvh, &urdf, &csv, &[], "toe under");
    let t = Trajectory::read(&csv);
    let yaw = t
        .names
        .iter()
        .position(|n| n == "left_hip_yaw_joint")
        .unwrap();
    let worst = (0..t.rows.len())
        .map(|f| t.rows[f][yaw].abs())
        .fold(0.0, f64::max);
    eprintln!("toe under at frames {frames:?}: left hip yaw at most {worst:.2} rad");
    // The walk itself turns the hip by a few tenths; following the toe's
    // half-turned heading took it to the joint's limit (2.76 rad).
    assert!(worst < 1.0, "the left hip turned {worst:.2} rad");
    let m = Measured {
        clip: "toe under".into(),
        csv: csv.clone(),
        per_frame: csv.clone(),
        source: read_bvh_file(&bvh).unwrap().clip,
    };
    let (away, bent, first) = knees_turned_away(&m, &Urdf::read(&urdf), &csv);
    assert!(
        away == 0,
        "{away} of {bent} bent knees point away, first at {first:?}"
    );
}

#[test]
fn csv_json_npz_and_bvh_carry_the_same_motion() {
    let (Some(urdf), Some(clip)) = (
        tests::g1_urdf(),
        tests::mocap_clip("accad_f1_B09_walk_turn_left90.bvh"),
    ) else {
        return;
    };
    let Some(b) = bin() else { return };
    let dir = out_dir("formats");
    for ext in ["csv", "json", "npz", "bvh"] {
        robot(&b, &clip, &urdf, &dir.join(format!("m.{ext}")), &[], ext);
    }
    let fps = read_bvh_file(&clip).unwrap().clip.motion.fps();
    let csv = read_csv(
        &std::fs::read_to_string(dir.join("m.csv")).unwrap(),
        fps,
        Path::new("m.csv"),
    )
    .unwrap();
    let json = read_json(
        &std::fs::read_to_string(dir.join("m.json")).unwrap(),
        Path::new("m.json"),
    )
    .unwrap();
    let npz = read_npz(
        &std::fs::read(dir.join("m.npz")).unwrap(),
        Path::new("m.npz"),
    )
    .unwrap();
    assert_eq!(csv.q, json.q);
    assert_eq!(csv.base, json.base);
    assert_eq!(json, npz);
    // The NPZ is a zip of .npy arrays, as numpy.savez writes it.
    let z = zip::ZipArchive::new(std::fs::File::open(dir.join("m.npz")).unwrap()).unwrap();
    let mut names: Vec<&str> = z.file_names().collect();
    names.sort_unstable();
    assert_eq!(
        names,
        [
            "dof_pos.npy",
            "fps.npy",
            "joint_names.npy",
            "root_pos.npy",
            "root_rot.npy"
        ]
    );
    // The BVH's link frames, by spacetime's FK, are the URDF's (Y up, cm).
    let u = Urdf::read(&urdf);
    let t = Trajectory::read(&dir.join("m.csv"));
    let bvh = read_bvh_file(dir.join("m.bvh")).unwrap().clip;
    for f in [0, t.rows.len() / 2, t.rows.len() - 1] {
        let w = u.fk(t.base(f), &t.joints(f));
        let fk = spacetime::forward_kinematics(
            &bvh.skeleton,
            bvh.motion.pose(f),
            bvh.motion.frame_translations(f),
        );
        for (i, j) in bvh.skeleton.joints().iter().enumerate() {
            let p = w[&j.name].translation.vector;
            let want = glam::DVec3::new(p.y, p.z, p.x) * 100.0;
            // The BVH text keeps 6 decimals of a centimetre.
            assert!(
                fk[i].position_world.distance(want) < 1e-3,
                "frame {f} {}: {} vs {want}",
                j.name,
                fk[i].position_world
            );
        }
    }
}

#[test]
fn the_automatic_map_of_the_g1_is_the_hand_written_one() {
    let Some(urdf) = tests::g1_urdf() else { return };
    let model = RobotModel::from_urdf_file(&urdf).unwrap();
    let hand = r#"{
        "pelvis": "pelvis", "torso": "torso_link", "head": "d435_link",
        "left_leg": {"upper": "left_hip_pitch_link", "middle": "left_knee_link", "lower": "left_ankle_roll_link"},
        "right_leg": {"upper": "right_hip_pitch_link", "middle": "right_knee_link", "lower": "right_ankle_roll_link"},
        "left_arm": {"upper": "left_shoulder_pitch_link", "middle": "left_elbow_link", "lower": "left_wrist_yaw_link"},
        "right_arm": {"upper": "right_shoulder_pitch_link", "middle": "right_elbow_link", "lower": "right_wrist_yaw_link"}
    }"#;
    assert_eq!(
        RobotMap::detect(&model).unwrap(),
        RobotMap::from_json(hand, &model).unwrap()
    );
    // A map naming a link the robot lacks, or a limb out of order, is refused.
    let e = RobotMap::from_json(&hand.replace("left_knee_link", "left_knee"), &model)
        .unwrap_err()
        .to_string();
    assert!(
        e.contains("left_leg.middle") && e.contains("'left_knee'"),
        "{e}"
    );
    let e = RobotMap::from_json(
        &hand.replace(
            r#""upper": "left_hip_pitch_link""#,
            r#""upper": "left_ankle_roll_link""#,
        ),
        &model,
    )
    .unwrap_err()
    .to_string();
    assert!(e.contains("not one chain"), "{e}");
}

/// Nothing in the map or the retarget may hang on the G1's names, joint
/// order or its limbs' places in the file: the same robot with every link
/// and joint renamed and the joints listed in reverse maps to the same
/// links and retargets to the same motion.
#[test]
fn renamed_and_reordered_g1_gives_the_same_map_and_motion() {
    let (Some(urdf), Some(clip)) = (
        tests::g1_urdf(),
        tests::mocap_clip("accad_f1_B09_walk_turn_left90.bvh"),
    ) else {
        return;
    };
    let mut text = std::fs::read_to_string(&urdf).unwrap();
    // Without its comments (one holds a commented-out joint).
    while let Some(a) = text.find("<!--") {
        let b = text[a..].find("-->").unwrap() + a + 3;
        text.replace_range(a..b, "");
    }
    let original = RobotModel::from_urdf_str(&text).unwrap();
    let mut renamed = text.clone();
    let mut names: Vec<String> = original.links().iter().map(|l| l.name.clone()).collect();
    names.extend(original.links().iter().filter_map(|l| l.joint_name.clone()));
    names.sort_by_key(|n| std::cmp::Reverse(n.len()));
    for (i, n) in names.iter().enumerate() {
        renamed = renamed.replace(&format!("\"{n}\""), &format!("\"part{i}\""));
    }
    // The joint elements in reverse order.
    let start = renamed.find("<joint").unwrap();
    let end = renamed.rfind("</joint>").unwrap() + "</joint>".len();
    let (head, body, tail) = (&renamed[..start], &renamed[start..end], &renamed[end..]);
    let mut parts: Vec<&str> = body.split_inclusive("</joint>").collect();
    parts.reverse();
    let renamed = format!("{head}{}{tail}", parts.concat());
    let model = RobotModel::from_urdf_str(&renamed).unwrap();
    let rename = |n: &str| format!("part{}", names.iter().position(|x| x == n).unwrap());
    let (a, b) = (
        RobotMap::detect(&original).unwrap(),
        RobotMap::detect(&model).unwrap(),
    );
    assert_eq!(
        a.to_json(&original)
            .replace(|c: char| c.is_whitespace(), ""),
        {
            let mut j = b.to_json(&model);
            for (i, n) in names.iter().enumerate().rev() {
                j = j.replace(&format!("\"part{i}\""), &format!("\"{n}\""));
            }
            j.replace(|c: char| c.is_whitespace(), "")
        }
    );
    let source = read_bvh_file(&clip).unwrap().clip;
    let opts = RetargetOptions::default();
    let (ma, _) = spacetime_robot::retarget(&source, &original, &a, &opts).unwrap();
    let (mb, _) = spacetime_robot::retarget(&source, &model, &b, &opts).unwrap();
    // Same joints by name (the order differs), same values to rounding.
    for (j, name) in ma.joint_names.iter().enumerate() {
        let k = mb
            .joint_names
            .iter()
            .position(|x| *x == rename(name))
            .unwrap();
        for f in 0..ma.len() {
            assert!(
                (ma.q[f][j] - mb.q[f][k]).abs() < 1e-6,
                "{name} frame {f}: {} vs {}",
                ma.q[f][j],
                mb.q[f][k]
            );
        }
    }
}

#[test]
fn bad_urdf_files_are_refused_naming_the_element_and_nothing_is_written() {
    let Some((urdf, clip, b)) = g1_b09_binary() else {
        return;
    };
    let text = std::fs::read_to_string(&urdf).unwrap();
    let dir = out_dir("bad");
    let cases = [
        ("missing link", text.replace("<parent link=\"left_hip_pitch_link\"/>", "<parent link=\"left_hip_link\"/>"), "joint 'left_hip_roll_joint'"),
        ("loop", text.replace("</robot>", "<joint name=\"back\" type=\"fixed\"><parent link=\"left_ankle_roll_link\"/><child link=\"pelvis\"/></joint></robot>"), "loop"),
        ("lower above upper", text.replacen("lower=\"-2.5307\" upper=\"2.8798\"", "lower=\"2.8798\" upper=\"-2.5307\"", 1), "joint 'left_hip_pitch_joint'"),
        ("not a number", text.replacen("lower=\"-2.5307\"", "lower=\"-2.5307rad\"", 1), "of joint 'left_hip_pitch_joint'"),
        ("not XML", "this is not a robot\n".to_string(), "not a readable URDF"),
        ("cut short", text[..text.len() / 2].to_string(), "line"),
    ];
    for (what, body, expect) in cases {
        let bad = dir.join("bad.urdf");
        std::fs::write(&bad, body).unwrap();
        let out = dir.join("out.csv");
        let _ = std::fs::remove_file(&out);
        let s = Command::new(&b)
            .arg("robot")
            .arg(&clip)
            .arg("--urdf")
            .arg(&bad)
            .arg("-o")
            .arg(&out)
            .output()
            .unwrap();
        let err = String::from_utf8_lossy(&s.stderr);
        assert!(!s.status.success(), "{what}: accepted");
        assert!(err.contains(expect), "{what}: {err}");
        assert!(!err.contains("panicked"), "{what}: {err}");
        assert!(!out.exists(), "{what}: wrote an output");
    }
}

/// `--render` draws the robot over the human clip: a PNG whose robot
/// (the BVH of its link frames placed back into the clip) stands where the
/// human does: at every frame the robot's feet (ankle links) are within a
/// tenth of the human's height of the human's ankles, in the clip's units.
#[test]
fn the_robot_is_drawn_where_the_human_walks() {
    let Some((urdf, clip, b)) = g1_b09_binary() else {
        return;
    };
    let dir = out_dir("render");
    let png = dir.join("robot.png");
    let _ = std::fs::remove_file(&png);
    let run = |extra: &[&str]| {
        Command::new(&b)
            .arg("robot")
            .arg(&clip)
            .arg("--urdf")
            .arg(&urdf)
            .arg("-o")
            .arg(dir.join("m.csv"))
            .arg("--render")
            .arg(&png)
            .args(extra)
            .output()
            .unwrap()
    };
    let s = run(&["--force"]);
    assert!(s.status.success(), "{}", String::from_utf8_lossy(&s.stderr));
    let bytes = std::fs::read(&png).unwrap();
    assert!(bytes.starts_with(b"\x89PNG\r\n\x1a\n") && bytes.len() > 10_000);
    // Without --force an existing drawing is kept.
    let s = run(&[]);
    assert!(!s.status.success());
    assert_eq!(std::fs::read(&png).unwrap(), bytes);
    // The placement: robot ankles near the human ankles, in the clip.
    let source = read_bvh_file(&clip).unwrap().clip;
    let model = RobotModel::from_urdf_file(&urdf).unwrap();
    let map = RobotMap::detect(&model).unwrap();
    let opts = RetargetOptions::default();
    let (motion, report) = spacetime_robot::retarget(&source, &model, &map, &opts).unwrap();
    let placed =
        spacetime_robot::output::to_bvh_placed(&model, &motion, &report.placement_in_clip())
            .unwrap();
    let hmap = HumanoidMap::detect(&source.skeleton);
    let h = spacetime::character_height(&source.skeleton, Some(&source.motion));
    for f in (0..motion.len()).step_by(10) {
        let hw = spacetime::forward_kinematics(
            &source.skeleton,
            source.motion.pose(f),
            source.motion.frame_translations(f),
        );
        let rw = spacetime::forward_kinematics(
            &placed.skeleton,
            placed.motion.pose(f),
            placed.motion.frame_translations(f),
        );
        for (limb, link) in [
            (spacetime::LimbId::LeftLeg, "left_ankle_roll_link"),
            (spacetime::LimbId::RightLeg, "right_ankle_roll_link"),
        ] {
            let human = hw[hmap.limb(limb).unwrap().lower()].position_world;
            let i = placed
                .skeleton
                .joints()
                .iter()
                .position(|j| j.name == link)
                .unwrap();
            let d = rw[i].position_world.distance(human);
            assert!(
                d < 0.1 * h,
                "frame {f} {link}: {d} from the human ankle (height {h})"
            );
        }
    }
}

/// The clips that are not walks or runs (boxing, dances, a ladder, jumps,
/// a pick-up, a raised hand; rigs without toe joints among them), fitted
/// by the command: inside the URDF limits, and no flat foot sliding or
/// sinking far. The DAZ rig, which has no toe joint, slid its feet 87 cm
/// when the robot's toe followed a ball it does not have; it now follows
/// the foot's tip.
#[test]
fn every_other_clip_keeps_the_robot_in_its_limits_and_on_its_feet() {
    let (Some(urdf), Some(_), Some(b)) = (tests::g1_urdf(), tests::mocap_dir(), bin()) else {
        return;
    };
    let u = Urdf::read(&urdf);
    let dir = out_dir("others");
    for path in tests::mocap_clips() {
        let clip = tests::clip_name(&path);
        if clip.contains("walk") || clip.contains("run") {
            continue;
        }
        let csv = dir.join(format!("{clip}.csv"));
        robot(&b, &path, &urdf, &csv, &[], &clip);
        let t = Trajectory::read(&csv);
        for row in &t.rows {
            for (name, x) in t.names[7..].iter().zip(&row[7..]) {
                let (lo, hi, _) = u.limits[name.as_str()];
                assert!(*x >= lo && *x <= hi, "{clip}: {name} = {x}");
            }
        }
        let m = Measured {
            clip: clip.clone(),
            csv: csv.clone(),
            per_frame: csv.clone(),
            source: read_bvh_file(&path).unwrap().clip,
        };
        let (slide, below, float, _) = feet(&m, &u, &csv);
        eprintln!(
            "{clip}: flat-foot slide {slide:.2} cm, deepest {below:.2} cm below, float {float:.2} cm"
        );
        // The ladder's footholds are rungs above the floor, which the
        // holds put on the ground: not a clip this retarget is for yet.
        let (slide_max, float_max) = if clip.contains("ladder") {
            (20.0, 2.0)
        } else {
            (3.0, 1.0)
        };
        assert!(
            slide < slide_max && below < 3.0 && float < float_max,
            "{clip}: {slide:.2} / {below:.2} / {float:.2} cm"
        );
    }
}

/// The legs' finish has its knots at a time, not a frame count: the same
/// walk at 120 fps (resampled by `--fps 120`) goes no deeper into the
/// ground than at its own 30 fps plus 1 cm, and is no more jittery in
/// joint acceleration than 2.5 times (accelerations of the same motion
/// sampled finer are larger by themselves). With two-frame knots at
/// 120 fps a swing toe went 4.3–5.0 cm under (B09, B15), the human
/// ankle's frame-to-frame noise being cut by the velocity pass.
#[test]
fn a_120_fps_walk_is_fitted_like_its_30_fps_self() {
    let (Some(urdf), Some(b)) = (tests::g1_urdf(), bin()) else {
        return;
    };
    let u = Urdf::read(&urdf);
    let dir = out_dir("fps");
    for name in [
        "accad_f1_B09_walk_turn_left90.bvh",
        "accad_f1_B15_walk_turn_around180.bvh",
    ] {
        let Some(path) = tests::mocap_clip(name) else {
            return;
        };
        let source = read_bvh_file(&path).unwrap().clip;
        let mut depth = Vec::new();
        let mut jitter = Vec::new();
        let mut slide = Vec::new();
        for fps in [30.0, 120.0] {
            let m = robot_at_fps(&b, (&path, &source), &urdf, &dir, fps);
            let (sl, below, _, _) = feet(&m, &u, &m.csv);
            depth.push(below);
            slide.push(sl);
            jitter.push(jitter_p99(&m.csv, fps));
        }
        eprintln!(
            "{name}: below ground {:.2} cm at 30 fps, {:.2} cm at 120; jitter p99 {:.0} / {:.0} rad/s²; flat-foot slide {:.2} / {:.2} cm",
            depth[0], depth[1], jitter[0], jitter[1], slide[0], slide[1]
        );
        // A knee that jumped between two ways of meeting the holds, cut by
        // the velocity limits into a lag of the held foot, made B09 at
        // 120 fps slide 7.3 cm (1.0 at 30 fps).
        assert!(
            slide[1] < slide[0] + 0.5,
            "{name}: a flat foot slides {:.2} cm at 120 fps against {:.2} at 30",
            slide[1],
            slide[0]
        );
        assert!(
            depth[1] < depth[0] + 1.0,
            "{name}: {:.2} cm below the ground at 120 fps against {:.2} at 30",
            depth[1],
            depth[0]
        );
        assert!(
            jitter[1] < 2.5 * jitter[0],
            "{name}: jitter p99 {:.0} at 120 fps against {:.0} at 30",
            jitter[1],
            jitter[0]
        );
    }
}

/// `|x(f) − ½(x(f−1) + x(f+1))|`, the largest over the frames: how far a
/// track jumps off the mean of its neighbours in one frame.
fn worst_pop(track: &[glam::DVec3]) -> f64 {
    (1..track.len().saturating_sub(1))
        .map(|f| (track[f] - 0.5 * (track[f - 1] + track[f + 1])).length())
        .fold(0.0, f64::max)
}

/// The legs' finish lifted a sole the legs alone could not with the base
/// as well, frame by frame as solved, and the base jumped up to 1.8 cm in
/// one frame on `cmu_max_131_01` (0.9 on `cmu_mb_02_01_walk`, 2.1 on C20;
/// it is now raised by the solved lifts eased over the holds' ease). On
/// every walk the robot's base jumps off the mean of its neighbouring
/// frames at most as far as the human hips do at the robot's size, plus
/// 3 mm.
#[test]
fn the_base_does_not_jump_where_the_human_hips_do_not() {
    let Some(all) = measured() else { return };
    for m in all {
        let t = Trajectory::read(&m.csv);
        let base: Vec<glam::DVec3> = t
            .rows
            .iter()
            .map(|r| glam::DVec3::new(r[0], r[1], r[2]))
            .collect();
        let (sk, mo) = (&m.source.skeleton, &m.source.motion);
        assert_eq!(
            base.len(),
            mo.len(),
            "{}: the robot keeps the clip's frames",
            m.clip
        );
        let worlds: Vec<_> = (0..mo.len())
            .map(|f| spacetime::forward_kinematics(sk, mo.pose(f), mo.frame_translations(f)))
            .collect();
        let map = HumanoidMap::detect(sk);
        let hip = |f: usize| {
            let at = |l: LimbId| worlds[f][map.limb(l).unwrap().upper()].position_world;
            0.5 * (at(LimbId::LeftLeg) + at(LimbId::RightLeg))
        };
        let hips: Vec<glam::DVec3> = (0..mo.len()).map(hip).collect();
        // The robot's size against the human's: its base's median height
        // over the human hips' median height above the lowest joint.
        let floor = worlds
            .iter()
            .flatten()
            .map(|w| w.position_world.y)
            .fold(f64::INFINITY, f64::min);
        let median = |mut v: Vec<f64>| {
            v.sort_by(f64::total_cmp);
            v[v.len() / 2]
        };
        let scale = median(base.iter().map(|b| b.z).collect())
            / median(hips.iter().map(|h| h.y - floor).collect());
        let (robot, human) = (worst_pop(&base), scale * worst_pop(&hips));
        eprintln!(
            "{}: base pop {:.2} cm, the human hips' {:.2} cm at the robot's size",
            m.clip,
            100.0 * robot,
            100.0 * human
        );
        assert!(
            robot <= human + 0.003,
            "{}: the base jumps {:.2} cm in one frame, the hips {:.2} cm",
            m.clip,
            100.0 * robot,
            100.0 * human
        );
    }
}
