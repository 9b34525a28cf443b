//! Scene + options → display lists ([`Figure`]s): stills and animation
//! frames.

use glam::{DVec2, DVec3};

use crate::contacts::{ContactOptions, Foot, detect_contacts_with_height};
use crate::fk::{end_site_world, forward_kinematics_into};
use crate::ik::HeightField;
use crate::render::camera::Camera;
use crate::render::{Figure, Layout, RenderOptions, Rgba, Role, Scene, Shape, View};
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
}

/// Everything computed once for a scene and a frame list.
struct Prepared {
    frames: Vec<usize>,
    /// `posed[c][k]`: clip `c` (original first) at `frames[k]`.
    posed: Vec<Vec<Posed>>,
    styles: Vec<Style>,
    camera: Camera,
    view: View,
    ground: Terrain,
    has_terrain: bool,
    height: f64,
    /// Mean root depth along the camera's forward axis.
    depth: f64,
    /// XZ bounding box of the drawn roots (for top/perspective grids).
    xz_lo: DVec2,
    xz_hi: DVec2,
}

fn pose_clip(clip: &Clip, frames: &[usize], contacts: Option<&crate::Contacts>) -> Vec<Posed> {
    let (sk, m) = (&clip.skeleton, &clip.motion);
    let h = character_height(sk, Some(m)).max(1e-12);
    // A still root's link to the child that carries the walk is travel,
    // not a bone (Bandai's joint_Root at the origin under a walking Hips).
    let travel = travel_links(sk, m, h);
    let carrier = TravelJoint::detect(sk, m, h).joint();
    let detached_root = detached_root(sk, &travel);
    let mut world = Vec::new();
    frames
        .iter()
        .map(|&f| {
            forward_kinematics_into(sk, m.pose(f), m.frame_translations(f), &mut world);
            let mut bones = Vec::new();
            let mut joints = Vec::new();
            for i in 0..sk.len() {
                let p = world[i].position_world;
                if i > 0 || !detached_root {
                    joints.push(p);
                }
                if let Some(parent) = sk.parent(i).filter(|_| !travel[i]) {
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
            if let Some(c) = contacts {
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
                root: world[carrier].position_world,
            }
        })
        .collect()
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

fn prepare(scene: &Scene, options: &RenderOptions, animation: bool) -> Result<Prepared, Error> {
    options.validate()?;
    let len = scene.frames();
    let (frames, _) = options.resolve_frames(len, scene.original.motion.fps(), animation)?;
    let mut clips: Vec<(&Clip, Style, bool)> = Vec::new();
    if scene.edited.is_empty() {
        clips.push((
            &scene.original,
            Style {
                color: SOLO,
                width: 2.0,
            },
            true,
        ));
    } else {
        clips.push((
            &scene.original,
            Style {
                color: GHOST,
                width: 1.2,
            },
            false,
        ));
        for (i, c) in scene.edited.iter().enumerate() {
            clips.push((
                c,
                Style {
                    color: EDIT_COLORS[i % EDIT_COLORS.len()],
                    width: 2.0,
                },
                true,
            ));
        }
    }
    let mut posed = Vec::new();
    let mut styles = Vec::new();
    for (clip, style, marks) in clips {
        let contacts = if marks && options.contacts {
            let (sk, m) = (&clip.skeleton, &clip.motion);
            let map = HumanoidMap::detect(sk);
            let h = character_height(sk, Some(m));
            // A rig without two legs has no contacts to mark.
            detect_contacts_with_height(sk, m, &map, h, &ContactOptions::default()).ok()
        } else {
            None
        };
        posed.push(pose_clip(clip, &frames, contacts.as_ref()));
        styles.push(style);
    }
    let height = character_height(&scene.original.skeleton, Some(&scene.original.motion));
    let (ground, has_terrain) = match &scene.terrain {
        Some(t) => (t.clone(), true),
        None => (Terrain::flat(floor_height(&scene.original)), false),
    };
    let mut lo = DVec3::splat(f64::INFINITY);
    let mut hi = DVec3::splat(f64::NEG_INFINITY);
    for p in posed.iter().flatten() {
        for &j in &p.joints {
            lo = lo.min(j);
            hi = hi.max(j);
        }
        let g = DVec3::new(p.root.x, ground.height(p.root.x, p.root.z), p.root.z);
        lo = lo.min(g);
        hi = hi.max(g);
    }
    let roots = &posed[0];
    let travel = match (roots.first(), roots.last()) {
        (Some(a), Some(b)) => b.root - a.root,
        _ => DVec3::ZERO,
    };
    let camera = Camera::new(options.view, lo, hi, travel);
    let depth = roots
        .iter()
        .map(|p| p.root.dot(camera.forward))
        .sum::<f64>()
        / roots.len() as f64;
    Ok(Prepared {
        frames,
        posed,
        styles,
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

/// A transform fitting `lo..hi` into the pixel rectangle `(x, y, w, h)`
/// with a margin, at most at scale `s_max`.
fn fit(lo: DVec2, hi: DVec2, rect: (f64, f64, f64, f64), s_max: f64) -> Xf {
    let (x, y, w, h) = rect;
    let ext = (hi - lo).max(DVec2::splat(1e-9));
    let s = (0.9 * w / ext.x).min(0.86 * h / ext.y).min(s_max);
    let c = 0.5 * (lo + hi);
    Xf {
        cu: c.x,
        cv: c.y,
        s,
        x0: x + 0.5 * w,
        y0: y + 0.5 * h,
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

/// The ground (profile line, or grid for top/perspective views) and the
/// doorways whose posts fall in the window `u_lo..u_hi`.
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
                let w = u * cam.right + p.depth * cam.forward;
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
        let ext = (hi - lo).max_element().max(1e-9);
        let step = nice_step(ext / 10.0);
        let sample = |x: f64, z: f64| {
            cam.project(DVec3::new(x, p.ground.height(x, z), z))
                .map(|uv| xf.px(uv))
        };
        let n = 48;
        let mut x = (lo.x / step).floor() * step;
        while x <= hi.x + 1e-9 * ext {
            let pts: Option<Vec<_>> = (0..=n)
                .map(|i| sample(x, lo.y + (hi.y - lo.y) * i as f64 / n as f64))
                .collect();
            push_grid(fig, pts, lw);
            x += step;
        }
        let mut z = (lo.y / step).floor() * step;
        while z <= hi.y + 1e-9 * ext {
            let pts: Option<Vec<_>> = (0..=n)
                .map(|i| sample(lo.x + (hi.x - lo.x) * i as f64 / n as f64, z))
                .collect();
            push_grid(fig, pts, lw);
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

fn push_grid(fig: &mut Figure, pts: Option<Vec<(f32, f32)>>, lw: f32) {
    if let Some(points) = pts {
        fig.shapes.push(Shape::Polyline {
            points,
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

/// Draws frame `k` of every clip, then the contact and target marks.
fn draw_frame(
    fig: &mut Figure,
    scene: &Scene,
    p: &Prepared,
    xf: &Xf,
    k: usize,
    lw: f32,
    only_frame: bool,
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
    let frame = p.frames[k];
    for t in &scene.targets {
        if only_frame && t.frame != frame {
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

/// A still (filmstrip) of `scene`: the chosen frames side by side or
/// overlaid along the path, the original ghosted under the edits, the
/// ground or terrain, doorways, planted feet and targets.
///
/// # Errors
/// An argument error ([`Error::is_argument`]) for a bad size or frame selection, or a
/// scene whose clips have no frames.
pub fn render_still(scene: &Scene, options: &RenderOptions) -> Result<Figure, Error> {
    let p = prepare(scene, options, false)?;
    let (w, h) = (f64::from(options.width), f64::from(options.height));
    let mut fig = Figure::new(options.width, options.height, BACKGROUND);
    let boxes: Vec<Option<(DVec2, DVec2)>> =
        (0..p.frames.len()).map(|k| frame_box(&p, k)).collect();
    let mut lo = DVec2::splat(f64::INFINITY);
    let mut hi = DVec2::splat(f64::NEG_INFINITY);
    for (a, b) in boxes.iter().flatten() {
        lo = lo.min(*a);
        hi = hi.max(*b);
    }
    if !(lo.x.is_finite() && hi.x.is_finite()) {
        return Ok(fig);
    }
    let layout = match options.layout {
        Layout::Auto => {
            let first = boxes.first().copied().flatten();
            let last = boxes.last().copied().flatten();
            let travel = match (first, last) {
                (Some(a), Some(b)) => (0.5 * (b.0 + b.1) - 0.5 * (a.0 + a.1)).x.abs(),
                _ => 0.0,
            };
            let fig_h = (hi.y - lo.y).max(1e-12);
            if p.frames.len() > 1 && travel >= 0.5 * fig_h * (p.frames.len() as f64 / 8.0).max(1.0)
            {
                Layout::Overlay
            } else {
                Layout::Strip
            }
        }
        l => l,
    };
    if layout == Layout::Overlay || p.frames.len() == 1 {
        for q in setting_points(scene, &p) {
            lo = lo.min(q);
            hi = hi.max(q);
        }
        let xf = fit(lo, hi, (0.0, 0.0, w, h), f64::INFINITY);
        let lw = line_width(&p, &xf);
        draw_setting(&mut fig, scene, &p, &xf, (xf.u_at(0.0), xf.u_at(w)), lw);
        for k in 0..p.frames.len() {
            draw_frame(&mut fig, scene, &p, &xf, k, lw, false);
        }
    } else {
        let n = p.frames.len() as f64;
        let pw = w / n;
        let max_w = boxes
            .iter()
            .flatten()
            .map(|(a, b)| b.x - a.x)
            .fold(1e-9, f64::max);
        let s = (0.9 * pw / max_w).min(0.86 * h / (hi.y - lo.y).max(1e-9));
        for (k, b) in boxes.iter().enumerate() {
            let Some((a, b)) = b else { continue };
            let xf = Xf {
                cu: 0.5 * (a.x + b.x),
                cv: 0.5 * (lo.y + hi.y),
                s,
                x0: (k as f64 + 0.5) * pw,
                y0: 0.5 * h,
            };
            let lw = line_width(&p, &xf);
            let x_lo = k as f64 * pw;
            draw_setting(
                &mut fig,
                scene,
                &p,
                &xf,
                (xf.u_at(x_lo + 0.02 * pw), xf.u_at(x_lo + 0.98 * pw)),
                lw,
            );
            draw_frame(&mut fig, scene, &p, &xf, k, lw, true);
        }
    }
    Ok(fig)
}

/// The frames of an animation of `scene` (one [`Figure`] per frame, all
/// in one fixed camera framing) and the delay between them in seconds
/// (the clip's frame time times the subsampling step).
///
/// # Errors
/// As [`render_still`].
pub fn render_animation(
    scene: &Scene,
    options: &RenderOptions,
) -> Result<(Vec<Figure>, f64), Error> {
    let p = prepare(scene, options, true)?;
    let len = scene.frames();
    let (_, step) = options.resolve_frames(len, scene.original.motion.fps(), true)?;
    let (w, h) = (f64::from(options.width), f64::from(options.height));
    let mut lo = DVec2::splat(f64::INFINITY);
    let mut hi = DVec2::splat(f64::NEG_INFINITY);
    for (a, b) in (0..p.frames.len()).filter_map(|k| frame_box(&p, k)) {
        lo = lo.min(a);
        hi = hi.max(b);
    }
    if lo.x.is_finite() && hi.x.is_finite() {
        for q in setting_points(scene, &p) {
            lo = lo.min(q);
            hi = hi.max(q);
        }
    }
    let figures = if lo.x.is_finite() && hi.x.is_finite() {
        let xf = fit(lo, hi, (0.0, 0.0, w, h), f64::INFINITY);
        let lw = line_width(&p, &xf);
        let mut setting = Figure::new(options.width, options.height, BACKGROUND);
        draw_setting(&mut setting, scene, &p, &xf, (xf.u_at(0.0), xf.u_at(w)), lw);
        (0..p.frames.len())
            .map(|k| {
                let mut fig = setting.clone();
                draw_frame(&mut fig, scene, &p, &xf, k, lw, false);
                fig
            })
            .collect()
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
