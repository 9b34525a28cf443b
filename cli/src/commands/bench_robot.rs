//! `spacetime bench --robot ROBOT.urdf [--clip X.bvh | --clips DIR]`: the
//! human-to-robot retarget against per-frame IK on the same goals, per
//! clip: single-threaded throughput of the whole job (read the BVH,
//! retarget, format the CSV), limit excess, feet, jitter and tracking.

use std::path::{Path, PathBuf};
use std::time::Instant;

use spacetime_robot::output::to_csv;
use spacetime_robot::quality::{RobotQuality, measure};
use spacetime_robot::retarget::per_frame;
use spacetime_robot::{RetargetOptions, RobotMap, RobotModel, retarget};

struct Row {
    clip: String,
    frames: usize,
    fit_fps: f64,
    per_frame_fps: f64,
    fit: RobotQuality,
    per_frame: RobotQuality,
}

fn median(mut v: Vec<f64>) -> f64 {
    v.sort_by(f64::total_cmp);
    v[v.len() / 2]
}

fn one(path: &Path, model: &RobotModel, map: &RobotMap, runs: usize) -> Result<Row, String> {
    let options = RetargetOptions::default();
    let (mut fit_t, mut pf_t) = (Vec::new(), Vec::new());
    let mut last = None;
    for _ in 0..runs.max(1) {
        let t = Instant::now();
        let clip = spacetime::read_bvh_file(path)
            .map_err(|e| e.to_string())?
            .clip;
        let (m, _) = retarget(&clip, model, map, &options).map_err(|e| e.to_string())?;
        std::hint::black_box(to_csv(&m));
        fit_t.push(t.elapsed().as_secs_f64());
        let t = Instant::now();
        let clip2 = spacetime::read_bvh_file(path)
            .map_err(|e| e.to_string())?
            .clip;
        let p = per_frame(&clip2, model, map, &options).map_err(|e| e.to_string())?;
        std::hint::black_box(to_csv(&p));
        pf_t.push(t.elapsed().as_secs_f64());
        last = Some((clip, m, p));
    }
    let (clip, m, p) = last.ok_or("no run")?;
    let n = m.len() as f64;
    Ok(Row {
        clip: path
            .file_stem()
            .map(|s| s.to_string_lossy().into_owned())
            .unwrap_or_default(),
        frames: m.len(),
        fit_fps: n / median(fit_t),
        per_frame_fps: n / median(pf_t),
        fit: measure(&clip, model, map, &options, &m).map_err(|e| e.to_string())?,
        per_frame: measure(&clip, model, map, &options, &p).map_err(|e| e.to_string())?,
    })
}

pub(crate) fn run(urdf: &Path, clips: &[PathBuf], runs: usize, json: bool) -> Result<(), String> {
    let model = RobotModel::from_urdf_file(urdf).map_err(|e| e.to_string())?;
    let map = RobotMap::detect(&model).map_err(|e| e.to_string())?;
    let mut rows = Vec::new();
    for c in clips {
        rows.push(one(c, &model, &map, runs)?);
    }
    if json {
        let j: Vec<serde_json::Value> = rows
            .iter()
            .map(|r| {
                serde_json::json!({
                    "clip": r.clip, "frames": r.frames,
                    "fit_frames_per_second": r.fit_fps, "per_frame_frames_per_second": r.per_frame_fps,
                    "fit": r.fit, "per_frame": r.per_frame,
                })
            })
            .collect();
        println!("{}", serde_json::Value::Array(j));
        return Ok(());
    }
    println!(
        "robot '{}' ({} joints), {} run(s) per clip, medians; fit = multilevel displacement maps, per-frame = the same IK frame after frame",
        model.name(),
        model.joints().len(),
        runs.max(1)
    );
    println!(
        "{:<34} {:>6} {:>15} {:>11} {:>13} {:>13} {:>15} {:>13} {:>13} {:>11}",
        "clip",
        "frames",
        "frames/s",
        "limit rad",
        "slide cm",
        "below cm",
        "jitter p99",
        "feet cm",
        "knees cm",
        "hands cm"
    );
    println!(
        "{:<34} {:>6} {:>15} {:>11} {:>13} {:>13} {:>15} {:>13} {:>13} {:>11}",
        "",
        "",
        "fit / per-frame",
        "fit/pf",
        "fit / pf",
        "fit / pf",
        "fit / pf",
        "fit / pf",
        "fit / pf",
        "fit / pf"
    );
    for r in &rows {
        println!(
            "{:<34} {:>6} {:>7.0} / {:>5.0} {:>5.0e}/{:<5.0e} {:>5.2} / {:>5.2} {:>5.2} / {:>5.2} {:>6.0} / {:>6.0} {:>5.2} / {:>5.2} {:>5.1} / {:>5.1} {:>4.1} / {:>4.1}",
            r.clip,
            r.frames,
            r.fit_fps,
            r.per_frame_fps,
            r.fit.limit_excess,
            r.per_frame.limit_excess,
            r.fit.slide_cm,
            r.per_frame.slide_cm,
            r.fit.penetration_cm,
            r.per_frame.penetration_cm,
            r.fit.jitter_p99,
            r.per_frame.jitter_p99,
            r.fit.feet_error_cm.1,
            r.per_frame.feet_error_cm.1,
            r.fit.knees_error_cm.1,
            r.per_frame.knees_error_cm.1,
            r.fit.hands_error_cm.0,
            r.per_frame.hands_error_cm.0,
        );
    }
    Ok(())
}
