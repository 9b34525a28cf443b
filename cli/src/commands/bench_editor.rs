//! `spacetime bench --editor`: the editor's latency, over HTTP on loopback
//! against the real server, as the page sees it: a joint dragged through
//! a sequence of targets, each move one `PUT` of the pin whose answer
//! carries the whole refitted motion; then a load test of 10,000 requests
//! from 8 concurrent clients.

use std::net::{IpAddr, Ipv4Addr};
use std::path::Path;
use std::sync::Arc;
use std::time::Instant;

use spacetime::editor::{Editor, EditorClip};
use spacetime::{Clip, ExampleWalkOptions, example_walk_with};

use super::output::read_clip;
use super::serve::start;

/// What one run measured, for the table and `--json`.
#[derive(serde::Serialize)]
struct Report {
    clip: String,
    frames: usize,
    joints: usize,
    moves: usize,
    constrained_frames: usize,
    round_trip_ms: Stats,
    fit_ms: Stats,
    response_bytes: usize,
    max_pin_residual_percent: f64,
    mean_ik_iterations: f64,
    load: Load,
}

/// The load test: requests from concurrent clients, each on its own
/// session, mostly state reads with a refit every 50th request.
#[derive(serde::Serialize)]
struct Load {
    clients: usize,
    requests: usize,
    failures: usize,
    seconds: f64,
    latency_ms: Percentiles,
}

#[derive(serde::Serialize)]
struct Percentiles {
    p50: f64,
    p90: f64,
    p99: f64,
    max: f64,
}

/// `requests` requests from `clients` threads, each with its own session:
/// of every 50, one pin move (a refit, answered without points), five
/// joint queries and 44 state reads.
fn load_test(
    base: &str,
    frame: usize,
    joint: usize,
    p0: [f64; 3],
    clients: usize,
    requests: usize,
) -> Result<Load, String> {
    let per = requests / clients;
    let t0 = Instant::now();
    let client = |c: usize| -> Result<(Vec<f64>, usize), String> {
        let agent = ureq::AgentBuilder::new()
            .timeout(std::time::Duration::from_secs(60))
            .build();
        let s: serde_json::Value = agent
            .post(&format!("{base}/api/sessions?points=0"))
            .set("X-Spacetime", "1")
            .call()
            .map_err(|e| format!("client {c}: {e}"))?
            .into_json()
            .map_err(|e| format!("client {c}: {e}"))?;
        let sid = s["session"].as_str().ok_or("no session id")?;
        let (mut lat, mut failures, mut pin) = (Vec::with_capacity(per), 0, None);
        for k in 0..per {
            let t = Instant::now();
            let r = match k % 50 {
                0 => {
                    let body = serde_json::json!({"joint": joint, "frame": frame,
                        "position": [p0[0] + 0.01 * k as f64, p0[1], p0[2]]});
                    match pin {
                        None => agent
                            .post(&format!("{base}/api/sessions/{sid}/pins?points=0"))
                            .send_json(body),
                        Some(p) => agent
                            .put(&format!(
                                "{base}/api/sessions/{sid}/pins/{p}?points=0&merge=1"
                            ))
                            .send_json(body),
                    }
                }
                1..=5 => agent
                    .get(&format!("{base}/api/sessions/{sid}/joints?frame={frame}"))
                    .call(),
                _ => agent
                    .get(&format!("{base}/api/sessions/{sid}?points=0"))
                    .call(),
            };
            match r.map(|r| r.into_json::<serde_json::Value>()) {
                Ok(Ok(v)) => {
                    if pin.is_none() {
                        pin = v["pin"].as_u64();
                    }
                }
                _ => failures += 1,
            }
            lat.push(t.elapsed().as_secs_f64() * 1e3);
        }
        Ok((lat, failures))
    };
    let results: Vec<Result<(Vec<f64>, usize), String>> = std::thread::scope(|scope| {
        let handles: Vec<_> = (0..clients)
            .map(|c| scope.spawn(move || client(c)))
            .collect();
        handles
            .into_iter()
            .map(|h| h.join().unwrap_or_else(|_| Err("a client panicked".into())))
            .collect()
    });
    let seconds = t0.elapsed().as_secs_f64();
    let (mut all, mut failures) = (Vec::new(), 0);
    for r in results {
        let (lat, f) = r?;
        all.extend(lat);
        failures += f;
    }
    if all.is_empty() {
        return Err("the load test made no request".into());
    }
    all.sort_by(f64::total_cmp);
    let at = |q: f64| all[((all.len() - 1) as f64 * q).round() as usize];
    Ok(Load {
        clients,
        requests: all.len(),
        failures,
        seconds,
        latency_ms: Percentiles {
            p50: at(0.5),
            p90: at(0.9),
            p99: at(0.99),
            max: at(1.0),
        },
    })
}

#[derive(serde::Serialize)]
struct Stats {
    median: f64,
    p90: f64,
    max: f64,
}

fn stats(mut v: Vec<f64>) -> Stats {
    v.sort_by(f64::total_cmp);
    let at = |q: f64| v[((v.len() - 1) as f64 * q).round() as usize];
    Stats {
        median: at(0.5),
        p90: at(0.9),
        max: at(1.0),
    }
}

/// Runs the editor benchmark on `clip` (or the example walk) cut to
/// `frames` frames, dragging the left wrist (or the last joint) through
/// `moves` targets.
pub(crate) fn run(
    clip: Option<&Path>,
    frames: usize,
    moves: usize,
    json: bool,
) -> Result<(), String> {
    let (clip, name) = match clip {
        Some(p) => (read_clip(p)?, p.display().to_string()),
        None => {
            let fps = 60.0;
            let step_time = 0.55;
            let steps = ((frames as f64 / (fps * step_time)).ceil() as usize).max(1) + 1;
            (
                example_walk_with(&ExampleWalkOptions::default().steps(steps))
                    .map_err(|e| e.to_string())?,
                "built-in example walk".to_owned(),
            )
        }
    };
    let n = frames.min(clip.motion.len());
    if n < 2 || moves == 0 {
        return Err("the editor bench needs at least 2 frames and 1 move".into());
    }
    let motion = clip.motion.slice(0..n).map_err(|e| e.to_string())?;
    let clip = Clip {
        skeleton: clip.skeleton,
        motion,
    };
    let joints = clip.skeleton.len();
    // The left wrist (the arm's lower joint), else the last joint.
    let hand = spacetime::HumanoidMap::detect(&clip.skeleton)
        .limb(spacetime::LimbId::LeftArm)
        .map_or(joints - 1, spacetime::Limb::lower);
    let editor = Arc::new(Editor::new(
        EditorClip::new(&name, clip).map_err(|e| e.to_string())?,
        None,
    ));
    let height = editor.clip().height();
    let (addr, _server) = start(editor, IpAddr::V4(Ipv4Addr::LOCALHOST), 0)?;
    let base = format!("http://{addr}");
    let agent = ureq::AgentBuilder::new().build();
    let call = |method: &str,
                path: &str,
                body: Option<serde_json::Value>|
     -> Result<(serde_json::Value, usize), String> {
        // As the page does: the header that marks a request as not sent
        // by a page of another site (docs/editor-api.md, Safety).
        let req = agent
            .request(method, &format!("{base}{path}"))
            .set("X-Spacetime", "1");
        let resp = match body {
            Some(b) => req.send_json(b),
            None => req.call(),
        }
        .map_err(|e| format!("{method} {path}: {e}"))?;
        let text = resp.into_string().map_err(|e| e.to_string())?;
        let len = text.len();
        let v = serde_json::from_str(&text).map_err(|e| format!("{method} {path}: {e}"))?;
        Ok((v, len))
    };
    // Every answer must carry every frame's drawn points.
    let (c, _) = call("GET", "/api/clip", None)?;
    let points_per_frame = c["points_per_frame"]
        .as_u64()
        .ok_or("the clip answer has no points_per_frame")? as usize;
    let (s, _) = call("POST", "/api/sessions", None)?;
    let sid = s["session"].as_str().ok_or("no session id")?.to_owned();
    let frame = n / 2;
    let (j, _) = call(
        "GET",
        &format!("/api/sessions/{sid}/joints?frame={frame}"),
        None,
    )?;
    let p0: Vec<f64> = j["joints"][hand]["position"]
        .as_array()
        .ok_or("no joint position")?
        .iter()
        .filter_map(serde_json::Value::as_f64)
        .collect();
    if p0.len() != 3 {
        return Err("bad joint position".into());
    }
    // A drag: out 10% of the height and round a small circle.
    let target = |k: usize| {
        let t = k as f64 / moves as f64;
        let r = 0.1 * height * t.min(0.3) / 0.3;
        let a = std::f64::consts::TAU * t;
        [
            p0[0] + r * a.cos(),
            p0[1] + r * a.sin(),
            p0[2] + 0.02 * height * t,
        ]
    };
    let (first, _) = call(
        "POST",
        &format!("/api/sessions/{sid}/pins"),
        Some(serde_json::json!({"joint": hand, "frame": frame, "position": target(0)})),
    )?;
    let pin = first["pin"].as_u64().ok_or("no pin id")?;
    let (mut rt, mut fit) = (Vec::new(), Vec::new());
    let (mut bytes, mut residual, mut constrained) = (0, 0.0f64, 0);
    let mut iterations = 0u64;
    for k in 1..=moves {
        let t0 = Instant::now();
        let (v, len) = call(
            "PUT",
            &format!("/api/sessions/{sid}/pins/{pin}"),
            Some(serde_json::json!({"joint": hand, "frame": frame, "position": target(k)})),
        )?;
        rt.push(t0.elapsed().as_secs_f64() * 1e3);
        fit.push(v["fit"]["milliseconds"].as_f64().unwrap_or(f64::NAN));
        iterations += v["fit"]["levels"].as_array().map_or(0, |l| {
            l.iter()
                .filter_map(|x| x["ik_iterations"].as_u64())
                .sum::<u64>()
        });
        bytes = len;
        constrained = v["fit"]["constrained_frames"].as_u64().unwrap_or(0) as usize;
        residual = residual.max(
            v["pins"][0]["residual_percent"]
                .as_f64()
                .unwrap_or(f64::NAN),
        );
        if v["points"].as_array().map_or(0, Vec::len) != 3 * n * points_per_frame {
            return Err("the answer lacks the motion's points".into());
        }
    }
    let load = load_test(&base, frame, hand, [p0[0], p0[1], p0[2]], 8, 10_000)?;
    let report = Report {
        clip: name,
        frames: n,
        joints,
        moves,
        constrained_frames: constrained,
        round_trip_ms: stats(rt),
        fit_ms: stats(fit),
        response_bytes: bytes,
        max_pin_residual_percent: residual,
        mean_ik_iterations: iterations as f64 / moves as f64,
        load,
    };
    if json {
        println!(
            "{}",
            serde_json::to_string_pretty(&report).map_err(|e| e.to_string())?
        );
    } else {
        println!(
            "editor — {} ({} frames, {} joints, {} constrained frames)",
            report.clip, report.frames, report.joints, report.constrained_frames
        );
        println!(
            "  {} pin moves over HTTP on loopback, answer {} KB each, {:.1} IK iterations per refit",
            moves,
            bytes / 1024,
            report.mean_ik_iterations
        );
        println!("                     median      p90      max");
        for (label, s) in [
            ("round trip (ms)", &report.round_trip_ms),
            ("fit (ms)", &report.fit_ms),
        ] {
            println!(
                "  {label:<16} {:>8.2} {:>8.2} {:>8.2}",
                s.median, s.p90, s.max
            );
        }
        println!(
            "  max pin residual  {:.5} % of height",
            report.max_pin_residual_percent
        );
        let l = &report.load;
        println!(
            "  load: {} requests from {} clients in {:.2} s, {} failures; latency (ms) p50 {:.2}, p90 {:.2}, p99 {:.2}, max {:.2}",
            l.requests,
            l.clients,
            l.seconds,
            l.failures,
            l.latency_ms.p50,
            l.latency_ms.p90,
            l.latency_ms.p99,
            l.latency_ms.max
        );
    }
    Ok(())
}
