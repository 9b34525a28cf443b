//! The editor model without HTTP: sessions after any sequence of edits
//! equal a fresh session with the same pins and options; undo and redo;
//! request decoding.
#![allow(clippy::unwrap_used)]

use std::sync::Arc;

use glam::DVec3;
use spacetime::editor::{
    Editor, EditorClip, EditorOptions, JointRef, PinSpec, Request, Session, decode,
};
use spacetime::{ExampleWalkOptions, example_walk_with};

fn clip() -> Arc<EditorClip> {
    let c = example_walk_with(&ExampleWalkOptions::default().steps(4)).unwrap();
    Arc::new(EditorClip::new("walk.bvh", c).unwrap())
}

/// A small deterministic generator (xorshift).
struct Rng(u64);
impl Rng {
    fn next(&mut self) -> u64 {
        self.0 ^= self.0 << 13;
        self.0 ^= self.0 >> 7;
        self.0 ^= self.0 << 17;
        self.0
    }
    fn below(&mut self, n: usize) -> usize {
        (self.next() % n as u64) as usize
    }
    fn unit(&mut self) -> f64 {
        (self.next() >> 11) as f64 / (1u64 << 53) as f64
    }
}

fn random_spec(c: &EditorClip, rng: &mut Rng) -> PinSpec {
    let joints = c.clip().skeleton.len();
    let joint = 1 + rng.below(joints - 1);
    let first = rng.below(c.frames());
    let last = (first + rng.below(6)).min(c.frames() - 1);
    let p = c.original(first, joint).position_world;
    let offset = DVec3::new(rng.unit() - 0.5, rng.unit() - 0.5, rng.unit() - 0.5) * 20.0;
    PinSpec {
        joint,
        first,
        last,
        position: Some(p + offset),
        orientation: (rng.below(4) == 0).then(|| c.original(first, joint).rotation_world),
    }
}

#[test]
fn any_edit_sequence_ends_where_a_fresh_session_with_its_pins_does() {
    let c = clip();
    let mut rng = Rng(0x5EED_1234_ABCD_0001);
    let mut s = Session::new(Arc::clone(&c), EditorOptions::default()).unwrap();
    for step in 0..40 {
        match rng.below(7) {
            0 | 1 => {
                s.add_pin(random_spec(&c, &mut rng)).unwrap();
            }
            2 if !s.pins().is_empty() => {
                let id = s.pins()[rng.below(s.pins().len())].id;
                let merge = rng.below(2) == 0;
                s.update_pin_with(id, random_spec(&c, &mut rng), merge)
                    .unwrap();
            }
            3 if !s.pins().is_empty() => {
                let id = s.pins()[rng.below(s.pins().len())].id;
                s.remove_pin(id).unwrap();
            }
            4 => {
                let mut o = s.options();
                o.coarsest_spacing = [4.0, 8.0, 16.0][rng.below(3)];
                o.hold_feet = rng.below(3) != 0;
                // The joint limits on (the default) or off.
                o.limits = rng.below(3) != 0;
                s.set_options(o).unwrap();
            }
            5 => {
                s.undo().unwrap();
            }
            _ => {
                s.redo().unwrap();
            }
        }
        if step % 8 == 7 {
            let mut fresh = Session::new(Arc::clone(&c), s.options()).unwrap();
            for p in s.pins() {
                fresh.add_pin(p.spec.clone()).unwrap();
            }
            assert_eq!(s.points(), fresh.points(), "step {step}");
            let (a, b) = (s.last_fit().unwrap(), fresh.last_fit().unwrap());
            assert_eq!(a.residuals, b.residuals, "step {step}");
        }
    }
}

#[test]
fn undo_and_redo_walk_the_history_and_a_drag_is_one_step() {
    let c = clip();
    let mut s = Session::new(Arc::clone(&c), EditorOptions::default()).unwrap();
    let start = s.points();
    assert!(!s.can_undo() && !s.can_redo());
    let hand = c.joint_index("LeftHand").unwrap();
    let p0 = c.original(60, hand).position_world;
    let spec = |dx: f64| PinSpec {
        joint: hand,
        first: 60,
        last: 60,
        position: Some(p0 + DVec3::new(dx, 5.0, 0.0)),
        orientation: None,
    };
    let id = s.add_pin(spec(0.0)).unwrap();
    for k in 1..=5 {
        s.update_pin_with(id, spec(k as f64), true).unwrap();
    }
    let dragged = s.points();
    assert_eq!(s.revision(), 1, "a drag of 6 requests is one step");
    assert!(s.undo().unwrap());
    assert!(s.pins().is_empty());
    assert_eq!(s.points(), start);
    assert!(!s.undo().unwrap());
    assert!(s.redo().unwrap());
    assert_eq!(s.points(), dragged);
    assert_eq!(s.pins()[0].spec, spec(5.0));
    // Without merge every move is a step.
    s.update_pin(id, spec(6.0)).unwrap();
    s.update_pin(id, spec(7.0)).unwrap();
    assert_eq!(s.revision(), 3);
    assert!(s.undo().unwrap());
    assert_eq!(s.pins()[0].spec, spec(6.0));
    // An edit after an undo drops the redo branch; merge does not reach
    // back over it either.
    let other = s
        .add_pin(PinSpec {
            joint: c.joint_index("Head").unwrap(),
            ..spec(0.0)
        })
        .unwrap();
    assert!(!s.can_redo());
    s.update_pin_with(id, spec(9.0), true).unwrap();
    assert!(s.undo().unwrap());
    assert!(s.pins().iter().any(|p| p.id == other));
    assert_eq!(s.pins()[0].spec, spec(6.0));
}

#[test]
fn invalid_edits_leave_the_session_unchanged() {
    let c = clip();
    let mut s = Session::new(Arc::clone(&c), EditorOptions::default()).unwrap();
    let before = s.points();
    let n = c.frames();
    let good = PinSpec {
        joint: 3,
        first: 10,
        last: 12,
        position: Some(DVec3::ZERO),
        orientation: None,
    };
    let bad = [
        PinSpec {
            joint: 999,
            ..good.clone()
        },
        PinSpec {
            first: 13,
            ..good.clone()
        },
        PinSpec {
            last: n,
            ..good.clone()
        },
        PinSpec {
            position: None,
            ..good.clone()
        },
        PinSpec {
            position: Some(DVec3::new(f64::NAN, 0.0, 0.0)),
            ..good.clone()
        },
        PinSpec {
            position: Some(DVec3::splat(f64::INFINITY)),
            ..good.clone()
        },
        PinSpec {
            position: None,
            orientation: Some(glam::DQuat::from_xyzw(0.0, 0.0, 0.0, 0.0)),
            ..good.clone()
        },
    ];
    for spec in bad {
        let e = s.add_pin(spec.clone()).unwrap_err();
        assert!(!e.to_string().is_empty(), "{spec:?}");
        assert!(s.pins().is_empty());
        assert!(!s.can_undo());
    }
    let mut o = s.options();
    o.levels = 0;
    assert!(s.set_options(o).is_err());
    o.levels = 4;
    o.coarsest_spacing = f64::NAN;
    assert!(s.set_options(o).is_err());
    assert_eq!(s.options(), EditorOptions::default());
    assert_eq!(s.points(), before);
    assert!(s.update_pin(7, good.clone()).is_err());
    assert!(s.remove_pin(7).is_err());
}

/// A well-formed session id (32 hex digits), as the server makes them.
const ID: &str = "0123456789abcdef0123456789abcdef";

#[test]
fn decode_routes_and_refusals() {
    let pin = br#"{"joint": "Head", "frame": 3, "position": [1, 2, 3]}"#;
    assert_eq!(decode("GET", "/api/clip", b"").unwrap(), Request::Clip);
    match decode("POST", &format!("/api/sessions/{ID}/pins?points=0"), pin).unwrap() {
        Request::AddPin {
            session,
            pin,
            points,
        } => {
            assert_eq!((session.as_str(), points), (ID, false));
            assert_eq!(pin.joint, JointRef::Name("Head".into()));
            assert_eq!(pin.position, Some([1.0, 2.0, 3.0]));
        }
        r => panic!("{r:?}"),
    }
    match decode("PUT", &format!("/api/sessions/{ID}/pins/2?merge=1"), pin).unwrap() {
        Request::UpdatePin {
            id, merge, points, ..
        } => assert!(id == 2 && merge && points),
        r => panic!("{r:?}"),
    }
    let s = |rest: &str| format!("/api/sessions/{ID}{rest}");
    let cases: Vec<(&str, String, &[u8], u16)> = vec![
        ("GET", "/api/clipx".into(), b"", 404),
        ("GET", "/api/sessions/x".into(), b"", 404),
        // Small sequential numbers are not session ids.
        ("GET", "/api/sessions/1".into(), b"", 404),
        ("GET", s("0"), b"", 404),
        (
            "GET",
            format!("/api/sessions/{}", ID.to_uppercase()),
            b"",
            404,
        ),
        ("GET", s("/pins/y"), b"", 404),
        ("PATCH", s(""), b"", 405),
        ("GET", s("/pins"), b"", 405),
        ("POST", s("/pins"), b"{", 400),
        (
            "POST",
            s("/pins"),
            br#"{"joint": "Head", "frame": -1}"#,
            400,
        ),
        ("GET", s("?points=2"), b"", 400),
        ("GET", s("?points=1&points=0"), b"", 400),
        ("POST", s("/pins"), &[b' '; 70_000], 413),
    ];
    for (m, t, b, status) in cases {
        let e = decode(m, &t, b).unwrap_err();
        assert_eq!(e.status, status, "{m} {t}: {}", e.message);
        assert!(!e.message.is_empty());
    }
}

#[test]
fn the_editor_answers_every_request_with_json() {
    let ed = Editor::new(
        EditorClip::new(
            "walk.bvh",
            example_walk_with(&ExampleWalkOptions::default().steps(3)).unwrap(),
        )
        .unwrap(),
        None,
    );
    let r = ed.handle("POST", "/api/sessions?points=0", b"");
    assert_eq!(r.status, 201);
    let v: serde_json::Value = serde_json::from_slice(&r.body).unwrap();
    let id = v["session"].as_str().unwrap().to_owned();
    assert_eq!(id.len(), 32, "{id}");
    assert!(v.get("points").is_none());
    for (m, t, b) in [
        (
            "GET",
            format!("/api/sessions/{id}/joints?frame=0"),
            &b""[..],
        ),
        ("POST", format!("/api/sessions/{id}/undo"), b""),
        ("POST", format!("/api/sessions/{id}/pins"), b"[]"),
        ("DELETE", format!("/api/sessions/{id}/pins/1"), b""),
        ("GET", "/api/sessions/99".to_owned(), b""),
    ] {
        let r = ed.handle(m, &t, b);
        assert_eq!(r.content_type, "application/json");
        let v: serde_json::Value = serde_json::from_slice(&r.body).unwrap();
        if r.status >= 400 {
            assert!(v["error"].is_string(), "{m} {t}: {v}");
        }
    }
    let r = ed.handle("GET", &format!("/api/sessions/{id}/export.bvh"), b"");
    assert_eq!(r.status, 200);
    assert_eq!(r.download_name.as_deref(), Some("walk-edited.bvh"));
    let back = spacetime::read_bvh_str(std::str::from_utf8(&r.body).unwrap()).unwrap();
    assert_eq!(back.clip.motion.len(), ed.clip().frames());
}

/// Fuzzing of the request decoder: requests built from the API's own
/// routes and bodies, then mutated (segments swapped for junk, numbers for
/// huge or negative ones, bodies truncated, bytes flipped, inserted or
/// deleted). [`decode`] must never panic and must refuse with a 4xx
/// naming the problem; what it accepts must be a request of the route
/// asked. `SPACETIME_FUZZ_CASES` sets the number of cases (default 20,000;
/// the closing note of the hardening issue ran 1,000,000).
#[test]
fn fuzz_the_request_decoder() {
    let cases: usize = std::env::var("SPACETIME_FUZZ_CASES")
        .ok()
        .and_then(|v| v.parse().ok())
        .unwrap_or(20_000);
    let methods = [
        "GET", "POST", "PUT", "DELETE", "PATCH", "HEAD", "", "get", "POST\0",
    ];
    let routes = [
        "/api/clip",
        "/api/sessions",
        "/api/sessions/0123456789abcdef0123456789abcdef",
        "/api/sessions/0123456789abcdef0123456789abcdef/pins",
        "/api/sessions/0123456789abcdef0123456789abcdef/pins/2",
        "/api/sessions/0123456789abcdef0123456789abcdef/options",
        "/api/sessions/0123456789abcdef0123456789abcdef/undo",
        "/api/sessions/0123456789abcdef0123456789abcdef/redo",
        "/api/sessions/0123456789abcdef0123456789abcdef/joints?frame=3",
        "/api/sessions/0123456789abcdef0123456789abcdef/export.bvh",
        "/api/sessions/0123456789abcdef0123456789abcdef/save",
    ];
    let queries = [
        "",
        "?points=0",
        "?points=1&merge=1",
        "?merge=true",
        "?points",
        "?=&&=",
        "?points=0&points=0",
        "?frame=-1",
        "?%ff=%00",
    ];
    let bodies: [&[u8]; 8] = [
        br#"{"joint": "Head", "frame": 3, "position": [1, 2, 3]}"#,
        br#"{"joint": 4, "frames": [1, 9], "orientation": [0, 0, 0, 1]}"#,
        br#"{"joint": "LeftHand", "frame": 0, "position": [1e308, -1e308, 0], "orientation": [1, 1, 1, 1]}"#,
        br#"{"coarsest_spacing": 8, "levels": 3, "hold_feet": false, "exact": true}"#,
        br#"{"levels": 18446744073709551615}"#,
        b"{}",
        b"",
        b"null",
    ];
    let junk = [
        "",
        "-1",
        "18446744073709551616",
        "..",
        "%2e%2e",
        "\u{0}",
        "pins",
        "0x10",
        "1e3",
        "\u{1F600}",
        "/",
        "//",
    ];
    let mut rng = Rng(0xF022_DEC0_DE00_0001);
    let mut accepted = 0;
    for case in 0..cases {
        let method = methods[rng.below(methods.len())];
        let mut path = String::from(routes[rng.below(routes.len())]);
        if rng.below(3) == 0 {
            let mut parts: Vec<String> = path.split('/').map(str::to_owned).collect();
            let k = rng.below(parts.len());
            parts[k] = junk[rng.below(junk.len())].to_owned();
            path = parts.join("/");
        }
        if !path.contains('?') {
            path.push_str(queries[rng.below(queries.len())]);
        }
        let mut body = bodies[rng.below(bodies.len())].to_vec();
        for _ in 0..rng.below(4) {
            match rng.below(5) {
                0 if !body.is_empty() => {
                    let n = rng.below(body.len());
                    body.truncate(n);
                }
                1 if !body.is_empty() => {
                    let i = rng.below(body.len());
                    body[i] ^= 1 << rng.below(8);
                }
                2 => {
                    let i = rng.below(body.len() + 1);
                    let alphabet = b"{}[],:\"0-9e.\\\x00\xff";
                    let b = alphabet[rng.below(alphabet.len())];
                    body.insert(i, b);
                }
                3 if !body.is_empty() => {
                    let i = rng.below(body.len());
                    body.remove(i);
                }
                _ => {
                    if rng.below(50) == 0 {
                        body = vec![b'['; 70_000]; // over the limit, deeply nested
                    }
                }
            }
        }
        match decode(method, &path, &body) {
            Ok(r) => {
                accepted += 1;
                // Only the routes' own methods get through.
                let ok = matches!(
                    (method, &r),
                    (
                        "GET",
                        Request::Clip
                            | Request::GetSession { .. }
                            | Request::Joints { .. }
                            | Request::Export(_)
                    ) | (
                        "POST",
                        Request::CreateSession { .. }
                            | Request::AddPin { .. }
                            | Request::Undo { .. }
                            | Request::Redo { .. }
                            | Request::Save(_)
                    ) | (
                        "PUT",
                        Request::UpdatePin { .. } | Request::SetOptions { .. }
                    ) | (
                        "DELETE",
                        Request::DeleteSession(_) | Request::RemovePin { .. }
                    )
                );
                assert!(ok, "case {case}: {method} {path} decoded as {r:?}");
            }
            Err(e) => {
                assert!(
                    (400..500).contains(&e.status),
                    "case {case}: {method} {path}: {e:?}"
                );
                assert!(!e.message.is_empty(), "case {case}");
            }
        }
    }
    // The mutations leave enough valid requests that the accepting paths
    // are exercised too.
    assert!(accepted > cases / 50, "only {accepted} of {cases} accepted");
    eprintln!("fuzz_the_request_decoder: {cases} cases, {accepted} accepted");
}

/// The whole editor on mutated requests (fewer cases: accepted edits
/// refit): never a panic, never a 5xx, always a JSON answer, and the
/// session stays usable.
#[test]
fn fuzz_the_editor_answers() {
    let cases: usize = std::env::var("SPACETIME_FUZZ_EDITOR_CASES")
        .ok()
        .and_then(|v| v.parse().ok())
        .unwrap_or(400);
    let ed = Editor::new(
        EditorClip::new(
            "walk.bvh",
            example_walk_with(&ExampleWalkOptions::default().steps(2)).unwrap(),
        )
        .unwrap(),
        None,
    );
    let id = {
        let r = ed.handle("POST", "/api/sessions?points=0", b"");
        let v: serde_json::Value = serde_json::from_slice(&r.body).unwrap();
        v["session"].as_str().unwrap().to_owned()
    };
    let mut rng = Rng(0xED17_0000_0000_0003);
    let frames = ed.clip().frames();
    for case in 0..cases {
        let joint = match rng.below(4) {
            0 => serde_json::json!(rng.below(40)),
            1 => serde_json::json!(["Head", "LeftHand", "Hips", "Nope", ""][rng.below(5)]),
            2 => serde_json::json!(-1),
            _ => serde_json::json!(null),
        };
        let big = |r: &mut Rng| {
            [1e-300, 0.0, 1.0, 50.0, 1e6, 1e200, -1e200][r.below(7)]
                * if r.below(2) == 0 { 1.0 } else { -1.0 }
        };
        let frame = [0, frames / 2, frames - 1, frames, usize::MAX][rng.below(5)];
        let body = serde_json::json!({
            "joint": joint,
            "frame": frame,
            "position": [big(&mut rng), big(&mut rng), big(&mut rng)],
        });
        let (method, path) = match rng.below(6) {
            0 | 1 => ("POST", format!("/api/sessions/{id}/pins?points=0")),
            2 => (
                "PUT",
                format!("/api/sessions/{id}/pins/{}?points=0&merge=1", rng.below(5)),
            ),
            3 => (
                "DELETE",
                format!("/api/sessions/{id}/pins/{}?points=0", rng.below(5)),
            ),
            4 => (
                "POST",
                format!(
                    "/api/sessions/{id}/{}?points=0",
                    ["undo", "redo"][rng.below(2)]
                ),
            ),
            _ => ("PUT", format!("/api/sessions/{id}/options?points=0")),
        };
        let body = if path.ends_with("options?points=0") {
            serde_json::json!({"coarsest_spacing": big(&mut rng), "levels": rng.below(12)})
        } else {
            body
        };
        let bytes = serde_json::to_vec(&body).unwrap();
        let r = ed.handle(method, &path, &bytes);
        assert!(
            r.status < 500,
            "case {case}: {method} {path} {body}: {} {}",
            r.status,
            String::from_utf8_lossy(&r.body)
        );
        let v: serde_json::Value = serde_json::from_slice(&r.body).unwrap();
        if r.status < 300 {
            for p in v["pins"].as_array().unwrap() {
                let x = p["residual_percent"].as_f64().unwrap();
                assert!(x.is_finite() && x >= 0.0, "case {case}: {p}");
            }
        } else {
            assert!(v["error"].is_string(), "case {case}: {v}");
        }
    }
    // Still answering, with finite points.
    let r = ed.handle("GET", &format!("/api/sessions/{id}"), b"");
    assert_eq!(r.status, 200);
    let v: serde_json::Value = serde_json::from_slice(&r.body).unwrap();
    assert!(
        v["points"]
            .as_array()
            .unwrap()
            .iter()
            .all(|x| x.as_f64().is_some_and(f64::is_finite))
    );
}

/// A hand dragged far at one frame: the held feet stay where the clip has
/// them (each contact eased in and out), measured from the edited clip
/// with the quality report.
#[test]
fn a_drag_leaves_the_feet_planted() {
    let c = clip();
    let h = c.height();
    let mut s = Session::new(Arc::clone(&c), EditorOptions::default()).unwrap();
    let hand = c.joint_index("LeftHand").unwrap();
    let p0 = c.original(60, hand).position_world;
    s.add_pin(PinSpec {
        joint: hand,
        first: 60,
        last: 60,
        position: Some(p0 + DVec3::new(0.25 * h, -0.2 * h, 0.1 * h)),
        orientation: None,
    })
    .unwrap();
    let edited = s.edited_clip();
    let r = spacetime::quality::measure_quality(
        c.clip(),
        &edited,
        None,
        &spacetime::quality::QualityOptions::default(),
    )
    .unwrap();
    let slide = r
        .points
        .iter()
        .filter_map(|p| p.slide_beyond.as_ref().map(|s| s.percent))
        .fold(f64::NEG_INFINITY, f64::max);
    assert!(slide < 0.3, "{}", r.summary_line());
}

/// An editor of a short walk with `budget` bytes for its sessions.
fn budget_editor(budget: u64) -> Editor {
    let c = example_walk_with(&ExampleWalkOptions::default().steps(2)).unwrap();
    Editor::new(EditorClip::new("walk.bvh", c).unwrap(), None).with_memory_budget(budget)
}

fn json(r: &spacetime::editor::Response) -> serde_json::Value {
    serde_json::from_slice(&r.body).unwrap()
}

/// A new session's id (201 asserted).
fn create(ed: &Editor) -> String {
    let r = ed.handle("POST", "/api/sessions?points=0", b"");
    assert_eq!(r.status, 201, "{}", String::from_utf8_lossy(&r.body));
    json(&r)["session"].as_str().unwrap().to_owned()
}

/// Adds a pin on the head at frame 10 (an unsaved edit).
fn edit(ed: &Editor, id: &str) {
    let p = ed
        .clip()
        .original(10, ed.clip().joint_index("Head").unwrap());
    let body = serde_json::json!({"joint": "Head", "frame": 10,
        "position": [p.position_world.x + 3.0, p.position_world.y, p.position_world.z]});
    let r = ed.handle(
        "POST",
        &format!("/api/sessions/{id}/pins?points=0"),
        &serde_json::to_vec(&body).unwrap(),
    );
    assert_eq!(r.status, 201, "{}", String::from_utf8_lossy(&r.body));
}

fn status(ed: &Editor, id: &str) -> u16 {
    ed.handle("GET", &format!("/api/sessions/{id}?points=0"), b"")
        .status
}

#[test]
fn session_ids_are_random_and_long() {
    let ed = budget_editor(1 << 30);
    let (a, b) = (create(&ed), create(&ed));
    assert_ne!(a, b);
    for id in [&a, &b] {
        assert_eq!(id.len(), 32, "{id}");
        assert!(id.bytes().all(|c| c.is_ascii_hexdigit()), "{id}");
    }
    // Not sequential: they differ in many of their 128 bits.
    let differing: u32 = a
        .bytes()
        .zip(b.bytes())
        .map(|(x, y)| {
            let v = |c: u8| (c as char).to_digit(16).unwrap();
            (v(x) ^ v(y)).count_ones()
        })
        .sum();
    assert!(differing > 20, "{a} and {b} differ in {differing} bits");
}

#[test]
fn the_memory_budget_refuses_sessions_and_never_closes_unsaved_edits() {
    let probe = budget_editor(1 << 30);
    let one = probe.clip().session_bytes(&EditorOptions::default(), 0);
    // Room for two sessions (and a pin's few kilobytes), not three.
    let ed = budget_editor(2 * one + one / 2);
    let (a, b) = (create(&ed), create(&ed));
    edit(&ed, &a);
    edit(&ed, &b);
    // Both have unsaved edits: the third is refused, naming the budget
    // and the estimate, and nothing is closed.
    let r = ed.handle("POST", "/api/sessions", b"");
    assert_eq!(r.status, 503);
    let msg = json(&r)["error"].as_str().unwrap().to_owned();
    assert!(
        msg.contains("memory budget") && msg.contains("needs about") && msg.contains("MiB"),
        "{msg}"
    );
    assert_eq!((status(&ed, &a), status(&ed, &b)), (200, 200));
    // Exporting saves a's edits: now it may be closed, and it is (the
    // least recently used closable one), b is kept.
    let r = ed.handle("GET", &format!("/api/sessions/{a}/export.bvh"), b"");
    assert_eq!(r.status, 200);
    let c = create(&ed);
    assert_eq!(status(&ed, &a), 404);
    assert_eq!(status(&ed, &b), 200);
    let v = json(&ed.handle("GET", &format!("/api/sessions/{b}?points=0"), b""));
    assert_eq!(v["pins"].as_array().unwrap().len(), 1, "{v}");
    // c is unedited: a new session may close it.
    let d = create(&ed);
    assert_eq!(status(&ed, &c), 404);
    assert_eq!(status(&ed, &d), 200);
    // Options that would make b larger than the room left are refused
    // and change nothing.
    edit(&ed, &d);
    let r = ed.handle(
        "PUT",
        &format!("/api/sessions/{b}/options?points=0"),
        br#"{"levels": 8, "coarsest_spacing": 1}"#,
    );
    assert_eq!(r.status, 503, "{}", String::from_utf8_lossy(&r.body));
    let v = json(&ed.handle("GET", &format!("/api/sessions/{b}?points=0"), b""));
    assert_eq!(v["options"]["levels"], 4, "{v}");
    // Closing one makes room again.
    assert_eq!(
        ed.handle("DELETE", &format!("/api/sessions/{d}"), b"")
            .status,
        200
    );
    create(&ed);
}

#[test]
fn a_session_larger_than_the_budget_is_refused_up_front() {
    let probe = budget_editor(1 << 30);
    let one = probe.clip().session_bytes(&EditorOptions::default(), 0);
    let ed = budget_editor(one - 1);
    let r = ed.handle("POST", "/api/sessions", b"");
    assert_eq!(r.status, 503);
    let msg = json(&r)["error"].as_str().unwrap().to_owned();
    assert!(
        msg.contains("needs about") && msg.contains("more than the") && msg.contains("frames"),
        "{msg}"
    );
    // Invalid options are still the client's mistake, not a full server.
    let r = ed.handle("POST", "/api/sessions", br#"{"levels": 99}"#);
    assert_eq!(r.status, 400, "{}", String::from_utf8_lossy(&r.body));
}

#[test]
fn the_session_count_limit_closes_only_sessions_without_unsaved_edits() {
    let ed = budget_editor(u64::MAX);
    let ids: Vec<String> = (0..spacetime::editor::MAX_SESSIONS)
        .map(|_| create(&ed))
        .collect();
    for id in &ids {
        edit(&ed, id);
    }
    let r = ed.handle("POST", "/api/sessions", b"");
    assert_eq!(r.status, 503);
    let msg = json(&r)["error"].as_str().unwrap().to_owned();
    assert!(msg.contains("unsaved edits"), "{msg}");
    assert!(ids.iter().all(|id| status(&ed, id) == 200));
    // An export marks a session's edits saved: it may then be closed.
    let r = ed.handle("GET", &format!("/api/sessions/{}/export.bvh", ids[5]), b"");
    assert_eq!(r.status, 200);
    create(&ed);
    assert_eq!(status(&ed, &ids[5]), 404);
    assert_eq!(
        ids.iter().filter(|id| status(&ed, id) == 200).count(),
        ids.len() - 1
    );
}

#[test]
fn the_estimate_grows_with_frames_joints_levels_and_pins() {
    let c = clip();
    let o = EditorOptions::default();
    let base = c.session_bytes(&o, 0);
    assert!(c.session_bytes(&o, 100) > base);
    let finer = EditorOptions {
        levels: 8,
        coarsest_spacing: 1.0,
        ..o
    };
    assert!(c.session_bytes(&finer, 0) > 2 * base - (1 << 20));
    let longer = example_walk_with(&ExampleWalkOptions::default().steps(8)).unwrap();
    let longer = EditorClip::new("long.bvh", longer).unwrap();
    let ratio = (longer.session_bytes(&o, 0) - (1 << 20)) as f64 / (base - (1 << 20)) as f64;
    let frames = longer.frames() as f64 / c.frames() as f64;
    assert!((ratio - frames).abs() < 1e-6, "{ratio} vs {frames}");
}
