//! proptest strategies for rotations, poses and displacements, shared with
//! the other crates' tests (feature `proptest`).

use std::f64::consts::PI;

use glam::{DQuat, DVec3};
use proptest::prelude::*;

use crate::{Displacement, Pose};

/// A vector with components in `[-r, r]`.
pub fn vec3(r: f64) -> impl Strategy<Value = DVec3> {
    (-r..=r, -r..=r, -r..=r).prop_map(|(x, y, z)| DVec3::new(x, y, z))
}

/// A unit vector, roughly uniform on the sphere.
pub fn unit_vec3() -> impl Strategy<Value = DVec3> {
    vec3(1.0)
        .prop_filter("away from zero", |v| v.length() > 1e-3)
        .prop_map(DVec3::normalize)
}

/// A rotation vector with angle in `[0, max_angle]` (radians).
pub fn rotation_vector(max_angle: f64) -> impl Strategy<Value = DVec3> {
    (unit_vec3(), 0.0..=max_angle).prop_map(|(a, t)| a * t)
}

/// A rotation vector with angle within `1e-6` of `π`, on either side.
pub fn rotation_vector_near_pi() -> impl Strategy<Value = DVec3> {
    (unit_vec3(), -1e-6..=1e-6f64).prop_map(|(a, e)| a * (PI + e))
}

/// A unit quaternion, either sign.
pub fn unit_quat() -> impl Strategy<Value = DQuat> {
    (rotation_vector(PI), any::<bool>()).prop_map(|(v, neg)| {
        let q = crate::exp(v);
        if neg { -q } else { q }
    })
}

/// A pose of `n` rotations, root within `[-10, 10]³`.
pub fn pose(n: usize) -> impl Strategy<Value = Pose> {
    (vec3(10.0), proptest::collection::vec(unit_quat(), n)).prop_map(|(p, r)| Pose::new(p, r))
}

/// A displacement for poses of `n` rotations, every angle below
/// `max_angle`.
pub fn displacement(n: usize, max_angle: f64) -> impl Strategy<Value = Displacement> {
    (
        vec3(5.0),
        proptest::collection::vec(rotation_vector(max_angle), n),
    )
        .prop_map(|(v0, vs)| {
            let mut v = Vec::with_capacity(vs.len() + 1);
            v.push(v0);
            v.extend(vs);
            Displacement::new(v)
        })
}
