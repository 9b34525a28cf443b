//! `spacetime positions CLIP.bvh [--frames LIST] [--csv | --json]`

use std::io::Write;
use std::path::PathBuf;

use spacetime::{end_site_world, forward_kinematics_into};

use super::output::read_clip;
use spacetime::frames::parse_frame_list;

/// Arguments of `spacetime positions`.
#[derive(clap::Args)]
pub(crate) struct Args {
    /// The clip.
    input: PathBuf,
    /// Frames: comma-separated indices (negative from the end) and A..B ranges (B exclusive).
    #[arg(long, value_name = "LIST")]
    frames: Option<String>,
    /// CSV, one row per frame (the default): frame, time, then <name>.x, .y, .z per joint and End Site; fields quoted as RFC 4180 says.
    #[arg(long, conflicts_with = "json")]
    csv: bool,
    /// JSON: {"positions": {"<frame>": {"<joint>": [x, y, z]}}}, with the CSV's column names.
    #[arg(long)]
    json: bool,
    /// Leave out End Sites (named "<joint>_end"; "<joint>_end~2", "~3", …
    /// when a joint already has that name).
    #[arg(long)]
    no_end_sites: bool,
}

/// `field` as a CSV field (RFC 4180): in double quotes, its quotes
/// doubled, when it holds a comma, a quote, CR or LF; else as it is.
fn csv_field(field: &str) -> std::borrow::Cow<'_, str> {
    if field.contains([',', '"', '\r', '\n']) {
        format!("\"{}\"", field.replace('"', "\"\"")).into()
    } else {
        field.into()
    }
}

pub(crate) fn run(args: Args) -> Result<(), String> {
    let clip = read_clip(&args.input)?;
    let (sk, motion) = (&clip.skeleton, &clip.motion);
    let frames = match &args.frames {
        Some(spec) => parse_frame_list(spec, motion.len()).map_err(|e| format!("--frames: {e}"))?,
        None => (0..motion.len()).collect(),
    };
    let columns = sk.point_names(!args.no_end_sites);
    let stdout = std::io::stdout();
    let mut w = std::io::BufWriter::new(stdout.lock());
    let mut world = Vec::new();
    let io = |e: std::io::Error| e.to_string();
    if args.json {
        let mut positions = serde_json::Map::new();
        for &f in &frames {
            forward_kinematics_into(sk, motion.pose(f), motion.frame_translations(f), &mut world);
            let mut joints = serde_json::Map::new();
            for (name, i, end) in &columns {
                let p = if *end {
                    end_site_world(sk, &world, *i).unwrap_or(world[*i].position_world)
                } else {
                    world[*i].position_world
                };
                joints.insert(name.clone(), serde_json::json!(p.to_array()));
            }
            positions.insert(f.to_string(), serde_json::Value::Object(joints));
        }
        let out = serde_json::json!({ "positions": positions });
        serde_json::to_writer(&mut w, &out).map_err(|e| e.to_string())?;
        writeln!(w).map_err(io)?;
    } else {
        write!(w, "frame,time").map_err(io)?;
        for (name, _, _) in &columns {
            for axis in ["x", "y", "z"] {
                write!(w, ",{}", csv_field(&format!("{name}.{axis}"))).map_err(io)?;
            }
        }
        writeln!(w).map_err(io)?;
        for &f in &frames {
            forward_kinematics_into(sk, motion.pose(f), motion.frame_translations(f), &mut world);
            write!(w, "{f},{}", f as f64 * motion.frame_time()).map_err(io)?;
            for (_, i, end) in &columns {
                let p = if *end {
                    end_site_world(sk, &world, *i).unwrap_or(world[*i].position_world)
                } else {
                    world[*i].position_world
                };
                write!(w, ",{},{},{}", p.x, p.y, p.z).map_err(io)?;
            }
            writeln!(w).map_err(io)?;
        }
    }
    w.flush().map_err(io)
}

#[cfg(test)]
mod tests {
    use super::csv_field;

    #[test]
    fn csv_fields_are_quoted() {
        assert_eq!(csv_field("plain.x"), "plain.x");
        assert_eq!(csv_field("a,b.x"), "\"a,b.x\"");
        assert_eq!(csv_field("say \"hi\".x"), "\"say \"\"hi\"\".x\"");
    }
}
