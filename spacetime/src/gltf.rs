//! glTF 2.0 export (feature `gltf`): a clip as a node hierarchy with its
//! rest pose and one animation, for game engines and web viewers.
//!
//! # Layout
//!
//! - One **node per joint**, named as in the BVH, children as in the
//!   hierarchy; the rest pose is each joint's OFFSET as the node's
//!   translation (rotation identity, as BVH's rest pose). An End Site is a
//!   child node `<joint>_end` at its offset (`<joint>_end~2` where a
//!   joint has that name: [`Skeleton::point_names`](crate::Skeleton::point_names),
//!   as `spacetime positions` names it), so a viewer shows the tips.
//! - **Units and axes.** glTF is metres with +Y up, as BVH usually is up;
//!   lengths are multiplied by [`GltfOptions::metres_per_unit`]
//!   ([`guess_metres_per_unit`] from the character height when not given).
//! - **One animation**, `motion`: per joint a rotation channel (its local
//!   rotation per frame, `x y z w`), for the root and every joint with
//!   position channels a translation channel, all sampled at the frame
//!   times `f · frame_time` with LINEAR interpolation (slerp for
//!   rotations). Values are float32, as glTF animation data is.
//! - **GLB** is the binary container (JSON chunk + BIN chunk); **.gltf** is
//!   the JSON with the buffer embedded as a base64 data URI.
//! - **The body** ([`GltfOptions::mesh`]): a skinned mesh, one capsule per
//!   bone (joint to child joint, and joint to End Site), each capsule
//!   bound rigidly (weight 1) to the joint whose rotation moves that bone,
//!   the joints' inverse bind matrices those of the rest pose. Its radius
//!   is 3 % of the character's height, at most a quarter of the bone's
//!   length (fingers stay thin). A segment to a joint that has position
//!   channels of its own (Bandai's root-to-hips) is not a bone and gets no
//!   capsule. The mesh node is a root of the scene with no transform, as
//!   glTF asks of skinned meshes.

use glam::{DQuat, DVec3};
use gltf_json as json;
use json::validation::{Checked, USize64};

use crate::{Clip, Error};

/// Options of the export.
#[derive(Clone, Copy, Debug, PartialEq, Default)]
pub struct GltfOptions {
    /// Metres per clip unit; `None`: [`guess_metres_per_unit`].
    pub metres_per_unit: Option<f64>,
    /// Adds a skinned body, a capsule per bone, so that any viewer shows
    /// a figure and not only empty nodes (see the module docs).
    pub mesh: bool,
}

/// The unit a clip is most likely in, from its character height `h`:
/// centimetres for 100–250, metres for 1–2.5, inches for 40–100 (CMU's
/// MotionBuilder files), else whatever makes it 1.7 m tall.
#[must_use]
pub fn guess_metres_per_unit(h: f64) -> f64 {
    if (100.0..=250.0).contains(&h) {
        0.01
    } else if (1.0..=2.5).contains(&h) {
        1.0
    } else if (40.0..=100.0).contains(&h) {
        0.0254
    } else if h.is_finite() && h > 0.0 {
        1.7 / h
    } else {
        1.0
    }
}

/// A growing little-endian buffer with 4-byte aligned views.
struct Bin {
    bytes: Vec<u8>,
    views: Vec<json::buffer::View>,
    accessors: Vec<json::Accessor>,
}

impl Bin {
    /// Adds `data` (float32, `kind` per element) as a view and an accessor;
    /// `bounds` adds its min/max (required for animation inputs).
    fn floats(
        &mut self,
        data: &[f32],
        kind: json::accessor::Type,
        per: usize,
        bounds: bool,
    ) -> json::Index<json::Accessor> {
        self.floats_for(data, kind, per, bounds, None)
    }

    /// A new 4-byte aligned view of `bytes` for `target`.
    fn view(
        &mut self,
        bytes: &[u8],
        target: Option<json::buffer::Target>,
    ) -> json::Index<json::buffer::View> {
        while self.bytes.len() % 4 != 0 {
            self.bytes.push(0);
        }
        let offset = self.bytes.len();
        self.bytes.extend_from_slice(bytes);
        let view = json::Index::new(self.views.len() as u32);
        self.views.push(json::buffer::View {
            buffer: json::Index::new(0),
            byte_length: USize64::from(bytes.len()),
            byte_offset: Some(USize64::from(offset)),
            byte_stride: None,
            name: None,
            target: target.map(Checked::Valid),
            extensions: None,
            extras: Default::default(),
        });
        view
    }

    /// An accessor of `count` elements of `kind` in `view`.
    fn accessor(
        &mut self,
        view: json::Index<json::buffer::View>,
        count: usize,
        component: json::accessor::ComponentType,
        kind: json::accessor::Type,
        bounds: Option<(serde_json::Value, serde_json::Value)>,
    ) -> json::Index<json::Accessor> {
        let (min, max) = bounds.map_or((None, None), |(a, b)| (Some(a), Some(b)));
        let index = json::Index::new(self.accessors.len() as u32);
        self.accessors.push(json::Accessor {
            buffer_view: Some(view),
            byte_offset: None,
            count: USize64::from(count),
            component_type: Checked::Valid(json::accessor::GenericComponentType(component)),
            extensions: None,
            extras: Default::default(),
            type_: Checked::Valid(kind),
            min,
            max,
            name: None,
            normalized: false,
            sparse: None,
        });
        index
    }

    fn floats_for(
        &mut self,
        data: &[f32],
        kind: json::accessor::Type,
        per: usize,
        bounds: bool,
        target: Option<json::buffer::Target>,
    ) -> json::Index<json::Accessor> {
        let bytes: Vec<u8> = data.iter().flat_map(|x| x.to_le_bytes()).collect();
        let view = self.view(&bytes, target);
        let bounds = bounds.then(|| {
            let mut lo = vec![f32::INFINITY; per];
            let mut hi = vec![f32::NEG_INFINITY; per];
            for row in data.chunks_exact(per) {
                for (k, &v) in row.iter().enumerate() {
                    lo[k] = lo[k].min(v);
                    hi[k] = hi[k].max(v);
                }
            }
            (serde_json::json!(lo), serde_json::json!(hi))
        });
        self.accessor(
            view,
            data.len() / per,
            json::accessor::ComponentType::F32,
            kind,
            bounds,
        )
    }
}

/// The body's triangles: capsules in the rest pose, metres.
#[derive(Default)]
struct Body {
    positions: Vec<[f32; 3]>,
    normals: Vec<[f32; 3]>,
    joints: Vec<u16>,
    indices: Vec<u32>,
}

/// Segments around a capsule, and latitude rings per cap.
const AROUND: usize = 10;
const CAP_RINGS: usize = 3;

impl Body {
    /// Appends a capsule from `a` to `b` of radius `r`, bound to `joint`.
    fn capsule(&mut self, a: DVec3, b: DVec3, r: f64, joint: u16) {
        let axis = (b - a).normalize();
        let (u, v) = axis.any_orthonormal_pair();
        let base = self.positions.len() as u32;
        let push = |p: DVec3, n: DVec3, body: &mut Body| {
            body.positions.push(p.as_vec3().to_array());
            body.normals.push(n.normalize().as_vec3().to_array());
            body.joints.push(joint);
        };
        // Pole at a, rings up the cap at a, rings up the cap at b, pole at b.
        push(a - axis * r, -axis, self);
        let half = std::f64::consts::FRAC_PI_2;
        let mut rings: Vec<(DVec3, f64)> = Vec::new();
        for i in 1..=CAP_RINGS {
            rings.push((a, -half + half * i as f64 / CAP_RINGS as f64));
        }
        for i in 0..CAP_RINGS {
            rings.push((b, half * i as f64 / CAP_RINGS as f64));
        }
        for &(c, theta) in &rings {
            for k in 0..AROUND {
                let phi = std::f64::consts::TAU * k as f64 / AROUND as f64;
                let radial = u * phi.cos() + v * phi.sin();
                let n = axis * theta.sin() + radial * theta.cos();
                push(c + n * r, n, self);
            }
        }
        push(b + axis * r, axis, self);
        let ring = |i: usize, k: usize| base + 1 + (i * AROUND + k % AROUND) as u32;
        let top = base + 1 + (rings.len() * AROUND) as u32;
        let tri = |x: u32, y: u32, z: u32, body: &mut Body| {
            // Counter-clockwise seen from outside: the face normal points
            // along the vertices' normals.
            let p = |i: u32| DVec3::from(body.positions[i as usize].map(f64::from));
            let n = |i: u32| DVec3::from(body.normals[i as usize].map(f64::from));
            let face = (p(y) - p(x)).cross(p(z) - p(x));
            if face.dot(n(x) + n(y) + n(z)) >= 0.0 {
                body.indices.extend([x, y, z]);
            } else {
                body.indices.extend([x, z, y]);
            }
        };
        for k in 0..AROUND {
            tri(base, ring(0, k), ring(0, k + 1), self);
            tri(
                top,
                ring(rings.len() - 1, k),
                ring(rings.len() - 1, k + 1),
                self,
            );
        }
        for i in 0..rings.len() - 1 {
            for k in 0..AROUND {
                tri(ring(i, k), ring(i + 1, k), ring(i + 1, k + 1), self);
                tri(ring(i, k), ring(i + 1, k + 1), ring(i, k + 1), self);
            }
        }
    }

    /// Capsules on every bone of `sk` at the rest world positions `rest`
    /// (metres), radius 3 % of `height` (metres), at most a quarter of the
    /// bone.
    fn of(clip: &Clip, rest: &[DVec3], unit: f64, height: f64) -> Body {
        let (sk, m) = (&clip.skeleton, &clip.motion);
        let mut body = Body::default();
        // Joints whose own position channels move them off their OFFSET:
        // the segment from the parent is no rigid bone.
        let eps_units = 1e-6 * height / unit;
        let translated: Vec<usize> = sk
            .translated_joints()
            .iter()
            .enumerate()
            .filter(|&(k, &j)| {
                (0..m.len())
                    .any(|f| m.frame_translations(f)[k].distance(sk.joint(j).offset) > eps_units)
            })
            .map(|(_, &j)| j)
            .collect();
        let r_max = 0.03 * height;
        let eps = 1e-6 * height;
        let bone = |a: DVec3, b: DVec3, joint: usize, body: &mut Body| {
            let len = a.distance(b);
            if len > eps && joint <= usize::from(u16::MAX) {
                body.capsule(a, b, r_max.min(0.25 * len), joint as u16);
            }
        };
        for (i, j) in sk.joints().iter().enumerate() {
            if let Some(p) = j.parent {
                if !translated.contains(&i) {
                    bone(rest[p], rest[i], p, &mut body);
                }
            }
            if let Some(e) = j.end_site {
                bone(rest[i], rest[i] + e * unit, i, &mut body);
            }
        }
        body
    }
}

/// Writes `body` into `bin` as one skinned mesh: its mesh, skin and
/// material, and returns the node that holds them.
fn add_body(
    bin: &mut Bin,
    body: &Body,
    rest: &[DVec3],
    meshes: &mut Vec<json::Mesh>,
    skins: &mut Vec<json::Skin>,
    materials: &mut Vec<json::Material>,
) -> json::Node {
    use json::accessor::{ComponentType, Type};
    use json::buffer::Target;
    let vertices = body.positions.len();
    let flat = |v: &[[f32; 3]]| -> Vec<f32> { v.iter().flatten().copied().collect() };
    let position = bin.floats_for(
        &flat(&body.positions),
        Type::Vec3,
        3,
        true,
        Some(Target::ArrayBuffer),
    );
    let normal = bin.floats_for(
        &flat(&body.normals),
        Type::Vec3,
        3,
        false,
        Some(Target::ArrayBuffer),
    );
    let joints_bytes: Vec<u8> = body
        .joints
        .iter()
        .flat_map(|&j| [j, 0, 0, 0])
        .flat_map(u16::to_le_bytes)
        .collect();
    let view = bin.view(&joints_bytes, Some(Target::ArrayBuffer));
    let joints = bin.accessor(view, vertices, ComponentType::U16, Type::Vec4, None);
    let weights_data: Vec<f32> = (0..vertices).flat_map(|_| [1.0, 0.0, 0.0, 0.0]).collect();
    let weights = bin.floats_for(
        &weights_data,
        Type::Vec4,
        4,
        false,
        Some(Target::ArrayBuffer),
    );
    let index_bytes: Vec<u8> = body.indices.iter().flat_map(|i| i.to_le_bytes()).collect();
    let view = bin.view(&index_bytes, Some(Target::ElementArrayBuffer));
    let indices = bin.accessor(
        view,
        body.indices.len(),
        ComponentType::U32,
        Type::Scalar,
        None,
    );
    // The rest pose has identity rotations: each joint's bind matrix is a
    // translation to its rest position, the inverse one back (column-major).
    let ibm: Vec<f32> = rest
        .iter()
        .flat_map(|p| {
            let t = (-*p).as_vec3();
            [
                1.0, 0.0, 0.0, 0.0, 0.0, 1.0, 0.0, 0.0, 0.0, 0.0, 1.0, 0.0, t.x, t.y, t.z, 1.0,
            ]
        })
        .collect();
    let inverse_bind = bin.floats(&ibm, Type::Mat4, 16, false);
    let mut attributes = std::collections::BTreeMap::new();
    for (semantic, accessor) in [
        (json::mesh::Semantic::Positions, position),
        (json::mesh::Semantic::Normals, normal),
        (json::mesh::Semantic::Joints(0), joints),
        (json::mesh::Semantic::Weights(0), weights),
    ] {
        attributes.insert(Checked::Valid(semantic), accessor);
    }
    materials.push(json::Material {
        name: Some("body".into()),
        pbr_metallic_roughness: json::material::PbrMetallicRoughness {
            base_color_factor: json::material::PbrBaseColorFactor([0.72, 0.74, 0.78, 1.0]),
            metallic_factor: json::material::StrengthFactor(0.0),
            roughness_factor: json::material::StrengthFactor(0.8),
            ..Default::default()
        },
        ..Default::default()
    });
    meshes.push(json::Mesh {
        extensions: None,
        extras: Default::default(),
        name: Some("body".into()),
        primitives: vec![json::mesh::Primitive {
            attributes,
            extensions: None,
            extras: Default::default(),
            indices: Some(indices),
            material: Some(json::Index::new(0)),
            mode: Checked::Valid(json::mesh::Mode::Triangles),
            targets: None,
        }],
        weights: None,
    });
    skins.push(json::Skin {
        extensions: None,
        extras: Default::default(),
        inverse_bind_matrices: Some(inverse_bind),
        joints: (0..rest.len())
            .map(|i| json::Index::new(i as u32))
            .collect(),
        name: Some("skeleton".into()),
        skeleton: Some(json::Index::new(0)),
    });
    json::Node {
        mesh: Some(json::Index::new(0)),
        skin: Some(json::Index::new(0)),
        translation: None,
        ..node("body".into(), DVec3::ZERO, Vec::new())
    }
}

fn node(name: String, translation: DVec3, children: Vec<json::Index<json::Node>>) -> json::Node {
    json::Node {
        camera: None,
        children: (!children.is_empty()).then_some(children),
        extensions: None,
        extras: Default::default(),
        matrix: None,
        mesh: None,
        name: Some(name),
        rotation: None,
        scale: None,
        translation: Some(translation.as_vec3().to_array()),
        skin: None,
        weights: None,
    }
}

/// The glTF document of `clip` and its binary buffer (see the module docs).
///
/// # Errors
/// [`Error::OutOfRange`] for a non-positive or non-finite unit; an error
/// when a value does not fit float32 (beyond ±3.4·10³⁸).
pub fn to_gltf(clip: &Clip, options: &GltfOptions) -> Result<(json::Root, Vec<u8>), Error> {
    let (sk, m) = (&clip.skeleton, &clip.motion);
    let unit = match options.metres_per_unit {
        Some(u) => u,
        None => guess_metres_per_unit(crate::character_height(sk, Some(m))),
    };
    if !(unit.is_finite() && unit > 0.0) {
        return Err(Error::out_of_range(
            "metres per unit",
            unit,
            "a positive number",
        ));
    }
    let n = sk.len();
    // Nodes: joints in order, then End Sites after all joints.
    let mut children: Vec<Vec<json::Index<json::Node>>> = vec![Vec::new(); n];
    for (i, j) in sk.joints().iter().enumerate() {
        if let Some(p) = j.parent {
            children[p].push(json::Index::new(i as u32));
        }
    }
    let mut nodes: Vec<json::Node> = Vec::with_capacity(2 * n);
    let mut ends: Vec<json::Node> = Vec::new();
    // End Sites named as `spacetime positions` names them (unique).
    for (name, i, _) in sk.point_names(true).into_iter().filter(|p| p.2) {
        if let Some(e) = sk.joint(i).end_site {
            children[i].push(json::Index::new((n + ends.len()) as u32));
            ends.push(node(name, e * unit, Vec::new()));
        }
    }
    for (i, j) in sk.joints().iter().enumerate() {
        let offset = if i == 0 {
            m.pose(0).root_position
        } else {
            j.offset
        };
        nodes.push(node(
            j.name.clone(),
            offset * unit,
            std::mem::take(&mut children[i]),
        ));
    }
    nodes.extend(ends);
    // Animation data.
    let frames = m.len();
    let mut bin = Bin {
        bytes: Vec::new(),
        views: Vec::new(),
        accessors: Vec::new(),
    };
    let times: Vec<f32> = (0..frames)
        .map(|f| (f as f64 * m.frame_time()) as f32)
        .collect();
    let input = bin.floats(&times, json::accessor::Type::Scalar, 1, true);
    let mut samplers = Vec::new();
    let mut channels = Vec::new();
    let fits = |x: f64| x.is_finite() && x.abs() < f64::from(f32::MAX);
    let mut add = |data: Vec<f32>,
                   kind: json::accessor::Type,
                   per: usize,
                   node: usize,
                   path: json::animation::Property| {
        let output = bin.floats(&data, kind, per, false);
        let sampler = json::Index::new(samplers.len() as u32);
        samplers.push(json::animation::Sampler {
            extensions: None,
            extras: Default::default(),
            input,
            interpolation: Checked::Valid(json::animation::Interpolation::Linear),
            output,
        });
        channels.push(json::animation::Channel {
            sampler,
            target: json::animation::Target {
                extensions: None,
                extras: Default::default(),
                node: json::Index::new(node as u32),
                path: Checked::Valid(path),
            },
            extensions: None,
            extras: Default::default(),
        });
    };
    let translated = sk.translated_joints();
    for j in 0..n {
        let mut rot = Vec::with_capacity(4 * frames);
        for f in 0..frames {
            let q: DQuat = m.pose(f).rotations[j];
            rot.extend([q.x as f32, q.y as f32, q.z as f32, q.w as f32]);
        }
        add(
            rot,
            json::accessor::Type::Vec4,
            4,
            j,
            json::animation::Property::Rotation,
        );
        let t: Option<Vec<DVec3>> = if j == 0 {
            Some((0..frames).map(|f| m.pose(f).root_position).collect())
        } else {
            translated
                .iter()
                .position(|&t| t == j)
                .map(|k| (0..frames).map(|f| m.frame_translations(f)[k]).collect())
        };
        if let Some(t) = t {
            if let Some(bad) = t
                .iter()
                .find(|p| !(fits(p.x * unit) && fits(p.y * unit) && fits(p.z * unit)))
            {
                return Err(Error::NotFinite {
                    what: format!(
                        "a translation of '{}' ({bad}) in float32 metres",
                        sk.joint(j).name
                    ),
                });
            }
            let data: Vec<f32> = t
                .iter()
                .flat_map(|p| (*p * unit).as_vec3().to_array())
                .collect();
            add(
                data,
                json::accessor::Type::Vec3,
                3,
                j,
                json::animation::Property::Translation,
            );
        }
    }
    let mut scene_nodes = vec![json::Index::new(0)];
    let mut meshes = Vec::new();
    let mut skins = Vec::new();
    let mut materials = Vec::new();
    if options.mesh {
        // Rest world positions, metres (the nodes' default transforms).
        let mut rest = vec![DVec3::ZERO; n];
        for (i, j) in sk.joints().iter().enumerate() {
            rest[i] = match j.parent {
                Some(p) => rest[p] + j.offset * unit,
                None => m.pose(0).root_position * unit,
            };
        }
        let height = crate::character_height(sk, Some(m)) * unit;
        let body = Body::of(clip, &rest, unit, height);
        if !body.indices.is_empty() {
            let skin_node = add_body(
                &mut bin,
                &body,
                &rest,
                &mut meshes,
                &mut skins,
                &mut materials,
            );
            scene_nodes.push(json::Index::new(nodes.len() as u32));
            nodes.push(skin_node);
        }
    }
    let root = json::Root {
        accessors: bin.accessors,
        animations: vec![json::Animation {
            extensions: None,
            extras: Default::default(),
            channels,
            name: Some("motion".into()),
            samplers,
        }],
        asset: json::Asset {
            generator: Some(format!("spacetime {}", env!("CARGO_PKG_VERSION"))),
            ..Default::default()
        },
        buffers: vec![json::Buffer {
            byte_length: USize64::from(bin.bytes.len()),
            name: None,
            uri: None,
            extensions: None,
            extras: Default::default(),
        }],
        buffer_views: bin.views,
        nodes,
        meshes,
        skins,
        materials,
        scene: Some(json::Index::new(0)),
        scenes: vec![json::Scene {
            extensions: None,
            extras: Default::default(),
            name: Some("clip".into()),
            nodes: scene_nodes,
        }],
        ..Default::default()
    };
    Ok((root, bin.bytes))
}

/// The clip as a binary glTF (`.glb`).
///
/// # Errors
/// As [`to_gltf`].
pub fn to_glb(clip: &Clip, options: &GltfOptions) -> Result<Vec<u8>, Error> {
    let (root, mut bin) = to_gltf(clip, options)?;
    let mut text = json::serialize::to_vec(&root)
        .map_err(|_| Error::Internal("the glTF document did not serialise"))?;
    while text.len() % 4 != 0 {
        text.push(b' ');
    }
    while bin.len() % 4 != 0 {
        bin.push(0);
    }
    let total = 12 + 8 + text.len() + 8 + bin.len();
    let mut out = Vec::with_capacity(total);
    out.extend_from_slice(b"glTF");
    out.extend_from_slice(&2u32.to_le_bytes());
    out.extend_from_slice(&(total as u32).to_le_bytes());
    out.extend_from_slice(&(text.len() as u32).to_le_bytes());
    out.extend_from_slice(b"JSON");
    out.extend_from_slice(&text);
    out.extend_from_slice(&(bin.len() as u32).to_le_bytes());
    out.extend_from_slice(b"BIN\0");
    out.extend_from_slice(&bin);
    Ok(out)
}

/// The clip as glTF JSON (`.gltf`) with its buffer embedded as a base64
/// data URI.
///
/// # Errors
/// As [`to_gltf`].
pub fn to_gltf_text(clip: &Clip, options: &GltfOptions) -> Result<String, Error> {
    let (mut root, bin) = to_gltf(clip, options)?;
    if let Some(b) = root.buffers.first_mut() {
        use base64::Engine as _;
        let data = base64::engine::general_purpose::STANDARD.encode(&bin);
        b.uri = Some(format!("data:application/octet-stream;base64,{data}"));
    }
    json::serialize::to_string(&root)
        .map_err(|_| Error::Internal("the glTF document did not serialise"))
}

/// The two glTF containers.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum Container {
    /// Binary glTF, `.glb` ([`to_glb`]).
    Glb,
    /// glTF JSON with the buffer embedded, `.gltf` ([`to_gltf_text`]).
    Gltf,
}

impl Container {
    /// The container a file name's extension asks for (`.glb`, `.gltf`,
    /// any case), if any.
    #[must_use]
    pub fn from_path(path: &std::path::Path) -> Option<Container> {
        match path.extension()?.to_str()?.to_ascii_lowercase().as_str() {
            "glb" => Some(Container::Glb),
            "gltf" => Some(Container::Gltf),
            _ => None,
        }
    }

    /// `clip` in this container.
    ///
    /// # Errors
    /// As [`to_gltf`].
    pub fn encode(self, clip: &Clip, options: &GltfOptions) -> Result<Vec<u8>, Error> {
        match self {
            Container::Glb => to_glb(clip, options),
            Container::Gltf => to_gltf_text(clip, options).map(String::into_bytes),
        }
    }
}
