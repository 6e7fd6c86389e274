//! SVG figures of a run.

use std::path::Path;

use mca_model::{ix, Limits};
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

fn draw_panel(area: &DrawingArea<SVGBackend, plotters::coord::Shift>, p: &Panel) -> PlotResult {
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
    let mut chart = ChartBuilder::on(area)
        .caption(p.title, ("sans-serif", 16))
        .margin(8)
        .x_label_area_size(32)
        .y_label_area_size(56)
        .build_cartesian_2d(0.0..t_end, lo..hi)?;
    chart
        .configure_mesh()
        .x_desc("t (s)")
        .y_desc(p.y_label)
        .light_line_style(RGBColor(235, 235, 235))
        .draw()?;
    for (name, color, s) in &p.series {
        let c = *color;
        chart
            .draw_series(LineSeries::new(s.iter().copied(), c.stroke_width(2)))?
            .label(*name)
            .legend(move |(x, y)| PathElement::new(vec![(x, y), (x + 16, y)], c.stroke_width(2)));
    }
    if let Some((a, b)) = p.limits {
        chart.draw_series(LineSeries::new(
            [(0.0, a), (t_end, a)],
            RED.mix(0.7).stroke_width(1),
        ))?;
        chart
            .draw_series(LineSeries::new(
                [(0.0, b), (t_end, b)],
                RED.mix(0.7).stroke_width(1),
            ))?
            .label("limit")
            .legend(|(x, y)| PathElement::new(vec![(x, y), (x + 16, y)], RED.stroke_width(1)));
    }
    chart
        .configure_series_labels()
        .background_style(WHITE.mix(0.8))
        .border_style(BLACK.mix(0.3))
        .position(SeriesLabelPosition::UpperRight)
        .draw()?;
    Ok(())
}

/// Per channel: reference and achieved specific force; displacement and tilt rate against their
/// limits.
pub fn tracking_svg(path: &Path, title: &str, trace: &Trace, limits: &Limits) -> PlotResult {
    let root = SVGBackend::new(path, (1200, 900)).into_drawing_area();
    root.fill(&WHITE)?;
    let root = root.titled(title, ("sans-serif", 20))?;
    let areas = root.split_evenly((3, 2));
    let col = |f: &dyn Fn(&mca_sim::Row) -> f64| -> Vec<(f64, f64)> {
        drawable(trace.rows.iter().map(|r| (r.t, f(r))))
    };
    let deg = 180.0 / std::f64::consts::PI;
    let r_disp = limits.displacement_radius;
    let panels = [
        Panel {
            title: "longitudinal specific force",
            y_label: "f_long (m/s^2)",
            series: vec![
                ("reference", BLACK, col(&|r| r.f_ref[0])),
                ("platform", BLUE, col(&|r| r.f[0])),
            ],
            limits: None,
        },
        Panel {
            title: "lateral specific force",
            y_label: "f_lat (m/s^2)",
            series: vec![
                ("reference", BLACK, col(&|r| r.f_ref[1])),
                ("platform", BLUE, col(&|r| r.f[1])),
            ],
            limits: None,
        },
        Panel {
            title: "surge displacement",
            y_label: "s_long (m)",
            series: vec![("s_long", BLUE, col(&|r| r.x[ix::S_LONG]))],
            limits: Some((-r_disp, r_disp)),
        },
        Panel {
            title: "sway displacement",
            y_label: "s_lat (m)",
            series: vec![("s_lat", BLUE, col(&|r| r.x[ix::S_LAT]))],
            limits: Some((-r_disp, r_disp)),
        },
        Panel {
            title: "pitch tilt rate",
            y_label: "omega_long (deg/s)",
            series: vec![("omega_long", BLUE, col(&|r| r.x[ix::OMEGA_LONG] * deg))],
            limits: Some((limits.omega_long.min * deg, limits.omega_long.max * deg)),
        },
        Panel {
            title: "roll tilt rate",
            y_label: "omega_lat (deg/s)",
            series: vec![("omega_lat", BLUE, col(&|r| r.x[ix::OMEGA_LAT] * deg))],
            limits: Some((limits.omega_lat.min * deg, limits.omega_lat.max * deg)),
        },
    ];
    for (area, p) in areas.iter().zip(&panels) {
        draw_panel(area, p)?;
    }
    root.present()?;
    Ok(())
}
