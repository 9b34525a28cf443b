//! The editor's HTTP JSON API, independent of any HTTP library: a request
//! (method, path with query, body) is decoded by [`decode`] and answered by
//! [`Editor::handle`]. `docs/editor-api.md` documents every route.

use std::collections::BTreeMap;
use std::path::PathBuf;
use std::sync::{Arc, Mutex, MutexGuard, TryLockError};
use std::time::{Duration, Instant};

use glam::{DQuat, DVec3};
use serde::{Deserialize, Serialize};

use super::session::{EditorClip, EditorOptions, PinSpec, Session};
use crate::{Clip, Error, write_bvh, write_bvh_file_atomic};

/// The largest request body accepted, bytes.
pub const MAX_BODY_BYTES: usize = 64 * 1024;
/// The most sessions kept at once (see [`Editor`] for which one a new
/// session may close).
pub const MAX_SESSIONS: usize = 32;
/// The default memory budget of all sessions together
/// ([`Editor::with_memory_budget`]): 2 GiB.
pub const DEFAULT_MEMORY_BUDGET: u64 = 2 << 30;
/// A session with unsaved edits that has not been used for this long (a
/// day) counts as abandoned: a new session may close it for room.
pub const ABANDONED_AFTER: Duration = Duration::from_secs(24 * 60 * 60);
/// The length of a session id: 32 hex digits, 128 random bits.
const SESSION_ID_DIGITS: usize = 32;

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
    /// A frame range `[start, end]`, end exclusive (`start..end`), as in
    /// constraint files and on the command line.
    #[serde(default)]
    pub frames: Option<[usize; 2]>,
    /// The same range in the API's old form, `[first, last]` inclusive
    /// (an alias of `frames: [first, last + 1]`).
    #[serde(default)]
    pub frames_inclusive: Option<[usize; 2]>,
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
        session: String,
        /// Include the edited motion's points.
        points: bool,
    },
    /// `DELETE /api/sessions/{id}`.
    DeleteSession(String),
    /// `POST /api/sessions/{id}/pins`.
    AddPin {
        /// The session.
        session: String,
        /// The pin.
        pin: PinBody,
        /// Include the edited motion's points in the answer.
        points: bool,
    },
    /// `PUT /api/sessions/{id}/pins/{pin}` (`?merge=1`: one undo step with
    /// the previous edit of this pin, for the moves of a drag).
    UpdatePin {
        /// The session.
        session: String,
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
        session: String,
        /// The pin's id.
        id: u64,
        /// Include the edited motion's points in the answer.
        points: bool,
    },
    /// `PUT /api/sessions/{id}/options`.
    SetOptions {
        /// The session.
        session: String,
        /// The changes.
        options: OptionsBody,
        /// Include the edited motion's points in the answer.
        points: bool,
    },
    /// `POST /api/sessions/{id}/undo`.
    Undo {
        /// The session.
        session: String,
        /// Include the edited motion's points in the answer.
        points: bool,
    },
    /// `POST /api/sessions/{id}/redo`.
    Redo {
        /// The session.
        session: String,
        /// Include the edited motion's points in the answer.
        points: bool,
    },
    /// `GET /api/sessions/{id}/joints?frame=F`: every joint's world
    /// position and orientation at a frame of the edited motion.
    Joints {
        /// The session.
        session: String,
        /// The frame.
        frame: usize,
    },
    /// `GET /api/sessions/{id}/export.bvh`: the edited clip as BVH.
    Export(String),
    /// `POST /api/sessions/{id}/save`: writes the edited clip to the
    /// server's `--save` path.
    Save(String),
}

/// Decodes a request: `method`, `target` (path and query, as in the HTTP
/// request line) and `body`.
///
/// # Errors
/// 404 for an unknown path (a session id that is not 32 hex digits
/// included), 405 for a method the path does not take, 413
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
            let session = parse_session(s)?;
            match method {
                "GET" => Ok(Request::GetSession { session, points }),
                "DELETE" => Ok(Request::DeleteSession(session)),
                _ => not_allowed(),
            }
        }
        ["", "api", "sessions", s, what] => {
            let session = parse_session(s)?;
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
            let session = parse_session(s)?;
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

/// A session id as the server makes them: 32 lowercase hex digits.
fn parse_session(s: &str) -> Result<String, ApiError> {
    if s.len() == SESSION_ID_DIGITS && s.bytes().all(|b| matches!(b, b'0'..=b'9' | b'a'..=b'f')) {
        return Ok(s.to_owned());
    }
    let shown: String = s.chars().take(40).collect();
    Err(ApiError::new(
        404,
        format!(
            "'{shown}' is not a session id (the server's ids are {SESSION_ID_DIGITS} hex digits; POST /api/sessions makes one)"
        ),
    ))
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

/// A session and whether it has edits that were neither saved nor
/// exported.
struct Entry {
    session: Session,
    /// Edits made: changes of pins or options, undos and redos.
    edits: u64,
    /// `edits` when the edited clip was last saved or exported.
    saved: u64,
}

impl Entry {
    fn unsaved(&self) -> bool {
        self.edits != self.saved
    }
}

struct Slot {
    entry: Arc<Mutex<Entry>>,
    last_used: Instant,
    /// The bytes charged against the budget: the largest estimate of any
    /// state the session has had (undo and redo return only to those).
    bytes: u64,
}

impl Slot {
    /// Whether a new session (or another session's growth) may close this
    /// one: nobody is using it now, and it has no unsaved edits or was
    /// abandoned ([`ABANDONED_AFTER`]).
    fn closable(&self, now: Instant) -> bool {
        if Arc::strong_count(&self.entry) > 1 {
            return false; // a request holds it
        }
        let unsaved = match self.entry.try_lock() {
            Ok(e) => e.unsaved(),
            Err(TryLockError::Poisoned(p)) => p.into_inner().unsaved(),
            Err(TryLockError::WouldBlock) => return false,
        };
        !unsaved || now.duration_since(self.last_used) >= ABANDONED_AFTER
    }
}

/// The open sessions and those being built.
#[derive(Default)]
struct Sessions {
    slots: BTreeMap<String, Slot>,
    /// Sessions being built and the bytes reserved for them.
    building: usize,
    reserved: u64,
}

impl Sessions {
    fn used(&self) -> u64 {
        self.slots
            .values()
            .fold(self.reserved, |sum, s| sum.saturating_add(s.bytes))
    }

    /// The least recently used closable session other than `keep`.
    fn closable(&self, keep: Option<&str>, now: Instant) -> Option<String> {
        self.slots
            .iter()
            .filter(|(k, s)| Some(k.as_str()) != keep && s.closable(now))
            .min_by_key(|(_, s)| s.last_used)
            .map(|(k, _)| k.clone())
    }
}

/// Bytes reserved for a session being built; given back when dropped
/// unless [`Reservation::complete`] turned them into the session's slot.
struct Reservation<'a> {
    editor: &'a Editor,
    bytes: u64,
    done: bool,
}

impl Reservation<'_> {
    fn complete(mut self, id: String, slot: Slot) {
        let mut s = lock(&self.editor.sessions);
        s.building = s.building.saturating_sub(1);
        s.reserved = s.reserved.saturating_sub(self.bytes);
        s.slots.insert(id, slot);
        self.done = true;
    }
}

impl Drop for Reservation<'_> {
    fn drop(&mut self) {
        if !self.done {
            let mut s = lock(&self.editor.sessions);
            s.building = s.building.saturating_sub(1);
            s.reserved = s.reserved.saturating_sub(self.bytes);
        }
    }
}

/// Bytes for messages: MiB below a GiB, else GiB (`512.0 MiB`,
/// `2.00 GiB`).
#[must_use]
pub fn show_bytes(bytes: u64) -> String {
    let b = bytes as f64;
    if b < f64::from(1u32 << 30) {
        format!("{:.1} MiB", b / f64::from(1u32 << 20))
    } else {
        format!("{:.2} GiB", b / f64::from(1u32 << 30))
    }
}

/// A new session id: 128 bits from the operating system's random number
/// generator, as 32 lowercase hex digits.
fn new_session_id() -> Result<String, ApiError> {
    let mut bytes = [0u8; SESSION_ID_DIGITS / 2];
    getrandom::fill(&mut bytes).map_err(|e| {
        ApiError::new(
            500,
            format!("the operating system's random number generator failed: {e}"),
        )
    })?;
    Ok(bytes.iter().fold(String::new(), |mut s, b| {
        s.push_str(&format!("{b:02x}"));
        s
    }))
}

/// The frames a pin covers, 0 for an invalid range (refused later).
fn pin_frames(spec: &PinSpec, frames: usize) -> usize {
    if spec.first <= spec.last && spec.last < frames {
        spec.last - spec.first + 1
    } else {
        0
    }
}

/// The editor behind the HTTP server: one clip, many sessions (one per
/// browser tab or script), each with its own pins and history.
///
/// Session ids are 128 random bits, so one client cannot name another's
/// session. The sessions share a memory budget
/// ([`Editor::with_memory_budget`], default [`DEFAULT_MEMORY_BUDGET`]):
/// each is charged [`EditorClip::session_bytes`] for the largest state it
/// has had, checked before a session is built and before an edit (pins or
/// options) makes it larger. A new session, or a session's growth, may
/// close another session only if nobody is using it at that moment and it
/// has no unsaved edits (every edit since it was last saved or exported),
/// or it has not been used for [`ABANDONED_AFTER`]; the least recently
/// used such session goes first. The same holds for the count limit
/// [`MAX_SESSIONS`]. When nothing may be closed the request gets 503 with
/// the budget and the estimate, and nothing changes.
pub struct Editor {
    clip: Arc<EditorClip>,
    sessions: Mutex<Sessions>,
    save_path: Option<PathBuf>,
    memory_budget: u64,
}

impl std::fmt::Debug for Editor {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.debug_struct("Editor")
            .field("clip", &self.clip.name())
            .field("save_path", &self.save_path)
            .field("memory_budget", &self.memory_budget)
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
    /// else. The sessions' memory budget is [`DEFAULT_MEMORY_BUDGET`].
    #[must_use]
    pub fn new(clip: EditorClip, save_path: Option<PathBuf>) -> Editor {
        Editor {
            clip: Arc::new(clip),
            sessions: Mutex::new(Sessions::default()),
            save_path,
            memory_budget: DEFAULT_MEMORY_BUDGET,
        }
    }

    /// The editor with `bytes` as the memory budget of all its sessions
    /// together (estimated by [`EditorClip::session_bytes`]).
    #[must_use]
    pub fn with_memory_budget(mut self, bytes: u64) -> Editor {
        self.memory_budget = bytes;
        self
    }

    /// The memory budget of all sessions together, bytes.
    #[must_use]
    pub fn memory_budget(&self) -> u64 {
        self.memory_budget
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

    /// The edited clip of session `id` (the session's motion now) and its
    /// revision, for views the API does not draw itself (the command
    /// line's robot view).
    ///
    /// # Errors
    /// 404 when there is no such session.
    pub fn edited_clip(&self, id: &str) -> Result<(Clip, usize), ApiError> {
        let e = self.session(id)?;
        let e = lock(&e);
        Ok((e.session.edited_clip(), e.session.revision()))
    }

    fn session(&self, id: &str) -> Result<Arc<Mutex<Entry>>, ApiError> {
        let mut sessions = lock(&self.sessions);
        let slot = sessions.slots.get_mut(id).ok_or_else(|| {
            ApiError::new(
                404,
                format!("no session {id} (it may have been closed; create a new one)"),
            )
        })?;
        slot.last_used = Instant::now();
        Ok(Arc::clone(&slot.entry))
    }

    /// Closes sessions ([`Slot::closable`], never `keep`) until `extra`
    /// more bytes fit the budget and, with `new_session`, one more
    /// session fits [`MAX_SESSIONS`]; `what` names what needs the room.
    fn make_room(
        &self,
        sessions: &mut Sessions,
        extra: u64,
        new_session: bool,
        keep: Option<&str>,
        what: &str,
    ) -> Result<(), ApiError> {
        let now = Instant::now();
        loop {
            let count_ok = !new_session || sessions.slots.len() + sessions.building < MAX_SESSIONS;
            let used = sessions.used();
            let bytes_ok = used.saturating_add(extra) <= self.memory_budget;
            if count_ok && bytes_ok {
                return Ok(());
            }
            if let Some(k) = sessions.closable(keep, now) {
                sessions.slots.remove(&k);
                continue;
            }
            return Err(if count_ok {
                ApiError::new(
                    503,
                    format!(
                        "no memory for {what}: it needs about {} more, and the {} open sessions \
                         hold about {} of the {} memory budget for sessions, each in use or with \
                         unsaved edits; save or close one, or try again later",
                        show_bytes(extra),
                        sessions.slots.len() + sessions.building,
                        show_bytes(used),
                        show_bytes(self.memory_budget)
                    ),
                )
            } else {
                ApiError::new(
                    503,
                    format!(
                        "{MAX_SESSIONS} sessions are open, the most kept, each in use or with \
                         unsaved edits; save or close one (DELETE /api/sessions/{{id}}), or try \
                         again later"
                    ),
                )
            });
        }
    }

    /// Raises the charge of session `id` to `need` bytes if that is more,
    /// closing other sessions for room; 503 when there is none.
    fn charge(&self, id: &str, need: u64) -> Result<(), ApiError> {
        if need > self.memory_budget {
            return Err(ApiError::new(
                503,
                format!(
                    "this edit would make the session need about {}, more than the {} memory \
                     budget for sessions",
                    show_bytes(need),
                    show_bytes(self.memory_budget)
                ),
            ));
        }
        let mut s = lock(&self.sessions);
        let Some(current) = s.slots.get(id).map(|slot| slot.bytes) else {
            return Ok(()); // closed meanwhile: nothing to charge
        };
        if need <= current {
            return Ok(());
        }
        self.make_room(&mut s, need - current, false, Some(id), "this edit")?;
        if let Some(slot) = s.slots.get_mut(id) {
            slot.bytes = need;
        }
        Ok(())
    }

    fn answer(&self, request: Request) -> Result<Response, ApiError> {
        match request {
            Request::Clip => Ok(Response::json(200, &self.clip_json())),
            Request::CreateSession { options, points } => self.create_session(&options, points),
            Request::GetSession { session, points } => {
                let e = self.session(&session)?;
                let mut e = lock(&e);
                Ok(Response::json(
                    200,
                    &state(&session, &mut e.session, points, None),
                ))
            }
            Request::DeleteSession(id) => {
                lock(&self.sessions)
                    .slots
                    .remove(&id)
                    .ok_or_else(|| ApiError::new(404, format!("no session {id}")))?;
                Ok(Response::json(200, &serde_json::json!({ "deleted": id })))
            }
            Request::AddPin {
                session,
                pin,
                points,
            } => {
                let e = self.session(&session)?;
                let mut e = lock(&e);
                let spec = self.pin_spec(&pin)?;
                let frames = e.session.pin_frames() + pin_frames(&spec, self.clip.frames());
                let options = e.session.options();
                self.charge(&session, self.clip.session_bytes(&options, frames))?;
                let id = e.session.add_pin(spec)?;
                e.edits += 1;
                Ok(Response::json(
                    201,
                    &state(&session, &mut e.session, points, Some(id)),
                ))
            }
            Request::UpdatePin {
                session,
                id,
                pin,
                merge,
                points,
            } => {
                let e = self.session(&session)?;
                let mut e = lock(&e);
                let spec = self.pin_spec(&pin)?;
                let n = self.clip.frames();
                let old = e
                    .session
                    .pins()
                    .iter()
                    .find(|p| p.id == id)
                    .map_or(0, |p| pin_frames(&p.spec, n));
                let frames = e.session.pin_frames().saturating_sub(old) + pin_frames(&spec, n);
                let options = e.session.options();
                self.charge(&session, self.clip.session_bytes(&options, frames))?;
                e.session
                    .update_pin_with(id, spec, merge)
                    .map_err(not_found_pin)?;
                e.edits += 1;
                Ok(Response::json(
                    200,
                    &state(&session, &mut e.session, points, Some(id)),
                ))
            }
            Request::RemovePin {
                session,
                id,
                points,
            } => {
                let e = self.session(&session)?;
                let mut e = lock(&e);
                e.session.remove_pin(id).map_err(not_found_pin)?;
                e.edits += 1;
                Ok(Response::json(
                    200,
                    &state(&session, &mut e.session, points, None),
                ))
            }
            Request::SetOptions {
                session,
                options,
                points,
            } => {
                let e = self.session(&session)?;
                let mut e = lock(&e);
                let o = merge_options(e.session.options(), &options);
                o.validate()?;
                let frames = e.session.pin_frames();
                self.charge(&session, self.clip.session_bytes(&o, frames))?;
                e.session.set_options(o)?;
                e.edits += 1;
                Ok(Response::json(
                    200,
                    &state(&session, &mut e.session, points, None),
                ))
            }
            Request::Undo { session, points } => self.undo_redo(&session, points, true),
            Request::Redo { session, points } => self.undo_redo(&session, points, false),
            Request::Joints { session, frame } => self.joints(&session, frame),
            Request::Export(session) => {
                let e = self.session(&session)?;
                let (clip, edits) = {
                    let e = lock(&e);
                    (e.session.edited_clip(), e.edits)
                };
                let mut body = Vec::new();
                write_bvh(&mut body, &clip)?;
                let mut e = lock(&e);
                e.saved = e.saved.max(edits);
                Ok(Response {
                    status: 200,
                    content_type: "application/octet-stream",
                    body,
                    download_name: Some(self.export_name()),
                })
            }
            Request::Save(session) => self.save(&session),
        }
    }

    /// `POST /api/sessions`: a new session, if it fits the budget and the
    /// count (closing others as the type's doc says).
    fn create_session(&self, options: &OptionsBody, points: bool) -> Result<Response, ApiError> {
        let options = merge_options(EditorOptions::default(), options);
        options.validate()?;
        let need = self.clip.session_bytes(&options, 0);
        if need > self.memory_budget {
            return Err(ApiError::new(
                503,
                format!(
                    "a session of this clip ({} frames × {} joints) needs about {}, more than \
                     the {} memory budget for sessions",
                    self.clip.frames(),
                    self.clip.clip().skeleton.len(),
                    show_bytes(need),
                    show_bytes(self.memory_budget)
                ),
            ));
        }
        let (id, reservation) = {
            let mut s = lock(&self.sessions);
            self.make_room(&mut s, need, true, None, "a new session")?;
            let id = loop {
                let id = new_session_id()?;
                if !s.slots.contains_key(&id) {
                    break id;
                }
            };
            s.building += 1;
            s.reserved = s.reserved.saturating_add(need);
            (
                id,
                Reservation {
                    editor: self,
                    bytes: need,
                    done: false,
                },
            )
        };
        // Built outside the lock (a long clip takes seconds); its bytes
        // are reserved meanwhile.
        let session = Session::new(Arc::clone(&self.clip), options)?;
        let entry = Arc::new(Mutex::new(Entry {
            session,
            edits: 0,
            saved: 0,
        }));
        reservation.complete(
            id.clone(),
            Slot {
                entry: Arc::clone(&entry),
                last_used: Instant::now(),
                bytes: need,
            },
        );
        let mut e = lock(&entry);
        Ok(Response::json(
            201,
            &state(&id, &mut e.session, points, None),
        ))
    }

    /// `POST …/undo` (`undo`) or `…/redo`.
    fn undo_redo(&self, session: &str, points: bool, undo: bool) -> Result<Response, ApiError> {
        let e = self.session(session)?;
        let mut e = lock(&e);
        let done = if undo {
            e.session.undo()?
        } else {
            e.session.redo()?
        };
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
        e.edits += 1;
        Ok(Response::json(
            200,
            &state(session, &mut e.session, points, None),
        ))
    }

    /// `GET …/joints?frame=F`: every joint's world transform at frame `F`.
    fn joints(&self, session: &str, frame: usize) -> Result<Response, ApiError> {
        let e = self.session(session)?;
        let mut e = lock(&e);
        if frame >= self.clip.frames() {
            return Err(ApiError::bad(format!(
                "frame {frame} is outside the clip's frames 0..={}",
                self.clip.frames() - 1
            )));
        }
        let sk = &self.clip.clip().skeleton;
        let joints: Vec<JointJson> = (0..sk.len())
            .map(|j| {
                let w = e.session.world(frame, j);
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
    fn save(&self, session: &str) -> Result<Response, ApiError> {
        let Some(path) = &self.save_path else {
            return Err(ApiError::new(
                403,
                "the server was started without --save PATH, so it writes nothing",
            ));
        };
        let e = self.session(session)?;
        let (clip, edits) = {
            let e = lock(&e);
            (e.session.edited_clip(), e.edits)
        };
        write_bvh_file_atomic(path, &clip, true)?;
        let mut e = lock(&e);
        e.saved = e.saved.max(edits);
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
        let (first, last) = match (pin.frame, pin.frames, pin.frames_inclusive) {
            (Some(f), None, None) => (f, f),
            (None, Some([a, b]), None) if b > a => (a, b - 1),
            (None, Some([a, b]), None) => {
                return Err(ApiError::bad(format!(
                    "frames [{a}, {b}] is an empty range: the end is exclusive ([start, end], start < end; [{a}, {}] is frame {a} alone)",
                    a + 1
                )));
            }
            (None, None, Some([a, b])) => (a, b),
            _ => {
                return Err(ApiError::bad(
                    "a pin needs exactly one of \"frame\", \"frames\" ([start, end], end exclusive) or \"frames_inclusive\" ([first, last])",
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
    session: String,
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
    /// `[start, end]`, end exclusive.
    frames: [usize; 2],
    /// `[first, last]`: the same range in the old, inclusive form.
    frames_inclusive: [usize; 2],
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

fn state(id: &str, s: &mut Session, points: bool, pin: Option<u64>) -> StateJson {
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
                frames: [p.spec.first, p.spec.last + 1],
                frames_inclusive: [p.spec.first, p.spec.last],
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
        session: id.to_owned(),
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
