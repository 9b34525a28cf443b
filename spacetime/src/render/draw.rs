//! Scene + options → display lists ([`Figure`]s): stills and animation
//! frames.

use glam::{DVec2, DVec3};

use crate::contacts::{ContactOptions, Contacts, Foot, detect_contacts_with_height};
use crate::fk::{end_site_world, forward_kinematics_into};
use crate::ik::HeightField;
use crate::render::camera::Camera;
use crate::render::heading::travel_heading;
use crate::render::legend::{Entry, INK, Legend, Swatch};
use crate::render::options::spread_frames;
use crate::render::{
    Anchor, Figure, FrameSelection, Layout, RenderOptions, Rgba, Role, Scene, Shape, View,
};
use crate::{Clip, Error, HumanoidMap, Terrain, TravelJoint, character_height, travel_links};

/// The background.
pub(crate) const BACKGROUND: Rgba = Rgba::rgb(255, 255, 255);
/// The ghosted original under edits.
pub const GHOST: Rgba = Rgba::rgb(170, 170, 170);
/// A lone clip (no edits).
pub const SOLO: Rgba = Rgba::rgb(0, 51, 102);
/// The colours of edited clips, in order (repeating).
pub const EDIT_COLORS: [Rgba; 4] = [
    Rgba::rgb(204, 51, 0),
    Rgba::rgb(0, 102, 204),
    Rgba::rgb(0, 153, 51),
    Rgba::rgb(153, 0, 204),
];
/// Planted-foot marks.
pub const CONTACT: Rgba = Rgba::rgb(255, 153, 0);
/// Constraint-target marks.
pub const TARGET: Rgba = Rgba::rgb(204, 0, 0);
const GROUND: Rgba = Rgba::rgb(102, 102, 102);
const TERRAIN: Rgba = Rgba::rgb(153, 102, 51);
const GRID: Rgba = Rgba::rgb(204, 204, 204);
const DOORWAY: Rgba = Rgba::rgb(102, 51, 0);

/// The gap between strip panels, as a fraction of the figure's height.
const STRIP_GAP: f64 = 0.12;
/// An automatic strip takes the most frames (up to 8) that fit across at
/// this fraction of the full-height scale or more.
const STRIP_FILL: f64 = 0.85;
/// An automatic layout overlays the frames only if that draws the figure
/// at least this fraction of the picture's height.
const OVERLAY_FILL: f64 = 0.65;

/// One clip's geometry at one frame, world coordinates.
struct Posed {
    bones: Vec<(DVec3, DVec3)>,
    joints: Vec<DVec3>,
    planted: Vec<DVec3>,
    /// The joint that carries the travel ([`TravelJoint`]): the root, or
    /// the child of a still root that walks.
    root: DVec3,
}

/// How one clip is drawn.
struct Style {
    color: Rgba,
    width: f32,
}

/// One clip of the scene with what posing it needs, computed once.
struct Cast<'a> {
    clip: &'a Clip,
    /// The character height, world units.
    height: f64,
    /// [`travel_links`]: links that are travel, not bones.
    travel: Vec<bool>,
    /// The joint that carries the travel.
    carrier: usize,
    /// Whether the root is no part of the figure ([`detached_root`]).
    detached: bool,
    /// The contacts whose planted feet are marked.
    contacts: Option<Contacts>,
}

impl<'a> Cast<'a> {
    fn new(clip: &'a Clip, marks: bool) -> Cast<'a> {
        let (sk, m) = (&clip.skeleton, &clip.motion);
        let height = character_height(sk, Some(m)).max(1e-12);
        // A still root's link to the child that carries the walk is
        // travel, not a bone (Bandai's joint_Root at the origin under a
        // walking Hips).
        let travel = travel_links(sk, m, height);
        let contacts = marks
            .then(|| {
                let map = HumanoidMap::detect(sk);
                // A rig without two legs has no contacts to mark.
                detect_contacts_with_height(sk, m, &map, height, &ContactOptions::default()).ok()
            })
            .flatten();
        Cast {
            clip,
            height,
            carrier: TravelJoint::detect(sk, m, height).joint(),
            detached: detached_root(sk, &travel),
            travel,
            contacts,
        }
    }

    /// The clip at `frames`.
    fn pose(&self, frames: &[usize]) -> Vec<Posed> {
        let (sk, m) = (&self.clip.skeleton, &self.clip.motion);
        let h = self.height;
        let mut world = Vec::new();
        frames
            .iter()
            .map(|&f| {
                forward_kinematics_into(sk, m.pose(f), m.frame_translations(f), &mut world);
                let mut bones = Vec::new();
                let mut joints = Vec::new();
                for i in 0..sk.len() {
                    let p = world[i].position_world;
                    if i > 0 || !self.detached {
                        joints.push(p);
                    }
                    if let Some(parent) = sk.parent(i).filter(|_| !self.travel[i]) {
                        let a = world[parent].position_world;
                        if (p - a).length() > 1e-9 * h {
                            bones.push((a, p));
                        }
                    }
                    if let Some(e) = end_site_world(sk, &world, i) {
                        if (e - p).length() > 1e-9 * h {
                            bones.push((p, e));
                            joints.push(e);
                        }
                    }
                }
                let mut planted = Vec::new();
                if let Some(c) = &self.contacts {
                    for foot in [Foot::Left, Foot::Right] {
                        if c.is_planted(foot, f) {
                            planted.push(world[c.foot(foot).heel_joint].position_world);
                        }
                    }
                }
                Posed {
                    bones,
                    joints,
                    planted,
                    root: world[self.carrier].position_world,
                }
            })
            .collect()
    }

    /// Whether any frame has a planted foot to mark.
    fn has_marks(&self) -> bool {
        self.contacts.as_ref().is_some_and(|c| {
            (0..self.clip.motion.len())
                .any(|f| c.is_planted(Foot::Left, f) || c.is_planted(Foot::Right, f))
        })
    }
}

/// Everything computed once for a scene, and the frames posed.
struct Prepared<'a> {
    cast: Vec<Cast<'a>>,
    frames: Vec<usize>,
    /// `posed[c][k]`: clip `c` (original first) at `frames[k]`.
    posed: Vec<Vec<Posed>>,
    styles: Vec<Style>,
    /// The legend's name of each clip (`None`: not listed).
    names: Vec<Option<String>>,
    camera: Camera,
    view: View,
    ground: Terrain,
    has_terrain: bool,
    height: f64,
    /// Mean root depth along the camera's forward axis.
    depth: f64,
    /// XZ bounding box of the roots (for top/perspective grids).
    xz_lo: DVec2,
    xz_hi: DVec2,
}

impl Prepared<'_> {
    /// Poses every clip at `frames`.
    fn set_frames(&mut self, frames: Vec<usize>) {
        self.posed = self.cast.iter().map(|c| c.pose(&frames)).collect();
        self.frames = frames;
    }
}

/// Whether the root is no part of the figure, neither a bone nor a dot:
/// every link to its children is travel (`travel`, [`travel_links`]) and
/// it has no End Site.
fn detached_root(sk: &crate::Skeleton, travel: &[bool]) -> bool {
    !sk.children(0).is_empty()
        && sk.children(0).iter().all(|&c| travel[c])
        && sk.joint(0).end_site.is_none()
}

/// The floor height of a clip on flat ground: a low percentile (5 %) of
/// the per-frame lowest joint or End Site (a detached root, see
/// [`detached_root`], not counted).
fn floor_height(clip: &Clip) -> f64 {
    let (sk, m) = (&clip.skeleton, &clip.motion);
    let h = character_height(sk, Some(m)).max(1e-12);
    let first = usize::from(detached_root(sk, &travel_links(sk, m, h)));
    let mut world = Vec::new();
    let stride = (m.len() / 2000).max(1);
    let mut lows: Vec<f64> = (0..m.len())
        .step_by(stride)
        .map(|f| {
            forward_kinematics_into(sk, m.pose(f), m.frame_translations(f), &mut world);
            (first..sk.len())
                .flat_map(|i| {
                    let p = world[i].position_world.y;
                    let e = end_site_world(sk, &world, i).map_or(p, |e| e.y);
                    [p, e]
                })
                .fold(f64::INFINITY, f64::min)
        })
        .filter(|y| y.is_finite())
        .collect();
    lows.sort_by(f64::total_cmp);
    if lows.is_empty() {
        0.0
    } else {
        lows[lows.len() / 20]
    }
}

/// The clips, styles and names of `scene`, its ground, and the camera of
/// `options.view` set from the original's heading and the bounding box of
/// every clip over 64 frames spread over the scene. No frames are posed
/// yet ([`Prepared::set_frames`]).
fn prepare<'a>(scene: &'a Scene, options: &RenderOptions) -> Result<Prepared<'a>, Error> {
    options.validate()?;
    let len = scene.frames();
    if len == 0 {
        return Err(Error::Empty {
            what: "the clip has no frames".into(),
        });
    }
    let (original_name, edited_names) = scene.legend_names();
    let mut cast = Vec::new();
    let mut styles = Vec::new();
    let mut names = Vec::new();
    if scene.edited.is_empty() {
        cast.push(Cast::new(&scene.original, options.contacts));
        styles.push(Style {
            color: SOLO,
            width: 2.0,
        });
    } else {
        cast.push(Cast::new(&scene.original, false));
        styles.push(Style {
            color: GHOST,
            width: 1.2,
        });
        for (i, c) in scene.edited.iter().enumerate() {
            cast.push(Cast::new(c, options.contacts));
            styles.push(Style {
                color: EDIT_COLORS[i % EDIT_COLORS.len()],
                width: 2.0,
            });
        }
    }
    names.push(original_name);
    names.extend(edited_names.into_iter().map(Some));
    let height = character_height(&scene.original.skeleton, Some(&scene.original.motion));
    let (ground, has_terrain) = match &scene.terrain {
        Some(t) => (t.clone(), true),
        None => (Terrain::flat(floor_height(&scene.original)), false),
    };
    let (sample, _) = spread_frames(len, 64);
    let sampled: Vec<Vec<Posed>> = cast.iter().map(|c| c.pose(&sample)).collect();
    let mut lo = DVec3::splat(f64::INFINITY);
    let mut hi = DVec3::splat(f64::NEG_INFINITY);
    for p in sampled.iter().flatten() {
        for &j in &p.joints {
            lo = lo.min(j);
            hi = hi.max(j);
        }
        let g = DVec3::new(p.root.x, ground.height(p.root.x, p.root.z), p.root.z);
        lo = lo.min(g);
        hi = hi.max(g);
    }
    if !(lo.is_finite() && hi.is_finite()) {
        (lo, hi) = (DVec3::ZERO, DVec3::ONE);
    }
    let heading = travel_heading(&scene.original).direction_world;
    let camera = Camera::new(options.view, lo, hi, heading);
    let roots = &sampled[0];
    let depth = roots
        .iter()
        .map(|p| p.root.dot(camera.forward()))
        .sum::<f64>()
        / roots.len().max(1) as f64;
    Ok(Prepared {
        cast,
        frames: Vec::new(),
        posed: Vec::new(),
        styles,
        names,
        camera,
        view: options.view,
        ground,
        has_terrain,
        height,
        depth,
        xz_lo: DVec2::new(lo.x, lo.z),
        xz_hi: DVec2::new(hi.x, hi.z),
    })
}

/// The camera [`render_still`] and [`render_animation`] draw `scene`
/// with under `options`: `options.view` set from the original clip's
/// heading ([`crate::render::travel_heading`]), a perspective one framing
/// the whole scene.
///
/// # Errors
/// As [`render_still`].
pub fn scene_camera(scene: &Scene, options: &RenderOptions) -> Result<Camera, Error> {
    let plain = options.clone().contacts(false);
    Ok(prepare(scene, &plain)?.camera)
}
/// `(u, v)` view coordinates to pixels: `x = x0 + (u − cu)·s`,
/// `y = y0 − (v − cv)·s`.
#[derive(Clone, Copy, Debug)]
struct Xf {
    cu: f64,
    cv: f64,
    s: f64,
    x0: f64,
    y0: f64,
}

impl Xf {
    fn px(&self, p: DVec2) -> (f32, f32) {
        (
            (self.x0 + (p.x - self.cu) * self.s) as f32,
            (self.y0 - (p.y - self.cv) * self.s) as f32,
        )
    }
    fn u_at(&self, x: f64) -> f64 {
        self.cu + (x - self.x0) / self.s
    }
    fn x_at(&self, u: f64) -> f64 {
        self.x0 + (u - self.cu) * self.s
    }
}

/// The view-coordinate bounding box of frame `k` of every clip (and the
/// ground under its root); `None` when nothing projects.
fn frame_box(p: &Prepared, k: usize) -> Option<(DVec2, DVec2)> {
    let mut lo = DVec2::splat(f64::INFINITY);
    let mut hi = DVec2::splat(f64::NEG_INFINITY);
    for clip in &p.posed {
        let f = &clip[k];
        let g = DVec3::new(f.root.x, p.ground.height(f.root.x, f.root.z), f.root.z);
        for q in f.joints.iter().copied().chain([g]) {
            if let Some(uv) = p.camera.project(q) {
                lo = lo.min(uv);
                hi = hi.max(uv);
            }
        }
    }
    (lo.x.is_finite() && hi.x.is_finite()).then_some((lo, hi))
}

/// The view coordinates of the targets and doorway corners, which an
/// overlay or animation keeps in the picture.
fn setting_points(scene: &Scene, p: &Prepared) -> Vec<DVec2> {
    let mut world: Vec<DVec3> = scene.targets.iter().map(|t| t.position_world).collect();
    for d in &scene.doorways {
        for (x, z) in [(d.x0, d.z0), (d.x1, d.z1)] {
            let g = p.ground.height(x, z);
            world.push(DVec3::new(x, g, z));
            world.push(DVec3::new(x, g + d.height, z));
        }
    }
    world
        .into_iter()
        .filter_map(|q| p.camera.project(q))
        .collect()
}

/// A transform fitting `lo..hi` into the pixel rectangle `(x, y, w, h)`:
/// centred across, standing on the rectangle's bottom (the room left
/// over goes above, under the legend).
fn fit(lo: DVec2, hi: DVec2, rect: (f64, f64, f64, f64)) -> Xf {
    let (x, y, w, h) = rect;
    let ext = (hi - lo).max(DVec2::splat(1e-9));
    let s = (w / ext.x).min(h / ext.y);
    Xf {
        cu: 0.5 * (lo.x + hi.x),
        cv: lo.y,
        s,
        x0: x + 0.5 * w,
        y0: y + h,
    }
}

fn line(fig: &mut Figure, a: (f32, f32), b: (f32, f32), color: Rgba, width: f32, role: Role) {
    fig.shapes.push(Shape::Line {
        a,
        b,
        color,
        width,
        dash: None,
        role,
    });
}

/// The ground (profile line, or grid for top/perspective views around
/// the path, both cut to the window `u_lo..u_hi`) and the doorways whose
/// posts fall in the window.
fn draw_setting(
    fig: &mut Figure,
    scene: &Scene,
    p: &Prepared,
    xf: &Xf,
    window: (f64, f64),
    lw: f32,
) {
    let cam = &p.camera;
    if p.view.is_elevation() {
        // Profile along the view at the figure's mean depth.
        let n = 240;
        let pts: Vec<(f32, f32)> = (0..=n)
            .filter_map(|i| {
                let u = window.0 + (window.1 - window.0) * i as f64 / n as f64;
                let w = u * cam.right() + p.depth * cam.forward();
                let y = p.ground.height(w.x, w.z);
                cam.project(DVec3::new(w.x, y, w.z)).map(|uv| xf.px(uv))
            })
            .collect();
        fig.shapes.push(Shape::Polyline {
            points: pts,
            color: if p.has_terrain { TERRAIN } else { GROUND },
            width: 1.5 * lw,
            dash: None,
            role: Role::Ground,
        });
    } else {
        // A grid on the surface around the path.
        let margin = 0.4 * p.height;
        let lo = p.xz_lo - DVec2::splat(margin);
        let hi = p.xz_hi + DVec2::splat(margin);
        let (x_lo, x_hi) = (xf.x_at(window.0), xf.x_at(window.1));
        let ext = (hi - lo).max_element().max(1e-9);
        let step = nice_step(ext / 10.0);
        let sample = |x: f64, z: f64| {
            cam.project(DVec3::new(x, p.ground.height(x, z), z))
                .map(|uv| xf.px(uv))
        };
        let n = 120;
        let mut x = (lo.x / step).floor() * step;
        while x <= hi.x + 1e-9 * ext {
            let pts: Option<Vec<_>> = (0..=n)
                .map(|i| sample(x, lo.y + (hi.y - lo.y) * i as f64 / n as f64))
                .collect();
            push_grid(fig, pts, lw, (x_lo, x_hi));
            x += step;
        }
        let mut z = (lo.y / step).floor() * step;
        while z <= hi.y + 1e-9 * ext {
            let pts: Option<Vec<_>> = (0..=n)
                .map(|i| sample(lo.x + (hi.x - lo.x) * i as f64 / n as f64, z))
                .collect();
            push_grid(fig, pts, lw, (x_lo, x_hi));
            z += step;
        }
    }
    for d in &scene.doorways {
        let post = |x: f64, z: f64| {
            let g = p.ground.height(x, z);
            (DVec3::new(x, g, z), DVec3::new(x, g + d.height, z))
        };
        let (a0, a1) = post(d.x0, d.z0);
        let (b0, b1) = post(d.x1, d.z1);
        let inside = |q: DVec3| {
            cam.project(q)
                .is_some_and(|uv| uv.x >= window.0 && uv.x <= window.1)
        };
        if !(inside(a0) || inside(b0)) {
            continue;
        }
        for (s, e) in [(a0, a1), (b0, b1), (a1, b1)] {
            if let (Some(s), Some(e)) = (cam.project(s), cam.project(e)) {
                line(fig, xf.px(s), xf.px(e), DOORWAY, 2.0 * lw, Role::Doorway);
            }
        }
    }
}

/// A grid line through `pts` (`None`: part of it is behind the camera),
/// cut to the pixel columns `x_lo..x_hi`.
fn push_grid(fig: &mut Figure, pts: Option<Vec<(f32, f32)>>, lw: f32, (x_lo, x_hi): (f64, f64)) {
    let Some(pts) = pts else { return };
    let inside = |p: &(f32, f32)| (x_lo..=x_hi).contains(&f64::from(p.0));
    for run in pts.split(|p| !inside(p)).filter(|r| r.len() >= 2) {
        fig.shapes.push(Shape::Polyline {
            points: run.to_vec(),
            color: GRID,
            width: lw,
            dash: None,
            role: Role::Ground,
        });
    }
}

/// 1, 2 or 5 times a power of ten, at least `x`.
pub(crate) fn nice_step(x: f64) -> f64 {
    if !(x.is_finite() && x > 0.0) {
        return 1.0;
    }
    let p = 10f64.powf(x.log10().floor());
    [1.0, 2.0, 5.0, 10.0]
        .into_iter()
        .map(|m| m * p)
        .find(|&s| s >= x)
        .unwrap_or(10.0 * p)
}

/// Draws frame `k` of every clip, then the contact marks and, when
/// `own_targets`, the targets of that frame (an overlay or animation
/// draws every target once instead, [`draw_targets`]).
fn draw_frame(
    fig: &mut Figure,
    scene: &Scene,
    p: &Prepared,
    xf: &Xf,
    k: usize,
    lw: f32,
    own_targets: bool,
) {
    let cam = &p.camera;
    for (clip, style) in p.posed.iter().zip(&p.styles) {
        let f = &clip[k];
        for &(a, b) in &f.bones {
            if let (Some(a), Some(b)) = (cam.project(a), cam.project(b)) {
                line(
                    fig,
                    xf.px(a),
                    xf.px(b),
                    style.color,
                    style.width * lw,
                    Role::Bone,
                );
            }
        }
        for &j in &f.joints {
            if let Some(c) = cam.project(j) {
                fig.shapes.push(Shape::Dot {
                    c: xf.px(c),
                    r: 0.9 * style.width * lw,
                    color: style.color,
                    role: Role::Joint,
                });
            }
        }
    }
    for clip in &p.posed {
        for &q in &clip[k].planted {
            if let Some(c) = cam.project(q) {
                fig.shapes.push(Shape::Dot {
                    c: xf.px(c),
                    r: 3.5 * lw,
                    color: CONTACT,
                    role: Role::Contact,
                });
            }
        }
    }
    if own_targets {
        draw_targets(fig, scene, p, xf, lw, Some(p.frames[k]));
    }
}

/// The targets of `frame` (all of them for `None`) as crosses.
fn draw_targets(
    fig: &mut Figure,
    scene: &Scene,
    p: &Prepared,
    xf: &Xf,
    lw: f32,
    frame: Option<usize>,
) {
    let cam = &p.camera;
    for t in &scene.targets {
        if frame.is_some_and(|f| t.frame != f) {
            continue;
        }
        if let Some(c) = cam.project(t.position_world) {
            let (x, y) = xf.px(c);
            let r = 5.0 * lw;
            line(
                fig,
                (x - r, y - r),
                (x + r, y + r),
                TARGET,
                1.5 * lw,
                Role::Target,
            );
            line(
                fig,
                (x - r, y + r),
                (x + r, y - r),
                TARGET,
                1.5 * lw,
                Role::Target,
            );
        }
    }
}

/// Line widths follow the figure's size on screen: its mean drawn
/// height (view units, times the scale) over 160, within 0.6..=4 px.
fn line_width(p: &Prepared, xf: &Xf) -> f32 {
    let boxes: Vec<f64> = (0..p.frames.len())
        .filter_map(|k| frame_box(p, k))
        .map(|(lo, hi)| hi.y - lo.y)
        .collect();
    let extent = boxes.iter().sum::<f64>() / boxes.len().max(1) as f64;
    ((xf.s * extent / 160.0) as f32).clamp(0.6, 4.0)
}

/// The bands of a picture around the drawing: a margin, the legend at
/// the top, the frame numbers at the bottom; and the text size.
struct Bands {
    /// Labels' cap height, pixels; 0 without labels.
    text: f64,
    margin: f64,
    legend: Option<Legend>,
    /// The legend band's height (with its gap below), pixels.
    legend_h: f64,
    /// The frame-number band's height, pixels.
    numbers_h: f64,
    width: f64,
    height: f64,
}

impl Bands {
    /// The bands of a `w` × `h` picture of `p`: no labels unless
    /// `options.labels` and at least 160 × 100 pixels; a legend listing
    /// every clip named ([`Scene::legend_names`]), planted feet when some
    /// frame of an edited (or lone) clip has them, and the terrain,
    /// doorways and targets of the scene.
    fn new(scene: &Scene, p: &Prepared, options: &RenderOptions, (w, h): (f64, f64)) -> Bands {
        let margin = (0.02 * h).max(4.0);
        let mut b = Bands {
            text: 0.0,
            margin,
            legend: None,
            legend_h: 0.0,
            numbers_h: 0.0,
            width: w,
            height: h,
        };
        if !(options.labels && w >= 160.0 && h >= 100.0) {
            return b;
        }
        let t = (h / 42.0).clamp(9.0, 14.0);
        b.text = t;
        b.numbers_h = 1.7 * t;
        let mut entries = Vec::new();
        for (name, style) in p.names.iter().zip(&p.styles) {
            if let Some(name) = name {
                entries.push(Entry {
                    name: name.clone(),
                    swatch: Swatch::Line(style.color, 1.4 * style.width),
                    shows: Role::Bone,
                });
            }
        }
        if p.cast.iter().any(Cast::has_marks) {
            entries.push(Entry {
                name: "planted foot".into(),
                swatch: Swatch::Dot(CONTACT),
                shows: Role::Contact,
            });
        }
        if p.has_terrain {
            // A profile line in the side and front views, a grid else.
            let color = if p.view.is_elevation() { TERRAIN } else { GRID };
            entries.push(Entry {
                name: "ground (terrain)".into(),
                swatch: Swatch::Line(color, 3.0),
                shows: Role::Ground,
            });
        }
        if !scene.doorways.is_empty() {
            entries.push(Entry {
                name: "doorway".into(),
                swatch: Swatch::Line(DOORWAY, 3.0),
                shows: Role::Doorway,
            });
        }
        if !scene.targets.is_empty() {
            entries.push(Entry {
                name: "target".into(),
                swatch: Swatch::Cross(TARGET),
                shows: Role::Target,
            });
        }
        let legend = Legend {
            entries,
            text: t as f32,
        };
        let lh = legend.height(w - 2.0 * margin);
        // A legend that would take more than a fifth of the picture is
        // left out.
        if lh > 0.0 && lh <= 0.2 * h {
            b.legend_h = lh + 0.25 * t;
            b.legend = Some(legend);
        }
        b
    }

    /// The rectangle `(x, y, w, h)` left for the drawing, pixels.
    fn rect(&self) -> (f64, f64, f64, f64) {
        let m = self.margin;
        (
            m,
            m + self.legend_h,
            (self.width - 2.0 * m).max(1.0),
            (self.height - 2.0 * m - self.legend_h - self.numbers_h).max(1.0),
        )
    }

    /// The baseline of a frame number under a drawing whose lowest point
    /// is at `y`, pixels.
    fn number_baseline(&self, y: f64) -> f64 {
        y + 1.45 * self.text
    }

    /// Draws the legend, less the entries naming nothing `fig` shows.
    fn draw_legend(&self, fig: &mut Figure) {
        if let Some(legend) = &self.legend {
            let mut legend = legend.clone();
            legend.keep_drawn(fig);
            let m = self.margin;
            legend.draw(fig, (self.width - m, m), self.width - 2.0 * m);
        }
    }
}

/// A frame number: `text` centred (or as `anchor` says) on `(x, y)`.
fn number(fig: &mut Figure, text: String, (x, y): (f64, f64), size: f64, anchor: Anchor) {
    fig.shapes.push(Shape::Text {
        at: (x as f32, y as f32),
        text,
        size: size as f32,
        color: INK,
        anchor,
        role: Role::FrameNumber,
    });
}

/// The union of the frame boxes ([`frame_box`]); `None` when nothing
/// projects.
fn union_box(boxes: &[Option<(DVec2, DVec2)>]) -> Option<(DVec2, DVec2)> {
    let mut lo = DVec2::splat(f64::INFINITY);
    let mut hi = DVec2::splat(f64::NEG_INFINITY);
    for (a, b) in boxes.iter().flatten() {
        lo = lo.min(*a);
        hi = hi.max(*b);
    }
    (lo.x.is_finite() && hi.x.is_finite()).then_some((lo, hi))
}

fn boxes(p: &Prepared) -> Vec<Option<(DVec2, DVec2)>> {
    (0..p.frames.len()).map(|k| frame_box(p, k)).collect()
}

/// A strip's scale for the posed frames in `rect`: the scale that fits
/// them across and the one that makes the figure the rectangle's height
/// (the strip uses the smaller), in pixels per view unit.
fn strip_scales(p: &Prepared, rect: (f64, f64, f64, f64)) -> Option<(f64, f64)> {
    let boxes = boxes(p);
    let (lo, hi) = union_box(&boxes)?;
    let fig_h = (hi.y - lo.y).max(1e-9);
    let across: f64 = boxes
        .iter()
        .map(|b| b.map_or(0.0, |(a, b)| b.x - a.x) + STRIP_GAP * fig_h)
        .sum();
    Some((rect.2 / across.max(1e-9), rect.3 / fig_h))
}

/// The first and last of the posed frames set apart across the view by
/// at least half the figure's height (more for more than 8 frames), and
/// an overlay of them drawing the figure at least [`OVERLAY_FILL`] of the
/// picture's height.
fn overlay_suits(scene: &Scene, p: &Prepared, rect: (f64, f64, f64, f64), h: f64) -> bool {
    let boxes = boxes(p);
    let Some((mut lo, mut hi)) = union_box(&boxes) else {
        return false;
    };
    let centre = |b: Option<(DVec2, DVec2)>| b.map(|(a, b)| 0.5 * (a.x + b.x));
    let travel = match (
        centre(boxes.first().copied().flatten()),
        centre(boxes.last().copied().flatten()),
    ) {
        (Some(a), Some(b)) => (b - a).abs(),
        _ => 0.0,
    };
    let fig_h = (hi.y - lo.y).max(1e-12);
    let n = p.frames.len() as f64;
    if !(n > 1.0 && travel >= 0.5 * fig_h * (n / 8.0).max(1.0)) {
        return false;
    }
    for q in setting_points(scene, p) {
        lo = lo.min(q);
        hi = hi.max(q);
    }
    let s = fit(lo, hi, rect).s;
    let mean_h = boxes.iter().flatten().map(|(a, b)| b.y - a.y).sum::<f64>()
        / boxes.iter().flatten().count().max(1) as f64;
    s * mean_h >= OVERLAY_FILL * h
}

/// A still (filmstrip) of `scene`: the chosen frames side by side or
/// overlaid along the path ([`Layout`]), the original ghosted under the
/// edits, the ground or terrain, doorways, planted feet and targets; each
/// pose's frame number under it and a legend at the top right
/// ([`RenderOptions::labels`]).
///
/// # Errors
/// An argument error ([`Error::is_argument`]) for a bad size or frame selection, or a
/// scene whose clips have no frames.
pub fn render_still(scene: &Scene, options: &RenderOptions) -> Result<Figure, Error> {
    let mut p = prepare(scene, options)?;
    let len = scene.frames();
    let (frames, _) = options.resolve_frames(len, scene.original.motion.fps(), false)?;
    p.set_frames(frames);
    let (w, h) = (f64::from(options.width), f64::from(options.height));
    let mut fig = Figure::new(options.width, options.height, BACKGROUND);
    let bands = Bands::new(scene, &p, options, (w, h));
    let rect = bands.rect();
    if union_box(&boxes(&p)).is_none() {
        return Ok(fig);
    }
    let layout = match options.layout {
        Layout::Auto if overlay_suits(scene, &p, rect, h) => Layout::Overlay,
        Layout::Auto => Layout::Strip,
        l => l,
    };
    if layout == Layout::Strip && options.frames == FrameSelection::Auto {
        // The most frames, up to 8, that fit across near full height.
        for n in (1..=len.min(8)).rev() {
            p.set_frames(spread_frames(len, n).0);
            if n == 1 || strip_scales(&p, rect).is_some_and(|(s, full)| s >= STRIP_FILL * full) {
                break;
            }
        }
    }
    if layout == Layout::Overlay || p.frames.len() == 1 {
        draw_overlay(&mut fig, scene, &p, &bands);
    } else {
        draw_strip(&mut fig, scene, &p, &bands);
    }
    bands.draw_legend(&mut fig);
    Ok(fig)
}

/// Every posed frame at its world position, the scale fitting them and
/// the setting; frame numbers under the poses that have room for one.
fn draw_overlay(fig: &mut Figure, scene: &Scene, p: &Prepared, bands: &Bands) {
    let boxes = boxes(p);
    let Some((mut lo, mut hi)) = union_box(&boxes) else {
        return;
    };
    for q in setting_points(scene, p) {
        lo = lo.min(q);
        hi = hi.max(q);
    }
    let xf = fit(lo, hi, bands.rect());
    let lw = line_width(p, &xf);
    draw_setting(fig, scene, p, &xf, (xf.u_at(0.0), xf.u_at(bands.width)), lw);
    for k in 0..p.frames.len() {
        draw_frame(fig, scene, p, &xf, k, lw, false);
    }
    draw_targets(fig, scene, p, &xf, lw, None);
    if bands.text <= 0.0 {
        return;
    }
    // Numbers left to right; one that would touch an earlier one is left
    // out.
    let t = bands.text;
    let mut taken: Vec<(f64, f64)> = Vec::new();
    for (k, b) in boxes.iter().enumerate() {
        let Some((a, b)) = b else { continue };
        let (x, y) = xf.px(DVec2::new(0.5 * (a.x + b.x), a.y));
        let (x, y) = (f64::from(x), f64::from(y));
        let text = frame_text(p, k);
        let half = 0.5 * f64::from(crate::render::font::text_width(&text, t as f32)) + 0.4 * t;
        if taken.iter().any(|&(l, r)| x - half < r && x + half > l) {
            continue;
        }
        taken.push((x - half, x + half));
        number(fig, text, (x, bands.number_baseline(y)), t, Anchor::Middle);
    }
}

/// The label of the `k`-th posed frame: "frame N" for the first, "N" for
/// the rest.
fn frame_text(p: &Prepared, k: usize) -> String {
    let f = p.frames[k];
    if k == 0 {
        format!("frame {f}")
    } else {
        f.to_string()
    }
}

/// The posed frames side by side in panels as wide as each pose (plus a
/// gap), all at one scale on one ground line, centred across; each
/// frame's number under it.
fn draw_strip(fig: &mut Figure, scene: &Scene, p: &Prepared, bands: &Bands) {
    let boxes = boxes(p);
    let (Some((lo, hi)), Some((across, full))) = (union_box(&boxes), strip_scales(p, bands.rect()))
    else {
        return;
    };
    let (rx, ry, rw, rh) = bands.rect();
    let s = across.min(full);
    let fig_h = (hi.y - lo.y).max(1e-9);
    let gap = STRIP_GAP * fig_h;
    let total: f64 = boxes
        .iter()
        .map(|b| b.map_or(0.0, |(a, b)| b.x - a.x) + gap)
        .sum::<f64>()
        * s;
    let mut x = rx + 0.5 * (rw - total);
    // Standing on the rectangle's bottom, as `fit`.
    let (cv, y0) = (lo.y, ry + rh);
    let bottom = y0;
    for (k, b) in boxes.iter().enumerate() {
        let Some((a, b)) = b else { continue };
        let pw = (b.x - a.x + gap) * s;
        let xf = Xf {
            cu: 0.5 * (a.x + b.x),
            cv,
            s,
            x0: x + 0.5 * pw,
            y0,
        };
        let lw = line_width(p, &xf);
        let inset = 0.25 * gap * s;
        draw_setting(
            fig,
            scene,
            p,
            &xf,
            (xf.u_at(x + inset), xf.u_at(x + pw - inset)),
            lw,
        );
        draw_frame(fig, scene, p, &xf, k, lw, true);
        if bands.text > 0.0 {
            number(
                fig,
                frame_text(p, k),
                (xf.x0, bands.number_baseline(bottom)),
                bands.text,
                Anchor::Middle,
            );
        }
        x += pw;
    }
}

/// The frames of an animation of `scene` (one [`Figure`] per frame, all
/// in one fixed camera framing) and the delay between them in seconds
/// (the clip's frame time times the subsampling step). Each frame has its
/// number in the bottom left corner and the legend at the top right
/// ([`RenderOptions::labels`]).
///
/// # Errors
/// As [`render_still`].
pub fn render_animation(
    scene: &Scene,
    options: &RenderOptions,
) -> Result<(Vec<Figure>, f64), Error> {
    let mut p = prepare(scene, options)?;
    let len = scene.frames();
    let (frames, step) = options.resolve_frames(len, scene.original.motion.fps(), true)?;
    p.set_frames(frames);
    let (w, h) = (f64::from(options.width), f64::from(options.height));
    let bands = Bands::new(scene, &p, options, (w, h));
    let boxes = boxes(&p);
    let figures = if let Some((mut lo, mut hi)) = union_box(&boxes) {
        for q in setting_points(scene, &p) {
            lo = lo.min(q);
            hi = hi.max(q);
        }
        let xf = fit(lo, hi, bands.rect());
        let lw = line_width(&p, &xf);
        let mut setting = Figure::new(options.width, options.height, BACKGROUND);
        draw_setting(&mut setting, scene, &p, &xf, (xf.u_at(0.0), xf.u_at(w)), lw);
        draw_targets(&mut setting, scene, &p, &xf, lw, None);
        let mut figures: Vec<Figure> = (0..p.frames.len())
            .map(|k| {
                let mut fig = setting.clone();
                draw_frame(&mut fig, scene, &p, &xf, k, lw, false);
                fig
            })
            .collect();
        if bands.text > 0.0 {
            // One legend for the whole animation: what any frame draws.
            let mut probe = setting.clone();
            for role in [Role::Bone, Role::Contact, Role::Target] {
                if let Some(s) = figures
                    .iter()
                    .find_map(|f| f.shapes.iter().find(|s| s.role() == role))
                {
                    probe.shapes.push(s.clone());
                }
            }
            bands.draw_legend(&mut probe);
            let legend: Vec<Shape> = probe
                .shapes
                .into_iter()
                .filter(|s| s.role() == Role::Legend)
                .collect();
            let baseline = h - bands.margin - 0.35 * bands.text;
            for (fig, &f) in figures.iter_mut().zip(&p.frames) {
                number(
                    fig,
                    format!("frame {f}"),
                    (bands.margin, baseline),
                    bands.text,
                    Anchor::Start,
                );
                fig.shapes.extend(legend.iter().cloned());
            }
        }
        figures
    } else {
        vec![Figure::new(options.width, options.height, BACKGROUND); p.frames.len()]
    };
    let delay = scene.original.motion.frame_time() * step as f64;
    Ok((figures, delay))
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::example_walk;
    use crate::render::FrameSelection;

    fn dots(fig: &Figure, role: Role) -> Vec<(f32, f32)> {
        fig.shapes
            .iter()
            .filter_map(|s| match s {
                Shape::Dot { c, role: r, .. } if *r == role => Some(*c),
                _ => None,
            })
            .collect()
    }

    #[test]
    fn example_walk_stands_upright_on_the_ground_line() {
        let scene = Scene::new(example_walk());
        for view in [View::Side, View::Front] {
            let opts = RenderOptions::default()
                .view(view)
                .frames(FrameSelection::List(vec![0]));
            let fig = render_still(&scene, &opts).unwrap_or_else(|_| Figure::new(1, 1, BACKGROUND));
            let joints = dots(&fig, Role::Joint);
            let lowest = joints.iter().map(|p| p.1).fold(f32::MIN, f32::max);
            let highest = joints.iter().map(|p| p.1).fold(f32::MAX, f32::min);
            let ground: Vec<f32> = fig
                .shapes
                .iter()
                .filter_map(|s| match s {
                    Shape::Polyline {
                        points,
                        role: Role::Ground,
                        ..
                    } => points.first().map(|p| p.1),
                    _ => None,
                })
                .collect();
            assert_eq!(ground.len(), 1, "{view:?}: one ground line");
            let tall = lowest - highest;
            // One frame fills 86 % of the height; the feet touch the line.
            assert!(tall > 0.8 * 540.0, "{view:?}: figure {tall} px tall");
            assert!(
                (ground[0] - lowest).abs() < 0.02 * tall,
                "{view:?}: ground at y = {}, lowest joint at {lowest}",
                ground[0]
            );
        }
    }

    /// The rows of `img` holding a pixel near `c`: (first, last).
    fn rows_of(img: &crate::render::Image, c: Rgba) -> Option<(u32, u32)> {
        let near =
            |p: Rgba| p.r.abs_diff(c.r) < 40 && p.g.abs_diff(c.g) < 40 && p.b.abs_diff(c.b) < 40;
        let rows: Vec<u32> = (0..img.height)
            .filter(|&y| (0..img.width).any(|x| near(img.pixel(x, y))))
            .collect();
        Some((*rows.first()?, *rows.last()?))
    }

    fn still(scene: &Scene, opts: &RenderOptions) -> Figure {
        render_still(scene, opts).unwrap_or_else(|e| panic!("render: {e}"))
    }

    #[test]
    fn the_side_view_looks_across_the_walk_and_the_front_view_along_it() {
        // The built-in walk travels along +Z: the side view has Z to the
        // right, so the root's path spans the picture's width.
        let walk = example_walk();
        let scene = Scene::new(walk.clone());
        let path: Vec<DVec3> = (0..walk.motion.len())
            .map(|f| walk.motion.pose(f).root_position)
            .collect();
        let length = (path[path.len() - 1] - path[0]).with_y(0.0).length();
        let span = |view: View| {
            let cam = scene_camera(&scene, &RenderOptions::default().view(view))
                .unwrap_or_else(|e| panic!("{e}"));
            let us: Vec<f64> = path
                .iter()
                .filter_map(|&p| cam.project(p))
                .map(|uv| uv.x)
                .collect();
            let vs: Vec<f64> = path
                .iter()
                .filter_map(|&p| cam.project(p))
                .map(|uv| uv.y)
                .collect();
            let ext = |x: &[f64]| {
                x.iter().copied().fold(f64::MIN, f64::max)
                    - x.iter().copied().fold(f64::MAX, f64::min)
            };
            (ext(&us), ext(&vs), cam)
        };
        let (u, v, cam) = span(View::Side);
        assert!(
            u > 0.99 * length,
            "side: root path spans {u} of {length} across"
        );
        assert!(v < 0.1 * u, "side: {v} up and down vs {u} across");
        assert!(
            cam.right().dot(DVec3::Z) > 0.999,
            "walks left to right: {}",
            cam.right()
        );
        let (u, _, cam) = span(View::Front);
        assert!(u < 0.05 * length, "front: root path spans {u} across");
        assert!(
            cam.forward().dot(DVec3::Z) < -0.999,
            "looks back at the figure"
        );
    }

    #[test]
    fn a_strip_fills_the_height_and_numbers_its_frames() {
        let scene = Scene::new(example_walk());
        let opts = RenderOptions::default().layout(Layout::Strip);
        let fig = still(&scene, &opts);
        let img = crate::render::rasterize_image(&fig).unwrap_or_else(|e| panic!("{e}"));
        let Some((top, bottom)) = rows_of(&img, SOLO) else {
            panic!("no figure drawn");
        };
        let tall = f64::from(bottom - top) / 540.0;
        assert!(
            tall >= 0.7,
            "the figure is {:.0} % of the height",
            100.0 * tall
        );
        // As many numbers as panels, each under its pose: below every
        // joint and inside the picture.
        let numbers = fig.texts(Role::FrameNumber);
        let panels = numbers.len();
        assert!((2..=8).contains(&panels), "{numbers:?}");
        assert_eq!(numbers[0], "frame 0");
        let lowest = dots(&fig, Role::Joint)
            .iter()
            .map(|p| p.1)
            .fold(f32::MIN, f32::max);
        // The lowest pixel any drawing (no text) reaches.
        let drawn_bottom = fig
            .shapes
            .iter()
            .map(|s| match s {
                Shape::Line { a, b, width, .. } => a.1.max(b.1) + width,
                Shape::Polyline { points, width, .. } => {
                    points.iter().map(|p| p.1).fold(f32::MIN, f32::max) + width
                }
                Shape::Dot { c, r, .. } => c.1 + r,
                Shape::Text { .. } => f32::MIN,
            })
            .fold(f32::MIN, f32::max);
        for s in &fig.shapes {
            if let Shape::Text {
                at,
                role: Role::FrameNumber,
                ..
            } = s
            {
                assert!(
                    at.1 > lowest && at.1 < 540.0,
                    "number at {at:?}, lowest joint {lowest}"
                );
            }
        }
        // Without labels: no numbers, no legend.
        let bare = still(&scene, &opts.clone().labels(false));
        assert_eq!(bare.count(Role::FrameNumber) + bare.count(Role::Legend), 0);
        // The numbers are what is drawn in the band under the poses.
        let mut bare = fig.clone();
        bare.shapes.retain(|s| s.role() != Role::FrameNumber);
        let band = |f: &Figure| {
            let img = crate::render::rasterize_image(f).unwrap_or_else(|e| panic!("{e}"));
            (drawn_bottom.ceil() as u32 + 1..540)
                .flat_map(|y| (0..960).map(move |x| (x, y)))
                .filter(|&(x, y)| img.pixel(x, y) != BACKGROUND)
                .count()
        };
        assert!(band(&fig) > 100, "numbers drawn: {} pixels", band(&fig));
        assert_eq!(band(&bare), 0);
    }

    #[test]
    fn the_legend_names_what_is_drawn_above_the_figures() {
        let walk = example_walk();
        let scene = Scene::new(walk.clone()).with_edited(walk);
        for layout in [Layout::Strip, Layout::Overlay] {
            let fig = still(&scene, &RenderOptions::default().layout(layout));
            assert_eq!(
                fig.texts(Role::Legend),
                ["original", "edited", "planted foot"],
                "{layout:?}"
            );
            // The legend sits above every bone.
            let legend_bottom = fig
                .text_anchors(Role::Legend)
                .iter()
                .map(|a| a.1)
                .fold(f32::MIN, f32::max);
            let top = fig
                .shapes
                .iter()
                .filter_map(|s| match s {
                    Shape::Line {
                        a,
                        b,
                        role: Role::Bone,
                        ..
                    } => Some(a.1.min(b.1)),
                    _ => None,
                })
                .fold(f32::MAX, f32::min);
            assert!(
                top > legend_bottom + 2.0,
                "{layout:?}: bones from y = {top}, legend to {legend_bottom}"
            );
        }
        // Named clips are named; a lone unnamed clip is not listed.
        let named = Scene::new(example_walk()).with_original_name("walk");
        let fig = still(&named, &RenderOptions::default());
        assert_eq!(fig.texts(Role::Legend), ["walk", "planted foot"]);
        let fig = still(
            &Scene::new(example_walk()),
            &RenderOptions::default().contacts(false),
        );
        assert!(fig.texts(Role::Legend).is_empty());
        // Too small a picture has no labels.
        let fig = still(&named, &RenderOptions::default().size(150, 90));
        assert_eq!(fig.count(Role::Legend) + fig.count(Role::FrameNumber), 0);
    }

    #[test]
    fn edits_are_coloured_over_the_ghost() {
        let walk = example_walk();
        let scene = Scene::new(walk.clone()).with_edited(walk);
        let fig = render_still(&scene, &RenderOptions::default().size(200, 100))
            .unwrap_or_else(|_| Figure::new(1, 1, BACKGROUND));
        let colors: Vec<Rgba> = fig
            .shapes
            .iter()
            .filter_map(|s| match s {
                Shape::Line {
                    color,
                    role: Role::Bone,
                    ..
                } => Some(*color),
                _ => None,
            })
            .collect();
        let ghost = colors.iter().filter(|c| **c == GHOST).count();
        let edit = colors.iter().filter(|c| **c == EDIT_COLORS[0]).count();
        assert!(ghost > 0 && ghost == edit, "ghost {ghost}, edit {edit}");
        // The ghost is drawn first (under) in each frame.
        assert_eq!(colors.first(), Some(&GHOST));
    }
}
