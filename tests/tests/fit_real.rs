//! The hierarchical motion fitter (`fit_motion`, paper Sec. 4) on real
//! clips: terrain edits of walks (Table 1 accuracy), locality, smoothness,
//! the spread of a one-frame edit (Figure 2), composition of levels,
//! parallel/serial determinism and the initial guess (Sec. 4.5).
//!
//! Every check prints the numbers it is about.

use glam::DVec3;
use quatmap::{Displacement, Pose};
use spacetime::ik::{BodyPoint, Constraint};
use spacetime::{
    ContactOptions, Contacts, FitOptions, FitReport, Foot, FrameConstraints, HumanoidMap, LimbId,
    Motion, Skeleton, character_height, detect_contacts_with_height, fit_motion,
    forward_kinematics, read_bvh_file,
};

struct Walk {
    name: &'static str,
    sk: Skeleton,
    m: Motion,
    map: HumanoidMap,
    h: f64,
    contacts: Contacts,
    /// Mean distance between successive contacts of one foot (a stride).
    stride: f64,
}

fn load(name: &'static str) -> Option<Walk> {
    let path = tests::mocap_clip(name)?;
    let clip = read_bvh_file(&path).expect("read clip").clip;
    let (sk, m) = (clip.skeleton, clip.motion);
    let map = HumanoidMap::detect(&sk);
    let h = character_height(&sk, Some(&m));
    let contacts = detect_contacts_with_height(&sk, &m, &map, h, &ContactOptions::default())
        .expect("contacts");
    let mut d = Vec::new();
    for foot in Foot::BOTH {
        let fc = contacts.foot(foot);
        let p: Vec<DVec3> = fc
            .heel
            .iter()
            .map(|r| ankle_at(&sk, &m, fc.heel_joint, (r.start + r.end - 1) / 2))
            .collect();
        d.extend(p.windows(2).map(|w| (w[1] - w[0]).length()));
    }
    assert!(!d.is_empty(), "{name}: no two heel contacts of one foot");
    let stride = d.iter().sum::<f64>() / d.len() as f64;
    Some(Walk {
        name,
        sk,
        m,
        map,
        h,
        contacts,
        stride,
    })
}

fn ankle_at(sk: &Skeleton, m: &Motion, ankle: usize, f: usize) -> DVec3 {
    forward_kinematics(sk, m.pose(f), m.frame_translations(f))[ankle].position_world
}

/// Smooth egg-crate terrain, heights in `[0, amp]`, period `width` along
/// both horizontal axes.
fn hill(p: DVec3, amp: f64, width: f64) -> f64 {
    let k = std::f64::consts::TAU / width;
    amp * 0.25 * (2.0 - (k * p.x).cos() - (k * p.z).cos())
}

/// The walk's feet moved onto the terrain: through every frame of each
/// detected heel contact (the frames where the ankle, the heel point, is
/// planted) the ankle is held at its mid-contact position raised by the
/// hill (amplitude 5 % of the height, period one stride), with its
/// mid-contact orientation when `orient`.
fn terrain_constraints(w: &Walk, orient: bool) -> FrameConstraints {
    let mut fc = FrameConstraints::new();
    for foot in Foot::BOTH {
        let c = w.contacts.foot(foot);
        let ankle = c.heel_joint;
        for r in &c.heel {
            let mid = (r.start + r.end - 1) / 2;
            let world = forward_kinematics(&w.sk, w.m.pose(mid), w.m.frame_translations(mid));
            let p = world[ankle].position_world;
            let target = p + DVec3::new(0.0, hill(p, 0.05 * w.h, w.stride), 0.0);
            let rot = world[ankle].rotation_world;
            fc.add_interval(r.clone(), |_| {
                Ok(Constraint::position(BodyPoint::joint(ankle), target)?.as_contact(true))
            })
            .expect("position constraint");
            if orient {
                fc.add_interval(r.clone(), |_| {
                    Ok(Constraint::orientation(ankle, rot)?.as_contact(true))
                })
                .expect("orientation constraint");
            }
        }
    }
    fc
}

fn fit(w: &Walk, fc: &FrameConstraints, opts: &FitOptions) -> (Motion, FitReport) {
    fit_motion(&w.sk, &w.m, fc, &[], w.h, opts).expect("fit_motion")
}

fn levels_str(r: &FitReport) -> String {
    let mut s = format!("initial {:.4}%", r.initial_max_error_percent);
    for l in &r.levels {
        s += &format!(
            " | {} fpk: {:.4}% ({:.3}°)",
            l.frames_per_knot, l.max_error_percent, l.max_orientation_error_degrees
        );
    }
    s
}

const WALKS: [&str; 2] = [
    "bandai2_walk_normal_001.bvh",
    "accad_f1_B15_walk_turn_around180.bvh",
];

fn terrain_reports(initial_guess: bool) -> Vec<(&'static str, FitReport)> {
    let mut out = Vec::new();
    for name in WALKS {
        let Some(w) = load(name) else { continue };
        assert!(w.m.len() >= 200, "{name}: {} frames", w.m.len());
        let fc = terrain_constraints(&w, true);
        let (_, r) = fit(
            &w,
            &fc,
            &FitOptions::default().levels(6).initial_guess(initial_guess),
        );
        eprintln!(
            "{} ({} frames, h {:.2}, stride {:.2} = {:.2} h, {} constrained frames, guess {initial_guess}): {}",
            w.name,
            w.m.len(),
            w.h,
            w.stride,
            w.stride / w.h,
            fc.frame_count(),
            levels_str(&r)
        );
        assert_eq!(r.levels.len(), 6);
        let fpk: Vec<f64> = r.levels.iter().map(|l| l.frames_per_knot).collect();
        assert_eq!(
            fpk,
            [16.0, 8.0, 4.0, 2.0, 1.0, 0.5],
            "{name}: level spacings"
        );
        out.push((name, r));
    }
    out
}

// ---------------------------------------------------------------- 1 ----

#[test]
fn terrain_walk_error_falls_level_by_level() {
    let mut bad = Vec::new();
    for (name, r) in terrain_reports(true) {
        let mut prev = r.initial_max_error_percent;
        for l in &r.levels {
            if l.max_error_percent >= prev {
                bad.push(format!(
                    "{name}: {} fpk {:.4}% ≥ previous {:.4}%",
                    l.frames_per_knot, l.max_error_percent, prev
                ));
            }
            prev = l.max_error_percent;
        }
    }
    assert!(
        bad.is_empty(),
        "max error did not fall level by level:\n{}",
        bad.join("\n")
    );
}

/// With the default options (the paper's Table 1 setup: 4 levels, 16, 8,
/// 4, 2 frames per knot) the max error is at most 1.1 % of the height.
/// (Not the 4th level of a 6-level run: the initial guess is fitted with
/// `levels` levels, so the first 4 levels of a 6-level run differ.)
#[test]
fn terrain_walk_within_table1_after_four_levels() {
    let mut bad = Vec::new();
    for name in WALKS {
        let Some(w) = load(name) else { continue };
        let fc = terrain_constraints(&w, true);
        let (_, r) = fit(&w, &fc, &FitOptions::default());
        eprintln!("{name} (default options): {}", levels_str(&r));
        let fpk: Vec<f64> = r.levels.iter().map(|l| l.frames_per_knot).collect();
        assert_eq!(fpk, [16.0, 8.0, 4.0, 2.0], "{name}: level spacings");
        let e4 = r.final_max_error_percent();
        if e4 > 1.1 {
            bad.push(format!(
                "{name}: after 4 levels (2 fpk) max error {e4:.4}% > 1.1% of height"
            ));
        }
    }
    assert!(bad.is_empty(), "{}", bad.join("\n"));
}

#[test]
fn terrain_walk_within_0_1_percent_after_six_levels() {
    for (name, r) in terrain_reports(true) {
        let e6 = r.levels[5].max_error_percent;
        assert!(
            e6 <= 0.1,
            "{name}: after 6 levels (0.5 fpk) max error {e6:.4}% > 0.1% of height"
        );
    }
}

// ---------------------------------------------------------------- 2 ----

/// Largest difference between two poses: root position (clip units) and
/// quaternion components.
fn pose_diff(a: &Pose, b: &Pose) -> f64 {
    let mut d = (a.root_position - b.root_position).abs().max_element();
    for (qa, qb) in a.rotations.iter().zip(&b.rotations) {
        d = d.max((*qa - *qb).length());
    }
    d
}

/// A short window in the middle of a clip: the left wrist moved 5 % of the
/// height sideways and up, through frames `window`.
fn hand_window(w: &Walk, window: std::ops::Range<usize>, amount: f64) -> FrameConstraints {
    let wrist = w.map.limb(LimbId::LeftArm).expect("left arm").lower();
    let mut fc = FrameConstraints::new();
    for f in window {
        let p = ankle_at(&w.sk, &w.m, wrist, f);
        let t = p + DVec3::new(0.6, 0.8, 0.0) * (amount * w.h);
        fc.add(
            f,
            Constraint::position(BodyPoint::joint(wrist), t).expect("constraint"),
        );
    }
    fc
}

/// `(frame, change)` pairs.
type FrameChanges = Vec<(usize, f64)>;

/// Changed frames farther than `n` coarsest spacings from every
/// constrained frame, and the farthest changed frame in spacings.
fn locality(n: f64) -> Option<(FrameChanges, f64, f64)> {
    let w = load("bandai2_walk_normal_001.bvh")?;
    let (a, b) = (130, 140);
    let fc = hand_window(&w, a..b, 0.05);
    let opts = FitOptions::default();
    let (out, r) = fit(&w, &fc, &opts);
    let s = opts.coarsest_spacing;
    let mut far_changed = Vec::new();
    let mut farthest = 0.0f64;
    for f in 0..w.m.len() {
        let dist = if f < a {
            (a - f) as f64
        } else if f >= b {
            (f - (b - 1)) as f64
        } else {
            0.0
        };
        let d = pose_diff(out.pose(f), w.m.pose(f));
        if d > 1e-12 {
            farthest = farthest.max(dist / s);
            if dist > n * s {
                far_changed.push((f, d));
            }
        }
    }
    eprintln!(
        "locality N={n}: window {a}..{b}, spacing {s}, final error {:.4}%, farthest changed frame {:.3} spacings away, {} changed frames beyond {} frames",
        r.final_max_error_percent(),
        farthest,
        far_changed.len(),
        n * s
    );
    Some((far_changed, farthest, s))
}

#[test]
fn frames_beyond_four_coarsest_spacings_are_unchanged() {
    let Some((far, farthest, _)) = locality(4.0) else {
        return;
    };
    assert!(
        far.is_empty(),
        "{} frames beyond 4 spacings changed (farthest {farthest:.3} spacings): first {:?}",
        far.len(),
        far.iter().take(5).collect::<Vec<_>>()
    );
}

/// Confirms that N = 2 is too small: with Eq. 2 an edit reaches beyond 2
/// coarsest spacings (up to 4).
#[test]
fn two_coarsest_spacings_are_not_enough_for_locality() {
    let Some((far, farthest, _)) = locality(2.0) else {
        return;
    };
    assert!(
        !far.is_empty() && farthest > 2.0 && farthest <= 4.0,
        "expected changes between 2 and 4 spacings away; farthest changed {farthest:.3} spacings, {} frames beyond 2",
        far.len()
    );
}

// ---------------------------------------------------------------- 3 ----

/// Per joint, the largest angular acceleration
/// `|log(q[f-1]⁻¹q[f]) − log(q[f]⁻¹q[f+1])|` (radians per frame²), and the
/// root's largest `|p[f-1] − 2p[f] + p[f+1]|`.
fn accelerations(m: &Motion) -> (Vec<f64>, f64) {
    let p = m.poses();
    let nj = p[0].rotations.len();
    let mut acc = vec![0.0f64; nj];
    let mut root = 0.0f64;
    for f in 1..p.len() - 1 {
        for (j, a) in acc.iter_mut().enumerate() {
            let v0 = quatmap::log(p[f - 1].rotations[j].conjugate() * p[f].rotations[j]);
            let v1 = quatmap::log(p[f].rotations[j].conjugate() * p[f + 1].rotations[j]);
            *a = a.max((v1 - v0).length());
        }
        root = root.max(
            (p[f - 1].root_position - 2.0 * p[f].root_position + p[f + 1].root_position).length(),
        );
    }
    (acc, root)
}

/// The terrain edit adds a C² displacement; at the finest default level (2
/// frames per knot) its second difference is of the order of the
/// displacement's size over (2 frames)², a few degrees over 4 — comparable
/// with the fastest captured joint (a foot at toe-off). So the edited
/// motion's largest angular acceleration may grow, but by at most a factor
/// of 2 overall (over all joints), and for each joint by at most 2× its own
/// original maximum plus 1 °/frame² (a floor for joints that barely move in
/// the capture, like the spine, whose own maximum is tiny). The pelvis
/// (world position, second difference) likewise stays within 2× the
/// capture's largest: the root displacement is a sum of splines of at least
/// 2 frames per knot, so it should not add a per-frame jolt larger than the
/// step's own (the capture's pelvis peaks at heel strike).
#[test]
fn terrain_edit_keeps_angular_accelerations_bounded() {
    const FACTOR: f64 = 2.0;
    let floor = 1.0f64.to_radians();
    for name in WALKS {
        let Some(w) = load(name) else { continue };
        let fc = terrain_constraints(&w, true);
        let (out, r) = fit(&w, &fc, &FitOptions::default());
        let pel = w.map.pelvis();
        let pacc = |m: &Motion| {
            let p: Vec<DVec3> = (0..m.len()).map(|f| ankle_at(&w.sk, m, pel, f)).collect();
            p.windows(3)
                .map(|q| (q[0] - 2.0 * q[1] + q[2]).length())
                .fold(0.0f64, f64::max)
                * 100.0
                / w.h
        };
        let (p0, p1) = (pacc(&w.m), pacc(&out));
        let (out6, _) = fit(&w, &fc, &FitOptions::default().levels(6));
        let (out6n, _) = fit(
            &w,
            &fc,
            &FitOptions::default().levels(6).initial_guess(false),
        );
        let (out4n, _) = fit(&w, &fc, &FitOptions::default().initial_guess(false));
        eprintln!(
            "{name}: pelvis max |Δ²p| (% h per frame²): original {p0:.4}, 4 levels {p1:.4} (guess off {:.4}), 6 levels {:.4} (guess off {:.4})",
            pacc(&out4n),
            pacc(&out6),
            pacc(&out6n)
        );
        let (a0, r0) = accelerations(&w.m);
        let (a1, r1) = accelerations(&out);
        let m0 = a0.iter().copied().fold(0.0, f64::max);
        let m1 = a1.iter().copied().fold(0.0, f64::max);
        let mut worst = (0.0f64, 0usize);
        for j in 0..a0.len() {
            let ratio = a1[j] / (a0[j] + floor);
            if ratio > worst.0 {
                worst = (ratio, j);
            }
        }
        let j = worst.1;
        eprintln!(
            "{name}: final error {:.4}%; max angular acceleration original {:.3}°/f², edited {:.3}°/f² (×{:.2}); worst joint '{}' {:.3} → {:.3}°/f²; root {:.4} → {:.4} units/f²",
            r.final_max_error_percent(),
            m0.to_degrees(),
            m1.to_degrees(),
            m1 / m0,
            w.sk.joint(j).name,
            a0[j].to_degrees(),
            a1[j].to_degrees(),
            r0,
            r1
        );
        assert!(
            p1 <= FACTOR * p0,
            "{name}: pelvis acceleration {p1:.4}% h/f² > {FACTOR}× original {p0:.4}% h/f²"
        );
        assert!(
            m1 <= FACTOR * m0,
            "{name}: edited max angular acceleration {:.3}°/f² > {FACTOR}× original {:.3}°/f²",
            m1.to_degrees(),
            m0.to_degrees()
        );
        assert!(
            a1[j] <= FACTOR * a0[j] + floor,
            "{name}: joint '{}' angular acceleration {:.3}°/f² > {FACTOR}× original {:.3}°/f² + 1°/f²",
            w.sk.joint(j).name,
            a1[j].to_degrees(),
            a0[j].to_degrees()
        );
    }
}

// ---------------------------------------------------------------- 4 ----

fn changed_frames(a: &Motion, b: &Motion, tol: f64) -> (usize, usize, usize) {
    let ch: Vec<usize> = (0..a.len())
        .filter(|&f| pose_diff(a.pose(f), b.pose(f)) > tol)
        .collect();
    (
        ch.len(),
        ch.first().copied().unwrap_or(0),
        ch.last().copied().unwrap_or(0),
    )
}

#[test]
fn one_frame_edit_spreads_with_the_coarsest_spacing() {
    let Some(w) = load("bandai2_walk_normal_001.bvh") else {
        return;
    };
    let wrist = w.map.limb(LimbId::RightArm).expect("right arm").lower();
    let f0 = 136;
    let p = ankle_at(&w.sk, &w.m, wrist, f0);
    let mut fc = FrameConstraints::new();
    fc.add(
        f0,
        Constraint::position(BodyPoint::joint(wrist), p + DVec3::new(0.0, 0.1 * w.h, 0.0))
            .expect("c"),
    );
    for guess in [true, false] {
        let mut counts = Vec::new();
        for s in [4.0, 6.0, 12.0] {
            let (out, r) = fit(
                &w,
                &fc,
                &FitOptions::default()
                    .coarsest_spacing(s)
                    .levels(3)
                    .initial_guess(guess),
            );
            let (n, first, last) = changed_frames(&out, &w.m, 1e-9);
            eprintln!(
                "guess {guess}, coarsest {s} fpk: {n} frames changed ({first}..={last}), error {:.4}%",
                r.final_max_error_percent()
            );
            counts.push((s, n));
        }
        for c in counts.windows(2) {
            assert!(
                c[1].1 > c[0].1,
                "guess {guess}: {} frames changed at {} fpk, not more than {} at {} fpk",
                c[1].1,
                c[1].0,
                c[0].1,
                c[0].0
            );
        }
    }
}

// ---------------------------------------------------------------- 5 ----

/// The uniform cubic B-spline basis.
fn basis(u: f64) -> [f64; 4] {
    let v = 1.0 - u;
    [
        v * v * v / 6.0,
        (3.0 * u * u * u - 6.0 * u * u + 4.0) / 6.0,
        (-3.0 * u * u * u + 3.0 * u * u + 3.0 * u + 1.0) / 6.0,
        u * u * u / 6.0,
    ]
}

/// Least-squares projection of per-frame rows (`len × dim`) onto the cubic
/// B-splines with knots every `s` frames from frame 0 (the knot layout of
/// `bspline_ml::Knots`); returns the largest residual.
fn spline_projection_residual(rows: &[Vec<f64>], s: f64) -> f64 {
    let len = rows.len();
    let dim = rows[0].len();
    let n = (((len - 1) as f64 / s).ceil() as usize).max(1);
    let nc = n + 3;
    let locate = |t: f64| {
        let u = (t / s).clamp(0.0, n as f64);
        let i = (u.floor() as usize).min(n - 1);
        (i, u - i as f64)
    };
    let mut ata = vec![0.0; nc * nc];
    let mut atb = vec![0.0; nc * dim];
    for (f, row) in rows.iter().enumerate() {
        let (i, u) = locate(f as f64);
        let b = basis(u);
        for a in 0..4 {
            for c in 0..4 {
                ata[(i + a) * nc + i + c] += b[a] * b[c];
            }
            for k in 0..dim {
                atb[(i + a) * dim + k] += b[a] * row[k];
            }
        }
    }
    // Gaussian elimination (the normal matrix is SPD).
    for p in 0..nc {
        let d = ata[p * nc + p];
        for r in p + 1..nc {
            let m = ata[r * nc + p] / d;
            if m == 0.0 {
                continue;
            }
            for c in p..nc {
                ata[r * nc + c] -= m * ata[p * nc + c];
            }
            for k in 0..dim {
                atb[r * dim + k] -= m * atb[p * dim + k];
            }
        }
    }
    let mut x = vec![0.0; nc * dim];
    for p in (0..nc).rev() {
        for k in 0..dim {
            let mut v = atb[p * dim + k];
            for c in p + 1..nc {
                v -= ata[p * nc + c] * x[c * dim + k];
            }
            x[p * dim + k] = v / ata[p * nc + p];
        }
    }
    let mut worst = 0.0f64;
    for (f, row) in rows.iter().enumerate() {
        let (i, u) = locate(f as f64);
        let b = basis(u);
        for k in 0..dim {
            let v: f64 = (0..4).map(|a| b[a] * x[(i + a) * dim + k]).sum();
            worst = worst.max((v - row[k]).abs());
        }
    }
    worst
}

/// The rotation part of `a ⊖ b` as a flat row.
fn rot_row(a: &Pose, b: &Pose) -> Vec<f64> {
    let d: Displacement = a.ominus(b);
    d.vectors[1..].iter().flat_map(|v| v.to_array()).collect()
}

/// Levels compose by ⊕. With `m_k` the result of `k` levels (initial guess
/// off, so `m_0` is the capture), each level's map `d_k` must be a cubic
/// B-spline at spacing `s_k`. Under composition `d_k = m_k ⊖ m_{k−1}`; if
/// levels were summed it would be `(m_k ⊖ m_0) − (m_{k−1} ⊖ m_0)`. Only the
/// first lies in the spline space (least-squares residual at rounding
/// level); and composing vs summing the maps gives measurably different
/// motions.
#[test]
fn levels_compose_rather_than_sum() {
    let Some(w) = load("bandai2_walk_normal_001.bvh") else {
        return;
    };
    let fc = terrain_constraints(&w, true);
    let opts = FitOptions::default().initial_guess(false);
    let ms: Vec<Motion> = std::iter::once(w.m.clone())
        .chain((1..=4).map(|k| fit(&w, &fc, &opts.clone().levels(k)).0))
        .collect();
    let len = w.m.len();
    for k in 2..=3 {
        let s = opts.coarsest_spacing / f64::powi(2.0, k as i32 - 1);
        let composed: Vec<Vec<f64>> = (0..len)
            .map(|f| rot_row(ms[k].pose(f), ms[k - 1].pose(f)))
            .collect();
        let summed: Vec<Vec<f64>> = (0..len)
            .map(|f| {
                let a = rot_row(ms[k].pose(f), w.m.pose(f));
                let b = rot_row(ms[k - 1].pose(f), w.m.pose(f));
                a.iter().zip(&b).map(|(x, y)| x - y).collect()
            })
            .collect();
        let size = composed
            .iter()
            .flatten()
            .fold(0.0f64, |a, v| a.max(v.abs()));
        let rc = spline_projection_residual(&composed, s);
        let rs = spline_projection_residual(&summed, s);
        eprintln!(
            "level {k} ({s} fpk): |d_k| ≤ {size:.3e} rad; spline residual composed {rc:.3e}, summed {rs:.3e}"
        );
        assert!(size > 1e-3, "level {k} does nothing ({size:.3e})");
        assert!(
            rc < 1e-10,
            "level {k}: m_k ⊖ m_(k−1) is not a spline at {s} fpk (residual {rc:.3e})"
        );
        assert!(
            rs > 1e3 * rc.max(1e-13),
            "level {k}: the summed hypothesis fits as well ({rs:.3e} vs {rc:.3e})"
        );
    }
    // Composed vs summed motions differ measurably.
    let mut diff = 0.0f64;
    let mut recompose = 0.0f64;
    for f in 0..len {
        let mut sum = Displacement::zero(w.m.pose(f).len());
        let mut comp = w.m.pose(f).clone();
        for k in 1..=4 {
            let d = ms[k].pose(f).ominus(ms[k - 1].pose(f));
            for (a, b) in sum.vectors.iter_mut().zip(&d.vectors) {
                *a += *b;
            }
            comp.oplus_assign(&d);
        }
        let summed = w.m.pose(f).oplus(&sum);
        diff = diff.max(pose_diff(&summed, ms[4].pose(f)));
        recompose = recompose.max(pose_diff(&comp, ms[4].pose(f)));
    }
    eprintln!(
        "4 levels: |compose − result| {recompose:.3e}, |sum − result| {diff:.3e} (quaternion components)"
    );
    assert!(recompose < 1e-12, "recomposition {recompose:.3e}");
    assert!(
        diff > 1e-6,
        "summing the levels gives the same motion to {diff:.3e}"
    );
}

// ---------------------------------------------------------------- 6 ----

#[test]
fn parallel_and_serial_fits_are_bitwise_identical() {
    for name in WALKS {
        let Some(w) = load(name) else { continue };
        let fc = terrain_constraints(&w, true);
        let opts = FitOptions::default().levels(5);
        let (a, ra) = fit(&w, &fc, &opts.clone().parallel(true));
        let (b, rb) = fit(&w, &fc, &opts.clone().parallel(false));
        let mut mismatches = 0;
        let mut worst = 0.0f64;
        for (pa, pb) in a.poses().iter().zip(b.poses()) {
            let fa = pa
                .root_position
                .to_array()
                .into_iter()
                .chain(pa.rotations.iter().flat_map(|q| q.to_array()));
            let fb = pb
                .root_position
                .to_array()
                .into_iter()
                .chain(pb.rotations.iter().flat_map(|q| q.to_array()));
            for (x, y) in fa.zip(fb) {
                if x.to_bits() != y.to_bits() {
                    mismatches += 1;
                    worst = worst.max((x - y).abs());
                }
            }
        }
        eprintln!(
            "{name}: {mismatches} differing numbers (largest {worst:.3e}); parallel {} / serial {}",
            levels_str(&ra),
            levels_str(&rb)
        );
        assert_eq!(
            mismatches, 0,
            "{name}: parallel and serial differ in {mismatches} numbers, up to {worst:.3e}"
        );
        for (la, lb) in ra.levels.iter().zip(&rb.levels) {
            assert_eq!(
                la.ik_iterations, lb.ik_iterations,
                "{name}: IK iterations differ"
            );
            assert_eq!(
                la.max_error_percent.to_bits(),
                lb.max_error_percent.to_bits()
            );
        }
    }
}

// ---------------------------------------------------------------- 7 ----

/// Sec. 4.5: the initial guess (root shifted by the average shift of the
/// contacts) must lower the error before and after the first level.
#[test]
fn initial_guess_lowers_early_errors() {
    let on = terrain_reports(true);
    let off = terrain_reports(false);
    for ((name, a), (_, b)) in on.iter().zip(&off) {
        let per_level: Vec<String> = a
            .levels
            .iter()
            .zip(&b.levels)
            .map(|(x, y)| {
                format!(
                    "{} fpk {:.4}% vs {:.4}%",
                    x.frames_per_knot, x.max_error_percent, y.max_error_percent
                )
            })
            .collect();
        eprintln!(
            "{name}: guess on vs off: initial {:.4}% vs {:.4}%; {}",
            a.initial_max_error_percent,
            b.initial_max_error_percent,
            per_level.join("; ")
        );
        assert!(
            a.initial_max_error_percent < b.initial_max_error_percent,
            "{name}: initial error with guess {:.4}% not below {:.4}% without",
            a.initial_max_error_percent,
            b.initial_max_error_percent
        );
        assert!(
            a.levels[0].max_error_percent < b.levels[0].max_error_percent,
            "{name}: level-1 error with guess {:.4}% not below {:.4}% without",
            a.levels[0].max_error_percent,
            b.levels[0].max_error_percent
        );
    }
}
