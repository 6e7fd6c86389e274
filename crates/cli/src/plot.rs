//! SVG figures of a run.

use std::path::Path;

use mca_model::{iu, ix, Constraints, LAT, LONG};
use mca_sim::Trace;
use plotters::prelude::*;

type PlotResult = Result<(), Box<dyn std::error::Error>>;

/// The most points a series keeps in a figure (a longer run is decimated).
pub const MAX_POINTS: usize = 10_000;

/// The largest magnitude a figure shows; beyond it a value is clipped (a figure of 1.7e308 would
/// have no finite range).
pub const CLIP: f64 = 1e9;

/// A series made fit to draw: non-finite values dropped, huge ones clipped to `CLIP`, and at most
/// about [`MAX_POINTS`] points kept (each bucket of consecutive points keeps its first, its
/// smallest and its largest, so peaks survive).
pub fn drawable(points: impl ExactSizeIterator<Item = (f64, f64)>) -> Vec<(f64, f64)> {
    let n = points.len();
    let clip =
        |(t, v): (f64, f64)| (t.is_finite() && !v.is_nan()).then(|| (t, v.clamp(-CLIP, CLIP)));
    if n <= MAX_POINTS {
        return points.filter_map(clip).collect();
    }
    let bucket = n.div_ceil(MAX_POINTS / 3);
    let mut out = Vec::with_capacity(MAX_POINTS + 3);
    let mut buf: Vec<(f64, f64)> = Vec::with_capacity(bucket);
    let flush = |buf: &mut Vec<(f64, f64)>, out: &mut Vec<(f64, f64)>| {
        if let Some(&first) = buf.first() {
            let lo = buf
                .iter()
                .copied()
                .fold(first, |a, b| if b.1 < a.1 { b } else { a });
            let hi = buf
                .iter()
                .copied()
                .fold(first, |a, b| if b.1 > a.1 { b } else { a });
            let mut three = [first, lo, hi];
            three.sort_by(|a, b| a.0.total_cmp(&b.0));
            out.extend(three);
        }
        buf.clear();
    };
    for p in points.filter_map(clip) {
        buf.push(p);
        if buf.len() == bucket {
            flush(&mut buf, &mut out);
        }
    }
    flush(&mut buf, &mut out);
    out
}

/// A finite, non-empty value range `(lo, hi)` with a margin, from the finite values seen (or
/// `[-1, 1]` without any).
pub fn value_range(lo: f64, hi: f64, share: f64, min_pad: f64) -> (f64, f64) {
    let (lo, hi) = if lo.is_finite() && hi.is_finite() && lo <= hi {
        (lo.max(-CLIP), hi.min(CLIP))
    } else {
        (-1.0, 1.0)
    };
    let pad = ((hi - lo) * share).max(min_pad);
    (lo - pad, hi + pad)
}

/// A named, coloured line of `(t, value)` points.
type Series<'a> = (&'a str, RGBColor, Vec<(f64, f64)>);

struct Panel<'a> {
    title: &'a str,
    y_label: &'a str,
    series: Vec<Series<'a>>,
    limits: Option<(f64, f64)>,
}

fn color_name(c: RGBColor) -> &'static str {
    match (c.0, c.1, c.2) {
        (0, 0, 0) => "black",
        (0, 0, 255) => "blue",
        (255, 0, 0) => "red",
        (0, 128, 0) => "green",
        (255, 140, 0) => "orange",
        (255, 0, 255) => "magenta",
        (0, 255, 255) => "cyan",
        _ => "",
    }
}

const GREEN_: RGBColor = RGBColor(0, 128, 0);
const ORANGE: RGBColor = RGBColor(255, 140, 0);

fn draw_panel(area: &DrawingArea<SVGBackend, plotters::coord::Shift>, p: &Panel) -> PlotResult {
    draw_panel_over(area, p, "t (s)")
}

fn draw_panel_over(
    area: &DrawingArea<SVGBackend, plotters::coord::Shift>,
    p: &Panel,
    x_desc: &str,
) -> PlotResult {
    let t_end = p
        .series
        .iter()
        .flat_map(|s| s.2.last().map(|v| v.0))
        .fold(0.0, f64::max)
        .clamp(1e-3, CLIP);
    let mut lo = f64::INFINITY;
    let mut hi = f64::NEG_INFINITY;
    for (_, _, s) in &p.series {
        for &(_, v) in s {
            if v.is_finite() {
                lo = lo.min(v);
                hi = hi.max(v);
            }
        }
    }
    if let Some((a, b)) = p.limits {
        lo = lo.min(a);
        hi = hi.max(b);
    }
    let (lo, hi) = value_range(lo, hi, 0.08, 1e-6);
    // the key in the caption, so that no legend box covers the data
    let mut key: Vec<String> = p
        .series
        .iter()
        .map(|(n, c, _)| format!("{n} ({})", color_name(*c)))
        .collect();
    if p.limits.is_some() {
        key.push("limits (red)".into());
    }
    let caption = format!("{}: {}", p.title, key.join(", "));
    let mut chart = ChartBuilder::on(area)
        .caption(caption, ("sans-serif", 14))
        .margin(8)
        // room for the last time tick's label
        .margin_right(24)
        .x_label_area_size(32)
        .y_label_area_size(64)
        .build_cartesian_2d(0.0..t_end, lo..hi)?;
    chart
        .configure_mesh()
        .x_desc(x_desc)
        .y_desc(p.y_label)
        .light_line_style(RGBColor(235, 235, 235))
        .draw()?;
    for (_, color, s) in &p.series {
        chart.draw_series(LineSeries::new(s.iter().copied(), color.stroke_width(2)))?;
    }
    if let Some((a, b)) = p.limits {
        for v in [a, b] {
            chart.draw_series(LineSeries::new(
                [(0.0, v), (t_end, v)],
                RED.mix(0.7).stroke_width(1),
            ))?;
        }
    }
    Ok(())
}

/// Per channel (columns): reference and achieved specific force, tilt angle, tilt rate, the
/// translational and the rotational command, each against its limits; last row: the
/// displacements, and the radii of the displacement and of the braking displacement against
/// their circles.
pub fn tracking_svg(path: &Path, title: &str, trace: &Trace, cons: &Constraints) -> PlotResult {
    // in 6-DoF two more rows: the vertical force and the yaw rate, heave and yaw against their
    // limits
    let six = trace.dof == mca_model::Dof::Six;
    let rows = if six { 8 } else { 6 };
    let root = SVGBackend::new(path, (1400, 300 * rows as u32)).into_drawing_area();
    root.fill(&WHITE)?;
    let root = root.titled(title, ("sans-serif", 20))?;
    let areas = root.split_evenly((rows, 2));
    let col = |f: &dyn Fn(&mca_sim::Row) -> f64| -> Vec<(f64, f64)> {
        drawable(trace.rows.iter().map(|r| (r.t, f(r))))
    };
    let deg = 180.0 / std::f64::consts::PI;
    let l = &cons.limits;
    let b = &cons.braking;
    let dg = |x: mca_model::Bound| Some((x.min * deg, x.max * deg));
    let pm = |x: mca_model::Bound| Some((x.min, x.max));
    let r_disp = l.displacement_radius;
    let r_br = l.braking_displacement_radius;
    let mut panels = Vec::new();
    for (ch, chan) in [(0usize, LONG), (1, LAT)] {
        let (theta_b, omega_b, tran_b, rot_b) = if ch == 0 {
            (l.theta_long, l.omega_long, l.u[0], l.u[1])
        } else {
            (l.theta_lat, l.omega_lat, l.u[2], l.u[3])
        };
        let (iu_t, iu_r) = if ch == 0 {
            (iu::LONG_TRAN, iu::LONG_ROT)
        } else {
            (iu::LAT_TRAN, iu::LAT_ROT)
        };
        panels.push((
            ch,
            vec![
                Panel {
                    title: if ch == 0 {
                        "longitudinal specific force"
                    } else {
                        "lateral specific force"
                    },
                    y_label: if ch == 0 {
                        "f_long (m/s^2)"
                    } else {
                        "f_lat (m/s^2)"
                    },
                    series: vec![
                        ("reference", BLACK, col(&|r| r.f_ref[ch])),
                        ("platform", BLUE, col(&|r| r.f[ch])),
                    ],
                    limits: None,
                },
                Panel {
                    title: if ch == 0 { "pitch tilt" } else { "roll tilt" },
                    y_label: if ch == 0 {
                        "theta_long (deg)"
                    } else {
                        "theta_lat (deg)"
                    },
                    series: vec![("theta", BLUE, col(&|r| r.x[chan.theta] * deg))],
                    limits: dg(theta_b),
                },
                Panel {
                    title: if ch == 0 {
                        "pitch tilt rate"
                    } else {
                        "roll tilt rate"
                    },
                    y_label: if ch == 0 {
                        "omega_long (deg/s)"
                    } else {
                        "omega_lat (deg/s)"
                    },
                    series: vec![("omega", BLUE, col(&|r| r.x[chan.omega] * deg))],
                    limits: dg(omega_b),
                },
                Panel {
                    title: if ch == 0 {
                        "surge command"
                    } else {
                        "sway command"
                    },
                    y_label: if ch == 0 {
                        "a_cmd_long_tran (m/s^2)"
                    } else {
                        "a_cmd_lat_tran (m/s^2)"
                    },
                    series: vec![("command", BLUE, col(&|r| r.u[iu_t]))],
                    limits: pm(tran_b),
                },
                Panel {
                    title: if ch == 0 {
                        "pitch command"
                    } else {
                        "roll command"
                    },
                    y_label: if ch == 0 {
                        "a_cmd_long_rot (deg/s^2)"
                    } else {
                        "a_cmd_lat_rot (deg/s^2)"
                    },
                    series: vec![("command", BLUE, col(&|r| r.u[iu_r] * deg))],
                    limits: dg(rot_b),
                },
            ],
        ));
    }
    for (ch, list) in &panels {
        for (row, p) in list.iter().enumerate() {
            draw_panel(&areas[row * 2 + ch], p)?;
        }
    }
    draw_panel(
        &areas[10],
        &Panel {
            title: "displacement",
            y_label: "s (m)",
            series: vec![
                ("s_long", BLUE, col(&|r| r.x[ix::S_LONG])),
                ("s_lat", GREEN_, col(&|r| r.x[ix::S_LAT])),
            ],
            limits: Some((-r_disp, r_disp)),
        },
    )?;
    let radial = |r: &mca_sim::Row| r.x[ix::S_LONG].hypot(r.x[ix::S_LAT]);
    let braking = |r: &mca_sim::Row| b.s(&r.x, LONG).hypot(b.s(&r.x, LAT));
    draw_panel(
        &areas[11],
        &Panel {
            title: "radii against the circles",
            y_label: "radius (m)",
            series: vec![
                ("|s|", BLUE, col(&radial)),
                ("|s_br|", ORANGE, col(&braking)),
            ],
            limits: Some((r_disp.min(r_br), r_disp.max(r_br))),
        },
    )?;
    if six {
        let six_panels = [
            Panel {
                title: "vertical specific force",
                y_label: "f_vert - g (m/s^2)",
                series: vec![
                    ("reference", BLACK, col(&|r| r.f_ref[mca_model::iy::F_VERT])),
                    ("platform", BLUE, col(&|r| r.f[mca_model::iy::F_VERT])),
                ],
                limits: None,
            },
            Panel {
                title: "yaw rate",
                y_label: "omega_yaw (deg/s)",
                series: vec![
                    (
                        "reference",
                        BLACK,
                        col(&|r| r.f_ref[mca_model::iy::OMEGA_YAW] * deg),
                    ),
                    (
                        "platform",
                        BLUE,
                        col(&|r| r.f[mca_model::iy::OMEGA_YAW] * deg),
                    ),
                ],
                limits: dg(l.omega_yaw),
            },
            Panel {
                title: "heave",
                y_label: "s_vert (m)",
                series: vec![("s_vert", BLUE, col(&|r| r.x[ix::S_VERT]))],
                limits: pm(l.s_vert),
            },
            Panel {
                title: "yaw",
                y_label: "psi (deg)",
                series: vec![("psi", BLUE, col(&|r| r.x[ix::PSI] * deg))],
                limits: dg(l.psi),
            },
        ];
        for (i, p) in six_panels.iter().enumerate() {
            draw_panel(&areas[12 + i], p)?;
        }
    }
    root.present()?;
    Ok(())
}

/// The emulator plant's legs: each leg's length against its end-stops, and per channel the
/// reference, the model's `y(x)` and the specific force achieved at the head.
pub fn legs_svg(path: &Path, title: &str, trace: &Trace, hex: &mca_hexapod::Hexapod) -> PlotResult {
    let root = SVGBackend::new(path, (1400, 1200)).into_drawing_area();
    root.fill(&WHITE)?;
    let root = root.titled(title, ("sans-serif", 20))?;
    let areas = root.split_evenly((3, 1));
    let col = |f: &dyn Fn(&mca_sim::Row) -> f64| -> Vec<(f64, f64)> {
        drawable(trace.rows.iter().map(|r| (r.t, f(r))))
    };
    let colours = [BLUE, GREEN_, ORANGE, BLACK, MAGENTA, CYAN];
    let names = ["leg 1", "leg 2", "leg 3", "leg 4", "leg 5", "leg 6"];
    let series = (0..6)
        .map(|i| {
            (
                names[i],
                colours[i],
                col(&|r| r.plant.map_or(f64::NAN, |p| p.legs[i])),
            )
        })
        .collect();
    draw_panel(
        &areas[0],
        &Panel {
            title: "leg lengths against their end-stops",
            y_label: "L (m)",
            series,
            limits: Some((hex.leg_min, hex.leg_max)),
        },
    )?;
    for ch in 0..2 {
        draw_panel(
            &areas[1 + ch],
            &Panel {
                title: if ch == 0 {
                    "longitudinal specific force: achieved at the head"
                } else {
                    "lateral specific force: achieved at the head"
                },
                y_label: if ch == 0 {
                    "f_long (m/s^2)"
                } else {
                    "f_lat (m/s^2)"
                },
                series: vec![
                    ("reference", BLACK, col(&|r| r.f_ref[ch])),
                    ("model y(x)", BLUE, col(&|r| r.f[ch])),
                    (
                        "emulator",
                        ORANGE,
                        col(&|r| r.plant.map_or(f64::NAN, |p| p.f[ch])),
                    ),
                ],
                limits: None,
            },
        )?;
    }
    root.present()?;
    Ok(())
}

/// A colour for `t` in `[0, 1]`: dark blue through green to yellow.
fn ramp(t: f64) -> RGBColor {
    let t = t.clamp(0.0, 1.0);
    let stops = [
        (40.0, 20.0, 110.0),
        (30.0, 150.0, 140.0),
        (250.0, 230.0, 40.0),
    ];
    let (i, f) = if t < 0.5 {
        (0, 2.0 * t)
    } else {
        (1, 2.0 * t - 1.0)
    };
    let (a, b) = (stops[i], stops[i + 1]);
    let mix = |x: f64, y: f64| (x + (y - x) * f).round() as u8;
    RGBColor(mix(a.0, b.0), mix(a.1, b.1), mix(a.2, b.2))
}

/// The hexapod's tilt reach over the head's surge/sway offsets: each cell coloured by the
/// largest tilt (deg) reachable in pitch and roll together on one scale (grey where the offset
/// itself is out of reach), the scale beside the map with the MCA's tilt limit marked on it,
/// and the MCA's displacement circle drawn over it, on equal axes (a circle is a circle).
pub fn workspace_svg(
    path: &Path,
    grid: &[(f64, f64, Option<f64>)],
    cell: f64,
    radius: f64,
    tilt_limit_deg: f64,
) -> PlotResult {
    let root = SVGBackend::new(path, (980, 820)).into_drawing_area();
    root.fill(&WHITE)?;
    let root = root.titled(
        &format!(
            "largest pitch and roll together (deg) at each surge/sway offset; the MCA's tilt \
             limit, {tilt_limit_deg:.1} deg, marked on the scale"
        ),
        ("sans-serif", 17),
    )?;
    let (map, bar) = root.split_horizontally(860);
    let ext = grid
        .iter()
        .fold(radius, |m, &(x, y, _)| m.max(x.abs()).max(y.abs()))
        + cell;
    let top = grid
        .iter()
        .filter_map(|g| g.2)
        .fold(tilt_limit_deg, f64::max)
        .max(1.0)
        * 1.05;
    // equal axes: the y range follows the plotting area's aspect
    let (pw, ph) = ChartBuilder::on(&map)
        .margin(15)
        .x_label_area_size(40)
        .y_label_area_size(50)
        .build_cartesian_2d(-ext..ext, -ext..ext)?
        .plotting_area()
        .dim_in_pixel();
    let ey = ext * f64::from(ph) / f64::from(pw.max(1));
    let mut chart = ChartBuilder::on(&map)
        .margin(15)
        .x_label_area_size(40)
        .y_label_area_size(50)
        .build_cartesian_2d(-ext..ext, -ey..ey)?;
    chart
        .configure_mesh()
        .x_desc("surge s_long (m)")
        .y_desc("sway s_lat (m)")
        .disable_mesh()
        .draw()?;
    let h = 0.5 * cell;
    chart.draw_series(grid.iter().map(|&(x, y, v)| {
        let colour = match v {
            None => RGBColor(200, 200, 200),
            Some(d) => ramp(d / top),
        };
        Rectangle::new([(x - h, y - h), (x + h, y + h)], colour.filled())
    }))?;
    let circle: Vec<(f64, f64)> = (0..=180)
        .map(|k| {
            let a = k as f64 * std::f64::consts::PI / 90.0;
            (radius * a.cos(), radius * a.sin())
        })
        .collect();
    chart.draw_series(LineSeries::new(circle, BLACK.stroke_width(2)))?;
    chart.draw_series(std::iter::once(Text::new(
        format!("MCA displacement circle, {radius} m"),
        (-radius * 0.7, radius * 1.02),
        ("sans-serif", 14).into_font(),
    )))?;
    // the colour scale, deg, with the tilt limit marked
    let mut scale = ChartBuilder::on(&bar)
        .margin_top(15)
        .margin_bottom(55)
        .margin_right(10)
        .y_label_area_size(45)
        .build_cartesian_2d(0.0..1.0, 0.0..top)?;
    scale
        .configure_mesh()
        .disable_x_axis()
        .disable_mesh()
        .y_desc("deg")
        .draw()?;
    let steps = 100;
    scale.draw_series((0..steps).map(|i| {
        let (a, b) = (
            top * i as f64 / steps as f64,
            top * (i + 1) as f64 / steps as f64,
        );
        Rectangle::new([(0.0, a), (1.0, b)], ramp(0.5 * (a + b) / top).filled())
    }))?;
    scale.draw_series(std::iter::once(PathElement::new(
        vec![(0.0, tilt_limit_deg), (1.0, tilt_limit_deg)],
        BLACK.stroke_width(3),
    )))?;
    scale.draw_series(std::iter::once(Text::new(
        "MCA",
        (0.1, tilt_limit_deg + 0.02 * top),
        ("sans-serif", 13).into_font(),
    )))?;
    root.present()?;
    Ok(())
}

/// The reference-scale sweep: per channel the RMSE on the model and against the force the
/// emulator achieved, and the correlations, against the reference's scale.
/// `rows`: `(scale, [rmse_long, rmse_lat], [corr_long, corr_lat], emulator rmse, emulator corr)`.
#[allow(clippy::type_complexity)]
pub fn scale_svg(
    path: &Path,
    title: &str,
    rows: &[(f64, [f64; 2], [f64; 2], Option<[f64; 2]>, Option<[f64; 2]>)],
) -> PlotResult {
    let root = SVGBackend::new(path, (1100, 800)).into_drawing_area();
    root.fill(&WHITE)?;
    let root = root.titled(title, ("sans-serif", 20))?;
    let areas = root.split_evenly((2, 1));
    let pick =
        |f: &dyn Fn(&(f64, [f64; 2], [f64; 2], Option<[f64; 2]>, Option<[f64; 2]>)) -> f64| {
            drawable(rows.iter().map(|r| (r.0, f(r))))
        };
    let mut rmse = vec![
        ("model long", BLUE, pick(&|r| r.1[0])),
        ("model lat", GREEN_, pick(&|r| r.1[1])),
    ];
    let mut corr = vec![
        ("model long", BLUE, pick(&|r| r.2[0])),
        ("model lat", GREEN_, pick(&|r| r.2[1])),
    ];
    if rows.iter().all(|r| r.3.is_some()) {
        rmse.push((
            "emulator long",
            ORANGE,
            pick(&|r| r.3.map_or(f64::NAN, |v| v[0])),
        ));
        rmse.push((
            "emulator lat",
            BLACK,
            pick(&|r| r.3.map_or(f64::NAN, |v| v[1])),
        ));
        corr.push((
            "emulator long",
            ORANGE,
            pick(&|r| r.4.map_or(f64::NAN, |v| v[0])),
        ));
        corr.push((
            "emulator lat",
            BLACK,
            pick(&|r| r.4.map_or(f64::NAN, |v| v[1])),
        ));
    }
    draw_panel_over(
        &areas[0],
        &Panel {
            title: "RMSE against the reference",
            y_label: "RMSE (m/s^2)",
            series: rmse,
            limits: None,
        },
        "reference scale",
    )?;
    draw_panel_over(
        &areas[1],
        &Panel {
            title: "correlation with the reference",
            y_label: "Pearson r",
            series: corr,
            limits: None,
        },
        "reference scale",
    )?;
    root.present()?;
    Ok(())
}
