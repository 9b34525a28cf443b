//! `--humanoid MAP.json`: the humanoid-map override file every command
//! that finds a humanoid's parts accepts.

use std::path::{Path, PathBuf};

use spacetime::{HumanoidMap, HumanoidNames, Skeleton};

/// The `--humanoid` option, flattened into each command's arguments.
#[derive(clap::Args, Clone, Debug, Default)]
pub(crate) struct HumanoidArg {
    /// A humanoid-map override file (JSON: `pelvis`, `spine`, `neck`,
    /// `head`, `left_clavicle`, `right_clavicle`, `left_arm`, `right_arm`,
    /// `left_leg`, `right_leg`) for rigs whose joint names detection
    /// misses; parts it does not name are detected. `spacetime info
    /// IN.bvh --print-humanoid` writes the detected map in this format.
    #[arg(long, value_name = "MAP.json")]
    pub(crate) humanoid: Option<PathBuf>,
}

impl HumanoidArg {
    /// The override names, when a file is given.
    pub(crate) fn names(&self) -> Result<Option<HumanoidNames>, String> {
        self.humanoid.as_deref().map(read_names).transpose()
    }

    /// The map of `skeleton` with the file's overrides, when a file is
    /// given.
    pub(crate) fn map(&self, skeleton: &Skeleton) -> Result<Option<HumanoidMap>, String> {
        let (Some(path), Some(names)) = (&self.humanoid, self.names()?) else {
            return Ok(None);
        };
        HumanoidMap::detect_with(skeleton, &names)
            .map(Some)
            .map_err(|e| format!("{}: {e}", path.display()))
    }
}

/// Reads an override file; errors name the file (and the line and
/// column of a JSON error).
pub(crate) fn read_names(path: &Path) -> Result<HumanoidNames, String> {
    let text = std::fs::read_to_string(path).map_err(|e| format!("{}: {e}", path.display()))?;
    HumanoidNames::from_json_str(&text).map_err(|e| match e {
        spacetime::Error::Parse {
            line, column, what, ..
        } => format!("{}:{line}:{column}: {what}", path.display()),
        other => format!("{}: {other}", path.display()),
    })
}
