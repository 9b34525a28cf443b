//! `spacetime serve CLIP.bvh [--port P] [--open] [--save PATH]`: the
//! browser motion editor. The HTTP transport only; the editor itself (the
//! JSON API, sessions, refits) is `spacetime::editor`.
//!
//! HTTP/1.1 with keep-alive, one thread per connection: a slow or
//! half-open client holds only its own thread, and every read and write
//! has a timeout, so a stalled connection is dropped after
//! [`IO_TIMEOUT`]. At most [`MAX_CONNECTIONS`] are served at once; more
//! get 503. Request heads are parsed by `httparse`; bodies need a
//! `Content-Length` and may be at most the API's limit (413 otherwise,
//! before they are read). A panic inside a request gets a 500 and leaves
//! the server running.

use std::io::{Read, Write};
use std::net::{IpAddr, SocketAddr, TcpListener, TcpStream};
use std::path::PathBuf;
use std::sync::Arc;
use std::sync::atomic::{AtomicUsize, Ordering};
use std::time::{Duration, Instant};

use spacetime::editor::{
    ApiError, Editor, EditorClip, EditorOptions, MAX_BODY_BYTES, Response, Session,
};

use super::output::read_clip;

/// Connections served at once; more get 503.
const MAX_CONNECTIONS: usize = 256;
/// A read or write that makes no progress for this long closes its
/// connection (and a request head must arrive within it).
const IO_TIMEOUT: Duration = Duration::from_secs(20);
/// The largest request head (request line and headers).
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
    /// Edit without the default joint limits (knees and elbows one-sided
    /// hinges; hips, shoulders, spine and neck cones: the clip's own
    /// ranges widened by 15°). A session can also turn them off with the
    /// option `limits`.
    #[arg(long)]
    no_limits: bool,
}

pub(crate) fn run(args: Args) -> Result<(), String> {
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
    let mut editor = EditorClip::new(&name, clip).map_err(|e| e.to_string())?;
    if args.no_limits {
        editor = editor.with_limits(None).map_err(|e| e.to_string())?;
    }
    let editor = Arc::new(Editor::new(editor, args.save.clone()));
    // A clip that loads must make sessions: the page's first request is a
    // session with the default options, so make one now and refuse the
    // clip with its message rather than answer every page with 400.
    if let Err(e) = Session::new(Arc::clone(editor.clip()), EditorOptions::default()) {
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

fn accept_loop(listener: &TcpListener, editor: &Arc<Editor>, loopback: bool, port: u16) {
    let open = Arc::new(AtomicUsize::new(0));
    for stream in listener.incoming() {
        let Ok(mut stream) = stream else {
            // A connection reset before it was accepted, or no file
            // descriptor left: drop it and go on.
            continue;
        };
        let _ = stream.set_nodelay(true);
        let _ = stream.set_read_timeout(Some(IO_TIMEOUT));
        let _ = stream.set_write_timeout(Some(IO_TIMEOUT));
        if open.fetch_add(1, Ordering::SeqCst) >= MAX_CONNECTIONS {
            open.fetch_sub(1, Ordering::SeqCst);
            let _ = stream.set_write_timeout(Some(Duration::from_secs(1)));
            let _ = write_response(
                &mut stream,
                &error(503, "the server is busy; try again"),
                false,
                false,
            );
            continue;
        }
        let editor = Arc::clone(editor);
        let guard = Arc::clone(&open);
        let spawned = std::thread::Builder::new()
            .name("connection".into())
            .spawn(move || {
                serve_connection(stream, &editor, loopback, port);
                guard.fetch_sub(1, Ordering::SeqCst);
            });
        if spawned.is_err() {
            // No thread for it: the stream was moved into the failed
            // closure and is closed; count it out again.
            open.fetch_sub(1, Ordering::SeqCst);
        }
    }
}

/// One parsed request.
struct Head {
    method: String,
    target: String,
    host: Option<String>,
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
    let value = |name: &str| {
        req.headers
            .iter()
            .find(|h| h.name.eq_ignore_ascii_case(name))
            .map(|h| String::from_utf8_lossy(h.value).trim().to_owned())
    };
    let content_length = match value("Content-Length") {
        None => None,
        Some(v) => Some(
            v.parse::<usize>()
                .map_err(|_| error(400, format!("Content-Length '{v}' is not a number")))?,
        ),
    };
    let connection = value("Connection").map(|v| v.to_ascii_lowercase());
    let version = req.version.unwrap_or(1);
    let keep_alive = match connection.as_deref() {
        Some(c) if c.contains("close") => false,
        Some(c) if c.contains("keep-alive") => true,
        _ => version >= 1,
    };
    Ok(Some((
        Head {
            method: req.method.unwrap_or("").to_ascii_uppercase(),
            target: req.path.unwrap_or("/").to_owned(),
            host: value("Host").map(|h| h.to_ascii_lowercase()),
            content_type: value("Content-Type").map(|v| v.to_ascii_lowercase()),
            content_length,
            chunked: value("Transfer-Encoding")
                .is_some_and(|v| v.to_ascii_lowercase().contains("chunked")),
            keep_alive,
        },
        n,
    )))
}

/// Serves requests on one connection until the client closes it, asks to
/// close, stalls past [`IO_TIMEOUT`], or sends something that ends it.
fn serve_connection(mut stream: TcpStream, editor: &Editor, loopback: bool, port: u16) {
    let mut buf: Vec<u8> = Vec::with_capacity(4096);
    let mut chunk = [0u8; 8192];
    loop {
        // The head, within the timeout and the size limit.
        let started = Instant::now();
        let (head, head_len) = loop {
            match parse_head(&buf) {
                Ok(Some(h)) => break h,
                Ok(None) => {}
                Err(r) => {
                    let _ = write_response(&mut stream, &r, false, false);
                    return linger(stream);
                }
            }
            if buf.len() > MAX_HEAD_BYTES {
                let r = error(
                    431,
                    format!("the request head is over {MAX_HEAD_BYTES} bytes"),
                );
                let _ = write_response(&mut stream, &r, false, false);
                return linger(stream);
            }
            if started.elapsed() > IO_TIMEOUT {
                return;
            }
            match stream.read(&mut chunk) {
                Ok(0) | Err(_) => return,
                Ok(n) => buf.extend_from_slice(&chunk[..n]),
            }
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
        while buf.len() < head_len + body_len {
            if started.elapsed() > 3 * IO_TIMEOUT {
                return;
            }
            match stream.read(&mut chunk) {
                Ok(0) | Err(_) => return,
                Ok(n) => buf.extend_from_slice(&chunk[..n]),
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
    if !target.starts_with("/api/") {
        return asset(method, target);
    }
    if !body.is_empty()
        && !head
            .content_type
            .as_deref()
            .is_some_and(|t| t.starts_with("application/json"))
    {
        return error(
            415,
            "a request body must be JSON (Content-Type: application/json)",
        );
    }
    let method = if method == "HEAD" { "GET" } else { method };
    std::panic::catch_unwind(std::panic::AssertUnwindSafe(|| {
        editor.handle(method, target, body)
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
