//! A resolution-independent display list: what the backends draw.

/// An sRGB colour with straight (not premultiplied) alpha.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Hash)]
pub struct Rgba {
    /// Red, 0–255.
    pub r: u8,
    /// Green, 0–255.
    pub g: u8,
    /// Blue, 0–255.
    pub b: u8,
    /// Alpha, 0 (transparent) to 255 (opaque).
    pub a: u8,
}

impl Rgba {
    /// An opaque colour.
    #[must_use]
    pub const fn rgb(r: u8, g: u8, b: u8) -> Self {
        Self { r, g, b, a: 255 }
    }

    /// `#rrggbb`, for SVG.
    #[must_use]
    pub fn to_hex(self) -> String {
        format!("#{:02x}{:02x}{:02x}", self.r, self.g, self.b)
    }
}

/// What a shape stands for; SVG writes it as the element's `class`, so a
/// reader can count bones or find the contact marks.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Hash)]
pub enum Role {
    /// A bone of a clip: parent to child joint, or joint to End Site.
    Bone,
    /// A joint dot.
    Joint,
    /// A planted foot (contact mark).
    Contact,
    /// A constraint target mark.
    Target,
    /// The ground line, terrain profile or grid.
    Ground,
    /// A doorway (posts and lintel).
    Doorway,
    /// Plot axes, grid lines and tick marks.
    Axis,
    /// A plotted data series.
    Series,
    /// Text.
    Label,
}

impl Role {
    /// The SVG class name.
    #[must_use]
    pub fn name(self) -> &'static str {
        match self {
            Role::Bone => "bone",
            Role::Joint => "joint",
            Role::Contact => "contact",
            Role::Target => "target",
            Role::Ground => "ground",
            Role::Doorway => "doorway",
            Role::Axis => "axis",
            Role::Series => "series",
            Role::Label => "label",
        }
    }
}

/// One shape in image coordinates (pixels, x right, y down).
#[derive(Clone, Debug, PartialEq)]
pub enum Shape {
    /// A straight line with round caps.
    Line {
        /// Start `(x, y)`, pixels.
        a: (f32, f32),
        /// End `(x, y)`, pixels.
        b: (f32, f32),
        /// Stroke colour.
        color: Rgba,
        /// Stroke width, pixels.
        width: f32,
        /// Dash length (pixels), `None` for a solid line.
        dash: Option<f32>,
        /// What it stands for.
        role: Role,
    },
    /// An open polyline.
    Polyline {
        /// The points, pixels.
        points: Vec<(f32, f32)>,
        /// Stroke colour.
        color: Rgba,
        /// Stroke width, pixels.
        width: f32,
        /// Dash length (pixels), `None` for a solid line.
        dash: Option<f32>,
        /// What it stands for.
        role: Role,
    },
    /// A filled disc.
    Dot {
        /// Centre, pixels.
        c: (f32, f32),
        /// Radius, pixels.
        r: f32,
        /// Fill colour.
        color: Rgba,
        /// What it stands for.
        role: Role,
    },
    /// A line of text (ASCII; the raster backend draws it with a small
    /// built-in bitmap font).
    Text {
        /// Anchor `(x, y)`: the left end of the baseline, pixels.
        at: (f32, f32),
        /// The text.
        text: String,
        /// Glyph height, pixels.
        size: f32,
        /// Colour.
        color: Rgba,
    },
}

/// A picture: a background and shapes drawn in order.
#[derive(Clone, Debug, PartialEq)]
pub struct Figure {
    /// Width, pixels.
    pub width: u32,
    /// Height, pixels.
    pub height: u32,
    /// Background colour.
    pub background: Rgba,
    /// The shapes, back to front.
    pub shapes: Vec<Shape>,
}

impl Figure {
    /// An empty figure.
    #[must_use]
    pub fn new(width: u32, height: u32, background: Rgba) -> Self {
        Self {
            width,
            height,
            background,
            shapes: Vec::new(),
        }
    }

    /// The number of shapes of `role`.
    #[must_use]
    pub fn count(&self, role: Role) -> usize {
        self.shapes
            .iter()
            .filter(|s| match s {
                Shape::Line { role: r, .. }
                | Shape::Polyline { role: r, .. }
                | Shape::Dot { role: r, .. } => *r == role,
                Shape::Text { .. } => role == Role::Label,
            })
            .count()
    }
}
