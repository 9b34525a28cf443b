//! `spacetime info CLIP.bvh [--json] [--humanoid MAP.json]`

use std::path::PathBuf;

use serde_json::json;
use spacetime::ik::{HumanoidLimitOptions, LimitSummary, humanoid_limits};
use spacetime::{
    ContactOptions, Foot, HumanoidMap, LimbId, detect_contacts_with_height, measure_height,
};

use super::output::read_clip;

/// Arguments of `spacetime info`.
#[derive(clap::Args)]
pub(crate) struct Args {
    /// The clip.
    input: PathBuf,
    /// Print JSON instead of text.
    #[arg(long)]
    json: bool,
    #[command(flatten)]
    humanoid: super::humanoid_arg::HumanoidArg,
    /// Print only the humanoid map, as an override file to edit and pass
    /// back with --humanoid (on info and every editing command).
    #[arg(long, conflicts_with = "json")]
    print_humanoid: bool,
}

pub(crate) fn run(args: Args) -> Result<(), String> {
    let clip = read_clip(&args.input)?;
    let (sk, motion) = (&clip.skeleton, &clip.motion);
    let map = match args.humanoid.map(sk)? {
        Some(m) => m,
        None => HumanoidMap::detect(sk),
    };
    if args.print_humanoid {
        println!("{}", map.names(sk).to_json_string());
        return Ok(());
    }
    let height = measure_height(sk, Some(motion));
    let contacts = if map.limb(LimbId::LeftLeg).is_some() && map.limb(LimbId::RightLeg).is_some() {
        Some(
            detect_contacts_with_height(sk, motion, &map, height.value, &ContactOptions::default())
                .map_err(|e| e.to_string())?,
        )
    } else {
        None
    };
    // The joint limits the editing commands apply (unless --no-limits).
    let limit_options = HumanoidLimitOptions::default();
    let limits = humanoid_limits(sk, motion, &map, &limit_options)
        .and_then(|ls| {
            ls.iter()
                .map(|l| LimitSummary::new(sk, Some(&map), l))
                .collect::<Result<Vec<_>, _>>()
        })
        .map_err(|e| format!("{}: joint limits: {e}", args.input.display()))?;
    let name = |i: usize| sk.joint(i).name.clone();
    if args.json {
        let limbs: serde_json::Map<String, serde_json::Value> = LimbId::ALL
            .iter()
            .map(|&id| {
                let v = map.limb(id).map_or(serde_json::Value::Null, |l| {
                    json!(l.joints().into_iter().map(name).collect::<Vec<_>>())
                });
                (id.name().to_string(), v)
            })
            .collect();
        let contacts_json = contacts.as_ref().map(|c| c.to_json(sk));
        let out = json!({
            "file": shown(&args.input),
            "joints": sk.joints().iter().map(|j| json!({
                "name": j.name,
                "parent": j.parent.map(name),
                "offset": j.offset.to_array(),
                "channels": j.channels.iter().map(|c| c.name()).collect::<Vec<_>>(),
                "end_site": j.end_site.map(|e| e.to_array()),
            })).collect::<Vec<_>>(),
            "frames": motion.len(),
            "frame_time": motion.frame_time(),
            "fps": motion.fps(),
            "duration_seconds": motion.duration(),
            "height": height.value,
            "height_source": height.source,
            "humanoid": {
                "pelvis": name(map.pelvis()),
                "spine": map.spine().iter().map(|&i| name(i)).collect::<Vec<_>>(),
                "neck": map.neck().map(name),
                "head": map.head().map(name),
                "left_clavicle": map.clavicle(LimbId::LeftArm).map(name),
                "right_clavicle": map.clavicle(LimbId::RightArm).map(name),
                "limbs": limbs,
                "missing": map.missing(),
                "rules": map.rules().iter().map(|r| json!({
                    "part": r.part, "joint": name(r.joint), "rule": r.rule,
                })).collect::<Vec<_>>(),
            },
            "contacts": contacts_json,
            "joint_limits": {
                "margin_degrees": limit_options.margin.to_degrees(),
                "straight_tolerance_degrees": limit_options.straight_tolerance.to_degrees(),
                "limits": limits,
            },
        });
        println!(
            "{}",
            serde_json::to_string_pretty(&out).map_err(|e| e.to_string())?
        );
        return Ok(());
    }
    println!("file:      {}", shown(&args.input));
    println!(
        "joints:    {} ({} channels per frame, {} End Sites)",
        sk.len(),
        sk.channel_count(),
        sk.joints().iter().filter(|j| j.end_site.is_some()).count()
    );
    println!(
        "frames:    {} at {:.4} fps (frame time {} s), duration {:.3} s",
        motion.len(),
        motion.fps(),
        motion.frame_time(),
        motion.duration()
    );
    println!(
        "height:    {:.4} units (from {})",
        height.value,
        height.source.in_words()
    );
    println!("pelvis:    {}", name(map.pelvis()));
    println!(
        "spine:     {}",
        map.spine()
            .iter()
            .map(|&i| name(i))
            .collect::<Vec<_>>()
            .join(" > ")
    );
    println!("neck:      {}", map.neck().map_or("(missing)".into(), name));
    println!("head:      {}", map.head().map_or("(missing)".into(), name));
    let clavicle = |id: LimbId| map.clavicle(id).map_or("(none)".into(), name);
    println!(
        "clavicles: {} (left), {} (right)",
        clavicle(LimbId::LeftArm),
        clavicle(LimbId::RightArm)
    );
    for id in LimbId::ALL {
        match map.limb(id) {
            Some(l) => println!(
                "{:<10} {}",
                format!("{}:", id.name()),
                l.joints()
                    .into_iter()
                    .map(name)
                    .collect::<Vec<_>>()
                    .join(" > ")
            ),
            None => println!("{:<10} (missing)", format!("{}:", id.name())),
        }
    }
    let missing = map.missing();
    if !missing.is_empty() {
        println!("missing:   {}", missing.join(", "));
    }
    println!("rules:     how each part was found");
    let width = map
        .rules()
        .iter()
        .map(|r| name(r.joint).chars().count())
        .max()
        .unwrap_or(0);
    for r in map.rules() {
        println!("  {:<20} {:<width$}  {}", r.part, name(r.joint), r.rule);
    }
    match &contacts {
        Some(c) => {
            for f in Foot::BOTH {
                let iv = &c.foot(f).foot;
                println!(
                    "{:<10} {} contacts: {}",
                    format!("{} foot:", f.name()),
                    iv.len(),
                    iv.iter()
                        .map(|r| format!("{}..{}", r.start, r.end))
                        .collect::<Vec<_>>()
                        .join(" ")
                );
                for p in &c.foot(f).points {
                    println!(
                        "  {:<5} ({}{}) {}",
                        p.kind.name(),
                        name(p.point.joint),
                        if p.point.offset_local == glam::DVec3::ZERO {
                            ""
                        } else {
                            " End Site"
                        },
                        p.intervals
                            .iter()
                            .map(|r| format!("{}..{}", r.start, r.end))
                            .collect::<Vec<_>>()
                            .join(" ")
                    );
                }
            }
        }
        None => println!("contacts:  not detected (a leg chain is missing)"),
    }
    println!(
        "limits:    {} joints (the clip's ranges widened by {:.0}°; edits apply them unless --no-limits)",
        limits.len(),
        limit_options.margin.to_degrees()
    );
    for l in &limits {
        println!("  {l}");
    }
    Ok(())
}

/// The input's name as shown: `-` is standard input.
fn shown(path: &std::path::Path) -> String {
    if path == std::path::Path::new("-") {
        "<standard input>".to_string()
    } else {
        path.display().to_string()
    }
}
