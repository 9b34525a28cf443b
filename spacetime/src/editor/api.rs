//! The editor's HTTP JSON API, independent of any HTTP library: a request
//! (method, path with query, body) is decoded by [`decode`] and answered by
//! [`Editor::handle`]. `docs/editor-api.md` documents every route.

use std::collections::BTreeMap;
use std::path::PathBuf;
use std::sync::atomic::{AtomicU64, Ordering};
use std::sync::{Arc, Mutex, MutexGuard};
use std::time::Instant;

use glam::{DQuat, DVec3};
use serde::{Deserialize, Serialize};

use super::session::{EditorClip, EditorOptions, PinSpec, Session};
use crate::{Error, write_bvh, write_bvh_file_atomic};

/// The largest request body accepted, bytes.
pub const MAX_BODY_BYTES: usize = 64 * 1024;
/// The most sessions kept at once; creating one more drops the one used
/// least recently.
pub const MAX_SESSIONS: usize = 32;

/// An answer: status, content type, body and, for downloads, a file name.
#[derive(Clone, Debug, PartialEq)]
pub struct Response {
    /// The HTTP status code.
    pub status: u16,
    /// The `Content-Type`.
    pub content_type: &'static str,
    /// The body.
    pub body: Vec<u8>,
    /// For a download, the file name of `Content-Disposition: attachment`.
    pub download_name: Option<String>,
}

impl Response {
    fn json(status: u16, value: &impl Serialize) -> Response {
        match serde_json::to_vec(value) {
            Ok(body) => Response {
                status,
                content_type: "application/json",
                body,
                download_name: None,
            },
            Err(e) => Response::error(&ApiError::new(500, format!("encoding the answer: {e}"))),
        }
    }

    /// The JSON error answer `{"error": message}` with the error's status.
    #[must_use]
    pub fn error(e: &ApiError) -> Response {
        let body = serde_json::to_vec(&ErrorBody { error: &e.message })
            .unwrap_or_else(|_| b"{\"error\":\"?\"}".to_vec());
        Response {
            status: e.status,
            content_type: "application/json",
            body,
            download_name: None,
        }
    }
}

#[derive(Serialize)]
struct ErrorBody<'a> {
    error: &'a str,
}

/// A request that cannot be answered: an HTTP status (4xx for the
/// client's mistakes) and a message naming what is wrong.
#[derive(Clone, Debug, PartialEq, Eq)]
pub struct ApiError {
    /// The HTTP status code.
    pub status: u16,
    /// What is wrong.
    pub message: String,
}

impl ApiError {
    /// An error with `status` and `message`.
    #[must_use]
    pub fn new(status: u16, message: impl Into<String>) -> ApiError {
        ApiError {
            status,
            message: message.into(),
        }
    }

    fn bad(message: impl Into<String>) -> ApiError {
        ApiError::new(400, message)
    }
}

impl From<Error> for ApiError {
    fn from(e: Error) -> ApiError {
        match e {
            e if e.is_argument() => ApiError::new(400, e.message()),
            e => ApiError::new(500, e.to_string()),
        }
    }
}

/// A joint named by name or by index.
#[derive(Clone, Debug, PartialEq, Deserialize)]
#[serde(untagged)]
pub enum JointRef {
    /// By index in the skeleton.
    Index(usize),
    /// By name.
    Name(String),
}

/// The body of a pin request (`POST …/pins`, `PUT …/pins/{id}`).
#[derive(Clone, Debug, PartialEq, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct PinBody {
    /// The joint.
    pub joint: JointRef,
    /// A single frame (or use `frames`).
    #[serde(default)]
    pub frame: Option<usize>,
    /// An inclusive frame range `[first, last]`.
    #[serde(default)]
    pub frames: Option<[usize; 2]>,
    /// The world position `[x, y, z]` to hold, if any.
    #[serde(default)]
    pub position: Option<[f64; 3]>,
    /// The world orientation `[x, y, z, w]` to hold, if any.
    #[serde(default)]
    pub orientation: Option<[f64; 4]>,
}

/// The body of `PUT …/options`: the options to change (absent ones stay).
#[derive(Clone, Debug, Default, PartialEq, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct OptionsBody {
    /// Frames per knot at the coarsest level.
    #[serde(default)]
    pub coarsest_spacing: Option<f64>,
    /// The number of levels.
    #[serde(default)]
    pub levels: Option<usize>,
    /// Hold planted feet.
    #[serde(default)]
    pub hold_feet: Option<bool>,
    /// Interpolate the IK answers at the end.
    #[serde(default)]
    pub exact: Option<bool>,
    /// Apply the clip's joint limits.
    #[serde(default)]
    pub limits: Option<bool>,
}

/// A decoded request.
#[derive(Clone, Debug, PartialEq)]
pub enum Request {
    /// `GET /api/clip`: the clip, its skeleton and original motion.
    Clip,
    /// `POST /api/sessions`: a new session (body: optional options).
    CreateSession {
        /// Its options (absent ones are the defaults).
        options: OptionsBody,
        /// Include the edited motion's points in the answer.
        points: bool,
    },
    /// `GET /api/sessions/{id}`: the session's state.
    GetSession {
        /// The session.
        session: u64,
        /// Include the edited motion's points.
        points: bool,
    },
    /// `DELETE /api/sessions/{id}`.
    DeleteSession(u64),
    /// `POST /api/sessions/{id}/pins`.
    AddPin {
        /// The session.
        session: u64,
        /// The pin.
        pin: PinBody,
        /// Include the edited motion's points in the answer.
        points: bool,
    },
    /// `PUT /api/sessions/{id}/pins/{pin}` (`?merge=1`: one undo step with
    /// the previous edit of this pin, for the moves of a drag).
    UpdatePin {
        /// The session.
        session: u64,
        /// The pin's id.
        id: u64,
        /// What it asks now.
        pin: PinBody,
        /// Merge into the previous undo step when that edited this pin.
        merge: bool,
        /// Include the edited motion's points in the answer.
        points: bool,
    },
    /// `DELETE /api/sessions/{id}/pins/{pin}`.
    RemovePin {
        /// The session.
        session: u64,
        /// The pin's id.
        id: u64,
        /// Include the edited motion's points in the answer.
        points: bool,
    },
    /// `PUT /api/sessions/{id}/options`.
    SetOptions {
        /// The session.
        session: u64,
        /// The changes.
        options: OptionsBody,
        /// Include the edited motion's points in the answer.
        points: bool,
    },
    /// `POST /api/sessions/{id}/undo`.
    Undo {
        /// The session.
        session: u64,
        /// Include the edited motion's points in the answer.
        points: bool,
    },
    /// `POST /api/sessions/{id}/redo`.
    Redo {
        /// The session.
        session: u64,
        /// Include the edited motion's points in the answer.
        points: bool,
    },
    /// `GET /api/sessions/{id}/joints?frame=F`: every joint's world
    /// position and orientation at a frame of the edited motion.
    Joints {
        /// The session.
        session: u64,
        /// The frame.
        frame: usize,
    },
    /// `GET /api/sessions/{id}/export.bvh`: the edited clip as BVH.
    Export(u64),
    /// `POST /api/sessions/{id}/save`: writes the edited clip to the
    /// server's `--save` path.
    Save(u64),
}

/// Decodes a request: `method`, `target` (path and query, as in the HTTP
/// request line) and `body`.
///
/// # Errors
/// 404 for an unknown path, 405 for a method the path does not take, 413
/// for a body over [`MAX_BODY_BYTES`], 400 for a body or query that is not
/// what the route takes (the message names the field, line and column).
pub fn decode(method: &str, target: &str, body: &[u8]) -> Result<Request, ApiError> {
    if body.len() > MAX_BODY_BYTES {
        return Err(ApiError::new(
            413,
            format!(
                "the body has {} bytes; the limit is {MAX_BODY_BYTES}",
                body.len()
            ),
        ));
    }
    let (path, query) = target.split_once('?').unwrap_or((target, ""));
    let query = parse_query(query)?;
    let flag = |name: &str, default: bool| match query.get(name).map(String::as_str) {
        None => Ok(default),
        Some("1" | "true") => Ok(true),
        Some("0" | "false") => Ok(false),
        Some(v) => Err(ApiError::bad(format!("{name}={v}: use 0 or 1"))),
    };
    let points = flag("points", true)?;
    let merge = flag("merge", false)?;
    let segments: Vec<&str> = path.trim_end_matches('/').split('/').collect();
    let not_allowed = || {
        Err(ApiError::new(
            405,
            format!("{method} is not a method of {path}"),
        ))
    };
    match segments.as_slice() {
        ["", "api", "clip"] => match method {
            "GET" => Ok(Request::Clip),
            _ => not_allowed(),
        },
        ["", "api", "sessions"] => match method {
            "POST" => Ok(Request::CreateSession {
                options: if body.iter().all(u8::is_ascii_whitespace) {
                    OptionsBody::default()
                } else {
                    parse_body(body)?
                },
                points,
            }),
            _ => not_allowed(),
        },
        ["", "api", "sessions", s] => {
            let session = parse_id(s, "session")?;
            match method {
                "GET" => Ok(Request::GetSession { session, points }),
                "DELETE" => Ok(Request::DeleteSession(session)),
                _ => not_allowed(),
            }
        }
        ["", "api", "sessions", s, what] => {
            let session = parse_id(s, "session")?;
            match (*what, method) {
                ("pins", "POST") => Ok(Request::AddPin {
                    session,
                    pin: parse_body(body)?,
                    points,
                }),
                ("options", "PUT") => Ok(Request::SetOptions {
                    session,
                    options: parse_body(body)?,
                    points,
                }),
                ("undo", "POST") => Ok(Request::Undo { session, points }),
                ("redo", "POST") => Ok(Request::Redo { session, points }),
                ("save", "POST") => Ok(Request::Save(session)),
                ("export.bvh", "GET") => Ok(Request::Export(session)),
                ("joints", "GET") => {
                    let frame = query
                        .get("frame")
                        .ok_or_else(|| ApiError::bad("joints needs ?frame=F"))?;
                    let frame = frame.parse().map_err(|_| {
                        ApiError::bad(format!("frame={frame} is not a frame number"))
                    })?;
                    Ok(Request::Joints { session, frame })
                }
                ("pins" | "options" | "undo" | "redo" | "save" | "export.bvh" | "joints", _) => {
                    not_allowed()
                }
                _ => Err(ApiError::new(404, format!("no route {path}"))),
            }
        }
        ["", "api", "sessions", s, "pins", p] => {
            let session = parse_id(s, "session")?;
            let id = parse_id(p, "pin")?;
            match method {
                "PUT" => Ok(Request::UpdatePin {
                    session,
                    id,
                    pin: parse_body(body)?,
                    merge,
                    points,
                }),
                "DELETE" => Ok(Request::RemovePin {
                    session,
                    id,
                    points,
                }),
                _ => not_allowed(),
            }
        }
        _ => Err(ApiError::new(404, format!("no route {path}"))),
    }
}

fn parse_id(s: &str, what: &str) -> Result<u64, ApiError> {
    s.parse()
        .map_err(|_| ApiError::new(404, format!("'{s}' is not a {what} id")))
}

fn parse_query(q: &str) -> Result<BTreeMap<String, String>, ApiError> {
    let mut out = BTreeMap::new();
    for part in q.split('&').filter(|p| !p.is_empty()) {
        let (k, v) = part.split_once('=').unwrap_or((part, ""));
        if out.insert(k.to_owned(), v.to_owned()).is_some() {
            return Err(ApiError::bad(format!("query parameter '{k}' given twice")));
        }
    }
    Ok(out)
}

fn parse_body<T: for<'de> Deserialize<'de>>(body: &[u8]) -> Result<T, ApiError> {
    serde_json::from_slice(body).map_err(|e| ApiError::bad(format!("request body: {e}")))
}

struct Slot {
    session: Arc<Mutex<Session>>,
    last_used: Instant,
}

/// The editor behind the HTTP server: one clip, many sessions (one per
/// browser tab or script), each with its own pins and history.
pub struct Editor {
    clip: Arc<EditorClip>,
    sessions: Mutex<BTreeMap<u64, Slot>>,
    next_session: AtomicU64,
    save_path: Option<PathBuf>,
}

impl std::fmt::Debug for Editor {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.debug_struct("Editor")
            .field("clip", &self.clip.name())
            .field("save_path", &self.save_path)
            .finish_non_exhaustive()
    }
}

fn lock<T>(m: &Mutex<T>) -> MutexGuard<'_, T> {
    // A panic while a session was locked leaves it as it was before the
    // edit at worst (edits commit only after a successful fit).
    m.lock().unwrap_or_else(std::sync::PoisonError::into_inner)
}

impl Editor {
    /// An editor of `clip`; `save_path` is where `POST …/save` writes
    /// (atomically), `None` to refuse saving. The server writes nothing
    /// else.
    #[must_use]
    pub fn new(clip: EditorClip, save_path: Option<PathBuf>) -> Editor {
        Editor {
            clip: Arc::new(clip),
            sessions: Mutex::new(BTreeMap::new()),
            next_session: AtomicU64::new(1),
            save_path,
        }
    }

    /// The clip edited.
    #[must_use]
    pub fn clip(&self) -> &Arc<EditorClip> {
        &self.clip
    }

    /// Answers one request; never panics on any input (see [`decode`] for
    /// the errors).
    #[must_use]
    pub fn handle(&self, method: &str, target: &str, body: &[u8]) -> Response {
        match decode(method, target, body).and_then(|r| self.answer(r)) {
            Ok(r) => r,
            Err(e) => Response::error(&e),
        }
    }

    fn session(&self, id: u64) -> Result<Arc<Mutex<Session>>, ApiError> {
        let mut sessions = lock(&self.sessions);
        let slot = sessions.get_mut(&id).ok_or_else(|| {
            ApiError::new(
                404,
                format!("no session {id} (it may have been closed; create a new one)"),
            )
        })?;
        slot.last_used = Instant::now();
        Ok(Arc::clone(&slot.session))
    }

    fn answer(&self, request: Request) -> Result<Response, ApiError> {
        match request {
            Request::Clip => Ok(Response::json(200, &self.clip_json())),
            Request::CreateSession { options, points } => self.create_session(&options, points),
            Request::GetSession { session, points } => {
                let s = self.session(session)?;
                let mut s = lock(&s);
                Ok(Response::json(200, &state(session, &mut s, points, None)))
            }
            Request::DeleteSession(id) => {
                lock(&self.sessions)
                    .remove(&id)
                    .ok_or_else(|| ApiError::new(404, format!("no session {id}")))?;
                Ok(Response::json(200, &serde_json::json!({ "deleted": id })))
            }
            Request::AddPin {
                session,
                pin,
                points,
            } => {
                let s = self.session(session)?;
                let mut s = lock(&s);
                let spec = self.pin_spec(&pin)?;
                let id = s.add_pin(spec)?;
                Ok(Response::json(
                    201,
                    &state(session, &mut s, points, Some(id)),
                ))
            }
            Request::UpdatePin {
                session,
                id,
                pin,
                merge,
                points,
            } => {
                let s = self.session(session)?;
                let mut s = lock(&s);
                let spec = self.pin_spec(&pin)?;
                s.update_pin_with(id, spec, merge).map_err(not_found_pin)?;
                Ok(Response::json(
                    200,
                    &state(session, &mut s, points, Some(id)),
                ))
            }
            Request::RemovePin {
                session,
                id,
                points,
            } => {
                let s = self.session(session)?;
                let mut s = lock(&s);
                s.remove_pin(id).map_err(not_found_pin)?;
                Ok(Response::json(200, &state(session, &mut s, points, None)))
            }
            Request::SetOptions {
                session,
                options,
                points,
            } => {
                let s = self.session(session)?;
                let mut s = lock(&s);
                let o = merge_options(s.options(), &options);
                s.set_options(o)?;
                Ok(Response::json(200, &state(session, &mut s, points, None)))
            }
            Request::Undo { session, points } => self.undo_redo(session, points, true),
            Request::Redo { session, points } => self.undo_redo(session, points, false),
            Request::Joints { session, frame } => self.joints(session, frame),
            Request::Export(session) => {
                let s = self.session(session)?;
                let clip = lock(&s).edited_clip();
                let mut body = Vec::new();
                write_bvh(&mut body, &clip)?;
                Ok(Response {
                    status: 200,
                    content_type: "application/octet-stream",
                    body,
                    download_name: Some(self.export_name()),
                })
            }
            Request::Save(session) => self.save(session),
        }
    }

    /// `POST /api/sessions`: a new session (the least recently used one
    /// closed beyond [`MAX_SESSIONS`]).
    fn create_session(&self, options: &OptionsBody, points: bool) -> Result<Response, ApiError> {
        let options = merge_options(EditorOptions::default(), options);
        let session = Session::new(Arc::clone(&self.clip), options)?;
        let id = self.next_session.fetch_add(1, Ordering::Relaxed);
        let session = Arc::new(Mutex::new(session));
        {
            let mut sessions = lock(&self.sessions);
            while sessions.len() >= MAX_SESSIONS {
                let oldest = sessions
                    .iter()
                    .min_by_key(|(_, s)| s.last_used)
                    .map(|(k, _)| *k);
                match oldest {
                    Some(k) => sessions.remove(&k),
                    None => break,
                };
            }
            sessions.insert(
                id,
                Slot {
                    session: Arc::clone(&session),
                    last_used: Instant::now(),
                },
            );
        }
        let mut s = lock(&session);
        Ok(Response::json(201, &state(id, &mut s, points, None)))
    }

    /// `POST …/undo` (`undo`) or `…/redo`.
    fn undo_redo(&self, session: u64, points: bool, undo: bool) -> Result<Response, ApiError> {
        let s = self.session(session)?;
        let mut s = lock(&s);
        let done = if undo { s.undo()? } else { s.redo()? };
        if !done {
            return Err(ApiError::new(
                409,
                if undo {
                    "nothing to undo"
                } else {
                    "nothing to redo"
                },
            ));
        }
        Ok(Response::json(200, &state(session, &mut s, points, None)))
    }

    /// `GET …/joints?frame=F`: every joint's world transform at frame `F`.
    fn joints(&self, session: u64, frame: usize) -> Result<Response, ApiError> {
        let s = self.session(session)?;
        let mut s = lock(&s);
        if frame >= self.clip.frames() {
            return Err(ApiError::bad(format!(
                "frame {frame} is outside the clip's frames 0..={}",
                self.clip.frames() - 1
            )));
        }
        let sk = &self.clip.clip().skeleton;
        let joints: Vec<JointJson> = (0..sk.len())
            .map(|j| {
                let w = s.world(frame, j);
                JointJson {
                    name: sk.joint(j).name.clone(),
                    position: w.position_world.to_array(),
                    orientation: w.rotation_world.to_array(),
                }
            })
            .collect();
        Ok(Response::json(
            200,
            &serde_json::json!({ "frame": frame, "joints": joints }),
        ))
    }

    /// `POST …/save`: the edited clip written over `--save PATH`.
    fn save(&self, session: u64) -> Result<Response, ApiError> {
        let Some(path) = &self.save_path else {
            return Err(ApiError::new(
                403,
                "the server was started without --save PATH, so it writes nothing",
            ));
        };
        let s = self.session(session)?;
        let clip = lock(&s).edited_clip();
        write_bvh_file_atomic(path, &clip, true)?;
        Ok(Response::json(
            200,
            &serde_json::json!({ "saved": path.display().to_string() }),
        ))
    }

    fn export_name(&self) -> String {
        let stem = std::path::Path::new(self.clip.name())
            .file_stem()
            .and_then(|s| s.to_str())
            .filter(|s| !s.is_empty())
            .unwrap_or("clip");
        let safe: String = stem
            .chars()
            .map(|c| {
                if c.is_ascii_alphanumeric() || "-_.".contains(c) {
                    c
                } else {
                    '_'
                }
            })
            .collect();
        format!("{safe}-edited.bvh")
    }

    fn pin_spec(&self, pin: &PinBody) -> Result<PinSpec, ApiError> {
        let sk = &self.clip.clip().skeleton;
        let joint = match &pin.joint {
            JointRef::Index(i) if *i < sk.len() => *i,
            JointRef::Index(i) => {
                return Err(ApiError::bad(format!(
                    "joint {i} is out of range: the skeleton has {} joints",
                    sk.len()
                )));
            }
            JointRef::Name(n) => self
                .clip
                .joint_index(n)
                .ok_or_else(|| ApiError::bad(format!("no joint named '{n}' in the skeleton")))?,
        };
        let (first, last) = match (pin.frame, pin.frames) {
            (Some(f), None) => (f, f),
            (None, Some([a, b])) => (a, b),
            _ => {
                return Err(ApiError::bad(
                    "a pin needs exactly one of \"frame\" or \"frames\"",
                ));
            }
        };
        Ok(PinSpec {
            joint,
            first,
            last,
            position: pin.position.map(DVec3::from_array),
            orientation: pin.orientation.map(DQuat::from_array),
        })
    }

    fn clip_json(&self) -> ClipJson {
        let c = &self.clip;
        let sk = &c.clip().skeleton;
        let mut parents: Vec<Option<usize>> = (0..sk.len()).map(|j| sk.parent(j)).collect();
        parents.extend(c.end_sites().iter().map(|&j| Some(j)));
        let intervals = |foot: crate::Foot| {
            c.contacts().map_or_else(Vec::new, |k| {
                k.foot(foot).foot.iter().map(|r| [r.start, r.end]).collect()
            })
        };
        ClipJson {
            name: c.name().to_owned(),
            frames: c.frames(),
            frame_time: c.clip().motion.frame_time(),
            height: c.height(),
            joints: (0..sk.len()).map(|j| sk.joint(j).name.clone()).collect(),
            parents,
            points_per_frame: c.point_count(),
            original: c.original_points(),
            contacts: ContactsJson {
                left: intervals(crate::Foot::Left),
                right: intervals(crate::Foot::Right),
            },
            can_save: self.save_path.is_some(),
        }
    }
}

fn not_found_pin(e: Error) -> ApiError {
    match e {
        Error::NotFound { what } => ApiError::new(404, what),
        e => e.into(),
    }
}

fn merge_options(mut o: EditorOptions, b: &OptionsBody) -> EditorOptions {
    if let Some(v) = b.coarsest_spacing {
        o.coarsest_spacing = v;
    }
    if let Some(v) = b.levels {
        o.levels = v;
    }
    if let Some(v) = b.hold_feet {
        o.hold_feet = v;
    }
    if let Some(v) = b.exact {
        o.exact = v;
    }
    if let Some(v) = b.limits {
        o.limits = v;
    }
    o
}

#[derive(Serialize)]
struct JointJson {
    name: String,
    position: [f64; 3],
    orientation: [f64; 4],
}

#[derive(Serialize)]
struct ClipJson {
    name: String,
    frames: usize,
    frame_time: f64,
    height: f64,
    joints: Vec<String>,
    /// Per drawn point (joints, then End Sites), its parent point.
    parents: Vec<Option<usize>>,
    points_per_frame: usize,
    original: Vec<f64>,
    contacts: ContactsJson,
    can_save: bool,
}

#[derive(Serialize)]
struct ContactsJson {
    left: Vec<[usize; 2]>,
    right: Vec<[usize; 2]>,
}

#[derive(Serialize)]
struct StateJson {
    session: u64,
    revision: usize,
    can_undo: bool,
    can_redo: bool,
    options: OptionsJson,
    pins: Vec<PinJson>,
    #[serde(skip_serializing_if = "Option::is_none")]
    pin: Option<u64>,
    fit: FitJson,
    #[serde(skip_serializing_if = "Option::is_none")]
    points: Option<Vec<f64>>,
}

#[derive(Serialize)]
struct OptionsJson {
    coarsest_spacing: f64,
    levels: usize,
    hold_feet: bool,
    exact: bool,
    limits: bool,
}

#[derive(Serialize)]
struct PinJson {
    id: u64,
    joint: String,
    joint_index: usize,
    frames: [usize; 2],
    position: Option<[f64; 3]>,
    orientation: Option<[f64; 4]>,
    residual_percent: f64,
    orientation_error_degrees: f64,
}

#[derive(Serialize)]
struct FitJson {
    milliseconds: f64,
    constrained_frames: usize,
    max_error_percent: f64,
    levels: Vec<LevelJson>,
}

#[derive(Serialize)]
struct LevelJson {
    frames_per_knot: f64,
    max_error_percent: f64,
    /// The frame of `max_error_percent` (null without position-type
    /// constraints).
    max_error_frame: Option<usize>,
    mean_error_percent: f64,
    milliseconds: f64,
    reused_frames: usize,
    ik_iterations: usize,
}

fn finite(x: f64) -> f64 {
    if x.is_finite() { x } else { f64::MAX }
}

fn state(id: u64, s: &mut Session, points: bool, pin: Option<u64>) -> StateJson {
    let o = s.options();
    let sk = &s.clip().clip().skeleton;
    let fit = s.last_fit();
    let pins = s
        .pins()
        .iter()
        .enumerate()
        .map(|(i, p)| {
            let r = fit.and_then(|f| f.residuals.get(i));
            PinJson {
                id: p.id,
                joint: sk.joint(p.spec.joint).name.clone(),
                joint_index: p.spec.joint,
                frames: [p.spec.first, p.spec.last],
                position: p.spec.position.map(|v| v.to_array()),
                orientation: p.spec.orientation.map(|q| q.to_array()),
                residual_percent: r.map_or(0.0, |r| finite(r.position_percent)),
                orientation_error_degrees: r.map_or(0.0, |r| finite(r.orientation_degrees)),
            }
        })
        .collect();
    let fit = fit.map_or(
        FitJson {
            milliseconds: 0.0,
            constrained_frames: 0,
            max_error_percent: 0.0,
            levels: Vec::new(),
        },
        |f| FitJson {
            milliseconds: f.seconds * 1e3,
            constrained_frames: f.report.constrained_frames,
            max_error_percent: finite(f.report.final_max_error_percent()),
            levels: f
                .report
                .levels
                .iter()
                .map(|l| LevelJson {
                    frames_per_knot: l.frames_per_knot,
                    max_error_percent: finite(l.max_error_percent),
                    max_error_frame: l.max_error_frame,
                    mean_error_percent: finite(l.mean_error_percent),
                    milliseconds: l.seconds * 1e3,
                    reused_frames: l.reused_frames,
                    ik_iterations: l.ik_iterations,
                })
                .collect(),
        },
    );
    StateJson {
        session: id,
        revision: s.revision(),
        can_undo: s.can_undo(),
        can_redo: s.can_redo(),
        options: OptionsJson {
            coarsest_spacing: o.coarsest_spacing,
            levels: o.levels,
            hold_feet: o.hold_feet,
            exact: o.exact,
            limits: o.limits,
        },
        pins,
        pin,
        fit,
        points: points.then(|| s.points()),
    }
}
