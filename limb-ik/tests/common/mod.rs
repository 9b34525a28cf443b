//! Shared test support: an independent forward kinematics (own quaternion →
//! matrix conversion, own Rodrigues rotation) and proptest strategies.

#![allow(dead_code, unreachable_pub)]

use glam::{DMat3, DQuat, DVec3};
use limb_ik::{HingeLimits, Limb, LimbBuilder};
use proptest::prelude::*;

/// Rotation matrix of a unit quaternion `(x, y, z, w)`, written out.
pub fn mat(q: DQuat) -> DMat3 {
    let n = (q.x * q.x + q.y * q.y + q.z * q.z + q.w * q.w).sqrt();
    let (x, y, z, w) = (q.x / n, q.y / n, q.z / n, q.w / n);
    DMat3::from_cols(
        DVec3::new(
            1.0 - 2.0 * (y * y + z * z),
            2.0 * (x * y + w * z),
            2.0 * (x * z - w * y),
        ),
        DVec3::new(
            2.0 * (x * y - w * z),
            1.0 - 2.0 * (x * x + z * z),
            2.0 * (y * z + w * x),
        ),
        DVec3::new(
            2.0 * (x * z + w * y),
            2.0 * (y * z - w * x),
            1.0 - 2.0 * (x * x + y * y),
        ),
    )
}

/// Rodrigues: `v` turned by `angle` about unit `axis`.
pub fn rodrigues(axis: DVec3, angle: f64, v: DVec3) -> DVec3 {
    let (s, c) = angle.sin_cos();
    v * c + axis.cross(v) * s + axis * axis.dot(v) * (1.0 - c)
}

/// World positions of elbow and wrist and the hand's world rotation matrix.
pub struct Fk {
    pub elbow_world: DVec3,
    pub wrist_world: DVec3,
    pub hand_world: DMat3,
    pub upper_world: DMat3,
}

/// Forward kinematics of a shoulder–elbow–wrist chain from its local
/// rotations and bone vectors (`elbow_upper` in the upper frame,
/// `wrist_lower` in the lower frame).
pub fn fk(
    shoulder_world: DVec3,
    parent_world: DQuat,
    elbow_upper: DVec3,
    wrist_lower: DVec3,
    shoulder_local: DQuat,
    elbow_local: DQuat,
    wrist_local: DQuat,
) -> Fk {
    let upper = mat(parent_world) * mat(shoulder_local);
    let lower = upper * mat(elbow_local);
    let hand = lower * mat(wrist_local);
    let elbow_world = shoulder_world + upper * elbow_upper;
    Fk {
        elbow_world,
        wrist_world: elbow_world + lower * wrist_lower,
        hand_world: hand,
        upper_world: upper,
    }
}

/// Angle (radians) of the rotation `a⁻¹·b` for rotation matrices.
pub fn mat_angle(a: DMat3, b: DMat3) -> f64 {
    let r = a.transpose() * b;
    // Robust: from the skew part and the trace.
    let s = DVec3::new(
        r.y_axis.z - r.z_axis.y,
        r.z_axis.x - r.x_axis.z,
        r.x_axis.y - r.y_axis.x,
    )
    .length()
        * 0.5;
    let c = 0.5 * (r.x_axis.x + r.y_axis.y + r.z_axis.z - 1.0);
    s.atan2(c)
}

/// Angle between two rotations given as quaternions (sign-agnostic).
pub fn quat_angle(a: DQuat, b: DQuat) -> f64 {
    mat_angle(mat(a), mat(b))
}

/// The elbow's local rotation of a hinge limb: `R(a, β)·T`, as a matrix.
pub fn hinge_mat(axis: DVec3, beta: f64, rest: DQuat) -> DMat3 {
    let r = DMat3::from_cols(
        rodrigues(axis, beta, DVec3::X),
        rodrigues(axis, beta, DVec3::Y),
        rodrigues(axis, beta, DVec3::Z),
    );
    r * mat(rest)
}

/// Uniform-ish unit vector.
pub fn unit() -> impl Strategy<Value = DVec3> {
    (-1.0..1.0f64, -1.0..1.0f64, -1.0..1.0f64)
        .prop_filter("not tiny", |(x, y, z)| x * x + y * y + z * z > 0.01)
        .prop_map(|(x, y, z)| DVec3::new(x, y, z).normalize())
}

/// Uniform-ish unit quaternion.
pub fn rotation() -> impl Strategy<Value = DQuat> {
    (-1.0..1.0f64, -1.0..1.0f64, -1.0..1.0f64, -1.0..1.0f64)
        .prop_filter("not tiny", |(x, y, z, w)| {
            x * x + y * y + z * z + w * w > 0.01
        })
        .prop_map(|(x, y, z, w)| DQuat::from_xyzw(x, y, z, w).normalize())
}

/// A random limb geometry: the raw inputs, so tests can recompute FK.
#[derive(Clone, Copy, Debug)]
pub struct Geometry {
    pub elbow_upper: DVec3,
    pub axis_upper: DVec3,
    pub wrist_lower: DVec3,
    pub elbow_rest: DQuat,
    pub limits: HingeLimits,
}

impl Geometry {
    pub fn limb(&self) -> Limb {
        LimbBuilder::new(self.elbow_upper, self.axis_upper, self.wrist_lower)
            .elbow_rest_local(self.elbow_rest)
            .hinge_limits(self.limits)
            .build()
            .expect("valid geometry")
    }

    pub fn scale(&self) -> f64 {
        self.elbow_upper.length() + self.wrist_lower.length()
    }

    /// Wrist in the upper frame at hinge angle `beta`, independently.
    pub fn wrist_upper(&self, beta: f64) -> DVec3 {
        self.elbow_upper + hinge_mat(self.axis_upper, beta, self.elbow_rest) * self.wrist_lower
    }
}

/// Bone of length `l` making angle `alpha` (|sin α| ≤ 0.5) with the plane
/// across `axis`: offsets up to half a length.
fn bone(axis: DVec3, across: DVec3, l: f64, alpha: f64) -> DVec3 {
    let p = (across - across.dot(axis) * axis).normalize();
    l * (alpha.cos() * p + alpha.sin() * axis)
}

/// Random geometries: lengths 0.05–1, axial offsets up to half a length,
/// random axes and rest rotations, with the given limits strategy.
pub fn geometry_with(
    limits: impl Strategy<Value = HingeLimits>,
) -> impl Strategy<Value = Geometry> {
    let half = std::f64::consts::FRAC_PI_6;
    (
        0.05..1.0f64,
        0.05..1.0f64,
        unit(),
        unit(),
        unit(),
        -half..half,
        -half..half,
        rotation(),
        limits,
    )
        .prop_filter(
            "bone directions across the axis",
            |(_, _, a, p1, p2, ..)| a.cross(*p1).length() > 0.1 && a.cross(*p2).length() > 0.1,
        )
        .prop_map(|(l1, l2, a, p1, p2, al1, al2, rest, limits)| {
            // The upper bone points from shoulder to elbow; the wrist's
            // "effective" position T·w is a bone too.
            let e = bone(a, p1, l1, al1);
            let w_eff = bone(a, p2, l2, al2);
            Geometry {
                elbow_upper: e,
                axis_upper: a,
                wrist_lower: rest.inverse() * w_eff,
                elbow_rest: rest,
                limits,
            }
        })
}

/// Random limits: lower end anywhere, span 0.2 rad up to a full turn.
pub fn limits() -> impl Strategy<Value = HingeLimits> {
    prop_oneof![
        1 => Just(HingeLimits::unlimited()),
        3 => (-3.2..3.2f64, 0.2..(std::f64::consts::TAU - 1e-9)).prop_map(|(lo, span)| HingeLimits::new(lo, lo + span).expect("valid limits")),
    ]
}

pub fn geometry() -> impl Strategy<Value = Geometry> {
    geometry_with(limits())
}

/// A random angle inside the limits.
pub fn inside(limits: HingeLimits, t: f64) -> f64 {
    limits.min() + t * (limits.max() - limits.min())
}

/// Signed angle from `p` to `q` about unit `axis` (both across it).
pub fn signed_angle(axis: DVec3, p: DVec3, q: DVec3) -> f64 {
    axis.dot(p.cross(q)).atan2(p.dot(q))
}

/// `x` wrapped into (−π, π].
pub fn wrap(x: f64) -> f64 {
    let t = std::f64::consts::TAU;
    let y = (x + std::f64::consts::PI).rem_euclid(t) - std::f64::consts::PI;
    if y <= -std::f64::consts::PI { y + t } else { y }
}

/// Min and max shoulder–wrist distance over the limits, by dense sampling
/// and golden-section refinement of the extremes.
pub fn reach_by_sampling(g: &Geometry) -> (f64, f64) {
    let (lo, hi) = (g.limits.min(), g.limits.max());
    let n = 4000;
    let step = (hi - lo) / n as f64;
    // Unlimited hinges are periodic: search across the ends too.
    let periodic = g.limits.is_unlimited();
    let clamp = |b: f64| if periodic { b } else { b.clamp(lo, hi) };
    let dist = |b: f64| g.wrist_upper(clamp(b)).length();
    let mut best_min = (f64::INFINITY, lo);
    let mut best_max = (f64::NEG_INFINITY, lo);
    for i in 0..=n {
        let b = lo + step * i as f64;
        let d = dist(b);
        if d < best_min.0 {
            best_min = (d, b);
        }
        if d > best_max.0 {
            best_max = (d, b);
        }
    }
    let refine = |center: f64, sign: f64| -> f64 {
        let (mut a, mut b) = (clamp(center - step), clamp(center + step));
        let f = |x: f64| sign * dist(x);
        let r = 0.5 * (5f64.sqrt() - 1.0);
        for _ in 0..200 {
            let c = b - r * (b - a);
            let d = a + r * (b - a);
            if f(c) < f(d) {
                b = d;
            } else {
                a = c;
            }
        }
        let m = 0.5 * (a + b);
        [dist(m), dist(lo), dist(hi)].into_iter().fold(
            if sign > 0.0 {
                f64::INFINITY
            } else {
                f64::NEG_INFINITY
            },
            |acc, x| {
                if sign > 0.0 { acc.min(x) } else { acc.max(x) }
            },
        )
    };
    (refine(best_min.1, 1.0), refine(best_max.1, -1.0))
}
