//! The sweep's picture (`sweep.svg`, `sweep.png`): for one key, the measure against it with the
//! analytic margin's curve beside the simulated one; for two, a heatmap with the stability
//! boundary drawn between the cells that hold and those that do not.

use std::path::{Path, PathBuf};

use plotters::coord::Shift;
use plotters::prelude::*;

use super::{value_text, Measure, PointResult, SweepReport};
use crate::plot::{atomically, png_file, PlotError};

/// The figure a point is coloured or drawn by: the simulated maximum delay, the growth rate
/// (−inf: the response vanished, +inf: it left the small-signal region), or the outcome's
/// measure over its tolerance.
pub fn figure(measure: Measure, p: &PointResult) -> Option<f64> {
    match measure {
        Measure::MaxDelay => p.simulated_max_delay_s,
        Measure::Growth => p.growth_rate_per_s,
        Measure::Outcome => p.outcome_ratio,
    }
    .filter(|v| !v.is_nan())
}

/// What the figure is, for axis titles.
pub fn figure_name(measure: Measure) -> &'static str {
    match measure {
        Measure::MaxDelay => "simulated max delay, s",
        Measure::Growth => "small-signal growth rate, 1/s",
        Measure::Outcome => "outcome measure / tolerance (< 1 holds)",
    }
}

/// A key's distinct values, numbers ascending, then texts in order of appearance.
pub fn axis(report: &SweepReport, key: usize) -> Vec<toml::Value> {
    let mut values: Vec<toml::Value> = Vec::new();
    for p in &report.points {
        if !values.contains(&p.values[key]) {
            values.push(p.values[key].clone());
        }
    }
    values.sort_by(|a, b| match (a.as_float(), b.as_float()) {
        (Some(x), Some(y)) => x.total_cmp(&y),
        (Some(_), None) => std::cmp::Ordering::Less,
        (None, Some(_)) => std::cmp::Ordering::Greater,
        (None, None) => std::cmp::Ordering::Equal,
    });
    values
}

/// A heatmap: each point's (column, row) and the edges between cells whose verdicts differ.
#[derive(Debug, Clone, PartialEq)]
pub struct Heat {
    /// The first key's values (columns).
    pub columns: Vec<toml::Value>,
    /// The second key's values (rows).
    pub rows: Vec<toml::Value>,
    /// Each cell's figure and verdict, `[row][column]`.
    pub cells: Vec<Vec<(Option<f64>, Option<bool>)>>,
    /// Boundary segments in cell coordinates, ((x0, y0), (x1, y1)).
    pub boundary: Vec<((f64, f64), (f64, f64))>,
}

/// The heatmap of a two-key report (further keys: their first value's slice).
pub fn heat(report: &SweepReport) -> Heat {
    let (columns, rows) = (axis(report, 0), axis(report, 1));
    let mut cells = vec![vec![(None, None); columns.len()]; rows.len()];
    let rest: Vec<Option<&toml::Value>> = (2..report.keys.len())
        .map(|k| axis_first(report, k))
        .collect();
    for p in &report.points {
        if p.values[2..].iter().zip(&rest).any(|(v, r)| Some(v) != *r) {
            continue;
        }
        let c = columns.iter().position(|v| *v == p.values[0]);
        let r = rows.iter().position(|v| *v == p.values[1]);
        if let (Some(c), Some(r)) = (c, r) {
            cells[r][c] = (figure(report.measure, p), p.holds(report.at_delay_s));
        }
    }
    let mut boundary = Vec::new();
    for (r, row) in cells.iter().enumerate() {
        for (c, cell) in row.iter().enumerate() {
            let (x, y) = (c as f64, r as f64);
            let differs = |other: &(Option<f64>, Option<bool>)| matches!((cell.1, other.1), (Some(a), Some(b)) if a != b);
            if row.get(c + 1).is_some_and(differs) {
                boundary.push(((x + 0.5, y - 0.5), (x + 0.5, y + 0.5)));
            }
            if cells.get(r + 1).is_some_and(|up| differs(&up[c])) {
                boundary.push(((x - 0.5, y + 0.5), (x + 0.5, y + 0.5)));
            }
        }
    }
    Heat {
        columns,
        rows,
        cells,
        boundary,
    }
}

fn axis_first(report: &SweepReport, key: usize) -> Option<&toml::Value> {
    report.points.first().map(|p| &p.values[key])
}

/// Viridis, by five anchors: 0 dark blue to 1 yellow.
fn colour(f: f64) -> RGBColor {
    const ANCHORS: [(u8, u8, u8); 5] = [
        (68, 1, 84),
        (59, 82, 139),
        (33, 145, 140),
        (94, 201, 98),
        (253, 231, 37),
    ];
    let f = f.clamp(0.0, 1.0) * 4.0;
    let i = (f.floor() as usize).min(3);
    let t = f - i as f64;
    let mix = |a: u8, b: u8| (a as f64 + (b as f64 - a as f64) * t).round() as u8;
    let (a, b) = (ANCHORS[i], ANCHORS[i + 1]);
    RGBColor(mix(a.0, b.0), mix(a.1, b.1), mix(a.2, b.2))
}

/// Grey: a cell without a figure.
const NO_FIGURE: RGBColor = RGBColor(200, 200, 200);

/// Writes sweep.svg and sweep.png. One key: a curve; two or more: the heatmap of the first two.
pub fn draw(report: &SweepReport, out: &Path) -> Result<Vec<PathBuf>, PlotError> {
    let title = format!(
        "{}: {} over {}",
        report.scenario,
        figure_name(report.measure),
        report.keys.join(" × ")
    );
    let (svg, png) = (out.join("sweep.svg"), out.join("sweep.png"));
    let size = (900, 620);
    atomically(&svg, |tmp| {
        render(
            SVGBackend::new(tmp, size).into_drawing_area(),
            &title,
            report,
        )
    })?;
    atomically(&png, |tmp| {
        png_file(tmp, size, |area| render(area, &title, report))
    })?;
    Ok(vec![svg, png])
}

/// One key: the curve; more: the heatmap of the first two.
fn render<DB: DrawingBackend>(
    root: DrawingArea<DB, Shift>,
    title: &str,
    report: &SweepReport,
) -> Result<(), String>
where
    DB::ErrorType: 'static,
{
    root.fill(&WHITE).map_err(|e| e.to_string())?;
    match report.keys.len() {
        1 => draw_curve(root, title, report),
        _ => draw_heat(root, title, report),
    }
}

/// Tick label of position `x` on an axis of `values`.
fn tick(values: &[toml::Value], x: f64) -> String {
    let i = x.round();
    match (x - i).abs() < 1e-6 && i >= 0.0 && (i as usize) < values.len() {
        true => short(&values[i as usize]),
        false => String::new(),
    }
}

fn short(v: &toml::Value) -> String {
    match v.as_float() {
        // Four significant digits: 112.631579 reads 112.6.
        Some(x) => format!("{}", format!("{x:.3e}").parse::<f64>().unwrap_or(x)),
        None => {
            let text = value_text(v);
            let name = Path::new(&text)
                .file_name()
                .map(|n| n.to_string_lossy().into_owned());
            name.unwrap_or(text)
        }
    }
}

#[allow(
    clippy::too_many_lines,
    reason = "one chart's builder calls in drawing order (series, mesh, curves, verdict dots, legend)"
)]
fn draw_curve<DB: DrawingBackend>(
    root: DrawingArea<DB, Shift>,
    title: &str,
    report: &SweepReport,
) -> Result<(), String>
where
    DB::ErrorType: 'static,
{
    let values = axis(report, 0);
    let position = |p: &PointResult| values.iter().position(|v| *v == p.values[0]);
    let series = |f: &dyn Fn(&PointResult) -> Option<f64>| -> Vec<(f64, f64)> {
        let mut s: Vec<(f64, f64)> = report
            .points
            .iter()
            .filter_map(|p| Some((position(p)? as f64, f(p).filter(|v| v.is_finite())?)))
            .collect();
        s.sort_by(|a, b| a.0.total_cmp(&b.0));
        s
    };
    let simulated = series(&|p| figure(report.measure, p));
    let analytic = match report.measure {
        Measure::MaxDelay => series(&|p| p.analytic_delay_margin_s),
        _ => Vec::new(),
    };
    let threshold = match report.measure {
        Measure::MaxDelay => (report.at_delay_s > 0.0).then_some(report.at_delay_s),
        Measure::Growth => Some(0.0),
        Measure::Outcome => Some(1.0),
    };
    let ys = simulated
        .iter()
        .chain(&analytic)
        .map(|p| p.1)
        .chain(threshold);
    let (lo, hi) = ys.fold((f64::INFINITY, f64::NEG_INFINITY), |(a, b), y| {
        (a.min(y), b.max(y))
    });
    let (lo, hi) = match lo.is_finite() {
        true => (
            lo - 0.05 * (hi - lo).max(1e-9),
            hi + 0.05 * (hi - lo).max(1e-9),
        ),
        false => (0.0, 1.0),
    };
    let n = values.len().max(1) as f64;
    let mut chart = ChartBuilder::on(&root)
        .caption(title, ("sans-serif", 16))
        .margin(12)
        .x_label_area_size(40)
        .y_label_area_size(70)
        .build_cartesian_2d(-0.5..n - 0.5, lo..hi)
        .map_err(|e| e.to_string())?;
    chart
        .configure_mesh()
        .x_desc(report.keys[0].as_str())
        .y_desc(match report.measure {
            Measure::MaxDelay => "delay, s",
            m => figure_name(m),
        })
        .x_labels(values.len().min(12))
        .x_label_formatter(&|x| tick(&values, *x))
        .draw()
        .map_err(|e| e.to_string())?;
    let blue = RGBColor(31, 119, 180);
    chart
        .draw_series(LineSeries::new(simulated.clone(), blue.stroke_width(2)))
        .map_err(|e| e.to_string())?
        .label(figure_name(report.measure))
        .legend(move |(x, y)| PathElement::new(vec![(x, y), (x + 18, y)], blue));
    if !analytic.is_empty() {
        let orange = RGBColor(255, 127, 14);
        chart
            .draw_series(DashedLineSeries::new(
                analytic,
                8,
                5,
                orange.stroke_width(2),
            ))
            .map_err(|e| e.to_string())?
            .label("analytic delay margin of the point's design loop, s")
            .legend(move |(x, y)| PathElement::new(vec![(x, y), (x + 18, y)], orange));
    }
    if let Some(t) = threshold {
        chart
            .draw_series(LineSeries::new([(-0.5, t), (n - 0.5, t)], BLACK))
            .map_err(|e| e.to_string())?;
    }
    let verdicts = report.points.iter().filter_map(|p| {
        let (x, y) = (
            position(p)? as f64,
            figure(report.measure, p)?.clamp(lo, hi),
        );
        let colour = match p.holds(report.at_delay_s) {
            Some(true) => GREEN,
            Some(false) => RED,
            None => NO_FIGURE,
        };
        Some(Circle::new((x, y), 4, colour.filled()))
    });
    chart.draw_series(verdicts).map_err(|e| e.to_string())?;
    chart
        .configure_series_labels()
        .position(SeriesLabelPosition::UpperRight)
        .background_style(WHITE.mix(0.85))
        .border_style(BLACK)
        .draw()
        .map_err(|e| e.to_string())?;
    root.present().map_err(|e| e.to_string())
}

fn draw_heat<DB: DrawingBackend>(
    root: DrawingArea<DB, Shift>,
    title: &str,
    report: &SweepReport,
) -> Result<(), String>
where
    DB::ErrorType: 'static,
{
    let heat = heat(report);
    // ±inf take the ends of the scale.
    let figures = heat
        .cells
        .iter()
        .flatten()
        .filter_map(|c| c.0)
        .filter(|v| v.is_finite());
    let (lo, hi) = figures.fold((f64::INFINITY, f64::NEG_INFINITY), |(a, b), y| {
        (a.min(y), b.max(y))
    });
    let scale = |v: f64| match (v.is_finite(), hi > lo) {
        (false, _) => f64::from(u8::from(v > 0.0)),
        (true, true) => (v - lo) / (hi - lo),
        (true, false) => 0.5,
    };
    let (w, h) = (heat.columns.len() as f64, heat.rows.len() as f64);
    let legend = format!(
        "colour: {} from {} (dark) to {} (light); ±inf at the ends, grey: no figure; black \
         line: where the loop stops holding",
        figure_name(report.measure),
        short(&toml::Value::Float(lo)),
        short(&toml::Value::Float(hi))
    );
    let (top, bottom) = root.split_vertically(52);
    let text = |line: &str, y: i32, size: u32| {
        top.draw(&Text::new(line.to_owned(), (12, y), ("sans-serif", size)))
            .map_err(|e| e.to_string())
    };
    text(title, 8, 16)?;
    text(&legend, 30, 12)?;
    let mut chart = ChartBuilder::on(&bottom)
        .margin(12)
        .x_label_area_size(40)
        .y_label_area_size(80)
        .build_cartesian_2d(-0.5..w - 0.5, -0.5..h - 0.5)
        .map_err(|e| e.to_string())?;
    chart
        .configure_mesh()
        .disable_mesh()
        .x_desc(report.keys[0].as_str())
        .y_desc(report.keys[1].as_str())
        .x_labels(heat.columns.len().min(12))
        .y_labels(heat.rows.len().min(12))
        .x_label_formatter(&|x| tick(&heat.columns, *x))
        .y_label_formatter(&|y| tick(&heat.rows, *y))
        .draw()
        .map_err(|e| e.to_string())?;
    let cells = heat.cells.iter().enumerate().flat_map(|(r, row)| {
        row.iter().enumerate().map(move |(c, cell)| {
            let fill = cell.0.map_or(NO_FIGURE, |v| colour(scale(v)));
            let (x, y) = (c as f64, r as f64);
            Rectangle::new([(x - 0.5, y - 0.5), (x + 0.5, y + 0.5)], fill.filled())
        })
    });
    chart.draw_series(cells).map_err(|e| e.to_string())?;
    let edges = heat
        .boundary
        .iter()
        .map(|(a, b)| PathElement::new(vec![*a, *b], BLACK.stroke_width(4)));
    chart.draw_series(edges).map_err(|e| e.to_string())?;
    root.present().map_err(|e| e.to_string())
}

#[cfg(test)]
mod tests {
    use super::*;

    fn point(index: usize, a: f64, d: f64, stable: bool) -> PointResult {
        let mut p: PointResult = serde_json::from_value(serde_json::json!({
            "index": index, "values": [a, d],
            "analytic_delay_margin_s": null, "simulated_max_delay_s": null,
            "simulated_first_unstable_s": null, "two_stage_max_delay_s": null,
            "growth_rate_per_s": if stable { -1.0 } else { 1.0 }, "stable": stable,
            "stabilized": null, "outcome_kind": null, "outcome_ratio": null, "diverged": null,
            "failure": null
        }))
        .unwrap();
        p.values = vec![a.into(), d.into()];
        p
    }

    #[test]
    fn the_boundary_runs_between_cells_that_hold_and_cells_that_do_not() {
        // Two a's (columns) by three delays (rows): the loop holds below the staircase.
        let holds = [[true, true], [true, false], [false, false]];
        let mut points = Vec::new();
        for (r, row) in holds.iter().enumerate() {
            for (c, h) in row.iter().enumerate() {
                points.push(point(points.len(), 100.0 + c as f64, r as f64 * 0.01, *h));
            }
        }
        let report = SweepReport {
            scenario: "t".into(),
            keys: vec!["plant.a".into(), "delay".into()],
            measure: Measure::Growth,
            at_delay_s: 0.0,
            samples: None,
            shard: None,
            total_points: 6,
            failures: 0,
            points,
        };
        let h = heat(&report);
        assert_eq!((h.columns.len(), h.rows.len()), (2, 3));
        assert_eq!(h.cells[1][1], (Some(1.0), Some(false)));
        // Between rows 0|1 at column 1, rows 1|2 at column 0, and columns 0|1 in row 1.
        let mut edges = h.boundary.clone();
        edges.sort_by(|a, b| a.partial_cmp(b).unwrap());
        assert_eq!(
            edges,
            vec![
                ((-0.5, 1.5), (0.5, 1.5)),
                ((0.5, 0.5), (0.5, 1.5)),
                ((0.5, 0.5), (1.5, 0.5)),
            ]
        );
        assert_eq!(colour(0.0), RGBColor(68, 1, 84));
        assert_eq!(colour(1.0), RGBColor(253, 231, 37));
    }
}
