//! glTF 2.0 export (feature `gltf`): a clip as a node hierarchy with its
//! rest pose and one animation, for game engines and web viewers.
//!
//! # Layout
//!
//! - One **node per joint**, named as in the BVH, children as in the
//!   hierarchy; the rest pose is each joint's OFFSET as the node's
//!   translation (rotation identity, as BVH's rest pose). An End Site is a
//!   child node `<joint>_end` at its offset (as `spacetime positions` names
//!   it), so a viewer shows the tips.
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

use glam::{DQuat, DVec3};
use gltf_json as json;
use json::validation::{Checked, USize64};

use crate::{Clip, Error};

/// Options of the export.
#[derive(Clone, Copy, Debug, PartialEq, Default)]
pub struct GltfOptions {
    /// Metres per clip unit; `None`: [`guess_metres_per_unit`].
    pub metres_per_unit: Option<f64>,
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
        while self.bytes.len() % 4 != 0 {
            self.bytes.push(0);
        }
        let offset = self.bytes.len();
        for x in data {
            self.bytes.extend_from_slice(&x.to_le_bytes());
        }
        let view = json::Index::new(self.views.len() as u32);
        self.views.push(json::buffer::View {
            buffer: json::Index::new(0),
            byte_length: USize64::from(data.len() * 4),
            byte_offset: Some(USize64::from(offset)),
            byte_stride: None,
            name: None,
            target: None,
            extensions: None,
            extras: Default::default(),
        });
        let (min, max) = if bounds {
            let mut lo = vec![f32::INFINITY; per];
            let mut hi = vec![f32::NEG_INFINITY; per];
            for row in data.chunks_exact(per) {
                for (k, &v) in row.iter().enumerate() {
                    lo[k] = lo[k].min(v);
                    hi[k] = hi[k].max(v);
                }
            }
            (Some(serde_json::json!(lo)), Some(serde_json::json!(hi)))
        } else {
            (None, None)
        };
        let index = json::Index::new(self.accessors.len() as u32);
        self.accessors.push(json::Accessor {
            buffer_view: Some(view),
            byte_offset: None,
            count: USize64::from(data.len() / per),
            component_type: Checked::Valid(json::accessor::GenericComponentType(
                json::accessor::ComponentType::F32,
            )),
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
    for (i, j) in sk.joints().iter().enumerate() {
        if let Some(e) = j.end_site {
            children[i].push(json::Index::new((n + ends.len()) as u32));
            ends.push(node(format!("{}_end", j.name), e * unit, Vec::new()));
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
        scene: Some(json::Index::new(0)),
        scenes: vec![json::Scene {
            extensions: None,
            extras: Default::default(),
            name: Some("clip".into()),
            nodes: vec![json::Index::new(0)],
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
