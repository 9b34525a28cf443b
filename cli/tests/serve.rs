//! The editor's HTTP API against a real `spacetime serve` on an ephemeral
//! loopback port: load, pin, refit, undo and redo, export and save, and
//! the errors of bad requests.
#![allow(clippy::unwrap_used)]

use std::io::{BufRead, BufReader, Read, Write};
use std::net::TcpStream;
use std::process::{Child, Command, Stdio};
use std::time::Duration;

use serde_json::{Value, json};

mod common;

use common::{listing, scratch};

/// A running server, killed on drop.
struct Server {
    child: Child,
    base: String,
}

impl Drop for Server {
    fn drop(&mut self) {
        let _ = self.child.kill();
        let _ = self.child.wait();
    }
}

fn serve(args: &[&str]) -> Server {
    let mut command = Command::new(env!("CARGO_BIN_EXE_spacetime"));
    command.arg("serve").args(args).args(["--port", "0"]);
    serve_with(command)
}

/// A server started by `command`, which prints the URL first.
fn serve_with(mut command: Command) -> Server {
    let mut child = command
        .stdout(Stdio::piped())
        .stderr(Stdio::inherit())
        .spawn()
        .unwrap();
    let mut line = String::new();
    BufReader::new(child.stdout.take().unwrap())
        .read_line(&mut line)
        .unwrap();
    let url = line
        .split_whitespace()
        .find(|w| w.starts_with("http://"))
        .unwrap_or_else(|| panic!("no URL in the first line: {line}"))
        .trim_end_matches('/')
        .to_owned();
    Server { child, base: url }
}

/// Status and JSON body of a request (4xx and 5xx included), sent as the
/// page sends it: with `X-Spacetime: 1`.
fn call(s: &Server, method: &str, path: &str, body: Option<Value>) -> (u16, Value) {
    call_with(&ureq::agent(), s, method, path, body)
}

/// [`call`] through `agent` (one per thread keeps one connection each).
fn call_with(
    agent: &ureq::Agent,
    s: &Server,
    method: &str,
    path: &str,
    body: Option<Value>,
) -> (u16, Value) {
    let req = agent
        .request(method, &format!("{}{path}", s.base))
        .set("X-Spacetime", "1");
    let r = match body {
        Some(b) => req.send_json(b),
        None => req.call(),
    };
    let resp = match r {
        Ok(r) => r,
        Err(ureq::Error::Status(_, r)) => r,
        Err(e) => panic!("{method} {path}: {e}"),
    };
    let status = resp.status();
    let text = resp.into_string().unwrap();
    (
        status,
        serde_json::from_str(&text).unwrap_or(Value::String(text)),
    )
}

fn ok(s: &Server, method: &str, path: &str, body: Option<Value>) -> Value {
    let (status, v) = call(s, method, path, body);
    assert!(
        (200..300).contains(&status),
        "{method} {path}: {status} {v}"
    );
    v
}

fn floats(v: &Value) -> Vec<f64> {
    v.as_array()
        .unwrap()
        .iter()
        .map(|x| x.as_f64().unwrap())
        .collect()
}

/// The joint names of a `GET /api/clip` answer.
fn joint_names(clip: &Value) -> Vec<&str> {
    clip["joints"]
        .as_array()
        .unwrap()
        .iter()
        .map(|v| v.as_str().unwrap())
        .collect()
}

fn joint_position(s: &Server, session: &str, frame: usize, joint: &str) -> [f64; 3] {
    let j = ok(
        s,
        "GET",
        &format!("/api/sessions/{session}/joints?frame={frame}"),
        None,
    );
    let p = j["joints"]
        .as_array()
        .unwrap()
        .iter()
        .find(|x| x["name"] == joint)
        .unwrap()["position"]
        .clone();
    let p = floats(&p);
    [p[0], p[1], p[2]]
}

/// A new session (its state without points), and its id.
fn new_session(s: &Server) -> String {
    ok(s, "POST", "/api/sessions?points=0", None)["session"]
        .as_str()
        .unwrap()
        .to_owned()
}

/// Pins the head of session `id` 5 units along +x at `frame` (an edit).
fn pin_head(s: &Server, id: &str, frame: usize) {
    let p0 = joint_position(s, id, frame, "Head");
    ok(
        s,
        "POST",
        &format!("/api/sessions/{id}/pins?points=0"),
        Some(json!({"joint": "Head", "frame": frame, "position": [p0[0] + 5.0, p0[1], p0[2]]})),
    );
}

fn dist(a: [f64; 3], b: [f64; 3]) -> f64 {
    ((a[0] - b[0]).powi(2) + (a[1] - b[1]).powi(2) + (a[2] - b[2]).powi(2)).sqrt()
}

/// The largest difference between two frames' points.
fn frame_diff(a: &[f64], b: &[f64], points: usize, frame: usize) -> f64 {
    let r = 3 * points * frame..3 * points * (frame + 1);
    a[r.clone()]
        .iter()
        .zip(&b[r])
        .fold(0.0f64, |m, (x, y)| m.max((x - y).abs()))
}

#[test]
fn clip_points_are_the_library_forward_kinematics() {
    let s = serve(&["--example"]);
    let c = ok(&s, "GET", "/api/clip", None);
    let clip = spacetime::example_walk();
    assert_eq!(c["frames"].as_u64().unwrap() as usize, clip.motion.len());
    let names = joint_names(&c);
    assert_eq!(names.len(), clip.skeleton.len());
    let points = c["points_per_frame"].as_u64().unwrap() as usize;
    let original = floats(&c["original"]);
    assert_eq!(original.len(), 3 * points * clip.motion.len());
    assert_eq!(c["parents"].as_array().unwrap().len(), points);
    for f in [0, 77, clip.motion.len() - 1] {
        let w = spacetime::forward_kinematics(
            &clip.skeleton,
            clip.motion.pose(f),
            clip.motion.frame_translations(f),
        );
        for (j, t) in w.iter().enumerate() {
            assert_eq!(names[j], clip.skeleton.joint(j).name);
            let k = 3 * (f * points + j);
            let p = [original[k], original[k + 1], original[k + 2]];
            assert!(
                dist(p, t.position_world.to_array()) < 1e-3,
                "frame {f} joint {j}"
            );
        }
    }
    // Contacts were detected on the walk: both feet have intervals.
    assert!(!c["contacts"]["left"].as_array().unwrap().is_empty());
    assert!(!c["contacts"]["right"].as_array().unwrap().is_empty());
}

#[test]
fn a_pin_moves_the_joint_to_its_target_locally_and_undo_redo_restore() {
    let s = serve(&["--example"]);
    let st = ok(&s, "POST", "/api/sessions", None);
    let id = st["session"].as_str().unwrap().to_owned();
    assert_eq!(st["pins"].as_array().unwrap().len(), 0);
    assert!(!st["can_undo"].as_bool().unwrap());
    let before = floats(&st["points"]);
    let points = ok(&s, "GET", "/api/clip", None)["points_per_frame"]
        .as_u64()
        .unwrap() as usize;
    let height = ok(&s, "GET", "/api/clip", None)["height"].as_f64().unwrap();

    let frame = 120;
    let p0 = joint_position(&s, &id, frame, "LeftHand");
    let target = [p0[0] + 12.0, p0[1] + 8.0, p0[2] - 6.0];
    let st = ok(
        &s,
        "POST",
        &format!("/api/sessions/{id}/pins"),
        Some(json!({"joint": "LeftHand", "frame": frame, "position": target})),
    );
    let pin = st["pin"].as_u64().unwrap();
    let residual = st["pins"][0]["residual_percent"].as_f64().unwrap();
    assert!(residual < 1e-3, "residual {residual}%");
    // Independently of the server's residual: the joint's position.
    let p = joint_position(&s, &id, frame, "LeftHand");
    assert!(dist(p, target) < 1e-5 * height, "{p:?} vs {target:?}");
    let after = floats(&st["points"]);
    // The edit is local: 4 spacings of 16 frames each side at most.
    assert!(frame_diff(&before, &after, points, frame) > 1.0);
    for f in [0, 30, frame + 70, frame + 120] {
        assert!(
            frame_diff(&before, &after, points, f) < 1e-3,
            "frame {f} moved by {}",
            frame_diff(&before, &after, points, f)
        );
    }
    // The fit report: levels coarse to fine plus the exact finish.
    let levels = st["fit"]["levels"].as_array().unwrap();
    assert_eq!(levels.len(), 5);
    assert_eq!(levels[0]["frames_per_knot"].as_f64().unwrap(), 16.0);
    // Each level names the frame of its largest error, a frame of the clip.
    let frames = st["points"].as_array().unwrap().len() / (3 * points);
    for l in levels {
        let f = l["max_error_frame"].as_u64().unwrap() as usize;
        assert!(f < frames, "worst frame {f} of {frames}: {l}");
    }

    // Undo: back to no pins and the motion before, bit for bit.
    let st = ok(&s, "POST", &format!("/api/sessions/{id}/undo"), None);
    assert_eq!(st["pins"].as_array().unwrap().len(), 0);
    assert!(st["can_redo"].as_bool().unwrap());
    assert_eq!(floats(&st["points"]), before);
    let (status, e) = call(&s, "POST", &format!("/api/sessions/{id}/undo"), None);
    assert_eq!(status, 409, "{e}");
    // Redo: the pin and the edited motion again.
    let st = ok(&s, "POST", &format!("/api/sessions/{id}/redo"), None);
    assert_eq!(st["pins"][0]["id"].as_u64().unwrap(), pin);
    assert_eq!(floats(&st["points"]), after);

    // Move the pin over a range, with the orientation held too.
    let target2 = [p0[0] - 5.0, p0[1] + 15.0, p0[2]];
    let st = ok(
        &s,
        "PUT",
        &format!("/api/sessions/{id}/pins/{pin}"),
        Some(
            json!({"joint": "LeftHand", "frames": [frame, frame + 11], "position": target2,
                    "orientation": [0.0, 0.0, 0.0, 1.0]}),
        ),
    );
    let r = &st["pins"][0];
    // Ranges are end-exclusive, as in constraint files; the old inclusive
    // form is reported (and accepted) as `frames_inclusive`.
    assert_eq!(r["frames"], json!([frame, frame + 11]));
    assert_eq!(r["frames_inclusive"], json!([frame, frame + 10]));
    let st_alias = ok(
        &s,
        "PUT",
        &format!("/api/sessions/{id}/pins/{pin}"),
        Some(
            json!({"joint": "LeftHand", "frames_inclusive": [frame, frame + 10], "position": target2,
                    "orientation": [0.0, 0.0, 0.0, 1.0]}),
        ),
    );
    assert_eq!(st_alias["pins"][0]["frames"], r["frames"]);
    assert_eq!(floats(&st_alias["points"]), floats(&st["points"]));
    assert!(r["residual_percent"].as_f64().unwrap() < 1e-3, "{r}");
    assert!(
        r["orientation_error_degrees"].as_f64().unwrap() < 1e-2,
        "{r}"
    );
    for f in [frame, frame + 5, frame + 10] {
        assert!(dist(joint_position(&s, &id, f, "LeftHand"), target2) < 1e-5 * height);
    }
    // Remove it: the motion is the unedited one again.
    let st = ok(
        &s,
        "DELETE",
        &format!("/api/sessions/{id}/pins/{pin}"),
        None,
    );
    assert!(st["pins"].as_array().unwrap().is_empty());
    assert_eq!(floats(&st["points"]), before);
    let (status, _) = call(
        &s,
        "DELETE",
        &format!("/api/sessions/{id}/pins/{pin}"),
        None,
    );
    assert_eq!(status, 404);
}

#[test]
fn the_coarsest_spacing_sets_the_range_of_influence() {
    let s = serve(&["--example"]);
    let id = ok(
        &s,
        "POST",
        "/api/sessions",
        Some(json!({"coarsest_spacing": 4})),
    )["session"]
        .as_str()
        .unwrap()
        .to_owned();
    let points = ok(&s, "GET", "/api/clip", None)["points_per_frame"]
        .as_u64()
        .unwrap() as usize;
    let before = floats(&ok(&s, "GET", &format!("/api/sessions/{id}"), None)["points"]);
    let frame = 120;
    let p0 = joint_position(&s, &id, frame, "Head");
    let st = ok(
        &s,
        "POST",
        &format!("/api/sessions/{id}/pins"),
        Some(json!({"joint": "Head", "frame": frame, "position": [p0[0], p0[1] - 10.0, p0[2]]})),
    );
    assert_eq!(st["options"]["coarsest_spacing"].as_f64().unwrap(), 4.0);
    let after = floats(&st["points"]);
    // 4 frames per knot: nothing moves 4 × 4 frames or more away.
    assert!(frame_diff(&before, &after, points, frame) > 1.0);
    assert!(frame_diff(&before, &after, points, frame - 17) < 1e-3);
    assert!(frame_diff(&before, &after, points, frame + 17) < 1e-3);
    // Wider: 32 frames per knot reaches 20 frames away.
    let st = ok(
        &s,
        "PUT",
        &format!("/api/sessions/{id}/options"),
        Some(json!({"coarsest_spacing": 32})),
    );
    let wide = floats(&st["points"]);
    assert!(frame_diff(&before, &wide, points, frame + 20) > 1e-2);
    let (status, e) = call(
        &s,
        "PUT",
        &format!("/api/sessions/{id}/options"),
        Some(json!({"levels": 0})),
    );
    assert_eq!(status, 400);
    assert!(e["error"].as_str().unwrap().contains("levels"), "{e}");
}

#[test]
fn sessions_are_independent_and_an_unreachable_pin_returns_its_residual() {
    let s = serve(&["--example"]);
    let a = ok(&s, "POST", "/api/sessions", None)["session"]
        .as_str()
        .unwrap()
        .to_owned();
    let b = ok(&s, "POST", "/api/sessions", None);
    let b_points = floats(&b["points"]);
    let b = b["session"].as_str().unwrap().to_owned();
    assert_ne!(a, b);
    // Ten heights away: out of reach.
    let st = ok(
        &s,
        "POST",
        &format!("/api/sessions/{a}/pins"),
        Some(json!({"joint": "RightHand", "frame": 50, "position": [0.0, 2000.0, 0.0]})),
    );
    let residual = st["pins"][0]["residual_percent"].as_f64().unwrap();
    assert!(residual > 100.0, "residual {residual}%");
    assert!(floats(&st["points"]).iter().all(|x| x.is_finite()));
    // Session b did not see a's pin.
    let sb = ok(&s, "GET", &format!("/api/sessions/{b}"), None);
    assert!(sb["pins"].as_array().unwrap().is_empty());
    assert_eq!(floats(&sb["points"]), b_points);
    ok(&s, "DELETE", &format!("/api/sessions/{b}"), None);
    assert_eq!(call(&s, "GET", &format!("/api/sessions/{b}"), None).0, 404);
}

#[test]
fn bad_requests_get_4xx_json_errors_and_the_server_keeps_going() {
    let s = serve(&["--example"]);
    let id = ok(&s, "POST", "/api/sessions", None)["session"]
        .as_str()
        .unwrap()
        .to_owned();
    let pins = format!("/api/sessions/{id}/pins");
    let cases: Vec<(&str, String, Option<Value>, u16, &str)> = vec![
        ("GET", "/api/nope".into(), None, 404, "no route"),
        (
            "GET",
            "/api/sessions/0123456789abcdef0123456789abcdef".into(),
            None,
            404,
            "no session",
        ),
        (
            "GET",
            "/api/sessions/abc".into(),
            None,
            404,
            "not a session id",
        ),
        ("DELETE", "/api/clip".into(), None, 405, "not a method"),
        (
            "POST",
            pins.clone(),
            Some(json!({"joint": "Nope", "frame": 1, "position": [0, 0, 0]})),
            400,
            "no joint named 'Nope'",
        ),
        (
            "POST",
            pins.clone(),
            Some(json!({"joint": 999, "frame": 1, "position": [0, 0, 0]})),
            400,
            "out of range",
        ),
        (
            "POST",
            pins.clone(),
            Some(json!({"joint": "Head", "frame": 100000, "position": [0, 0, 0]})),
            400,
            "frames",
        ),
        (
            "POST",
            pins.clone(),
            Some(json!({"joint": "Head", "frame": 1})),
            400,
            "neither",
        ),
        (
            "POST",
            pins.clone(),
            Some(json!({"joint": "Head", "frames": [9, 3], "position": [0, 0, 0]})),
            400,
            "range",
        ),
        (
            "POST",
            pins.clone(),
            Some(json!({"joint": "Head", "frame": 1, "frames": [1, 2], "position": [0, 0, 0]})),
            400,
            "exactly one",
        ),
        (
            "POST",
            pins.clone(),
            Some(json!({"joint": "Head", "frame": 1, "position": [0, 0, 0], "colour": 1})),
            400,
            "unknown field",
        ),
        (
            "POST",
            pins.clone(),
            Some(json!({"joint": "Head", "frame": 1, "orientation": [0, 0, 0, 0]})),
            400,
            "zero quaternion",
        ),
        (
            "POST",
            pins.clone(),
            Some(json!({"joint": "Head", "frame": 1, "position": [1e300, 0, 0]})),
            400,
            "absurdly far",
        ),
        (
            "POST",
            format!("/api/sessions/{id}/save"),
            None,
            403,
            "--save",
        ),
        (
            "GET",
            format!("/api/sessions/{id}/joints"),
            None,
            400,
            "frame",
        ),
        (
            "GET",
            format!("/api/sessions/{id}/joints?frame=100000"),
            None,
            400,
            "outside",
        ),
        ("GET", "/nope.html".into(), None, 404, "no page"),
    ];
    for (method, path, body, status, needle) in cases {
        let (got, v) = call(&s, method, &path, body.clone());
        assert_eq!(got, status, "{method} {path} {body:?}: {v}");
        let msg = v["error"]
            .as_str()
            .unwrap_or_else(|| panic!("no JSON error: {v}"));
        assert!(
            msg.contains(needle),
            "{method} {path}: '{msg}' lacks '{needle}'"
        );
    }
    // Raw requests: malformed JSON names line and column; a body over the
    // limit is refused; a body must say it is JSON; a foreign Host is
    // refused (DNS rebinding).
    let addr = s.base.trim_start_matches("http://").to_owned();
    let raw = |req: String| -> String {
        let mut t = TcpStream::connect(&addr).unwrap();
        t.set_read_timeout(Some(Duration::from_secs(30))).unwrap();
        t.write_all(req.as_bytes()).unwrap();
        let mut out = String::new();
        let _ = t.read_to_string(&mut out);
        out
    };
    let body = "{\"joint\": \"Head\",\n \"frame\": }";
    let r = raw(format!(
        "POST {pins} HTTP/1.1\r\nHost: {addr}\r\nContent-Type: application/json\r\nContent-Length: {}\r\nConnection: close\r\n\r\n{body}",
        body.len()
    ));
    assert!(r.starts_with("HTTP/1.1 400"), "{r}");
    assert!(r.contains("line 2 column"), "{r}");
    let big = "x".repeat(100_000);
    let r = raw(format!(
        "POST {pins} HTTP/1.1\r\nHost: {addr}\r\nContent-Type: application/json\r\nContent-Length: {}\r\nConnection: close\r\n\r\n{big}",
        big.len()
    ));
    assert!(r.starts_with("HTTP/1.1 413"), "{}", &r[..r.len().min(200)]);
    let r = raw(format!(
        "POST {pins} HTTP/1.1\r\nHost: {addr}\r\nContent-Length: 2\r\nConnection: close\r\n\r\n{{}}"
    ));
    assert!(r.starts_with("HTTP/1.1 415"), "{r}");
    let r =
        raw("GET /api/clip HTTP/1.1\r\nHost: evil.example:80\r\nConnection: close\r\n\r\n".into());
    assert!(r.starts_with("HTTP/1.1 403"), "{r}");
    // A client that sends half a request and waits does not block others.
    let mut half = TcpStream::connect(&addr).unwrap();
    half.write_all(b"POST /api/sessions HTTP/1.1\r\nHost: x\r\nContent-Length: 50\r\n\r\n{")
        .unwrap();
    // After all that the server still answers, and the session is intact.
    let st = ok(&s, "GET", &format!("/api/sessions/{id}"), None);
    assert!(st["pins"].as_array().unwrap().is_empty());
    drop(half);
}

#[test]
fn export_and_save_give_the_edited_clip_and_nothing_else_is_written() {
    let dir = scratch("save");
    let save = dir.join("edited.bvh");
    let s = serve(&["--example", "--save", save.to_str().unwrap()]);
    let c = ok(&s, "GET", "/api/clip", None);
    assert!(c["can_save"].as_bool().unwrap());
    let id = ok(&s, "POST", "/api/sessions", None)["session"]
        .as_str()
        .unwrap()
        .to_owned();
    let p0 = joint_position(&s, &id, 60, "Head");
    let target = [p0[0] + 5.0, p0[1] - 12.0, p0[2]];
    ok(
        &s,
        "POST",
        &format!("/api/sessions/{id}/pins"),
        Some(json!({"joint": "Head", "frame": 60, "position": target})),
    );
    // Nothing written before Save.
    assert!(listing(&dir).is_empty());
    let resp = ureq::get(&format!("{}/api/sessions/{id}/export.bvh", s.base))
        .call()
        .unwrap();
    let disposition = resp.header("Content-Disposition").unwrap().to_owned();
    assert!(disposition.contains("attachment"), "{disposition}");
    assert!(
        disposition.contains("example-walk-edited.bvh"),
        "{disposition}"
    );
    let text = resp.into_string().unwrap();
    let exported = spacetime::read_bvh_str(&text).unwrap().clip;
    let w = spacetime::forward_kinematics(
        &exported.skeleton,
        exported.motion.pose(60),
        exported.motion.frame_translations(60),
    );
    let head = exported.skeleton.find("Head").unwrap();
    // BVH keeps 6 decimals of Euler degrees: the head is where it was
    // pinned to well under a millimetre.
    assert!(dist(w[head].position_world.to_array(), target) < 0.05);
    let r = ok(&s, "POST", &format!("/api/sessions/{id}/save"), None);
    assert_eq!(r["saved"].as_str().unwrap(), save.to_str().unwrap());
    assert_eq!(listing(&dir), vec!["edited.bvh".to_owned()]);
    assert_eq!(std::fs::read_to_string(&save).unwrap(), text);
    let _ = std::fs::remove_dir_all(&dir);
}

#[test]
fn the_page_and_its_code_are_served_from_the_binary() {
    let s = serve(&["--example"]);
    let page = ureq::get(&format!("{}/", s.base)).call().unwrap();
    assert!(page.content_type().starts_with("text/html"));
    let html = page.into_string().unwrap();
    assert!(html.contains("/editor.js") && html.contains("/editor.css"));
    let js = ureq::get(&format!("{}/editor.js", s.base)).call().unwrap();
    assert!(js.content_type().contains("javascript"));
    assert!(js.into_string().unwrap().contains("/api/sessions"));
    // Nothing from elsewhere: no http(s) URL in the page or its code.
    assert!(!html.contains("https://") && !html.contains("http://"));
}

#[test]
fn save_onto_the_input_is_refused() {
    let dir = scratch("input");
    let input = dir.join("walk.bvh");
    spacetime::write_bvh_file_atomic(&input, &spacetime::example_walk(), false).unwrap();
    let before = std::fs::read(&input).unwrap();
    let out = Command::new(env!("CARGO_BIN_EXE_spacetime"))
        .args(["serve", input.to_str().unwrap(), "--port", "0", "--save"])
        .arg(&input)
        .output()
        .unwrap();
    assert!(!out.status.success());
    assert!(String::from_utf8_lossy(&out.stderr).contains("is the input clip"));
    assert_eq!(std::fs::read(&input).unwrap(), before);
    let _ = std::fs::remove_dir_all(&dir);
}

#[test]
fn a_real_clip_is_edited_through_the_api() {
    let Some(path) = tests::mocap_clip("cmu_max_131_01_start_walk_stop.bvh") else {
        return;
    };
    let s = serve(&[path.to_str().unwrap()]);
    let c = ok(&s, "GET", "/api/clip", None);
    let height = c["height"].as_f64().unwrap();
    let id = ok(&s, "POST", "/api/sessions", None)["session"]
        .as_str()
        .unwrap()
        .to_owned();
    let frame = 400;
    let p0 = joint_position(&s, &id, frame, "LeftWrist");
    let target = [p0[0], p0[1] + 0.1 * height, p0[2] + 0.05 * height];
    let st = ok(
        &s,
        "POST",
        &format!("/api/sessions/{id}/pins"),
        Some(json!({"joint": "LeftWrist", "frame": frame, "position": target})),
    );
    assert!(
        st["pins"][0]["residual_percent"].as_f64().unwrap() < 1e-3,
        "{}",
        st["pins"]
    );
    assert!(dist(joint_position(&s, &id, frame, "LeftWrist"), target) < 1e-5 * height);
    // Feet planted near the pinned frame stayed where they were.
    let names = joint_names(&c);
    let points = c["points_per_frame"].as_u64().unwrap() as usize;
    let original = floats(&c["original"]);
    let mut checked = 0;
    for (foot, ankle) in [("left", "LeftAnkle"), ("right", "RightAnkle")] {
        let j = names.iter().position(|n| *n == ankle).unwrap();
        for r in c["contacts"][foot].as_array().unwrap() {
            let (a, b) = (
                r[0].as_u64().unwrap() as usize,
                r[1].as_u64().unwrap() as usize,
            );
            for f in (a..b).filter(|f| f.abs_diff(frame) <= 40) {
                let k = 3 * (f * points + j);
                let o = [original[k], original[k + 1], original[k + 2]];
                let p = joint_position(&s, &id, f, ankle);
                assert!(
                    dist(p, o) < 1e-3 * height,
                    "{ankle} at frame {f}: {p:?} vs {o:?}"
                );
                checked += 1;
            }
        }
    }
    assert!(
        checked > 10,
        "only {checked} planted frames near frame {frame}"
    );
}

#[test]
fn ten_thousand_requests_from_eight_clients_all_succeed_past_stalled_clients() {
    let s = serve(&["--example"]);
    let addr = s.base.trim_start_matches("http://").to_owned();
    // A client that sent half a request and waits, and one that asked for
    // the whole clip and reads nothing: neither may hold up the others.
    let mut half = TcpStream::connect(&addr).unwrap();
    half.write_all(b"POST /api/sessions HTTP/1.1\r\nHost: x\r\nContent-Length: 99\r\n\r\n{")
        .unwrap();
    let mut slow = Vec::new();
    for _ in 0..4 {
        let mut t = TcpStream::connect(&addr).unwrap();
        for _ in 0..8 {
            t.write_all(format!("GET /api/clip HTTP/1.1\r\nHost: {addr}\r\n\r\n").as_bytes())
                .unwrap();
        }
        slow.push(t);
    }
    let sessions: Vec<String> = (0..8)
        .map(|_| {
            ok(&s, "POST", "/api/sessions?points=0", None)["session"]
                .as_str()
                .unwrap()
                .to_owned()
        })
        .collect();
    let base = s.base.clone();
    let failures = std::sync::atomic::AtomicUsize::new(0);
    let done = std::sync::atomic::AtomicUsize::new(0);
    std::thread::scope(|scope| {
        for (c, sid) in sessions.iter().enumerate() {
            let (base, failures, done) = (&base, &failures, &done);
            scope.spawn(move || {
                let agent = ureq::AgentBuilder::new().timeout(Duration::from_secs(60)).build();
                let mut pin = None;
                for k in 0..1250 {
                    let r = match k % 50 {
                        0 => {
                            let body = json!({"joint": "Head", "frame": 40 + c, "position": [0.0, 150.0 + k as f64 * 0.01, 0.0]});
                            match pin {
                                None => agent.post(&format!("{base}/api/sessions/{sid}/pins?points=0")).send_json(body),
                                Some(p) => agent.put(&format!("{base}/api/sessions/{sid}/pins/{p}?points=0&merge=1")).send_json(body),
                            }
                        }
                        1..=5 => agent.get(&format!("{base}/api/sessions/{sid}/joints?frame={}", k % 200)).call(),
                        _ => agent.get(&format!("{base}/api/sessions/{sid}?points=0")).call(),
                    };
                    match r.map(|r| r.into_json::<Value>()) {
                        Ok(Ok(v)) => {
                            if k % 50 == 0 && pin.is_none() {
                                pin = v["pin"].as_u64();
                            }
                        }
                        _ => {
                            failures.fetch_add(1, std::sync::atomic::Ordering::Relaxed);
                        }
                    }
                    done.fetch_add(1, std::sync::atomic::Ordering::Relaxed);
                }
            });
        }
    });
    assert_eq!(done.into_inner(), 10_000);
    assert_eq!(failures.into_inner(), 0);
    // Every session holds its one pin, moved 24 times in one undo step.
    for sid in &sessions {
        let st = ok(&s, "GET", &format!("/api/sessions/{sid}?points=0"), None);
        assert_eq!(st["pins"].as_array().unwrap().len(), 1, "{st}");
        assert_eq!(st["revision"].as_u64().unwrap(), 1, "{st}");
    }
    drop(half);
    drop(slow);
}

// ---- Hardening (#22): requests from other sites, ids, heads, memory,
// slow clients --------------------------------------------------------

/// `host:port` of a server.
fn addr(s: &Server) -> String {
    s.base.trim_start_matches("http://").to_owned()
}

/// Sends `req` as it is on a new connection; everything the server
/// answers until it closes.
fn raw(s: &Server, req: &str) -> String {
    let mut t = TcpStream::connect(addr(s)).unwrap();
    t.set_read_timeout(Some(Duration::from_secs(30))).unwrap();
    t.write_all(req.as_bytes()).unwrap();
    let mut out = Vec::new();
    let _ = t.read_to_end(&mut out);
    String::from_utf8_lossy(&out).into_owned()
}

/// The status code of a raw answer (0 when there is none).
fn status_of(answer: &str) -> u16 {
    answer
        .split_whitespace()
        .nth(1)
        .and_then(|c| c.parse().ok())
        .unwrap_or(0)
}

/// A request with `headers` (each ending in CRLF) and `body`, closing the
/// connection after the answer.
fn request(s: &Server, method: &str, path: &str, headers: &str, body: &str) -> String {
    format!(
        "{method} {path} HTTP/1.1\r\nHost: {}\r\n{headers}Content-Length: {}\r\nConnection: close\r\n\r\n{body}",
        addr(s),
        body.len()
    )
}

/// A session's state without its points.
fn session_state(s: &Server, id: &str) -> Value {
    ok(s, "GET", &format!("/api/sessions/{id}?points=0"), None)
}

#[test]
fn csrf_requests_from_other_sites_get_403_and_change_nothing() {
    use std::os::unix::fs::MetadataExt;
    let dir = scratch("csrf");
    let save = dir.join("edited.bvh");
    let s = serve(&["--example", "--save", save.to_str().unwrap()]);
    let id = ok(&s, "POST", "/api/sessions?points=0", None)["session"]
        .as_str()
        .unwrap()
        .to_owned();
    for (frame, dy) in [(60, -12.0), (150, 9.0)] {
        let p0 = joint_position(&s, &id, frame, "Head");
        ok(
            &s,
            "POST",
            &format!("/api/sessions/{id}/pins?points=0"),
            Some(json!({"joint": "Head", "frame": frame, "position": [p0[0], p0[1] + dy, p0[2]]})),
        );
        if frame == 60 {
            ok(&s, "POST", &format!("/api/sessions/{id}/save"), None);
        }
    }
    // The file holds the first edit; the session has two (a Save now
    // would change the file, an undo the session).
    let file = |p: &std::path::Path| {
        let m = std::fs::metadata(p).unwrap();
        (std::fs::read(p).unwrap(), m.modified().unwrap(), m.ino())
    };
    let saved = file(&save);
    let before = session_state(&s, &id);
    assert_eq!(before["pins"].as_array().unwrap().len(), 2, "{before}");

    let form = "Content-Type: application/x-www-form-urlencoded\r\n";
    let evil = "Origin: http://evil.example\r\n";
    let pin = r#"{"joint": "Head", "frame": 1, "position": [0, 0, 0]}"#;
    let json_ct = "Content-Type: application/json\r\n";
    let mut attacks: Vec<(String, &str)> = Vec::new();
    // What the issue sent: a form POST from another site, no preflight.
    for what in ["undo", "redo", "save"] {
        let path = format!("/api/sessions/{id}/{what}");
        attacks.push((
            request(&s, "POST", &path, &format!("{evil}{form}"), ""),
            "Origin",
        ));
    }
    for _ in 0..32 {
        attacks.push((
            request(&s, "POST", "/api/sessions", &format!("{evil}{form}"), ""),
            "Origin",
        ));
    }
    let undo = format!("/api/sessions/{id}/undo");
    let pins = format!("/api/sessions/{id}/pins");
    let delete = format!("/api/sessions/{id}");
    // A foreign Origin is refused even with the header or a JSON body
    // (a page cannot send those without a preflight, but a proxy might),
    // and so is a sandboxed page's Origin: null.
    attacks.push((
        request(&s, "POST", &undo, &format!("{evil}X-Spacetime: 1\r\n"), ""),
        "Origin",
    ));
    attacks.push((
        request(&s, "POST", &pins, &format!("{evil}{json_ct}"), pin),
        "Origin",
    ));
    attacks.push((
        request(
            &s,
            "DELETE",
            &delete,
            "Origin: null\r\nX-Spacetime: 1\r\n",
            "",
        ),
        "Origin",
    ));
    attacks.push((
        request(
            &s,
            "POST",
            &undo,
            &format!(
                "Origin: http://localhost.evil.example:{}\r\n",
                s.base.rsplit(':').next().unwrap()
            ),
            "",
        ),
        "Origin",
    ));
    // A browser's own verdict: Sec-Fetch-Site: cross-site, Origin or not.
    attacks.push((
        request(
            &s,
            "POST",
            &undo,
            "Sec-Fetch-Site: cross-site\r\nX-Spacetime: 1\r\n",
            "",
        ),
        "cross-site",
    ));
    // No Origin (an old browser): a form still cannot add the header.
    attacks.push((request(&s, "POST", &undo, form, ""), "X-Spacetime"));
    attacks.push((
        request(&s, "POST", "/api/sessions", form, ""),
        "X-Spacetime",
    ));
    for (req, needle) in &attacks {
        let r = raw(&s, req);
        assert_eq!(status_of(&r), 403, "{req}\n{r}");
        assert!(r.contains(needle), "'{needle}' missing: {r}");
    }
    // Nothing changed: the file (bytes, time, inode: not rewritten), the
    // session (still there, not evicted, the same state).
    assert_eq!(file(&save), saved, "the saved file was touched");
    let after = session_state(&s, &id);
    assert_eq!(after, before);
    // The server's own page (same Origin) is served.
    let own = format!(
        "Origin: http://{}\r\nSec-Fetch-Site: same-origin\r\nX-Spacetime: 1\r\n",
        addr(&s)
    );
    let r = raw(&s, &request(&s, "POST", &undo, &own, ""));
    assert_eq!(status_of(&r), 200, "{r}");
    assert_eq!(session_state(&s, &id)["pins"].as_array().unwrap().len(), 1);
    let _ = std::fs::remove_dir_all(&dir);
}

#[test]
fn a_body_less_post_without_the_header_is_refused() {
    let s = serve(&["--example"]);
    let id = new_session(&s);
    pin_head(&s, &id, 60);
    let before = session_state(&s, &id);
    for (method, path) in [
        ("POST", format!("/api/sessions/{id}/undo")),
        ("POST", format!("/api/sessions/{id}/save")),
        ("POST", "/api/sessions".to_owned()),
        ("DELETE", format!("/api/sessions/{id}/pins/1")),
        ("DELETE", format!("/api/sessions/{id}")),
    ] {
        let r = raw(&s, &request(&s, method, &path, "", ""));
        assert_eq!(status_of(&r), 403, "{method} {path}: {r}");
        assert!(r.contains("X-Spacetime: 1"), "{r}");
    }
    assert_eq!(session_state(&s, &id), before);
    // With the header (as the page sends it), or a JSON Content-Type.
    let r = raw(
        &s,
        &request(
            &s,
            "POST",
            &format!("/api/sessions/{id}/undo"),
            "X-Spacetime: 1\r\n",
            "",
        ),
    );
    assert_eq!(status_of(&r), 200, "{r}");
    let r = raw(
        &s,
        &request(
            &s,
            "POST",
            &format!("/api/sessions/{id}/redo"),
            "Content-Type: application/json\r\n",
            "",
        ),
    );
    assert_eq!(status_of(&r), 200, "{r}");
    // GETs need nothing.
    let r = raw(
        &s,
        &request(&s, "GET", &format!("/api/sessions/{id}?points=0"), "", ""),
    );
    assert_eq!(status_of(&r), 200, "{r}");
}

#[test]
fn an_http_1_1_request_without_host_gets_400() {
    let s = serve(&["--example"]);
    let r = raw(&s, "GET /api/clip HTTP/1.1\r\nConnection: close\r\n\r\n");
    assert_eq!(status_of(&r), 400, "{r}");
    assert!(r.contains("Host"), "{r}");
    let two = format!(
        "GET /api/clip HTTP/1.1\r\nHost: {0}\r\nHost: {0}\r\nConnection: close\r\n\r\n",
        addr(&s)
    );
    assert_eq!(status_of(&raw(&s, &two)), 400);
    // HTTP/1.0 has no Host requirement.
    let r = raw(&s, "GET /editor.css HTTP/1.0\r\n\r\n");
    assert_eq!(status_of(&r), 200, "{}", &r[..r.len().min(300)]);
}

#[test]
fn session_ids_are_random_and_long() {
    let s = serve(&["--example"]);
    let ids: Vec<String> = (0..2)
        .map(|_| {
            ok(&s, "POST", "/api/sessions?points=0", None)["session"]
                .as_str()
                .unwrap()
                .to_owned()
        })
        .collect();
    assert_ne!(ids[0], ids[1]);
    for id in &ids {
        assert_eq!(id.len(), 32, "{id}: 128 bits as hex");
        assert!(id.bytes().all(|c| c.is_ascii_hexdigit()), "{id}");
    }
    // The small numbers of before name nothing.
    for guess in ["1", "2", "43"] {
        let (status, v) = call(&s, "GET", &format!("/api/sessions/{guess}"), None);
        assert_eq!(status, 404, "{v}");
    }
}

#[test]
fn a_head_of_16_kib_is_taken_and_one_byte_more_is_refused() {
    let s = serve(&["--example"]);
    let head = |len: usize| {
        let start = format!(
            "GET /editor.css HTTP/1.1\r\nHost: {}\r\nConnection: close\r\nX-Pad: ",
            addr(&s)
        );
        let end = "\r\n\r\n";
        let pad = "a".repeat(len - start.len() - end.len());
        let h = format!("{start}{pad}{end}");
        assert_eq!(h.len(), len);
        h
    };
    let r = raw(&s, &head(16 * 1024));
    assert_eq!(status_of(&r), 200, "{}", &r[..r.len().min(300)]);
    let r = raw(&s, &head(16 * 1024 + 1));
    assert_eq!(status_of(&r), 431, "{r}");
    assert!(r.contains("16384"), "{r}");
    // A head that never ends is refused at the limit too.
    let mut t = TcpStream::connect(addr(&s)).unwrap();
    t.set_read_timeout(Some(Duration::from_secs(10))).unwrap();
    let _ = t.write_all(format!("GET / HTTP/1.1\r\nX-Pad: {}", "b".repeat(40_000)).as_bytes());
    let mut out = Vec::new();
    let _ = t.read_to_end(&mut out);
    assert_eq!(status_of(&String::from_utf8_lossy(&out)), 431);
}

#[test]
fn application_jsonx_is_refused_and_json_with_parameters_taken() {
    let s = serve(&["--example"]);
    let id = ok(&s, "POST", "/api/sessions?points=0", None)["session"]
        .as_str()
        .unwrap()
        .to_owned();
    let pins = format!("/api/sessions/{id}/pins?points=0");
    let p0 = joint_position(&s, &id, 60, "Head");
    let pin =
        json!({"joint": "Head", "frame": 60, "position": [p0[0], p0[1] - 4.0, p0[2]]}).to_string();
    for ct in [
        "application/jsonx",
        "application/json-seq",
        "text/plain",
        "application/x-www-form-urlencoded",
    ] {
        let r = raw(
            &s,
            &request(
                &s,
                "POST",
                &pins,
                &format!("Content-Type: {ct}\r\nX-Spacetime: 1\r\n"),
                &pin,
            ),
        );
        assert_eq!(status_of(&r), 415, "{ct}: {r}");
        assert!(r.contains(ct), "{r}");
    }
    assert!(
        session_state(&s, &id)["pins"]
            .as_array()
            .unwrap()
            .is_empty()
    );
    for ct in ["application/json; charset=utf-8", "Application/JSON"] {
        let r = raw(
            &s,
            &request(&s, "POST", &pins, &format!("Content-Type: {ct}\r\n"), &pin),
        );
        assert_eq!(status_of(&r), 201, "{ct}: {r}");
    }
}

#[test]
fn sessions_over_a_small_memory_budget_get_503_and_the_server_keeps_answering() {
    // A session on the example walk is estimated at about 5 MiB: room for
    // two in 12 MiB.
    let s = serve(&["--example", "--memory-budget", "12MiB"]);
    let ids: Vec<String> = (0..2).map(|_| new_session(&s)).collect();
    for id in &ids {
        pin_head(&s, id, 60);
    }
    let refused = std::sync::atomic::AtomicUsize::new(0);
    std::thread::scope(|scope| {
        for _ in 0..4 {
            scope.spawn(|| {
                let agent = ureq::agent();
                for _ in 0..8 {
                    let (status, v) = call_with(&agent, &s, "POST", "/api/sessions?points=0", None);
                    assert_eq!(status, 503, "{v}");
                    let msg = v["error"].as_str().unwrap();
                    assert!(
                        msg.contains("12.0 MiB") && msg.contains("needs about"),
                        "{msg}"
                    );
                    refused.fetch_add(1, std::sync::atomic::Ordering::Relaxed);
                }
            });
        }
    });
    assert_eq!(refused.into_inner(), 32);
    // The sessions with their edits are intact, and the server answers.
    for id in &ids {
        assert_eq!(session_state(&s, id)["pins"].as_array().unwrap().len(), 1);
    }
    ok(&s, "GET", "/api/clip", None);
    // Closing one makes room for one.
    ok(&s, "DELETE", &format!("/api/sessions/{}", ids[0]), None);
    ok(&s, "POST", "/api/sessions?points=0", None);
    let out = Command::new(env!("CARGO_BIN_EXE_spacetime"))
        .args(["serve", "--example", "--memory-budget", "2GB"])
        .output()
        .unwrap();
    assert!(!out.status.success());
    assert!(String::from_utf8_lossy(&out.stderr).contains("unknown unit"));
}

#[test]
fn a_hundred_sessions_on_a_100000_frame_clip_under_ulimit_get_503s_and_the_server_keeps_answering()
{
    let dir = scratch("big-clip");
    let clip = dir.join("walk100k.bvh");
    let out = Command::new(env!("CARGO_BIN_EXE_spacetime"))
        .args(["example", "--frames", "100000", "-o"])
        .arg(&clip)
        .output()
        .unwrap();
    assert!(
        out.status.success(),
        "{}",
        String::from_utf8_lossy(&out.stderr)
    );
    // 8,000,000 KiB of address space; one session on this clip is about
    // 1.5 GB, so before the budget the sixth POST aborted the process.
    let mut command = Command::new("sh");
    command
        .arg("-c")
        .arg("ulimit -v 8000000 && exec \"$0\" serve \"$1\" --port 0")
        .arg(env!("CARGO_BIN_EXE_spacetime"))
        .arg(&clip);
    let mut s = serve_with(command);
    let t0 = std::time::Instant::now();
    let id = new_session(&s);
    pin_head(&s, &id, 5000);
    eprintln!(
        "one session and a pin on 100,000 frames: {:.1} s",
        t0.elapsed().as_secs_f64()
    );
    let t1 = std::time::Instant::now();
    let answers: Vec<(u16, Value)> = std::thread::scope(|scope| {
        let handles: Vec<_> = (0..10)
            .map(|_| {
                scope.spawn(|| {
                    let agent = ureq::agent();
                    (0..10)
                        .map(|_| call_with(&agent, &s, "POST", "/api/sessions?points=0", None))
                        .collect::<Vec<_>>()
                })
            })
            .collect();
        handles
            .into_iter()
            .flat_map(|h| h.join().unwrap())
            .collect()
    });
    eprintln!("100 refused sessions: {:.2} s", t1.elapsed().as_secs_f64());
    assert_eq!(answers.len(), 100);
    for (status, v) in &answers {
        assert_eq!(*status, 503, "{v}");
        let msg = v["error"].as_str().unwrap();
        assert!(
            msg.contains("2.00 GiB") && msg.contains("needs about 1.5"),
            "{msg}"
        );
    }
    // Still running and answering, the edited session intact.
    assert!(s.child.try_wait().unwrap().is_none(), "the server stopped");
    let st = session_state(&s, &id);
    assert_eq!(st["pins"].as_array().unwrap().len(), 1, "{st}");
    let r = ureq::get(&format!("{}/editor.css", s.base)).call().unwrap();
    assert_eq!(r.status(), 200);
    drop(s);
    let _ = std::fs::remove_dir_all(&dir);
}

/// Opens a connection to `to` from the loopback address `from` (Linux
/// routes all of 127.0.0.0/8 to loopback), so that the server sees
/// another client.
fn connect_from(from: std::net::Ipv4Addr, to: &str) -> TcpStream {
    use socket2::{Domain, Socket, Type};
    let to: std::net::SocketAddr = to.parse().unwrap();
    let socket = Socket::new(Domain::IPV4, Type::STREAM, None).unwrap();
    socket
        .bind(&std::net::SocketAddr::from((from, 0)).into())
        .unwrap();
    socket.connect(&to.into()).unwrap();
    socket.into()
}

#[test]
fn slowloris_half_open_connections_do_not_starve_other_clients() {
    let s = serve(&["--example"]);
    let a = addr(&s);
    // 256 connections from one client (127.0.0.2), each half a head.
    let attacker = std::net::Ipv4Addr::new(127, 0, 0, 2);
    let mut held: Vec<TcpStream> = (0..256)
        .map(|_| {
            let mut t = connect_from(attacker, &a);
            let _ = t.write_all(b"GET /api/clip HTTP/1.1\r\nHost: 127.0.0.1\r\nX-Slow: ");
            t
        })
        .collect();
    // Another client is answered at once (it used to get 503 for 20 s).
    let t0 = std::time::Instant::now();
    let agent = ureq::AgentBuilder::new()
        .timeout(Duration::from_secs(30))
        .build();
    for path in ["/api/clip", "/editor.js"] {
        let r = agent.get(&format!("{}{path}", s.base)).call().unwrap();
        assert_eq!(r.status(), 200);
    }
    let sid = ok(&s, "POST", "/api/sessions?points=0", None)["session"]
        .as_str()
        .unwrap()
        .to_owned();
    session_state(&s, &sid);
    let answered = t0.elapsed();
    eprintln!(
        "answered in {:.3} s with 256 half-open connections from one client",
        answered.as_secs_f64()
    );
    assert!(answered < Duration::from_secs(5), "{answered:?}");
    // The server dropped the half-open ones: past the per-client limit at
    // once (503), the rest when the head timeout (5 s) ran out.
    let t1 = std::time::Instant::now();
    let mut refused = 0;
    for t in &mut held {
        t.set_read_timeout(Some(Duration::from_secs(15))).unwrap();
        let mut out = Vec::new();
        let _ = t.read_to_end(&mut out);
        let answer = String::from_utf8_lossy(&out);
        if status_of(&answer) == 503 {
            assert!(
                answer.contains("too many connections from 127.0.0.2"),
                "{answer}"
            );
            refused += 1;
        }
    }
    let closed = t1.elapsed();
    eprintln!(
        "{refused} refused at once; all 256 closed within {:.1} s",
        closed.as_secs_f64()
    );
    assert!(refused >= 256 - 32, "only {refused} refused");
    assert!(closed < Duration::from_secs(10), "{closed:?}");
    drop(held);
    // The same attack from the address the normal client uses holds only
    // its own slots, and only until the head timeout: the client is
    // answered within a few seconds, retrying on 503.
    let _held: Vec<TcpStream> = (0..64)
        .map(|_| {
            let mut t = TcpStream::connect(&a).unwrap();
            let _ = t.write_all(b"GET / HTTP/1.1\r\nHost: 127.0.0.1\r\nX-Slow: ");
            t
        })
        .collect();
    let t2 = std::time::Instant::now();
    let answered = loop {
        match ureq::AgentBuilder::new()
            .build()
            .get(&format!("{}/editor.css", s.base))
            .call()
        {
            Ok(r) => {
                assert_eq!(r.status(), 200);
                break t2.elapsed();
            }
            Err(ureq::Error::Status(503, _)) | Err(ureq::Error::Transport(_)) => {
                assert!(t2.elapsed() < Duration::from_secs(10), "still refused");
                std::thread::sleep(Duration::from_millis(200));
            }
            Err(e) => panic!("{e}"),
        }
    };
    eprintln!(
        "same address: answered after {:.1} s",
        answered.as_secs_f64()
    );
    assert!(answered < Duration::from_secs(8), "{answered:?}");
}

/// `serve --humanoid MAP.json` (#20): a rig whose joint names match no
/// convention (every joint renamed) has no feet to hold without the map
/// file, and with it the same contacts as the original rig.
#[test]
fn the_humanoid_map_file_gives_a_renamed_rig_its_feet() {
    let d = scratch("serve-humanoid");
    let orig = d.join("walk.bvh");
    let bin = env!("CARGO_BIN_EXE_spacetime");
    let o = Command::new(bin)
        .args(["example", "-o", orig.to_str().unwrap()])
        .output()
        .unwrap();
    assert!(o.status.success());
    let text = std::fs::read_to_string(&orig).unwrap();
    let mut names = std::collections::BTreeMap::new();
    let mut renamed = String::new();
    for line in text.lines() {
        let t = line.trim_start();
        match ["ROOT ", "JOINT "].into_iter().find(|k| t.starts_with(k)) {
            Some(k) => {
                let new = format!("j{}", names.len());
                names.insert(t[k.len()..].trim().to_string(), new.clone());
                renamed.push_str(&format!("{k}{new}\n"));
            }
            None => renamed.push_str(&format!("{line}\n")),
        }
    }
    let anon = d.join("anon.bvh");
    std::fs::write(&anon, renamed).unwrap();
    let o = Command::new(bin)
        .args(["info", orig.to_str().unwrap(), "--print-humanoid"])
        .output()
        .unwrap();
    let mut map = String::from_utf8(o.stdout).unwrap();
    for (old, new) in &names {
        map = map.replace(&format!("\"{old}\""), &format!("\"{new}\""));
    }
    let map_path = d.join("map.json");
    std::fs::write(&map_path, map).unwrap();
    let contacts = |args: &[&str]| {
        let s = serve(args);
        let clip = ok(&s, "GET", "/api/clip", None);
        clip["contacts"].clone()
    };
    let want = contacts(&[orig.to_str().unwrap()]);
    assert!(
        !want["left"].as_array().unwrap().is_empty(),
        "the example has contacts: {want}"
    );
    let without = contacts(&[anon.to_str().unwrap()]);
    assert!(
        without["left"].as_array().is_none_or(Vec::is_empty),
        "a renamed rig found feet: {without}"
    );
    let with = contacts(&[
        anon.to_str().unwrap(),
        "--humanoid",
        map_path.to_str().unwrap(),
    ]);
    assert_eq!(with, want);
}

/// `serve --robot ROBOT.urdf` (#19): the editor's robot view. The robot
/// of a session is the edited motion retargeted onto it, placed in the
/// clip's world: its pelvis follows the human's, and a pin that drags the
/// human's hand drags the robot's hand too (a new revision, a new answer).
#[test]
fn the_robot_view_follows_the_edit() {
    let Some(urdf) = tests::g1_urdf() else {
        return;
    };
    // Without --robot the routes say how to turn it on.
    let plain = serve(&["--example"]);
    let (status, e) = call(&plain, "GET", "/api/robot", None);
    assert_eq!(status, 404, "{e}");
    assert!(e["error"].as_str().unwrap().contains("--robot"), "{e}");
    drop(plain);
    let s = serve(&["--example", "--robot", urdf.to_str().unwrap()]);
    let info = ok(&s, "GET", "/api/robot", None);
    assert_eq!(info["model"], "g1_29dof_rev_1_0", "{info}");
    let clip = ok(&s, "GET", "/api/clip", None);
    let frames = clip["frames"].as_u64().unwrap() as usize;
    let height = clip["height"].as_f64().unwrap();
    let st = ok(&s, "POST", "/api/sessions", None);
    let id = st["session"].as_str().unwrap().to_owned();
    let r0 = ok(&s, "GET", &format!("/api/sessions/{id}/robot"), None);
    assert_eq!(
        r0["frames"].as_u64().unwrap() as usize,
        frames,
        "{}",
        r0["frames"]
    );
    let per = r0["points_per_frame"].as_u64().unwrap() as usize;
    let names: Vec<&str> = r0["joints"]
        .as_array()
        .unwrap()
        .iter()
        .map(|v| v.as_str().unwrap())
        .collect();
    let pts0 = floats(&r0["points"]);
    assert_eq!(pts0.len(), frames * per * 3);
    let at = |p: &[f64], f: usize, i: usize| {
        [
            p[3 * (f * per + i)],
            p[3 * (f * per + i) + 1],
            p[3 * (f * per + i) + 2],
        ]
    };
    // The robot's pelvis stays within a tenth of the height of the
    // human's hips (the robot is drawn at the human's size).
    let hips = joint_names(&clip)
        .iter()
        .position(|n| *n == "Hips")
        .unwrap();
    let pelvis = names.iter().position(|n| *n == "pelvis").unwrap();
    let human = floats(&clip["original"]);
    let hp = clip["points_per_frame"].as_u64().unwrap() as usize;
    for f in (0..frames).step_by(20) {
        let h = [
            human[3 * (f * hp + hips)],
            human[3 * (f * hp + hips) + 1],
            human[3 * (f * hp + hips) + 2],
        ];
        let d = dist(at(&pts0, f, pelvis), h);
        assert!(
            d < 0.1 * height,
            "frame {f}: robot pelvis {d} from the hips ({height} tall)"
        );
    }
    // Drag the human's left hand 20 % of the height up at frame 120.
    let frame = 120;
    let hand0 = joint_position(&s, &id, frame, "LeftHand");
    let target = [hand0[0], hand0[1] + 0.2 * height, hand0[2]];
    let st = ok(
        &s,
        "POST",
        &format!("/api/sessions/{id}/pins"),
        Some(json!({"joint": "LeftHand", "frame": frame, "position": target})),
    );
    let r1 = ok(&s, "GET", &format!("/api/sessions/{id}/robot"), None);
    assert_eq!(r1["revision"], st["revision"]);
    assert_ne!(r1["revision"], r0["revision"]);
    let pts1 = floats(&r1["points"]);
    let wrist = names
        .iter()
        .position(|n| n.contains("left") && (n.contains("wrist") || n.contains("hand")))
        .unwrap();
    let rise = at(&pts1, frame, wrist)[1] - at(&pts0, frame, wrist)[1];
    // The robot's arms are shorter than the human's (the hand goals are
    // scaled by the arm ratio): its wrist rises by a part of the hand's.
    assert!(
        rise > 0.05 * height,
        "the robot's {} rose {rise} for a hand raised {}",
        names[wrist],
        0.2 * height
    );
    // Far from the pin the robot is where it was.
    let far = dist(at(&pts1, 0, pelvis), at(&pts0, 0, pelvis));
    assert!(
        far < 1e-3 * height,
        "the robot's pelvis moved {far} at frame 0"
    );
    // An unknown session is a 404 with a message.
    let (status, e) = call(
        &s,
        "GET",
        "/api/sessions/00000000000000000000000000000000/robot",
        None,
    );
    assert_eq!(status, 404, "{e}");
}
