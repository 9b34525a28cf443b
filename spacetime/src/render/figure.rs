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
    /// Text: plot labels and titles.
    Label,
    /// A frame number under a pose.
    FrameNumber,
    /// The legend: its swatches and their names.
    Legend,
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
            Role::FrameNumber => "frame-number",
            Role::Legend => "legend",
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
    /// A line of text in DejaVu Sans (the raster backend fills the glyph
    /// outlines of an embedded copy; SVG writes a `<text>` element naming
    /// the family).
    Text {
        /// The anchor point on the baseline `(x, y)`, pixels: the start,
        /// middle or end of the text as `anchor` says.
        at: (f32, f32),
        /// The text.
        text: String,
        /// Cap height (the height of a capital letter), pixels.
        size: f32,
        /// Colour.
        color: Rgba,
        /// Which point of the text `at` is.
        anchor: Anchor,
        /// What it stands for: [`Role::Label`], [`Role::FrameNumber`] or
        /// [`Role::Legend`].
        role: Role,
    },
}

/// Where a [`Shape::Text`] sits relative to its anchor point.
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq, Hash)]
pub enum Anchor {
    /// The anchor is the start of the baseline (left-aligned text).
    #[default]
    Start,
    /// The anchor is the middle of the baseline (centred text).
    Middle,
    /// The anchor is the end of the baseline (right-aligned text).
    End,
}

impl Anchor {
    /// The SVG `text-anchor` value.
    #[must_use]
    pub fn name(self) -> &'static str {
        match self {
            Anchor::Start => "start",
            Anchor::Middle => "middle",
            Anchor::End => "end",
        }
    }

    /// The fraction of the text's width left of the anchor: 0, ½ or 1.
    #[must_use]
    pub fn fraction(self) -> f32 {
        match self {
            Anchor::Start => 0.0,
            Anchor::Middle => 0.5,
            Anchor::End => 1.0,
        }
    }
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
        self.shapes.iter().filter(|s| s.role() == role).count()
    }

    /// The strings of the text shapes of `role`, in drawing order.
    #[must_use]
    pub fn texts(&self, role: Role) -> Vec<&str> {
        self.shapes
            .iter()
            .filter_map(|s| match s {
                Shape::Text { text, role: r, .. } if *r == role => Some(text.as_str()),
                _ => None,
            })
            .collect()
    }

    /// The anchor points `(x, y)` of the texts with `role`, in drawing
    /// order.
    #[must_use]
    pub fn text_anchors(&self, role: Role) -> Vec<(f32, f32)> {
        self.shapes
            .iter()
            .filter_map(|s| match s {
                Shape::Text { at, role: r, .. } if *r == role => Some(*at),
                _ => None,
            })
            .collect()
    }
}

impl Shape {
    /// What the shape stands for.
    #[must_use]
    pub fn role(&self) -> Role {
        match self {
            Shape::Line { role, .. }
            | Shape::Polyline { role, .. }
            | Shape::Dot { role, .. }
            | Shape::Text { role, .. } => *role,
        }
    }
}
