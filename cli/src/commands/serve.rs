//! `spacetime serve CLIP.bvh [--port P] [--open] [--save PATH]
//! [--memory-budget SIZE]`: the browser motion editor. The HTTP transport
//! only; the editor itself (the JSON API, sessions, refits, the sessions'
//! memory budget) is `spacetime::editor`.
//!
//! HTTP/1.1 with keep-alive, one thread per connection: a slow or
//! half-open client holds only its own thread. A request head must arrive
//! within [`HEAD_TIMEOUT`] (an idle kept-alive connection is closed after
//! it too), a body within [`BODY_TIMEOUT`] after its head, and a write
//! that makes no progress for [`IO_TIMEOUT`] closes the connection. At
//! most [`MAX_CONNECTIONS`] are served at once and
//! [`MAX_CONNECTIONS_PER_CLIENT`] from one peer address; more get 503.
//! Request heads are parsed by `httparse` and may be at most
//! [`MAX_HEAD_BYTES`] (431); bodies need a `Content-Length` and may be at
//! most the API's limit (413 otherwise, before they are read). A panic
//! inside a request gets a 500 and leaves the server running.
//!
//! Requests from other sites: on loopback the `Host` must be the
//! machine's own (DNS rebinding); a state-changing request (`POST`, `PUT`,
//! `DELETE`, `PATCH`) is refused (403) when its `Origin` is not the
//! server's own or its `Sec-Fetch-Site` is `cross-site`, and it must carry
//! `Content-Type: application/json` or `X-Spacetime: 1`. A page of
//! another site can send neither without a CORS preflight, which the
//! server never grants (no `Access-Control-Allow-*` header, `OPTIONS` is
//! 405), so it cannot change anything even from a browser that sends no
//! `Origin`.

use std::collections::HashMap;
use std::io::{Read, Write};
use std::net::{IpAddr, Ipv4Addr, SocketAddr, TcpListener, TcpStream};
use std::path::PathBuf;
use std::sync::{Arc, Mutex};
use std::time::{Duration, Instant};

use spacetime::editor::{
    ApiError, Editor, EditorClip, EditorOptions, MAX_BODY_BYTES, Response, Session,
};

use super::output::read_clip;

/// Connections served at once; more get 503.
const MAX_CONNECTIONS: usize = 256;
/// Connections served at once from one peer address (IPv4-mapped IPv6
/// addresses count as their IPv4 address); more get 503. A browser opens
/// at most 6 to one server.
const MAX_CONNECTIONS_PER_CLIENT: usize = 32;
/// A request head must arrive within this long of when the server starts
/// waiting for it: after the connection is accepted, or after the answer
/// to the previous request on a kept-alive connection.
const HEAD_TIMEOUT: Duration = Duration::from_secs(5);
/// A request body must arrive within this long after its head.
const BODY_TIMEOUT: Duration = Duration::from_secs(10);
/// A write that makes no progress for this long closes its connection.
const IO_TIMEOUT: Duration = Duration::from_secs(20);
/// The largest request head: request line, headers and the empty line
/// that ends them, 16 KiB.
const MAX_HEAD_BYTES: usize = 16 * 1024;

/// The page and its code, embedded so the binary needs nothing else.
const INDEX_HTML: &str = include_str!("../../web/index.html");
const EDITOR_JS: &str = include_str!("../../web/editor.js");
const EDITOR_CSS: &str = include_str!("../../web/editor.css");

/// Arguments of `spacetime serve`.
#[derive(clap::Args)]
pub(crate) struct Args {
    /// The clip to edit (or --example).
    #[arg(required_unless_present = "example")]
    clip: Option<PathBuf>,
    /// Edit the built-in example walk instead of a file.
    #[arg(long, conflicts_with = "clip")]
    example: bool,
    #[command(flatten)]
    humanoid: super::humanoid_arg::HumanoidArg,
    /// The address to listen on. Only loopback by default: another
    /// address exposes the editor (and --save) to the network.
    #[arg(long, default_value = "127.0.0.1")]
    host: IpAddr,
    /// The port (0: any free port; the URL printed says which).
    #[arg(long, default_value_t = 8017)]
    port: u16,
    /// Open the page in the default browser.
    #[arg(long)]
    open: bool,
    /// Where the page's Save button (POST /api/sessions/{id}/save) writes
    /// the edited clip, atomically. Without it the server writes nothing.
    #[arg(long)]
    save: Option<PathBuf>,
    /// The memory all sessions together may use, estimated per session
    /// from the clip's frames and joints and the session's options and
    /// pins before it is built or grows: bytes, or with K, M, G (or KiB,
    /// MiB, GiB; all powers of 1024). Past it a new session or an edit
    /// gets 503; a session with unsaved edits is not closed for room
    /// (unless unused for a day).
    #[arg(long, value_name = "SIZE", default_value = "2GiB", value_parser = parse_size)]
    memory_budget: u64,
    /// Edit without the default joint limits (knees and elbows one-sided
    /// hinges; hips, shoulders, spine and neck cones: the clip's own
    /// ranges widened by 15°). A session can also turn them off with the
    /// option `limits`.
    #[arg(long)]
    no_limits: bool,
    /// Show this robot (URDF) beside the edited motion: the page's
    /// "robot" box draws the edit retargeted onto it (as `spacetime robot`
    /// does), refreshed after every edit.
    #[arg(long, value_name = "ROBOT.urdf")]
    robot: Option<PathBuf>,
    /// The robot's body map (JSON, as `spacetime robot --print-map`
    /// writes it); found from the URDF when not given.
    #[arg(long, value_name = "MAP.json", requires = "robot")]
    robot_map: Option<PathBuf>,
}

pub(crate) fn run(args: Args) -> Result<(), String> {
    if let Some(urdf) = &args.robot {
        let model = spacetime_robot::RobotModel::from_urdf_file(urdf).map_err(|e| e.to_string())?;
        let map = match &args.robot_map {
            Some(p) => {
                let text =
                    std::fs::read_to_string(p).map_err(|e| format!("{}: {e}", p.display()))?;
                spacetime_robot::RobotMap::from_json(&text, &model)
                    .map_err(|e| format!("{}: {e}", p.display()))?
            }
            None => spacetime_robot::RobotMap::detect(&model)
                .map_err(|e| format!("{}: {e}", urdf.display()))?,
        };
        super::serve_robot::enable(model, map);
    }
    let (name, clip) = match &args.clip {
        Some(path) => (
            path.file_name().map_or_else(
                || path.display().to_string(),
                |n| n.to_string_lossy().into_owned(),
            ),
            read_clip(path)?,
        ),
        None => ("example-walk.bvh".to_owned(), spacetime::example_walk()),
    };
    if let (Some(save), Some(input)) = (&args.save, &args.clip)
        && spacetime::is_same_file(save, input)
    {
        return Err(format!(
            "--save {} is the input clip; choose another path",
            save.display()
        ));
    }
    let frames = clip.motion.len();
    let joints = clip.skeleton.len();
    let map = args.humanoid.map(&clip.skeleton)?;
    let mut editor = EditorClip::with_map(&name, clip, map).map_err(|e| e.to_string())?;
    if args.no_limits {
        editor = editor.with_limits(None).map_err(|e| e.to_string())?;
    }
    let per_session = editor.session_bytes(&EditorOptions::default(), 0);
    let editor =
        Arc::new(Editor::new(editor, args.save.clone()).with_memory_budget(args.memory_budget));
    // A clip that loads must make sessions: the page's first request is a
    // session with the default options, so make one now and refuse the
    // clip with its message rather than answer every page with 400 (when
    // one fits in the memory budget; else every session gets 503 anyway).
    if per_session <= args.memory_budget
        && let Err(e) = Session::new(Arc::clone(editor.clip()), EditorOptions::default())
    {
        return Err(format!(
            "{name}: the editor cannot make a session of this clip: {}",
            e.message()
        ));
    }
    let (addr, server) = start(editor, args.host, args.port)?;
    let url = format!("http://{addr}/");
    // Tests and scripts read the URL from the first line. A closed stdout
    // (a script that read that line and went away) must not stop the
    // server, so write errors are ignored.
    let mut out = std::io::stdout().lock();
    let _ = writeln!(
        out,
        "spacetime editor: {name} ({frames} frames, {joints} joints) at {url}"
    );
    if let Some(s) = &args.save {
        let _ = writeln!(out, "  Save writes {}", s.display());
    }
    let _ = writeln!(
        out,
        "  Sessions may use {} (--memory-budget); one on this clip needs about {}, room for {}",
        spacetime::editor::show_bytes(args.memory_budget),
        spacetime::editor::show_bytes(per_session),
        args.memory_budget / per_session.max(1)
    );
    let _ = writeln!(out, "  Ctrl-C stops the server.");
    let _ = out.flush();
    drop(out);
    if args.open {
        open_browser(&url);
    }
    server
        .join()
        .map_err(|_| "the server thread stopped".to_owned())
}

/// Starts serving `editor` on `host:port` in a background thread; returns
/// the address bound (the port chosen when `port` is 0) and the thread,
/// which runs until the process ends.
pub(crate) fn start(
    editor: Arc<Editor>,
    host: IpAddr,
    port: u16,
) -> Result<(SocketAddr, std::thread::JoinHandle<()>), String> {
    let listener = listen(host, port)?;
    let addr = listener
        .local_addr()
        .map_err(|e| format!("the listening socket has no address: {e}"))?;
    let loopback = host.is_loopback();
    let thread = std::thread::Builder::new()
        .name("server".into())
        .spawn(move || accept_loop(&listener, &editor, loopback, addr.port()))
        .map_err(|e| format!("starting the server thread: {e}"))?;
    Ok((addr, thread))
}

/// A listening socket with `TCP_NODELAY`, which Linux passes on to every
/// accepted connection (set again on each, for other systems): with
/// Nagle's algorithm the last segment of an answer would wait for the
/// client's delayed ACK (40 ms on Linux), most of a refit's latency.
fn listen(host: IpAddr, port: u16) -> Result<TcpListener, String> {
    use socket2::{Domain, Protocol, Socket, Type};
    let addr = SocketAddr::new(host, port);
    let fail = |e: std::io::Error| format!("cannot listen on {addr}: {e}");
    let socket =
        Socket::new(Domain::for_address(addr), Type::STREAM, Some(Protocol::TCP)).map_err(fail)?;
    socket.set_reuse_address(true).map_err(fail)?;
    socket.set_nodelay(true).map_err(fail)?;
    socket.bind(&addr.into()).map_err(fail)?;
    socket.listen(256).map_err(fail)?;
    Ok(socket.into())
}

/// The connections being served: in all and per peer address.
#[derive(Default)]
struct Connections {
    total: usize,
    per_client: HashMap<IpAddr, usize>,
}

/// One admitted connection, counted out again when dropped.
struct Ticket {
    connections: Arc<Mutex<Connections>>,
    client: IpAddr,
}

impl Drop for Ticket {
    fn drop(&mut self) {
        let mut c = lock(&self.connections);
        c.total = c.total.saturating_sub(1);
        if let Some(n) = c.per_client.get_mut(&self.client) {
            *n = n.saturating_sub(1);
            if *n == 0 {
                c.per_client.remove(&self.client);
            }
        }
    }
}

pub(super) fn lock<T>(m: &Mutex<T>) -> std::sync::MutexGuard<'_, T> {
    // The counts are updated in one step each, so a panic elsewhere
    // leaves them consistent.
    m.lock().unwrap_or_else(std::sync::PoisonError::into_inner)
}

/// Admits a connection from `client`, or says why not.
fn admit(connections: &Arc<Mutex<Connections>>, client: IpAddr) -> Result<Ticket, String> {
    let mut c = lock(connections);
    if c.total >= MAX_CONNECTIONS {
        return Err(format!(
            "the server is busy ({MAX_CONNECTIONS} connections); try again"
        ));
    }
    let n = c.per_client.entry(client).or_insert(0);
    if *n >= MAX_CONNECTIONS_PER_CLIENT {
        return Err(format!(
            "too many connections from {client} ({MAX_CONNECTIONS_PER_CLIENT} at once); close some and try again"
        ));
    }
    *n += 1;
    c.total += 1;
    Ok(Ticket {
        connections: Arc::clone(connections),
        client,
    })
}

fn accept_loop(listener: &TcpListener, editor: &Arc<Editor>, loopback: bool, port: u16) {
    let connections = Arc::new(Mutex::new(Connections::default()));
    for stream in listener.incoming() {
        let Ok(mut stream) = stream else {
            // A connection reset before it was accepted, or no file
            // descriptor left: drop it and go on.
            continue;
        };
        let _ = stream.set_nodelay(true);
        let _ = stream.set_read_timeout(Some(HEAD_TIMEOUT));
        let _ = stream.set_write_timeout(Some(IO_TIMEOUT));
        let client = stream
            .peer_addr()
            .map_or(IpAddr::V4(Ipv4Addr::UNSPECIFIED), |a| a.ip().to_canonical());
        let ticket = match admit(&connections, client) {
            Ok(t) => t,
            Err(message) => {
                let _ = stream.set_write_timeout(Some(Duration::from_secs(1)));
                let _ = write_response(&mut stream, &error(503, message), false, false);
                continue;
            }
        };
        let editor = Arc::clone(editor);
        // If no thread can be made, the closure is dropped with the stream
        // and the ticket: the connection is closed and counted out.
        let _ = std::thread::Builder::new()
            .name("connection".into())
            .spawn(move || {
                serve_connection(stream, &editor, loopback, port);
                drop(ticket);
            });
    }
}

/// One parsed request.
struct Head {
    method: String,
    target: String,
    /// `Host`, lowercased.
    host: Option<String>,
    /// `Origin`, lowercased.
    origin: Option<String>,
    /// `Sec-Fetch-Site`, lowercased.
    sec_fetch_site: Option<String>,
    /// `X-Spacetime: 1` was sent.
    x_spacetime: bool,
    /// `Content-Type`, lowercased.
    content_type: Option<String>,
    content_length: Option<usize>,
    chunked: bool,
    keep_alive: bool,
}

/// Parses a complete head at the start of `buf`: the head and its length,
/// `Ok(None)` when more bytes are needed, or the 4xx to answer.
fn parse_head(buf: &[u8]) -> Result<Option<(Head, usize)>, Response> {
    let mut headers = [httparse::EMPTY_HEADER; 64];
    let mut req = httparse::Request::new(&mut headers);
    let n = match req.parse(buf) {
        Ok(httparse::Status::Complete(n)) => n,
        Ok(httparse::Status::Partial) => return Ok(None),
        Err(httparse::Error::TooManyHeaders) => {
            return Err(error(431, "more than 64 request headers"));
        }
        Err(e) => return Err(error(400, format!("malformed request: {e}"))),
    };
    if n > MAX_HEAD_BYTES {
        return Err(head_too_long());
    }
    let value = |name: &str| {
        req.headers
            .iter()
            .find(|h| h.name.eq_ignore_ascii_case(name))
            .map(|h| String::from_utf8_lossy(h.value).trim().to_owned())
    };
    let hosts = req
        .headers
        .iter()
        .filter(|h| h.name.eq_ignore_ascii_case("Host"))
        .count();
    let version = req.version.unwrap_or(1);
    if hosts > 1 {
        return Err(error(400, "the request has more than one Host header"));
    }
    if hosts == 0 && version >= 1 {
        return Err(error(400, "an HTTP/1.1 request needs a Host header"));
    }
    let content_length = match value("Content-Length") {
        None => None,
        Some(v) => Some(
            v.parse::<usize>()
                .map_err(|_| error(400, format!("Content-Length '{v}' is not a number")))?,
        ),
    };
    let connection = value("Connection").map(|v| v.to_ascii_lowercase());
    let keep_alive = match connection.as_deref() {
        Some(c) if c.contains("close") => false,
        Some(c) if c.contains("keep-alive") => true,
        _ => version >= 1,
    };
    let lower = |name: &str| value(name).map(|v| v.to_ascii_lowercase());
    Ok(Some((
        Head {
            method: req.method.unwrap_or("").to_ascii_uppercase(),
            target: req.path.unwrap_or("/").to_owned(),
            host: lower("Host"),
            origin: lower("Origin"),
            sec_fetch_site: lower("Sec-Fetch-Site"),
            x_spacetime: value("X-Spacetime").as_deref() == Some("1"),
            content_type: lower("Content-Type"),
            content_length,
            chunked: lower("Transfer-Encoding").is_some_and(|v| v.contains("chunked")),
            keep_alive,
        },
        n,
    )))
}

fn head_too_long() -> Response {
    error(
        431,
        format!("the request head is over {MAX_HEAD_BYTES} bytes"),
    )
}

/// Reads what arrives before `deadline` into `buf`; `false` when the
/// connection ended or failed, or the deadline passed.
fn read_some(
    stream: &mut TcpStream,
    buf: &mut Vec<u8>,
    chunk: &mut [u8],
    deadline: Instant,
) -> bool {
    let left = deadline.saturating_duration_since(Instant::now());
    if left.is_zero() || stream.set_read_timeout(Some(left)).is_err() {
        return false;
    }
    match stream.read(chunk) {
        Ok(0) => false,
        Ok(n) => {
            buf.extend_from_slice(&chunk[..n]);
            true
        }
        Err(e) => e.kind() == std::io::ErrorKind::Interrupted,
    }
}

/// Serves requests on one connection until the client closes it, asks to
/// close, is too slow ([`HEAD_TIMEOUT`], [`BODY_TIMEOUT`],
/// [`IO_TIMEOUT`]), or sends something that ends it.
fn serve_connection(mut stream: TcpStream, editor: &Editor, loopback: bool, port: u16) {
    let mut buf: Vec<u8> = Vec::with_capacity(4096);
    let mut chunk = [0u8; 8192];
    loop {
        // The head, within the timeout and the size limit.
        let deadline = Instant::now() + HEAD_TIMEOUT;
        let (head, head_len) = loop {
            let refusal = match parse_head(&buf) {
                Ok(Some(h)) => break h,
                // Nothing in `buf` is past the head yet: all of it counts.
                Ok(None) if buf.len() > MAX_HEAD_BYTES => head_too_long(),
                Ok(None) => {
                    if read_some(&mut stream, &mut buf, &mut chunk, deadline) {
                        continue;
                    }
                    if !buf.is_empty() && Instant::now() >= deadline {
                        let _ = stream.set_write_timeout(Some(Duration::from_secs(1)));
                        let r = error(
                            408,
                            format!(
                                "the request head did not arrive within {} s",
                                HEAD_TIMEOUT.as_secs()
                            ),
                        );
                        let _ = write_response(&mut stream, &r, false, false);
                    }
                    return;
                }
                Err(r) => r,
            };
            let _ = write_response(&mut stream, &refusal, false, false);
            return linger(stream);
        };
        let head_only = head.method == "HEAD";
        // The body: Content-Length only, within the limit.
        let answer = if head.chunked {
            Some(error(
                411,
                "chunked bodies are not taken; send Content-Length",
            ))
        } else if head.content_length.is_some_and(|n| n > MAX_BODY_BYTES) {
            Some(error(
                413,
                format!("the body is over the limit of {MAX_BODY_BYTES} bytes"),
            ))
        } else {
            None
        };
        if let Some(r) = answer {
            let _ = write_response(&mut stream, &r, false, head_only);
            return linger(stream);
        }
        let body_len = head.content_length.unwrap_or(0);
        let deadline = Instant::now() + BODY_TIMEOUT;
        while buf.len() < head_len + body_len {
            if !read_some(&mut stream, &mut buf, &mut chunk, deadline) {
                return;
            }
        }
        let body = buf[head_len..head_len + body_len].to_vec();
        buf.drain(..head_len + body_len);
        let response = answer_request(&head, &body, editor, loopback, port);
        if write_response(&mut stream, &response, head.keep_alive, head_only).is_err()
            || !head.keep_alive
        {
            return;
        }
    }
}

/// Closes a connection whose request was refused unread: stops sending,
/// then reads and drops what the client still sends (a little while, a
/// few megabytes at most), so that closing with unread data does not reset
/// the connection before the client has read the answer.
fn linger(mut stream: TcpStream) {
    let _ = stream.shutdown(std::net::Shutdown::Write);
    let _ = stream.set_read_timeout(Some(Duration::from_millis(500)));
    let mut sink = [0u8; 8192];
    let until = Instant::now() + Duration::from_secs(2);
    let mut left: usize = 4 << 20;
    while Instant::now() < until && left > 0 {
        match stream.read(&mut sink) {
            Ok(0) | Err(_) => break,
            Ok(n) => left = left.saturating_sub(n),
        }
    }
}

/// Whether the Host header names this machine's loopback (a page of
/// another site reaching the editor through DNS rebinding names its own
/// host).
fn host_is_local(host: Option<&str>, port: u16) -> bool {
    let Some(host) = host else {
        return true; // HTTP/1.0 without Host.
    };
    ["127.0.0.1", "localhost", "[::1]"]
        .iter()
        .any(|h| host == *h || host == format!("{h}:{port}"))
}

/// Whether a method changes state (the API's POST, PUT and DELETE; PATCH
/// is none of its methods but is screened the same).
fn is_state_changing(method: &str) -> bool {
    matches!(method, "POST" | "PUT" | "DELETE" | "PATCH")
}

/// Whether a (lowercased) `Content-Type` is exactly JSON's media type,
/// parameters such as `; charset=utf-8` allowed.
fn is_json(content_type: Option<&str>) -> bool {
    content_type.is_some_and(|t| {
        t.split(';')
            .next()
            .is_some_and(|m| m.trim() == "application/json")
    })
}

/// The 403 for a state-changing request that a page of another site may
/// have sent, if it is one.
fn refuse_cross_site(head: &Head) -> Option<Response> {
    let method = &head.method;
    if head.sec_fetch_site.as_deref() == Some("cross-site") {
        return Some(error(
            403,
            format!(
                "{method} refused: the browser marks it as sent by another site \
                 (Sec-Fetch-Site: cross-site); the editor takes changes only from its own page"
            ),
        ));
    }
    let origin = head.origin.as_deref()?;
    let own = head.host.as_deref().map(|h| format!("http://{h}"));
    if own.as_deref() == Some(origin) {
        return None;
    }
    Some(error(
        403,
        format!(
            "{method} refused: Origin {origin} is not this server's ({}); the editor takes \
             changes only from its own page",
            own.as_deref().unwrap_or("unknown: the request has no Host")
        ),
    ))
}

fn answer_request(
    head: &Head,
    body: &[u8],
    editor: &Editor,
    loopback: bool,
    port: u16,
) -> Response {
    if loopback && !host_is_local(head.host.as_deref(), port) {
        return error(
            403,
            "the editor answers only requests addressed to localhost",
        );
    }
    let (method, target) = (head.method.as_str(), head.target.as_str());
    let changes = is_state_changing(method);
    if changes && let Some(r) = refuse_cross_site(head) {
        return r;
    }
    let json = is_json(head.content_type.as_deref());
    if !body.is_empty() && !json {
        return error(
            415,
            match &head.content_type {
                Some(t) => format!(
                    "a request body must be JSON (Content-Type: application/json), not '{t}'"
                ),
                None => "a request body must be JSON (Content-Type: application/json); the \
                         request has no Content-Type"
                    .to_owned(),
            },
        );
    }
    if changes && !json && !head.x_spacetime {
        return error(
            403,
            format!(
                "{method} {} needs the header X-Spacetime: 1 (or a JSON body with Content-Type: \
                 application/json), so that a page of another site cannot send it",
                target.split('?').next().unwrap_or("")
            ),
        );
    }
    if !target.starts_with("/api/") {
        return asset(method, target);
    }
    let method = if method == "HEAD" { "GET" } else { method };
    std::panic::catch_unwind(std::panic::AssertUnwindSafe(|| {
        super::serve_robot::answer(editor, method, target)
            .unwrap_or_else(|| editor.handle(method, target, body))
    }))
    .unwrap_or_else(|_| error(500, format!("internal error answering {method} {target}")))
}

fn status_text(status: u16) -> &'static str {
    match status {
        200 => "OK",
        201 => "Created",
        400 => "Bad Request",
        403 => "Forbidden",
        404 => "Not Found",
        405 => "Method Not Allowed",
        408 => "Request Timeout",
        409 => "Conflict",
        411 => "Length Required",
        413 => "Content Too Large",
        415 => "Unsupported Media Type",
        431 => "Request Header Fields Too Large",
        500 => "Internal Server Error",
        503 => "Service Unavailable",
        _ => "",
    }
}

/// Writes `r` as one HTTP/1.1 response (head and body in one write).
fn write_response(
    stream: &mut TcpStream,
    r: &Response,
    keep_alive: bool,
    head_only: bool,
) -> std::io::Result<()> {
    let mut out = format!(
        "HTTP/1.1 {} {}\r\nContent-Type: {}\r\nContent-Length: {}\r\nCache-Control: no-store\r\nX-Content-Type-Options: nosniff\r\nConnection: {}\r\n",
        r.status,
        status_text(r.status),
        r.content_type,
        r.body.len(),
        if keep_alive { "keep-alive" } else { "close" }
    );
    if let Some(name) = &r.download_name {
        out.push_str(&format!(
            "Content-Disposition: attachment; filename=\"{name}\"\r\n"
        ));
    }
    out.push_str("\r\n");
    let mut bytes = out.into_bytes();
    if !head_only {
        bytes.extend_from_slice(&r.body);
    }
    stream.write_all(&bytes)?;
    stream.flush()
}

fn open_browser(url: &str) {
    let opener = if cfg!(target_os = "macos") {
        "open"
    } else {
        "xdg-open"
    };
    if let Err(e) = std::process::Command::new(opener)
        .arg(url)
        .stdout(std::process::Stdio::null())
        .stderr(std::process::Stdio::null())
        .spawn()
    {
        eprintln!("warning: could not open a browser ({opener}: {e}); open {url} yourself");
    }
}

fn error(status: u16, message: impl Into<String>) -> Response {
    Response::error(&ApiError::new(status, message))
}

fn asset(method: &str, target: &str) -> Response {
    if method != "GET" && method != "HEAD" {
        return error(405, format!("{method} is not a method of {target}"));
    }
    let path = target.split('?').next().unwrap_or("");
    let (content_type, text) = match path {
        "/" | "/index.html" => ("text/html; charset=utf-8", INDEX_HTML),
        "/editor.js" => ("text/javascript; charset=utf-8", EDITOR_JS),
        "/editor.css" => ("text/css; charset=utf-8", EDITOR_CSS),
        _ => return error(404, format!("no page {path}")),
    };
    Response {
        status: 200,
        content_type,
        body: text.as_bytes().to_vec(),
        download_name: None,
    }
}

/// `--memory-budget`: a byte count, or a number with K, M, G, KiB, MiB or
/// GiB (powers of 1024, any case); positive.
fn parse_size(text: &str) -> Result<u64, String> {
    let t = text.trim();
    let split = t
        .find(|c: char| !(c.is_ascii_digit() || c == '.'))
        .unwrap_or(t.len());
    let (number, unit) = t.split_at(split);
    let scale: u64 = match unit.trim().to_ascii_lowercase().as_str() {
        "" | "b" => 1,
        "k" | "kib" => 1 << 10,
        "m" | "mib" => 1 << 20,
        "g" | "gib" => 1 << 30,
        u => {
            return Err(format!(
                "'{text}': unknown unit '{u}' (use bytes, or K, M, G, KiB, MiB, GiB)"
            ));
        }
    };
    let n: f64 = number
        .parse()
        .map_err(|_| format!("'{text}' is not a size such as 2GiB, 512M or 1000000"))?;
    let bytes = n * scale as f64;
    if !(bytes.is_finite() && bytes >= 1.0 && bytes < 2f64.powi(63)) {
        return Err(format!("'{text}': give a positive size below 8 EiB"));
    }
    Ok(bytes as u64)
}
