//! `mca hexapod info`: the hexapod's geometry, its reach, and whether the MCA's workspace fits
//! in it.

use std::path::Path;

use mca_hexapod::workspace::{self, Dof};
use mca_hexapod::Hexapod;

use crate::common::{load_config, CliResult};
use crate::plot;

/// The tilt map's grid step, m.
const CELL_M: f64 = 0.025;
/// The largest tilt the map looks for, deg.
const TILT_CAP_DEG: f64 = 60.0;

/// Whether a limit lies inside a degree of freedom's reach alone (`(neg, pos)`, both
/// positive), as a note.
fn fits(b: mca_model::Bound, (neg, pos): (f64, f64), scale: f64) -> String {
    if -b.min <= neg + 1e-12 && b.max <= pos + 1e-12 {
        String::new()
    } else {
        format!(
            ", beyond the reach alone -{:.2} .. +{:.2}: nmpc.leg_limits holds the legs",
            neg * scale,
            pos * scale
        )
    }
}

pub fn info(config: Option<&Path>, out: &Path) -> CliResult<()> {
    let cfg = load_config(config)?;
    let hex = Hexapod::new(&cfg.hexapod).map_err(|e| e.to_string())?;
    let h = &cfg.hexapod;
    let deg = 180.0 / std::f64::consts::PI;
    println!(
        "base        6 joints on a {} m circle, pairs at 0/120/240 deg +- {} deg",
        h.base_radius_m, h.base_half_angle_deg
    );
    println!(
        "platform    6 joints on a {} m circle, pairs at 60/180/300 deg +- {} deg",
        h.platform_radius_m, h.platform_half_angle_deg
    );
    println!(
        "neutral     height {} m (joint plane to joint plane), head {} m above the upper joint plane",
        h.neutral_height_m, h.head_height_m
    );
    println!(
        "legs        neutral {:.4} m, stroke {} m: {:.4} .. {:.4} m, at most {} m/s and {} m/s^2",
        hex.neutral_leg,
        h.stroke_m,
        hex.leg_min,
        hex.leg_max,
        h.leg_velocity_max_mps,
        h.leg_acceleration_max_mps2
    );
    println!("joints      leg  base (x, y) m          platform (x, y) m");
    for i in 0..6 {
        let (b, a) = (hex.base[i], hex.platform[i]);
        println!(
            "            {}    ({:+.4}, {:+.4})      ({:+.4}, {:+.4})",
            i + 1,
            b.x,
            b.y,
            a.x,
            a.y
        );
    }
    let l = cfg.limits();
    let radius = l.displacement_radius;
    let tilt_limit = [
        l.theta_long.min,
        l.theta_long.max,
        l.theta_lat.min,
        l.theta_lat.max,
    ]
    .iter()
    .fold(0.0f64, |m, v| m.max(v.abs()))
        * deg;
    println!("reach       one degree of freedom alone, the others neutral (about the head):");
    let mut reach = [(0.0, 0.0); 6];
    for (k, dof) in Dof::ALL.into_iter().enumerate() {
        let (neg, pos) = workspace::single_axis_reach(&hex, dof);
        reach[k] = (neg, pos);
        let (scale, unit) = if dof.is_rotation() {
            (deg, "deg")
        } else {
            (1.0, "m")
        };
        let mca = match dof {
            Dof::Surge | Dof::Sway => format!("   (MCA: {radius} m circle)"),
            Dof::Pitch => format!(
                "   (MCA: theta_long {:.1} .. {:.1} deg)",
                l.theta_long.min * deg,
                l.theta_long.max * deg
            ),
            Dof::Roll => format!(
                "   (MCA: theta_lat {:.1} .. {:.1} deg)",
                l.theta_lat.min * deg,
                l.theta_lat.max * deg
            ),
            Dof::Heave | Dof::Yaw if cfg.platform.dof != 6 => {
                "   (not cued: platform.dof = 4)".to_owned()
            }
            Dof::Heave => format!(
                "   (MCA: s_vert {:.2} .. {:.2} m{})",
                l.s_vert.min,
                l.s_vert.max,
                fits(l.s_vert, workspace::single_axis_reach(&hex, dof), 1.0)
            ),
            Dof::Yaw => format!(
                "   (MCA: psi {:.1} .. {:.1} deg{})",
                l.psi.min * deg,
                l.psi.max * deg,
                fits(l.psi, workspace::single_axis_reach(&hex, dof), deg)
            ),
        };
        println!(
            "            {:<6} -{:.4} .. +{:.4} {unit}{mca}",
            dof.name(),
            neg * scale,
            pos * scale
        );
    }
    if cfg.platform.dof == 6 {
        println!(
            "six dof     the MCA's six limits together are more than the legs give: nmpc.leg_limits {} (the NMPC {} inside the legs over the whole pose)",
            if cfg.nmpc.leg_limits { "on" } else { "off" },
            if cfg.nmpc.leg_limits { "plans" } else { "does not plan" }
        );
    }
    // the tilt reachable at each surge/sway offset
    let ext = reach[0]
        .0
        .max(reach[0].1)
        .max(reach[1].0)
        .max(reach[1].1)
        .max(radius)
        * 1.05;
    let n = (ext / CELL_M).ceil() as i64;
    let mut grid = Vec::new();
    for i in -n..=n {
        for j in -n..=n {
            let (x, y) = (i as f64 * CELL_M, j as f64 * CELL_M);
            let t = workspace::tilt_reach(&hex, x, y, TILT_CAP_DEG.to_radians()).map(|t| t * deg);
            grid.push((x, y, t));
        }
    }
    let inside: Vec<&(f64, f64, Option<f64>)> = grid
        .iter()
        .filter(|g| g.0.hypot(g.1) <= radius + 1e-9)
        .collect();
    let centre =
        workspace::tilt_reach(&hex, 0.0, 0.0, TILT_CAP_DEG.to_radians()).unwrap_or(0.0) * deg;
    let unreachable = inside.iter().filter(|g| g.2.is_none()).count();
    let short = inside
        .iter()
        .filter(|g| g.2.is_none_or(|t| t < tilt_limit))
        .count();
    let worst = inside
        .iter()
        .filter_map(|g| g.2.map(|t| (t, g.0, g.1)))
        .fold(
            (f64::INFINITY, 0.0, 0.0),
            |m, v| if v.0 < m.0 { v } else { m },
        );
    // the largest radius up to which every offset holds a tilt of `t` deg
    let holds_within = |t: f64| {
        grid.iter()
            .filter(|g| g.2.is_none_or(|r| r < t))
            .map(|g| g.0.hypot(g.1))
            .fold(f64::INFINITY, f64::min)
            - CELL_M
    };
    println!(
        "tilt        pitch and roll together, largest |angle| reachable at each surge/sway offset of the head (grid {CELL_M} m, cap {TILT_CAP_DEG} deg):"
    );
    println!("            at the centre {centre:.2} deg");
    println!(
        "            inside the MCA's {radius} m circle ({} offsets): least {:.2} deg at ({:+.3}, {:+.3}) m; {} offsets below the MCA's {tilt_limit:.1} deg, {} out of reach entirely",
        inside.len(),
        worst.0,
        worst.1,
        worst.2,
        short,
        unreachable
    );
    let levels: Vec<String> = [2.0, 5.0, 10.0, tilt_limit]
        .iter()
        .map(|&t| {
            let r = holds_within(t);
            if r < 0.0 {
                format!("{t:.0} deg nowhere")
            } else {
                format!("{t:.0} deg within {r:.3} m")
            }
        })
        .collect();
    println!("            held at every offset: {}", levels.join(", "));
    if short == 0 {
        println!("            the MCA's workspace lies inside the hexapod's");
    } else {
        println!(
            "            the MCA's workspace ({radius} m circle, {tilt_limit:.1} deg tilts) is NOT inside the hexapod's: legs reach their end-stops before the MCA's limits (leg limits in the NMPC: nmpc.leg_limits)"
        );
    }
    std::fs::create_dir_all(out)
        .map_err(|e| format!("cannot create output folder {}: {e}", out.display()))?;
    let csv_path = out.join("workspace.csv");
    let mut w = csv::Writer::from_path(&csv_path)
        .map_err(|e| format!("cannot write {}: {e}", csv_path.display()))?;
    w.write_record(["s_long_m", "s_lat_m", "tilt_reach_deg"])?;
    for (x, y, t) in &grid {
        w.write_record([
            format!("{x:.4}"),
            format!("{y:.4}"),
            t.map(|t| format!("{t:.3}")).unwrap_or_default(),
        ])?;
    }
    w.flush()?;
    let svg = out.join("workspace.svg");
    plot::workspace_svg(&svg, &grid, CELL_M, radius, tilt_limit)
        .map_err(|e| format!("cannot draw {}: {e}", svg.display()))?;
    println!(
        "wrote {} (an empty reach: the offset is out of reach), {}",
        csv_path.display(),
        svg.display()
    );
    Ok(())
}
