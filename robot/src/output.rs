//! Robot trajectories as files.
//!
//! - **CSV**: a header line `x,y,z,qx,qy,qz,qw,<joint>,…` then one row per
//!   frame: the base position (metres), its rotation as a unit quaternion
//!   (x, y, z, w) and the joint positions in the URDF's order (the layout
//!   of the public retargeted-LAFAN1 robot datasets, with a header).
//! - **JSON**: `{"fps", "joint_names", "root_pos": [[x,y,z]…],
//!   "root_rot": [[x,y,z,w]…], "dof_pos": [[…]…]}`.
//! - **NPZ**: the same arrays as `numpy.savez` writes them (`fps` a 0-d
//!   float64, `joint_names` a `<U` string array, `root_pos` (frames × 3),
//!   `root_rot` (frames × 4, x y z w), `dof_pos` (frames × joints), all
//!   float64, little-endian, uncompressed): `numpy.load(path)` reads it.
//! - **BVH** ([`to_bvh`]): the robot's link frames as a BVH skeleton for
//!   viewing (Blender, any BVH player): one joint per link, named after it,
//!   its OFFSET the joint origin and its channels the link's whole local
//!   rotation (origin and joint angle); converted to Y up and centimetres,
//!   the robot's +X facing the BVH's +Z, as the human clips are.
//!
//! Numbers are written with Rust's shortest round-trip formatting, so a
//! file read back gives the same `f64`s. Both formats are read back
//! ([`read_csv`], [`read_json`]) with errors naming the line.

use std::fmt::Write as _;
use std::path::Path;

use glam::{DQuat, DVec3};

use crate::model::Frame;
use crate::{Error, RobotMotion};

/// The CSV text of `motion`.
#[must_use]
pub fn to_csv(motion: &RobotMotion) -> String {
    let mut s = String::with_capacity(motion.len() * (7 + motion.joint_names.len()) * 20);
    s.push_str("x,y,z,qx,qy,qz,qw");
    for name in &motion.joint_names {
        s.push(',');
        s.push_str(name);
    }
    s.push('\n');
    for (b, q) in motion.base.iter().zip(&motion.q) {
        let t = b.translation;
        let r = b.rotation;
        let _ = write!(s, "{},{},{},{},{},{},{}", t.x, t.y, t.z, r.x, r.y, r.z, r.w);
        for x in q {
            let _ = write!(s, ",{x}");
        }
        s.push('\n');
    }
    s
}

#[derive(serde::Serialize, serde::Deserialize)]
struct JsonMotion {
    fps: f64,
    joint_names: Vec<String>,
    root_pos: Vec<[f64; 3]>,
    root_rot: Vec<[f64; 4]>,
    dof_pos: Vec<Vec<f64>>,
}

/// The JSON text of `motion`.
#[must_use]
pub fn to_json(motion: &RobotMotion) -> String {
    let j = JsonMotion {
        fps: motion.fps,
        joint_names: motion.joint_names.clone(),
        root_pos: motion
            .base
            .iter()
            .map(|b| b.translation.to_array())
            .collect(),
        root_rot: motion
            .base
            .iter()
            .map(|b| [b.rotation.x, b.rotation.y, b.rotation.z, b.rotation.w])
            .collect(),
        dof_pos: motion.q.clone(),
    };
    serde_json::to_string(&j).unwrap_or_default()
}

fn bad(path: &Path, problem: String) -> Error {
    Error::MotionFile {
        path: path.to_path_buf(),
        problem,
    }
}

fn check_row(path: &Path, what: String, base: &Frame, q: &[f64]) -> Result<(), Error> {
    let r = base.rotation;
    if !(base.translation.is_finite() && r.is_finite() && q.iter().all(|x| x.is_finite())) {
        return Err(bad(path, format!("{what}: a value is not a finite number")));
    }
    if (r.length() - 1.0).abs() > 1e-6 {
        return Err(bad(
            path,
            format!("{what}: the root rotation is not a unit quaternion"),
        ));
    }
    Ok(())
}

/// Reads CSV text written by [`to_csv`] (`path` names the source in
/// errors; the frame rate is not in the file and is given).
///
/// # Errors
/// [`Error::MotionFile`] naming the line: a header that is not
/// `x,y,z,qx,qy,qz,qw,…`, a row with the wrong number of columns, a value
/// that is not a finite number, a rotation that is not unit.
pub fn read_csv(text: &str, fps: f64, path: &Path) -> Result<RobotMotion, Error> {
    let mut lines = text.lines().enumerate();
    let Some((_, header)) = lines.next() else {
        return Err(bad(path, "empty file".into()));
    };
    let cols: Vec<&str> = header.split(',').collect();
    if cols.len() < 7 || cols[..7] != ["x", "y", "z", "qx", "qy", "qz", "qw"] {
        return Err(bad(
            path,
            "line 1: the header must start x,y,z,qx,qy,qz,qw".into(),
        ));
    }
    let joint_names: Vec<String> = cols[7..].iter().map(|s| (*s).to_string()).collect();
    let mut base = Vec::new();
    let mut q = Vec::new();
    for (i, line) in lines {
        if line.trim().is_empty() {
            continue;
        }
        let what = format!("line {}", i + 1);
        let v: Result<Vec<f64>, _> = line.split(',').map(|s| s.trim().parse::<f64>()).collect();
        let v = v.map_err(|e| bad(path, format!("{what}: {e}")))?;
        if v.len() != cols.len() {
            return Err(bad(
                path,
                format!("{what}: {} values, the header has {}", v.len(), cols.len()),
            ));
        }
        let b = Frame {
            translation: DVec3::new(v[0], v[1], v[2]),
            rotation: DQuat::from_xyzw(v[3], v[4], v[5], v[6]),
        };
        check_row(path, what, &b, &v[7..])?;
        base.push(b);
        q.push(v[7..].to_vec());
    }
    Ok(RobotMotion {
        fps,
        joint_names,
        base,
        q,
    })
}

/// Reads JSON text written by [`to_json`].
///
/// # Errors
/// [`Error::MotionFile`]: not JSON of that shape (with line and column),
/// arrays of different lengths, non-finite values, non-unit rotations.
pub fn read_json(text: &str, path: &Path) -> Result<RobotMotion, Error> {
    let j: JsonMotion = serde_json::from_str(text).map_err(|e| bad(path, e.to_string()))?;
    let n = j.root_pos.len();
    if j.root_rot.len() != n || j.dof_pos.len() != n {
        return Err(bad(
            path,
            "root_pos, root_rot and dof_pos have different lengths".into(),
        ));
    }
    let mut base = Vec::with_capacity(n);
    for (f, ((p, r), q)) in j
        .root_pos
        .iter()
        .zip(&j.root_rot)
        .zip(&j.dof_pos)
        .enumerate()
    {
        let b = Frame {
            translation: DVec3::from_array(*p),
            rotation: DQuat::from_xyzw(r[0], r[1], r[2], r[3]),
        };
        if q.len() != j.joint_names.len() {
            return Err(bad(
                path,
                format!(
                    "frame {f}: {} joint values for {} joints",
                    q.len(),
                    j.joint_names.len()
                ),
            ));
        }
        check_row(path, format!("frame {f}"), &b, q)?;
        base.push(b);
    }
    Ok(RobotMotion {
        fps: j.fps,
        joint_names: j.joint_names,
        base,
        q: j.dof_pos,
    })
}

fn npy_f64(shape: &[u64], data: &[f64]) -> std::io::Result<Vec<u8>> {
    use npyz::WriterBuilder;
    let mut out = Vec::new();
    let mut w = npyz::WriteOptions::new()
        .default_dtype()
        .shape(shape)
        .writer(&mut out)
        .begin_nd()?;
    w.extend(data.iter().copied())?;
    w.finish()?;
    Ok(out)
}

fn npy_strings(names: &[String]) -> std::io::Result<Vec<u8>> {
    use npyz::WriterBuilder;
    let width = names
        .iter()
        .map(|n| n.chars().count())
        .max()
        .unwrap_or(1)
        .max(1);
    let dtype = npyz::DType::Plain(
        format!("<U{width}")
            .parse::<npyz::TypeStr>()
            .map_err(|e| std::io::Error::other(e.to_string()))?,
    );
    let mut out = Vec::new();
    let mut w = npyz::WriteOptions::<str>::new()
        .dtype(dtype)
        .shape(&[names.len() as u64])
        .writer(&mut out)
        .begin_nd()?;
    for n in names {
        w.push(n.as_str())?;
    }
    w.finish()?;
    Ok(out)
}

/// The NPZ bytes of `motion` (see the module docs).
///
/// # Errors
/// An I/O error from the encoders (none are expected writing to memory).
pub fn to_npz(motion: &RobotMotion) -> std::io::Result<Vec<u8>> {
    use std::io::Write;
    let n = motion.len() as u64;
    let j = motion.joint_names.len() as u64;
    let pos: Vec<f64> = motion
        .base
        .iter()
        .flat_map(|b| b.translation.to_array())
        .collect();
    let rot: Vec<f64> = motion
        .base
        .iter()
        .flat_map(|b| [b.rotation.x, b.rotation.y, b.rotation.z, b.rotation.w])
        .collect();
    let dof: Vec<f64> = motion.q.iter().flatten().copied().collect();
    let arrays: [(&str, Vec<u8>); 5] = [
        ("fps", npy_f64(&[], &[motion.fps])?),
        ("joint_names", npy_strings(&motion.joint_names)?),
        ("root_pos", npy_f64(&[n, 3], &pos)?),
        ("root_rot", npy_f64(&[n, 4], &rot)?),
        ("dof_pos", npy_f64(&[n, j], &dof)?),
    ];
    let mut zip = zip::ZipWriter::new(std::io::Cursor::new(Vec::new()));
    let stored = zip::write::SimpleFileOptions::default()
        .compression_method(zip::CompressionMethod::Stored)
        .large_file(false);
    for (name, bytes) in arrays {
        zip.start_file(format!("{name}.npy"), stored)
            .map_err(std::io::Error::other)?;
        zip.write_all(&bytes)?;
    }
    Ok(zip.finish().map_err(std::io::Error::other)?.into_inner())
}

/// Reads NPZ bytes written by [`to_npz`] (or by numpy with those arrays).
///
/// # Errors
/// [`Error::MotionFile`]: not a zip, an array missing or of the wrong
/// shape or type, non-finite values, non-unit rotations.
pub fn read_npz(bytes: &[u8], path: &Path) -> Result<RobotMotion, Error> {
    use std::io::Read;
    let mut zip = zip::ZipArchive::new(std::io::Cursor::new(bytes))
        .map_err(|e| bad(path, format!("not an NPZ (zip) archive: {e}")))?;
    let mut array = |name: &str| -> Result<npyz::NpyFile<std::io::Cursor<Vec<u8>>>, Error> {
        let mut f = zip
            .by_name(&format!("{name}.npy"))
            .map_err(|_| bad(path, format!("no array '{name}'")))?;
        let mut data = Vec::new();
        f.read_to_end(&mut data)
            .map_err(|e| bad(path, format!("array '{name}': {e}")))?;
        npyz::NpyFile::new(std::io::Cursor::new(data))
            .map_err(|e| bad(path, format!("array '{name}': {e}")))
    };
    let floats = |f: npyz::NpyFile<std::io::Cursor<Vec<u8>>>,
                  name: &str|
     -> Result<(Vec<u64>, Vec<f64>), Error> {
        let shape = f.shape().to_vec();
        let v = f
            .into_vec::<f64>()
            .map_err(|e| bad(path, format!("array '{name}': {e}")))?;
        Ok((shape, v))
    };
    let (_, fps) = floats(array("fps")?, "fps")?;
    let names: Vec<String> = array("joint_names")?
        .into_vec::<String>()
        .map_err(|e| bad(path, format!("array 'joint_names': {e}")))?;
    let (ps, pos) = floats(array("root_pos")?, "root_pos")?;
    let (rs, rot) = floats(array("root_rot")?, "root_rot")?;
    let (ds, dof) = floats(array("dof_pos")?, "dof_pos")?;
    let n = ps.first().copied().unwrap_or(0);
    let j = names.len() as u64;
    if ps != [n, 3] || rs != [n, 4] || ds != [n, j] || fps.len() != 1 {
        return Err(bad(
            path,
            format!(
                "shapes root_pos {ps:?}, root_rot {rs:?}, dof_pos {ds:?} do not match {n} frames of {j} joints"
            ),
        ));
    }
    let mut base = Vec::with_capacity(n as usize);
    let mut q = Vec::with_capacity(n as usize);
    for f in 0..n as usize {
        let b = Frame {
            translation: DVec3::new(pos[3 * f], pos[3 * f + 1], pos[3 * f + 2]),
            rotation: DQuat::from_xyzw(rot[4 * f], rot[4 * f + 1], rot[4 * f + 2], rot[4 * f + 3]),
        };
        let row = &dof[f * j as usize..(f + 1) * j as usize];
        check_row(path, format!("frame {f}"), &b, row)?;
        base.push(b);
        q.push(row.to_vec());
    }
    Ok(RobotMotion {
        fps: fps[0],
        joint_names: names,
        base,
        q,
    })
}

/// Where a robot's world goes in a BVH file: `p ↦ offset + scale·(rotation·p)`.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Placement {
    /// BVH units per metre.
    pub scale: f64,
    /// The robot's axes to the BVH's.
    pub rotation: DQuat,
    /// Where the robot world's origin goes.
    pub offset: DVec3,
}

impl Placement {
    /// Y up and centimetres: the inverse of the retarget's `c`, `(x, y, z)
    /// ↦ (y, z, x)`, so the robot's +X faces the BVH's +Z.
    pub const VIEW: Placement = Placement {
        scale: 100.0,
        // The rotation taking X to Z, Y to X and Z to Y: −120° about (1, 1, 1).
        rotation: DQuat::from_xyzw(-0.5, -0.5, -0.5, 0.5),
        offset: DVec3::ZERO,
    };
}

/// `motion` of `model` as a BVH clip of its link frames (see the module
/// docs).
///
/// # Errors
/// [`Error::Map`] for a robot with a prismatic joint (a BVH joint would
/// need position channels; CSV, JSON and NPZ carry it) or a motion whose
/// joints are not the model's; [`Error::Human`] if the clip is refused.
pub fn to_bvh(model: &crate::RobotModel, motion: &RobotMotion) -> Result<spacetime::Clip, Error> {
    to_bvh_placed(model, motion, &Placement::VIEW)
}

/// [`to_bvh`] with the robot's world placed by `place` (for instance over
/// the human clip it came from,
/// [`crate::retarget::RetargetReport::placement_in_clip`]).
///
/// # Errors
/// As [`to_bvh`].
pub fn to_bvh_placed(
    model: &crate::RobotModel,
    motion: &RobotMotion,
    place: &Placement,
) -> Result<spacetime::Clip, Error> {
    use spacetime::Channel as C;
    if motion.joint_names.len() != model.joints().len()
        || motion
            .joint_names
            .iter()
            .zip(model.joints())
            .any(|(a, b)| *a != b.name)
    {
        return Err(Error::Map(
            "the trajectory's joints are not the robot's".into(),
        ));
    }
    if let Some(j) = model
        .joints()
        .iter()
        .find(|j| j.kind == crate::JointKind::Prismatic)
    {
        return Err(Error::Map(format!(
            "BVH output: joint '{}' is prismatic (write CSV, JSON or NPZ instead)",
            j.name
        )));
    }
    let axes = place.rotation;
    let cm = |p: DVec3| place.scale * (axes * p);
    let turn = |r: DQuat| (axes * r * axes.conjugate()).normalize();
    let links = model.links();
    let mut has_child = vec![false; links.len()];
    for l in links {
        if let Some(p) = l.parent {
            has_child[p] = true;
        }
    }
    let joints: Vec<spacetime::Joint> = links
        .iter()
        .enumerate()
        .map(|(i, l)| spacetime::Joint {
            name: l.name.clone(),
            parent: l.parent,
            offset: if i == 0 {
                DVec3::ZERO
            } else {
                cm(l.origin.translation)
            },
            channels: if i == 0 {
                vec![
                    C::Xposition,
                    C::Yposition,
                    C::Zposition,
                    C::Zrotation,
                    C::Xrotation,
                    C::Yrotation,
                ]
            } else {
                vec![C::Zrotation, C::Xrotation, C::Yrotation]
            },
            end_site: (!has_child[i]).then_some(DVec3::ZERO),
        })
        .collect();
    let skeleton = spacetime::Skeleton::new(joints)?;
    let poses: Vec<spacetime::Pose> = motion
        .base
        .iter()
        .zip(&motion.q)
        .map(|(b, q)| spacetime::Pose {
            root_position: place.offset + cm(b.translation),
            rotations: links
                .iter()
                .enumerate()
                .map(|(i, l)| {
                    if i == 0 {
                        return turn(b.rotation);
                    }
                    let mut r = l.origin.rotation;
                    if let Some(j) = l.joint {
                        r *= DQuat::from_axis_angle(model.joints()[j].axis, q[j]);
                    }
                    turn(r)
                })
                .collect(),
        })
        .collect();
    let m = spacetime::Motion::new(&skeleton, 1.0 / motion.fps, poses, Vec::new())?;
    Ok(spacetime::Clip {
        skeleton,
        motion: m,
    })
}

/// The output formats.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum Format {
    /// [`to_csv`].
    Csv,
    /// [`to_json`].
    Json,
    /// [`to_npz`].
    Npz,
    /// [`to_bvh`].
    Bvh,
}

impl Format {
    /// The format a file name's extension asks for.
    #[must_use]
    pub fn from_path(path: &Path) -> Option<Format> {
        match path.extension()?.to_str()?.to_ascii_lowercase().as_str() {
            "csv" => Some(Format::Csv),
            "json" => Some(Format::Json),
            "npz" => Some(Format::Npz),
            "bvh" => Some(Format::Bvh),
            _ => None,
        }
    }
}

/// Writes `motion` to `path` in `format`, atomically (a temporary file
/// renamed over the target; an existing file only when `overwrite`).
///
/// # Errors
/// [`Error::Human`] carrying the write error (the path, and why).
pub fn write(
    model: &crate::RobotModel,
    motion: &RobotMotion,
    path: &Path,
    format: Format,
    overwrite: bool,
) -> Result<(), Error> {
    let bytes = match format {
        Format::Bvh => {
            spacetime::write_bvh_file_atomic(path, &to_bvh(model, motion)?, overwrite)?;
            return Ok(());
        }
        Format::Csv => to_csv(motion).into_bytes(),
        Format::Json => to_json(motion).into_bytes(),
        Format::Npz => to_npz(motion).map_err(|source| Error::Io {
            path: path.to_path_buf(),
            source,
        })?,
    };
    spacetime::write_file_atomic(path, &bytes, overwrite)?;
    Ok(())
}

#[cfg(test)]
mod tests {
    #![allow(clippy::unwrap_used)]
    use super::*;

    fn motion() -> RobotMotion {
        RobotMotion {
            fps: 30.0,
            joint_names: vec!["a".into(), "b".into()],
            base: vec![
                Frame {
                    translation: DVec3::new(0.1, -0.2, 0.7),
                    rotation: DQuat::from_rotation_z(0.3),
                },
                Frame {
                    translation: DVec3::new(1.0 / 3.0, 0.0, 0.75),
                    rotation: DQuat::from_rotation_x(-1.1),
                },
            ],
            q: vec![vec![0.5, -1.0 / 7.0], vec![1e-17, 2.5]],
        }
    }

    #[test]
    fn the_view_placement_is_y_up_with_x_forward_to_z() {
        let r = Placement::VIEW.rotation;
        assert!((r * DVec3::X - DVec3::Z).length() < 1e-15);
        assert!((r * DVec3::Y - DVec3::X).length() < 1e-15);
        assert!((r * DVec3::Z - DVec3::Y).length() < 1e-15);
    }

    #[test]
    fn csv_and_json_round_trip_bit_for_bit() {
        let m = motion();
        let p = Path::new("x");
        assert_eq!(read_csv(&to_csv(&m), 30.0, p).unwrap(), m);
        assert_eq!(read_json(&to_json(&m), p).unwrap(), m);
        assert_eq!(read_npz(&to_npz(&m).unwrap(), p).unwrap(), m);
        assert!(to_csv(&m).starts_with("x,y,z,qx,qy,qz,qw,a,b\n"));
    }

    #[test]
    fn bad_files_name_the_line() {
        let p = Path::new("m.csv");
        let e = read_csv("x,y,z,qx,qy,qz,qw,a\n0,0,0,0,0,0,1,zz\n", 30.0, p)
            .unwrap_err()
            .to_string();
        assert!(e.contains("line 2"), "{e}");
        let e = read_csv("x,y,z,qx,qy,qz,qw,a\n0,0,0,0,0,0,1\n", 30.0, p)
            .unwrap_err()
            .to_string();
        assert!(e.contains("line 2") && e.contains("values"), "{e}");
        let e = read_csv("a,b\n", 30.0, p).unwrap_err().to_string();
        assert!(e.contains("line 1"), "{e}");
        let e = read_csv("x,y,z,qx,qy,qz,qw\n0,0,0,0,0,0,2\n", 30.0, p)
            .unwrap_err()
            .to_string();
        assert!(e.contains("unit"), "{e}");
        let e = read_json("{\"fps\": 1}", p).unwrap_err().to_string();
        assert!(e.contains("line 1"), "{e}");
    }
}
