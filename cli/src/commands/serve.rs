//! `spacetime serve CLIP.bvh [--port P] [--open] [--save PATH]`: the
//! browser motion editor. The HTTP transport only; the editor itself (the
//! JSON API, sessions, refits) is `spacetime::editor`.
//!
//! Every request runs on its own thread, so a slow or half-open client
//! holds only its own; at most [`MAX_IN_FLIGHT`] requests run at once and
//! the rest get 503. Bodies over the API's limit get 413 before they are
//! read; a panic inside a request gets a 500 and leaves the server
//! running.

use std::io::{Read, Write};
use std::net::{IpAddr, SocketAddr};
use std::path::PathBuf;
use std::sync::Arc;
use std::sync::atomic::{AtomicUsize, Ordering};

use spacetime::editor::{ApiError, Editor, EditorClip, MAX_BODY_BYTES, Response};

use super::output::read_clip;

/// Requests handled at once; more get 503.
const MAX_IN_FLIGHT: usize = 256;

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
    let editor = EditorClip::new(&name, clip).map_err(|e| e.to_string())?;
    let editor = Arc::new(Editor::new(editor, args.save.clone()));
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
    let server = tiny_http::Server::from_listener(listen(host, port)?, None)
        .map_err(|e| format!("cannot listen on {host}:{port}: {e}"))?;
    let addr = server
        .server_addr()
        .to_ip()
        .ok_or_else(|| "the server has no IP address".to_owned())?;
    let loopback = host.is_loopback();
    let thread = std::thread::Builder::new()
        .name("server".into())
        .spawn(move || accept_loop(&server, &editor, loopback, addr.port()))
        .map_err(|e| format!("starting the server thread: {e}"))?;
    Ok((addr, thread))
}

/// A listening socket with `TCP_NODELAY`, which Linux passes on to every
/// accepted connection: the server writes through a small buffer, and
/// with Nagle's algorithm the last segment of an answer would wait for the
/// client's delayed ACK (40 ms on Linux) — most of a refit's latency.
fn listen(host: IpAddr, port: u16) -> Result<std::net::TcpListener, String> {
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

fn accept_loop(server: &tiny_http::Server, editor: &Arc<Editor>, loopback: bool, port: u16) {
    let in_flight = Arc::new(AtomicUsize::new(0));
    loop {
        let request = match server.recv() {
            Ok(r) => r,
            // Only a closed listener fails here; there is nothing to
            // report it to but the terminal.
            Err(e) => {
                let _ = writeln!(std::io::stderr(), "warning: accepting a request: {e}");
                continue;
            }
        };
        let editor = Arc::clone(editor);
        let in_flight = Arc::clone(&in_flight);
        // If no thread can be started the request is dropped (the client
        // sees the connection close) and the server goes on.
        let _ = std::thread::Builder::new()
            .name("request".into())
            .spawn(move || {
                let busy = in_flight.fetch_add(1, Ordering::SeqCst) >= MAX_IN_FLIGHT;
                serve_one(request, &editor, busy, loopback, port);
                in_flight.fetch_sub(1, Ordering::SeqCst);
            });
    }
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

fn header(name: &str, value: &str) -> Option<tiny_http::Header> {
    tiny_http::Header::from_bytes(name.as_bytes(), value.as_bytes()).ok()
}

fn respond(request: tiny_http::Request, r: Response) {
    let mut response = tiny_http::Response::from_data(r.body).with_status_code(r.status);
    let mut headers = vec![
        header("Content-Type", r.content_type),
        header("Cache-Control", "no-store"),
        header("X-Content-Type-Options", "nosniff"),
    ];
    if let Some(name) = &r.download_name {
        headers.push(header(
            "Content-Disposition",
            &format!("attachment; filename=\"{name}\""),
        ));
    }
    for h in headers.into_iter().flatten() {
        response.add_header(h);
    }
    // A client that went away is not the server's error.
    let _ = request.respond(response);
}

fn error(status: u16, message: impl Into<String>) -> Response {
    Response::error(&ApiError::new(status, message))
}

/// Whether the Host header names this machine's loopback (a page of
/// another site reaching the editor through DNS rebinding names its own
/// host).
fn host_is_local(request: &tiny_http::Request, port: u16) -> bool {
    let Some(host) = request
        .headers()
        .iter()
        .find(|h| h.field.equiv("Host"))
        .map(|h| h.value.as_str().to_ascii_lowercase())
    else {
        return true; // HTTP/1.0 without Host.
    };
    ["127.0.0.1", "localhost", "[::1]"]
        .iter()
        .any(|h| host == *h || host == format!("{h}:{port}"))
}

fn serve_one(
    mut request: tiny_http::Request,
    editor: &Editor,
    busy: bool,
    loopback: bool,
    port: u16,
) {
    if busy {
        return respond(request, error(503, "the server is busy; try again"));
    }
    if loopback && !host_is_local(&request, port) {
        return respond(
            request,
            error(
                403,
                "the editor answers only requests addressed to localhost",
            ),
        );
    }
    let method = request.method().as_str().to_ascii_uppercase();
    let target = request.url().to_owned();
    if request.body_length().is_some_and(|n| n > MAX_BODY_BYTES) {
        return respond(
            request,
            error(
                413,
                format!("the body is over the limit of {MAX_BODY_BYTES} bytes"),
            ),
        );
    }
    let mut body = Vec::new();
    if let Err(e) = request
        .as_reader()
        .take(MAX_BODY_BYTES as u64 + 1)
        .read_to_end(&mut body)
    {
        return respond(request, error(400, format!("reading the body: {e}")));
    }
    if !target.starts_with("/api/") {
        return respond(request, asset(&method, &target));
    }
    if !body.is_empty() {
        let json = request.headers().iter().any(|h| {
            h.field.equiv("Content-Type")
                && h.value
                    .as_str()
                    .to_ascii_lowercase()
                    .starts_with("application/json")
        });
        if !json {
            return respond(
                request,
                error(
                    415,
                    "a request body must be JSON (Content-Type: application/json)",
                ),
            );
        }
    }
    let answer = std::panic::catch_unwind(std::panic::AssertUnwindSafe(|| {
        editor.handle(&method, &target, &body)
    }))
    .unwrap_or_else(|_| error(500, format!("internal error answering {method} {target}")));
    respond(request, answer);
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
