//! Trajectory plots like thesis Fig. 2-7 and 3-8, as SVG and PNG (plotters).

use std::path::Path;

use plotters::coord::Shift;
use plotters::prelude::*;

use crate::simulate::Trajectory;

/// Why a plot could not be drawn.
#[derive(Debug, thiserror::Error)]
#[error("plot {path}: {message}")]
pub struct PlotError {
    /// The plot file.
    pub path: String,
    /// The plotting library's message.
    pub message: String,
}

/// One panel: a title and the columns drawn in it (solid first, dashed after).
pub struct Panel<'a> {
    /// Panel title.
    pub title: String,
    /// The column drawn solid.
    pub solid: &'a str,
    /// The column drawn dashed beside it.
    pub dashed: Option<String>,
}

/// One panel per state, with its reference dashed when tracking.
pub fn state_panels(names: &[String], tracking: bool) -> Vec<Panel<'_>> {
    names
        .iter()
        .map(|n| Panel {
            title: n.clone(),
            solid: n,
            dashed: tracking.then(|| format!("{n}_ref")),
        })
        .collect()
}

/// The panels of a two-stage (rig) run, first: θ(t) in degrees from upright (thesis Fig. 3-18,
/// 3-22 to 3-24) and the stage.
pub fn stage_panels() -> Vec<Panel<'static>> {
    vec![
        Panel {
            title: "theta (deg from upright): Fig. 3-18, 3-22 to 3-24".into(),
            solid: "angle_deg",
            dashed: None,
        },
        Panel {
            title: "stage (0 swing-up, 1 FNN controller)".into(),
            solid: "stage",
            dashed: None,
        },
    ]
}

/// Buckets a long series is drawn in: each keeps its smallest and largest point.
const PLOT_BUCKETS: usize = 4000;

fn series(traj: &Trajectory, column: &str) -> Vec<(f64, f64)> {
    let points: Vec<(f64, f64)> = match (traj.column("t"), traj.column(column)) {
        (Some(t), Some(v)) => t.zip(v).filter(|(_, v)| v.is_finite()).collect(),
        _ => Vec::new(),
    };
    envelope(points, PLOT_BUCKETS)
}

/// A series of more than 2·`buckets` points cut to each bucket's minimum and maximum, in time
/// order: an hour-long run plots in the same size as a short one, and no peak is lost.
fn envelope(points: Vec<(f64, f64)>, buckets: usize) -> Vec<(f64, f64)> {
    if points.len() <= 2 * buckets {
        return points;
    }
    let size = points.len().div_ceil(buckets);
    let mut kept = Vec::with_capacity(2 * buckets);
    for bucket in points.chunks(size) {
        let by_value = |a: &&(f64, f64), b: &&(f64, f64)| a.1.total_cmp(&b.1);
        let lo = bucket.iter().min_by(by_value).expect("non-empty bucket");
        let hi = bucket.iter().max_by(by_value).expect("non-empty bucket");
        let (first, second) = if lo.0 <= hi.0 { (lo, hi) } else { (hi, lo) };
        kept.push(*first);
        if second != first {
            kept.push(*second);
        }
    }
    kept
}

fn draw<DB: DrawingBackend>(
    root: DrawingArea<DB, Shift>,
    title: &str,
    traj: &Trajectory,
    panels: &[Panel<'_>],
) -> Result<(), String>
where
    DB::ErrorType: 'static,
{
    root.fill(&WHITE).map_err(|e| e.to_string())?;
    let root = root
        .titled(title, ("sans-serif", 22))
        .map_err(|e| e.to_string())?;
    let areas = root.split_evenly((panels.len(), 1));
    for (area, panel) in areas.iter().zip(panels) {
        let solid = series(traj, panel.solid);
        let dashed = panel
            .dashed
            .as_deref()
            .map(|c| series(traj, c))
            .unwrap_or_default();
        let (t0, t1) = solid
            .iter()
            .fold((f64::INFINITY, f64::NEG_INFINITY), |(a, b), (t, _)| {
                (a.min(*t), b.max(*t))
            });
        let (lo, hi) = solid
            .iter()
            .chain(&dashed)
            .fold((f64::INFINITY, f64::NEG_INFINITY), |(a, b), (_, v)| {
                (a.min(*v), b.max(*v))
            });
        if t0.partial_cmp(&t1) != Some(std::cmp::Ordering::Less) || !lo.is_finite() {
            continue;
        }
        let pad = ((hi - lo) * 0.08).max(1e-9);
        let mut chart = ChartBuilder::on(area)
            .caption(&panel.title, ("sans-serif", 16))
            .margin(8)
            .x_label_area_size(28)
            .y_label_area_size(60)
            .build_cartesian_2d(t0..t1, (lo - pad)..(hi + pad))
            .map_err(|e| e.to_string())?;
        chart
            .configure_mesh()
            .x_desc("t (s)")
            .light_line_style(WHITE.mix(0.0))
            .draw()
            .map_err(|e| e.to_string())?;
        chart
            .draw_series(LineSeries::new(solid, &BLUE))
            .map_err(|e| e.to_string())?;
        if !dashed.is_empty() {
            chart
                .draw_series(DashedLineSeries::new(
                    dashed,
                    6,
                    4,
                    ShapeStyle::from(&RED).stroke_width(1),
                ))
                .map_err(|e| e.to_string())?;
        }
    }
    root.present().map_err(|e| e.to_string())
}

/// The font the PNG plots draw their text in (`fonts-dejavu-core`, which `make deps` installs).
pub const FONT_PATH: &str = "/usr/share/fonts/truetype/dejavu/DejaVuSans.ttf";

/// Registers [`FONT_PATH`] as plotters' "sans-serif" once. plotters' font-kit backend clips
/// every glyph left of its origin, so a "j" came out as a comma; ab_glyph draws it whole.
fn register_font() -> Result<(), String> {
    static REGISTERED: std::sync::OnceLock<Result<(), String>> = std::sync::OnceLock::new();
    REGISTERED
        .get_or_init(|| {
            let bytes = std::fs::read(FONT_PATH)
                .map_err(|e| format!("cannot read the plot font {FONT_PATH}: {e} (make deps installs fonts-dejavu-core)"))?;
            let bytes: &'static [u8] = Box::leak(bytes.into_boxed_slice());
            plotters::style::register_font("sans-serif", FontStyle::Normal, bytes)
                .map_err(|_| format!("{FONT_PATH} is not a font plotters can read"))
        })
        .clone()
}

/// Renders into a temporary name and renames it to `path`, so a plot is whole or absent.
pub(crate) fn atomically(
    path: &Path,
    render: impl FnOnce(&Path) -> Result<(), String>,
) -> Result<(), PlotError> {
    register_font().map_err(|message| PlotError {
        path: path.display().to_string(),
        message,
    })?;
    hil_common::files::render_atomic(path, render).map_err(|e| PlotError {
        path: path.display().to_string(),
        message: e.to_string(),
    })
}

/// Draws a `size` figure into an RGB buffer and writes it to `path` as a PNG. The `png` crate
/// encodes it: plotters' own encoder (its `bitmap_encoder`) brings the `image` crate, with JPEG
/// and BMP codecs the bench never writes, into `make run`'s build.
pub(crate) fn png_file(
    path: &Path,
    (width, height): (u32, u32),
    draw: impl FnOnce(DrawingArea<BitMapBackend<'_>, Shift>) -> Result<(), String>,
) -> Result<(), String> {
    let mut rgb = vec![0u8; width as usize * height as usize * 3];
    draw(BitMapBackend::with_buffer(&mut rgb, (width, height)).into_drawing_area())?;
    let file = std::fs::File::create(path).map_err(|e| e.to_string())?;
    let mut encoder = png::Encoder::new(std::io::BufWriter::new(file), width, height);
    encoder.set_color(png::ColorType::Rgb);
    encoder.set_depth(png::BitDepth::Eight);
    let mut writer = encoder.write_header().map_err(|e| e.to_string())?;
    writer.write_image_data(&rgb).map_err(|e| e.to_string())?;
    writer.finish().map_err(|e| e.to_string())
}

/// Writes `<stem>.svg` and `<stem>.png` with one panel per entry of `panels`.
pub fn trajectory(
    dir: &Path,
    stem: &str,
    title: &str,
    traj: &Trajectory,
    panels: &[Panel<'_>],
) -> Result<Vec<String>, PlotError> {
    let height = 220 * panels.len() as u32 + 40;
    let svg = dir.join(format!("{stem}.svg"));
    let png = dir.join(format!("{stem}.png"));
    atomically(&svg, |tmp| {
        draw(
            SVGBackend::new(tmp, (900, height)).into_drawing_area(),
            title,
            traj,
            panels,
        )
    })?;
    atomically(&png, |tmp| {
        png_file(tmp, (900, height), |area| draw(area, title, traj, panels))
    })?;
    Ok(vec![svg.display().to_string(), png.display().to_string()])
}

/// A named, coloured percentile curve.
type Curve<'a> = (&'a str, Vec<(f64, f64)>, RGBColor);

/// `.hgrm` percentile curve: (1/(1−q), value µs) for q < 1.
fn hgrm_points(path: &Path) -> Vec<(f64, f64)> {
    let text = std::fs::read_to_string(path).unwrap_or_default();
    text.lines()
        .filter(|l| !l.trim_start().starts_with('#'))
        .filter_map(|l| {
            let cols: Vec<&str> = l.split_whitespace().collect();
            let value = cols.first()?.parse::<f64>().ok()?;
            let q = cols.get(1)?.parse::<f64>().ok()?;
            (q < 1.0).then(|| (1.0 / (1.0 - q), value))
        })
        .collect()
}

fn draw_latency<DB: DrawingBackend>(
    root: DrawingArea<DB, Shift>,
    title: &str,
    curves: &[Curve<'_>],
) -> Result<(), String>
where
    DB::ErrorType: 'static,
{
    root.fill(&WHITE).map_err(|e| e.to_string())?;
    let x_max = curves
        .iter()
        .flat_map(|(_, c, _)| c.iter().map(|p| p.0))
        .fold(10.0f64, f64::max);
    let y_max = curves
        .iter()
        .flat_map(|(_, c, _)| c.iter().map(|p| p.1))
        .fold(1.0f64, f64::max);
    let mut chart = ChartBuilder::on(&root)
        .caption(title, ("sans-serif", 18))
        .margin(10)
        .x_label_area_size(36)
        .y_label_area_size(60)
        .build_cartesian_2d((1.0..x_max).log_scale(), (0.01..y_max * 1.5).log_scale())
        .map_err(|e| e.to_string())?;
    chart
        .configure_mesh()
        .x_desc("1/(1-percentile): 10 = p90, 100 = p99, 1000 = p99.9")
        .y_desc("latency (µs)")
        .draw()
        .map_err(|e| e.to_string())?;
    for (name, points, color) in curves {
        let color = *color;
        chart
            .draw_series(LineSeries::new(
                points.iter().map(|&(x, y)| (x, y.max(0.01))),
                &color,
            ))
            .map_err(|e| e.to_string())?
            .label(*name)
            .legend(move |(x, y)| PathElement::new(vec![(x, y), (x + 18, y)], color));
    }
    chart
        .configure_series_labels()
        .background_style(WHITE.mix(0.8))
        .border_style(BLACK)
        .draw()
        .map_err(|e| e.to_string())?;
    root.present().map_err(|e| e.to_string())
}

/// The link in a plot title: `iceoryx2`, or `zenoh tcp/10.0.0.1:7447`.
fn link_label(t: &plant_sim::node::TransportReport) -> String {
    let endpoints: Vec<&str> = t
        .endpoints
        .iter()
        .map(|e| e.split_once(' ').map_or(e.as_str(), |(_, at)| at))
        .collect();
    match endpoints.is_empty() {
        true => t.kind.name().to_owned(),
        false => format!("{} {}", t.kind.name(), endpoints.join(", ")),
    }
}

/// Latency percentile distributions of a HIL run (from its `.hgrm` files), SVG and PNG.
pub fn latency(
    dir: &Path,
    stem: &str,
    report: &crate::report::Report,
) -> Result<Vec<String>, PlotError> {
    let curves = vec![
        ("total", hgrm_points(&dir.join("latency_total.hgrm")), BLUE),
        (
            "compute",
            hgrm_points(&dir.join("latency_compute.hgrm")),
            RED,
        ),
        (
            "transport",
            hgrm_points(&dir.join("latency_transport.hgrm")),
            GREEN,
        ),
        (
            "period jitter",
            hgrm_points(&dir.join("latency_jitter.hgrm")),
            MAGENTA,
        ),
    ];
    let title = format!(
        "{} ({}, {}) latency distribution, {} samples, run {}",
        report.scenario,
        report.mode,
        link_label(&report.transport),
        report.counts.samples,
        report.run_id
    );
    let svg = dir.join(format!("{stem}.svg"));
    let png = dir.join(format!("{stem}.png"));
    atomically(&svg, |tmp| {
        draw_latency(
            SVGBackend::new(tmp, (900, 560)).into_drawing_area(),
            &title,
            &curves,
        )
    })?;
    atomically(&png, |tmp| {
        png_file(tmp, (900, 560), |area| draw_latency(area, &title, &curves))
    })?;
    Ok(vec![svg.display().to_string(), png.display().to_string()])
}

/// One bar of the budget picture: a label, seconds, colour.
type Bar = (String, f64, RGBColor);

/// The delay budget of a HIL run at a glance: each share of the consumed delay as a bar on a
/// log axis of seconds, against the allowed delay and the figures it is the minimum of.
#[allow(
    clippy::too_many_lines,
    reason = "one chart's builder calls in drawing order (bars, limits, labels)"
)]
pub fn budget(
    dir: &Path,
    stem: &str,
    report: &crate::report::Report,
) -> Result<Vec<String>, PlotError> {
    let s = |ns: u64| ns as f64 * 1e-9;
    let l = &report.latency_ns;
    let h_half = report.sampling_delay_s;
    let mut bars: Vec<Bar> = vec![
        ("sampling, ZOH h/2".into(), h_half, RGBColor(120, 120, 120)),
        (
            "injected".into(),
            report.inject_delay_s,
            RGBColor(150, 100, 200),
        ),
        ("compute p99.9".into(), s(l.compute.p999), RED),
        ("transport p99.9".into(), s(l.transport.p999), GREEN),
        (
            "consumed (h/2 + injected + every sample's p99.9)".into(),
            report.consumed_delay_s,
            BLUE,
        ),
        (
            "worst sample (h/2 + injected + its delay)".into(),
            report.consumed_fraction_worst * report.budget.allowed_delay_s,
            RGBColor(80, 80, 200),
        ),
    ];
    if let Some(host) = &report.host_baseline {
        // The host alone, around the run: what no loop could do better than (the worse CPU,
        // the worse baseline).
        let p999 = |b: &crate::host_check::HostBaseline| {
            let controller = b.controller.as_ref().map_or(0, |c| c.latency_ns.p999);
            b.latency_ns.p999.max(controller)
        };
        let after = report.host_baseline_after.as_ref().map_or(0, p999);
        bars.push((
            "host wake-up p99.9 (baseline)".into(),
            s(p999(host).max(after)),
            RGBColor(200, 120, 40),
        ));
    }
    let b = &report.budget;
    let mut marks: Vec<(String, f64, RGBColor)> = Vec::new();
    if let Some(dm) = b.analytic_delay_margin_s {
        marks.push((format!("analytic margin {dm:.6} s"), dm, MAGENTA));
    }
    marks.push((
        format!(
            "simulated max + h/2 {:.6} s",
            b.simulated_max_delay_s + h_half
        ),
        b.simulated_max_delay_s + h_half,
        CYAN,
    ));
    if let Some(t) = b.two_stage_max_delay_s {
        marks.push((
            format!("whole experiment + h/2 {:.6} s", t + h_half),
            t + h_half,
            RGBColor(230, 140, 0),
        ));
    }
    // Last, so that it shows as a thin black line on the margin it equals.
    marks.push((
        format!("allowed {:.6} s", b.allowed_delay_s),
        b.allowed_delay_s,
        BLACK,
    ));
    // An infinite delay (a sample no command acted on) is drawn at the histograms' 60 s bound,
    // and its label says so; a logarithmic axis has no place for infinity.
    for (label, v, _) in bars.iter_mut().chain(marks.iter_mut()) {
        if v.is_infinite() {
            *v = crate::report::DELAY_BOUND_NS as f64 * 1e-9;
            label.push_str(" (infinite)");
        }
    }
    let title = format!(
        "{} ({}, {}) delay budget: {:.2}% of the allowed {:.6} s consumed",
        report.scenario,
        report.mode,
        link_label(&report.transport),
        100.0 * report.consumed_fraction,
        b.allowed_delay_s
    );
    let svg = dir.join(format!("{stem}.svg"));
    let png = dir.join(format!("{stem}.png"));
    atomically(&svg, |tmp| {
        draw_budget(
            SVGBackend::new(tmp, (900, 420)).into_drawing_area(),
            &title,
            &bars,
            &marks,
        )
    })?;
    atomically(&png, |tmp| {
        png_file(tmp, (900, 420), |area| {
            draw_budget(area, &title, &bars, &marks)
        })
    })?;
    Ok(vec![svg.display().to_string(), png.display().to_string()])
}

fn draw_budget<DB: DrawingBackend>(
    root: DrawingArea<DB, Shift>,
    title: &str,
    bars: &[Bar],
    marks: &[Bar],
) -> Result<(), String>
where
    DB::ErrorType: 'static,
{
    root.fill(&WHITE).map_err(|e| e.to_string())?;
    const FLOOR_S: f64 = 1e-7;
    let x_max = bars.iter().chain(marks).map(|b| b.1).fold(1e-3, f64::max) * 3.0;
    let rows = bars.len() as f64;
    let labels: Vec<String> = bars.iter().map(|b| b.0.clone()).collect();
    // Two empty rows on top hold the legend.
    let mut chart = ChartBuilder::on(&root)
        .caption(title, ("sans-serif", 16))
        .margin(10)
        .x_label_area_size(36)
        .y_label_area_size(250)
        .build_cartesian_2d((FLOOR_S..x_max).log_scale(), 0.0..rows + 2.0)
        .map_err(|e| e.to_string())?;
    chart
        .configure_mesh()
        .x_desc("delay, log scale")
        .x_label_formatter(&|x| seconds_label(*x))
        .y_labels(bars.len() * 2 + 5)
        .y_label_formatter(&|y| {
            let i = (rows - y - 0.5).round();
            if (rows - y - 0.5 - i).abs() < 0.05 && i >= 0.0 && (i as usize) < labels.len() {
                labels[i as usize].clone()
            } else {
                String::new()
            }
        })
        .disable_y_mesh()
        .draw()
        .map_err(|e| e.to_string())?;
    let top = |i: usize| rows - i as f64;
    chart
        .draw_series(bars.iter().enumerate().map(|(i, (_, v, color))| {
            Rectangle::new(
                [(FLOOR_S, top(i) - 0.8), (v.max(FLOOR_S), top(i) - 0.2)],
                color.filled(),
            )
        }))
        .map_err(|e| e.to_string())?;
    for (name, v, color) in marks {
        let color = *color;
        chart
            .draw_series(LineSeries::new(
                [(*v, 0.0), (*v, rows)],
                color.stroke_width(if color == BLACK { 1 } else { 4 }),
            ))
            .map_err(|e| e.to_string())?
            .label(name.as_str())
            .legend(move |(x, y)| PathElement::new(vec![(x, y), (x + 18, y)], color));
    }
    chart
        .configure_series_labels()
        .position(SeriesLabelPosition::UpperLeft)
        .background_style(WHITE.mix(0.85))
        .border_style(BLACK)
        .draw()
        .map_err(|e| e.to_string())?;
    root.present().map_err(|e| e.to_string())
}

/// 1e-6 → "1 µs": tick labels in the unit that reads best.
fn seconds_label(s: f64) -> String {
    let (value, unit) = if s >= 1.0 {
        (s, "s")
    } else if s >= 1e-3 {
        (s * 1e3, "ms")
    } else if s >= 1e-6 {
        (s * 1e6, "µs")
    } else {
        (s * 1e9, "ns")
    };
    let rounded = (value * 1e3).round() / 1e3;
    format!("{rounded} {unit}")
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn a_long_series_keeps_every_peak_in_fewer_points() {
        let points: Vec<(f64, f64)> = (0..100_000)
            .map(|k| (k as f64, if k == 54_321 { 9.0 } else { (k % 7) as f64 }))
            .collect();
        let kept = envelope(points, 1000);
        assert!(kept.len() <= 2000);
        assert!(kept.contains(&(54_321.0, 9.0)));
        assert!(kept.windows(2).all(|w| w[0].0 < w[1].0));
    }
}
