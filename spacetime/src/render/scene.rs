//! What is drawn: clips (an original and its edits), terrain, doorways
//! and constraint targets.

use glam::DVec3;
use serde_json::Value;

use crate::{Clip, Error, Terrain};

/// A doorway: a gap on the ground from `(x0, z0)` to `(x1, z1)` (world
/// XZ) under a lintel `height` above the ground there.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Doorway {
    /// One post's X, world units.
    pub x0: f64,
    /// One post's Z, world units.
    pub z0: f64,
    /// The other post's X, world units.
    pub x1: f64,
    /// The other post's Z, world units.
    pub z1: f64,
    /// The lintel's height above the ground, world units.
    pub height: f64,
}

/// A constraint target: a world position that some body point should
/// reach at a frame.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Target {
    /// The frame.
    pub frame: usize,
    /// The target position, world units.
    pub position_world: DVec3,
}

/// The clips to draw and their setting.
///
/// The first clip is the original: when edited clips follow it, it is
/// drawn ghosted (light grey, thinner) under them, each edited clip in
/// its own colour. Foot contacts are detected on each edited clip (on the
/// original when it is alone) and planted feet are marked. The legend
/// names the clips: "original" and "edited" (numbered when there are
/// several) unless named ([`Scene::with_original_name`],
/// [`Scene::with_edited_named`]); a lone unnamed clip is not listed.
#[derive(Clone, Debug)]
pub struct Scene {
    pub(crate) original: Clip,
    pub(crate) edited: Vec<Clip>,
    pub(crate) original_name: Option<String>,
    pub(crate) edited_names: Vec<Option<String>>,
    pub(crate) terrain: Option<Terrain>,
    pub(crate) doorways: Vec<Doorway>,
    pub(crate) targets: Vec<Target>,
}

impl Scene {
    /// A scene of one clip on flat ground.
    #[must_use]
    pub fn new(original: Clip) -> Self {
        Self {
            original,
            edited: Vec::new(),
            original_name: None,
            edited_names: Vec::new(),
            terrain: None,
            doorways: Vec::new(),
            targets: Vec::new(),
        }
    }

    /// Adds an edited version of the original.
    #[must_use]
    pub fn with_edited(mut self, clip: Clip) -> Self {
        self.edited.push(clip);
        self.edited_names.push(None);
        self
    }

    /// Adds an edited version of the original, named `name` in the
    /// legend.
    #[must_use]
    pub fn with_edited_named(mut self, clip: Clip, name: impl Into<String>) -> Self {
        self.edited.push(clip);
        self.edited_names.push(Some(name.into()));
        self
    }

    /// Names the original clip in the legend.
    #[must_use]
    pub fn with_original_name(mut self, name: impl Into<String>) -> Self {
        self.original_name = Some(name.into());
        self
    }

    /// The legend's names: the original's (`None` for a lone unnamed
    /// clip, which is not listed), then each edited clip's.
    #[must_use]
    pub fn legend_names(&self) -> (Option<String>, Vec<String>) {
        let original = match (&self.original_name, self.edited.is_empty()) {
            (Some(n), _) => Some(n.clone()),
            (None, true) => None,
            (None, false) => Some("original".to_owned()),
        };
        let several = self.edited.len() > 1;
        let edited = self
            .edited_names
            .iter()
            .enumerate()
            .map(|(i, n)| match n {
                Some(n) => n.clone(),
                None if several => format!("edited {}", i + 1),
                None => "edited".to_owned(),
            })
            .collect();
        (original, edited)
    }

    /// Sets the terrain (instead of the flat ground found from the clip).
    #[must_use]
    pub fn with_terrain(mut self, terrain: Terrain) -> Self {
        self.terrain = Some(terrain);
        self
    }

    /// Adds a doorway.
    #[must_use]
    pub fn with_doorway(mut self, doorway: Doorway) -> Self {
        self.doorways.push(doorway);
        self
    }

    /// Adds a constraint target.
    #[must_use]
    pub fn with_target(mut self, target: Target) -> Self {
        self.targets.push(target);
        self
    }

    /// The original clip.
    #[must_use]
    pub fn original(&self) -> &Clip {
        &self.original
    }

    /// The edited clips.
    #[must_use]
    pub fn edited(&self) -> &[Clip] {
        &self.edited
    }

    /// The number of frames every clip has (the shortest clip's length).
    #[must_use]
    pub fn frames(&self) -> usize {
        self.edited
            .iter()
            .map(|c| c.motion.len())
            .fold(self.original.motion.len(), usize::min)
    }

    /// Reads the setting from scene JSON and adds it: `{"terrain": {"x0",
    /// "z0", "spacing", "nx", "nz", "heights"}, "doorways": [{"x0", "z0",
    /// "x1", "z1", "height"}], "targets": [{"frame", "position": [x, y,
    /// z]}]}`, every key optional. `file` names the source in errors.
    ///
    /// # Errors
    /// [`Error::Parse`] for malformed JSON, an argument error ([`Error::is_argument`]) for
    /// a missing or bad field (naming it) or a bad terrain grid.
    pub fn with_setting_json(mut self, json: &str, file: &str) -> Result<Self, Error> {
        let v: Value = serde_json::from_str(json).map_err(|e| Error::Parse {
            file: file.to_owned(),
            line: e.line(),
            column: e.column(),
            what: e.to_string(),
        })?;
        let bad = |what: String| Error::InFile {
            file: file.to_string(),
            what,
        };
        if !v.is_object() {
            return Err(bad("the scene is not a JSON object".into()));
        }
        if let Some(t) = v.get("terrain") {
            let num = |k: &str| {
                t.get(k)
                    .and_then(Value::as_f64)
                    .ok_or_else(|| bad(format!("terrain.{k} is missing or not a number")))
            };
            let count = |k: &str| {
                t.get(k)
                    .and_then(Value::as_u64)
                    .and_then(|n| usize::try_from(n).ok())
                    .ok_or_else(|| bad(format!("terrain.{k} is missing or not a count")))
            };
            let heights = t
                .get("heights")
                .and_then(Value::as_array)
                .ok_or_else(|| bad("terrain.heights is missing or not an array".into()))?
                .iter()
                .enumerate()
                .map(|(i, h)| {
                    h.as_f64()
                        .ok_or_else(|| bad(format!("terrain.heights[{i}] is not a number")))
                })
                .collect::<Result<Vec<f64>, Error>>()?;
            let terrain = Terrain::new(
                num("x0")?,
                num("z0")?,
                num("spacing")?,
                count("nx")?,
                count("nz")?,
                heights,
            )
            .map_err(|e| bad(e.to_string()))?;
            self.terrain = Some(terrain);
        }
        if let Some(d) = v.get("doorways") {
            let list = d
                .as_array()
                .ok_or_else(|| bad("doorways is not an array".into()))?;
            for (i, d) in list.iter().enumerate() {
                let num = |k: &str| {
                    d.get(k)
                        .and_then(Value::as_f64)
                        .filter(|x| x.is_finite())
                        .ok_or_else(|| bad(format!("doorways[{i}].{k} is missing or not a number")))
                };
                let door = Doorway {
                    x0: num("x0")?,
                    z0: num("z0")?,
                    x1: num("x1")?,
                    z1: num("z1")?,
                    height: num("height")?,
                };
                if door.height <= 0.0 {
                    return Err(bad(format!("doorways[{i}].height is not positive")));
                }
                self.doorways.push(door);
            }
        }
        if let Some(ts) = v.get("targets") {
            let list = ts
                .as_array()
                .ok_or_else(|| bad("targets is not an array".into()))?;
            for (i, t) in list.iter().enumerate() {
                let frame = t
                    .get("frame")
                    .and_then(Value::as_u64)
                    .and_then(|n| usize::try_from(n).ok())
                    .ok_or_else(|| bad(format!("targets[{i}].frame is missing or not a frame")))?;
                let p = t
                    .get("position")
                    .and_then(Value::as_array)
                    .filter(|a| a.len() == 3)
                    .and_then(|a| {
                        let c: Option<Vec<f64>> = a.iter().map(Value::as_f64).collect();
                        c
                    })
                    .filter(|c| c.iter().all(|x| x.is_finite()))
                    .ok_or_else(|| bad(format!("targets[{i}].position is not [x, y, z]")))?;
                self.targets.push(Target {
                    frame,
                    position_world: DVec3::new(p[0], p[1], p[2]),
                });
            }
        }
        Ok(self)
    }
}
