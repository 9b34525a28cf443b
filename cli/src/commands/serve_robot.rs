//! `serve --robot ROBOT.urdf`: the editor shows the robot beside the
//! edited human motion. The robot crate sits above the editor's library
//! (it depends on `spacetime`), so the command line answers these two
//! routes itself, next to the editor's API:
//!
//! - `GET /api/robot`: `{"model", "links"}`, or 404 without `--robot`;
//! - `GET /api/sessions/{id}/robot`: the session's edited motion now,
//!   retargeted onto the robot ([`spacetime_robot::retarget`], the
//!   options `spacetime robot` uses by default) and placed in the clip's
//!   world as `robot --render` draws it: `{"model", "revision", "frames",
//!   "joints", "parents", "points_per_frame", "points", "milliseconds"}`,
//!   `points` as the editor's own (`frames × points_per_frame × 3`, the
//!   link origins then their End Sites). The answer is kept per session
//!   until its revision changes, for the [`CACHED`] sessions asked last.

use std::collections::HashMap;
use std::sync::{Mutex, OnceLock};

use serde_json::json;
use spacetime::editor::{ApiError, Editor, Response};
use spacetime_robot::{RetargetOptions, RobotMap, RobotModel};

/// How many sessions' answers are kept (the least recently asked one
/// goes first), so closed sessions leave nothing behind for long.
const CACHED: usize = 8;

/// The robot and the last answers: per session its revision, the body and
/// when it was last asked for.
pub(crate) struct RobotView {
    model: RobotModel,
    map: RobotMap,
    cache: Mutex<HashMap<String, Cached>>,
}

/// A session's revision, the answer's body and when it was last asked for.
type Cached = (usize, Vec<u8>, std::time::Instant);

static VIEW: OnceLock<RobotView> = OnceLock::new();

/// Turns the robot view on (once, before the server starts).
pub(crate) fn enable(model: RobotModel, map: RobotMap) {
    let _ = VIEW.set(RobotView {
        model,
        map,
        cache: Mutex::new(HashMap::new()),
    });
}

fn json_response(value: &serde_json::Value) -> Response {
    Response {
        status: 200,
        content_type: "application/json",
        body: value.to_string().into_bytes(),
        download_name: None,
    }
}

fn error(status: u16, message: impl Into<String>) -> Response {
    Response::error(&ApiError::new(status, message))
}

/// The answer to `GET target` when it is a robot route, else `None`.
pub(crate) fn answer(editor: &Editor, method: &str, target: &str) -> Option<Response> {
    let path = target.split('?').next().unwrap_or("");
    let segments: Vec<&str> = path.trim_end_matches('/').split('/').collect();
    let session = match segments.as_slice() {
        ["", "api", "robot"] => None,
        ["", "api", "sessions", s, "robot"] => Some(*s),
        _ => return None,
    };
    if method != "GET" {
        return Some(error(405, format!("{method} is not a method of {path}")));
    }
    let Some(view) = VIEW.get() else {
        return Some(error(
            404,
            "no robot: start the server with --robot ROBOT.urdf",
        ));
    };
    Some(match session {
        None => json_response(&json!({
            "model": view.model.name(),
            "links": view.model.links().len(),
        })),
        Some(id) => session_answer(view, editor, id),
    })
}

fn session_answer(view: &RobotView, editor: &Editor, id: &str) -> Response {
    let (clip, revision) = match editor.edited_clip(id) {
        Ok(c) => c,
        Err(e) => return Response::error(&e),
    };
    if let Some((rev, body, used)) = super::serve::lock(&view.cache).get_mut(id)
        && *rev == revision
    {
        *used = std::time::Instant::now();
        return Response {
            status: 200,
            content_type: "application/json",
            body: body.clone(),
            download_name: None,
        };
    }
    let start = std::time::Instant::now();
    let options = RetargetOptions::default();
    let placed = spacetime_robot::retarget(&clip, &view.model, &view.map, &options).and_then(
        |(motion, report)| {
            spacetime_robot::output::to_bvh_placed(
                &view.model,
                &motion,
                &report.placement_in_clip(),
            )
        },
    );
    let robot = match placed {
        Ok(r) => r,
        Err(e) => return error(422, format!("the robot retarget failed: {e}")),
    };
    let sk = &robot.skeleton;
    let ends: Vec<usize> = (0..sk.len())
        .filter(|&j| sk.joint(j).end_site.is_some())
        .collect();
    let per = sk.len() + ends.len();
    let mut points = Vec::with_capacity(robot.motion.len() * per * 3);
    let round = |x: f64| (x * 1e4).round() / 1e4;
    let mut world = Vec::new();
    for f in 0..robot.motion.len() {
        spacetime::forward_kinematics_into(
            sk,
            robot.motion.pose(f),
            robot.motion.frame_translations(f),
            &mut world,
        );
        for w in &world {
            points.extend(w.position_world.to_array().map(round));
        }
        for &j in &ends {
            let w = world[j];
            let e = sk.joint(j).end_site.unwrap_or_default();
            let p = w.position_world + w.rotation_world * e;
            points.extend(p.to_array().map(round));
        }
    }
    let mut parents: Vec<Option<usize>> = (0..sk.len()).map(|j| sk.parent(j)).collect();
    parents.extend(ends.iter().map(|&j| Some(j)));
    let value = json!({
        "model": view.model.name(),
        "revision": revision,
        "frames": robot.motion.len(),
        "joints": (0..sk.len()).map(|j| sk.joint(j).name.clone()).collect::<Vec<_>>(),
        "parents": parents,
        "points_per_frame": per,
        "points": points,
        "milliseconds": start.elapsed().as_secs_f64() * 1e3,
    });
    let body = value.to_string().into_bytes();
    let mut cache = super::serve::lock(&view.cache);
    cache.insert(
        id.to_owned(),
        (revision, body.clone(), std::time::Instant::now()),
    );
    while cache.len() > CACHED {
        let Some(oldest) = cache
            .iter()
            .min_by_key(|(_, (_, _, used))| *used)
            .map(|(k, _)| k.clone())
        else {
            break;
        };
        cache.remove(&oldest);
    }
    drop(cache);
    Response {
        status: 200,
        content_type: "application/json",
        body,
        download_name: None,
    }
}
