//! `mca view` (the console's page over recorded runs) and `mca report` (one HTML file of a
//! run or a comparison).

use std::fmt::Write as _;
use std::time::{Duration, Instant};

use mca_rt::ui::frame::{Info, RunInfo, CHANNELS};

use crate::args::{ReportArgs, ViewArgs};
use crate::common::{load_config, CliResult};

/// The recorded frames' spacing: the live console's rate.
const FRAME_EVERY_S: f64 = 1.0 / 30.0;

pub fn view(a: &ViewArgs) -> CliResult<()> {
    let cfg = load_config(a.config.as_deref())?;
    let addr: std::net::SocketAddr = a
        .addr
        .parse()
        .map_err(|_| format!("--addr {}: not an IP address with a port", a.addr))?;
    let hex = mca_hexapod::Hexapod::new(&cfg.hexapod)?;
    let setup = mca_rt::record::RecordSetup {
        hexapod: &hex,
        perception: &cfg.perception,
        ts: cfg.platform.ts_s,
    };
    let limits = cfg.model().limits();
    let mut runs = Vec::new();
    let mut frames = Vec::new();
    for (k, dir) in std::iter::once(&a.dir).chain(a.dir2.as_ref()).enumerate() {
        if !dir.join("trace.csv").exists() && !dir.join("executed.csv").exists() {
            return Err(format!(
                "{}: no trace.csv or executed.csv (the output folder of mca run, serve or emulator)",
                dir.display()
            )
            .into());
        }
        let (dof, f) = mca_rt::record::frames_of_dir(dir, k, FRAME_EVERY_S, &setup)?;
        let name = dir
            .file_name()
            .map_or_else(|| dir.display().to_string(), |n| n.to_string_lossy().into());
        runs.push(RunInfo::new(&name, dof, cfg.platform.ts_s, &hex, &limits));
        frames.extend(f);
    }
    let info = Info {
        mode: "recording",
        runs,
        channels: CHANNELS.to_vec(),
        controls: Vec::new(),
        token_header: mca_rt::ui::TOKEN_HEADER,
    };
    let n = frames.len();
    let frames = serde_json::to_string(&frames)?;
    let console = mca_rt::ui::Console::start(
        addr,
        &info,
        mca_rt::ui::Source::Recording { frames },
        cfg.ui.max_clients as usize,
    )?;
    eprintln!(
        "mca view: {n} frames of {} run(s) on http://{}/ ; SIGINT or SIGTERM stops",
        info.runs.len(),
        console.addr()
    );
    let stop = crate::cmd::realtime::stop_flag()?;
    let t0 = Instant::now();
    let limit = a.duration.map(Duration::from_secs_f64);
    while !stop.load(std::sync::atomic::Ordering::Relaxed) && limit.is_none_or(|l| t0.elapsed() < l)
    {
        std::thread::sleep(Duration::from_millis(100));
    }
    Ok(())
}

pub fn record(
    dir: &std::path::Path,
    file: &std::path::Path,
    config: Option<&std::path::Path>,
) -> CliResult<()> {
    let own = dir.join("config.toml");
    let cfg = match config {
        Some(c) => load_config(Some(c))?,
        None if own.exists() => load_config(Some(&own))?,
        None => load_config(None)?,
    };
    crate::common::write_recording(Some(file), dir, &cfg)
}

fn escape(s: &str) -> String {
    s.replace('&', "&amp;")
        .replace('<', "&lt;")
        .replace('>', "&gt;")
        .replace('"', "&quot;")
}

/// `summary.json` as rows of dotted keys and values (arrays of numbers on one row).
fn flatten(prefix: &str, v: &serde_json::Value, rows: &mut Vec<(String, String)>) {
    match v {
        serde_json::Value::Object(m) => {
            for (k, v) in m {
                let key = if prefix.is_empty() {
                    k.clone()
                } else {
                    format!("{prefix}.{k}")
                };
                flatten(&key, v, rows);
            }
        }
        serde_json::Value::Array(a) if a.iter().all(|x| !x.is_object() && !x.is_array()) => {
            let items: Vec<String> = a.iter().map(scalar).collect();
            rows.push((prefix.to_owned(), items.join(", ")));
        }
        serde_json::Value::Array(a) => {
            for (i, v) in a.iter().enumerate() {
                flatten(&format!("{prefix}[{i}]"), v, rows);
            }
        }
        _ => rows.push((prefix.to_owned(), scalar(v))),
    }
}

fn scalar(v: &serde_json::Value) -> String {
    match v {
        serde_json::Value::Number(n) => match n.as_f64() {
            Some(f) if f.fract() != 0.0 => format!("{f:.6}")
                .trim_end_matches('0')
                .trim_end_matches('.')
                .to_owned(),
            _ => n.to_string(),
        },
        serde_json::Value::String(s) => s.clone(),
        serde_json::Value::Null => "-".into(),
        other => other.to_string(),
    }
}

/// Markdown as the reports' text: headings, tables, paragraphs (what `compare.md` is made of).
fn markdown_html(md: &str) -> String {
    let mut html = String::new();
    let mut in_table = false;
    let mut header_done = false;
    for line in md.lines() {
        let l = line.trim();
        if l.starts_with('|') {
            let cells: Vec<&str> = l.trim_matches('|').split('|').map(str::trim).collect();
            if cells
                .iter()
                .all(|c| c.chars().all(|ch| ch == '-' || ch == ':'))
            {
                continue;
            }
            if !in_table {
                html += "<table>";
                in_table = true;
                header_done = false;
            }
            let tag = if header_done { "td" } else { "th" };
            html += "<tr>";
            for c in cells {
                let _ = write!(html, "<{tag}>{}</{tag}>", escape(c).replace('`', ""));
            }
            html += "</tr>";
            header_done = true;
            continue;
        }
        if in_table {
            html += "</table>";
            in_table = false;
        }
        if let Some(h) = l.strip_prefix("### ") {
            let _ = write!(html, "<h4>{}</h4>", escape(h));
        } else if let Some(h) = l.strip_prefix("## ") {
            let _ = write!(html, "<h3>{}</h3>", escape(h));
        } else if let Some(h) = l.strip_prefix("# ") {
            let _ = write!(html, "<h3>{}</h3>", escape(h));
        } else if !l.is_empty() {
            let _ = write!(html, "<p>{}</p>", escape(l).replace('`', ""));
        }
    }
    if in_table {
        html += "</table>";
    }
    html
}

/// An SVG file to inline: its `<svg ...>` element, without the XML prolog.
fn inline_svg(text: &str) -> Option<&str> {
    text.find("<svg").map(|i| &text[i..])
}

pub fn report(a: &ReportArgs) -> CliResult<()> {
    let dir = &a.dir;
    let read = |name: &str| std::fs::read_to_string(dir.join(name)).ok();
    let summary = read("summary.json");
    let compare = read("compare.md");
    if summary.is_none() && compare.is_none() {
        return Err(format!(
            "{}: no summary.json or compare.md (the output folder of mca run, serve, emulator or compare)",
            dir.display()
        )
        .into());
    }
    let title = format!(
        "mca report: {}",
        dir.file_name()
            .map_or_else(|| dir.display().to_string(), |n| n.to_string_lossy().into())
    );
    let mut body = String::new();
    let _ = write!(
        body,
        "<h1>{}</h1><p class=\"dim\">{} · made by mca {} on {}</p>",
        escape(&title),
        escape(&dir.display().to_string()),
        env!("CARGO_PKG_VERSION"),
        escape(&crate::common::utc_now())
    );
    if let Some(md) = &compare {
        body += "<h2>Comparison</h2>";
        body += &markdown_html(md);
    }
    let mut svgs: Vec<_> = std::fs::read_dir(dir)?
        .filter_map(Result::ok)
        .map(|e| e.path())
        .filter(|p| p.extension().is_some_and(|x| x == "svg"))
        .collect();
    svgs.sort();
    if !svgs.is_empty() {
        body += "<h2>Figures</h2>";
    }
    for p in &svgs {
        let text = std::fs::read_to_string(p)?;
        if let Some(svg) = inline_svg(&text) {
            let name = p.file_name().map(|n| n.to_string_lossy().into_owned());
            let _ = write!(
                body,
                "<figure>{svg}<figcaption>{}</figcaption></figure>",
                escape(&name.unwrap_or_default())
            );
        }
    }
    if let Some(s) = &summary {
        let v: serde_json::Value =
            serde_json::from_str(s).map_err(|e| format!("{}/summary.json: {e}", dir.display()))?;
        let mut rows = Vec::new();
        flatten("", &v, &mut rows);
        body += "<h2>Summary</h2><table>";
        for (k, v) in rows {
            let _ = write!(
                body,
                "<tr><td>{}</td><td class=\"v\">{}</td></tr>",
                escape(&k),
                escape(&v)
            );
        }
        body += "</table>";
    }
    if let Some(ev) = read("events.csv") {
        let lines: Vec<&str> = ev.lines().collect();
        if lines.len() > 1 {
            let _ = write!(body, "<h2>Events ({})</h2><table>", lines.len() - 1);
            for (i, l) in lines.iter().take(501).enumerate() {
                let tag = if i == 0 { "th" } else { "td" };
                body += "<tr>";
                for c in l.split(',') {
                    let _ = write!(body, "<{tag}>{}</{tag}>", escape(c));
                }
                body += "</tr>";
            }
            body += "</table>";
            if lines.len() > 501 {
                let _ = write!(
                    body,
                    "<p class=\"dim\">and {} more in events.csv</p>",
                    lines.len() - 501
                );
            }
        }
    }
    body += "<h2>Configuration</h2>";
    match read("config.toml") {
        Some(c) => {
            let _ = write!(body, "<pre>{}</pre>", escape(&c));
        }
        None => body += "<p class=\"dim\">No config.toml in the folder (written by runs of this version and later).</p>",
    }
    let html = format!(
        "<!doctype html><html lang=\"en\"><head><meta charset=\"utf-8\"><title>{}</title>\
         <link rel=\"icon\" href=\"data:,\"><style>{STYLE}</style></head><body>{body}</body></html>\n",
        escape(&title)
    );
    let out = a.out.clone().unwrap_or_else(|| dir.join("report.html"));
    std::fs::write(&out, html).map_err(|e| format!("cannot write {}: {e}", out.display()))?;
    println!("wrote {}", out.display());
    Ok(())
}

const STYLE: &str = "body{font:14px/1.45 system-ui,sans-serif;max-width:1100px;margin:24px auto;\
padding:0 16px;color:#1f2328}h1{font-size:22px}h2{font-size:17px;border-bottom:1px solid #d0d7de;\
padding-bottom:4px;margin-top:28px}table{border-collapse:collapse;margin:8px 0}td,th{border:1px solid \
#d0d7de;padding:3px 8px;font-size:13px}th{background:#f6f8fa}td.v{text-align:right;\
font-variant-numeric:tabular-nums}pre{background:#f6f8fa;padding:10px;overflow:auto;font-size:12px}\
figure{margin:12px 0}figure svg{max-width:100%;height:auto}figcaption{color:#656d76;font-size:12px}\
.dim{color:#656d76}";
