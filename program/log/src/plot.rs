//! The pictures: the error plot, the latency histogram and the sweep maps (SVG).
use crate::{axis_names, PlotPoints, PLOT_FLOOR};
use std::path::Path;

/// What a legend entry shows beside its label.
#[derive(Clone, Copy, Debug)]
enum Mark {
    /// A line of this colour and width.
    Line(plotters::style::RGBColor, u32),
    /// A translucent box with an edge on its left: a shaded span.
    Span(plotters::style::RGBColor),
    /// A filled triangle.
    Triangle(plotters::style::RGBColor),
    /// A cross.
    Cross(plotters::style::RGBColor),
}

/// The legend's font size and row height, px.
const LEGEND_FONT: u32 = 13;
const LEGEND_ROW: i32 = 20;

/// The colour of the safe-stop spans of the error plot (`#FF8C00`).
const SAFE_STOP_COLOR: plotters::style::RGBColor = plotters::style::RGBColor(255, 140, 0);
/// The colour of the re-arm markers (`#008000`).
const REARM_COLOR: plotters::style::RGBColor = plotters::style::RGBColor(0, 128, 0);
/// The colour of the orientation angle (`#9400D3`).
const ORIENTATION_COLOR: plotters::style::RGBColor = plotters::style::RGBColor(148, 0, 211);
/// The colour of the latency plot's deadline (`#FF8C00`).
const DEADLINE_COLOR: plotters::style::RGBColor = plotters::style::RGBColor(255, 140, 0);

/// The width of a legend panel that holds `entries`, px (the SVG backend's text estimate).
fn legend_width(entries: &[(String, Mark)]) -> u32 {
    let chars = entries
        .iter()
        .map(|(l, _)| l.chars().count())
        .max()
        .unwrap_or(0);
    (60 + (chars as f64 * 0.5 * LEGEND_FONT as f64) as u32).clamp(140, 480)
}

/// The height of a legend box of `n` entries, px.
fn legend_height(n: usize) -> i32 {
    10 + LEGEND_ROW * n as i32
}

/// Draws a legend box of `entries` into `area` (a panel split from the root beside or above
/// the chart, so that it never covers the data), from `top` px down.
fn draw_legend(
    area: &plotters::drawing::DrawingArea<
        plotters::prelude::SVGBackend<'_>,
        plotters::coord::Shift,
    >,
    entries: &[(String, Mark)],
    top: i32,
) -> Result<(), Box<dyn std::error::Error>> {
    use plotters::prelude::*;
    use plotters::style::text_anchor::{HPos, Pos, VPos};
    if entries.is_empty() {
        return Ok(());
    }
    let (w, _) = area.dim_in_pixel();
    let x0 = 6;
    let x1 = (x0 + legend_width(entries) as i32 - 12).min(w as i32 - 6);
    let y1 = top + legend_height(entries.len());
    area.draw(&Rectangle::new([(x0, top), (x1, y1)], WHITE.filled()))?;
    area.draw(&Rectangle::new([(x0, top), (x1, y1)], BLACK))?;
    let font: TextStyle = ("sans-serif", LEGEND_FONT).into_font().into();
    let font = font.pos(Pos::new(HPos::Left, VPos::Center));
    for (i, (label, mark)) in entries.iter().enumerate() {
        let y = top + 5 + LEGEND_ROW * i as i32 + LEGEND_ROW / 2;
        let (a, b) = (x0 + 8, x0 + 34);
        match *mark {
            Mark::Line(c, width) => area.draw(&PathElement::new(
                vec![(a, y), (b, y)],
                c.stroke_width(width),
            ))?,
            Mark::Span(c) => {
                area.draw(&Rectangle::new(
                    [(a, y - 6), (b, y + 6)],
                    c.mix(0.25).filled(),
                ))?;
                area.draw(&PathElement::new(vec![(a, y - 6), (a, y + 6)], c))?;
            }
            Mark::Triangle(c) => {
                area.draw(&PathElement::new(vec![(a + 13, y - 8), (a + 13, y + 8)], c))?;
                area.draw(&TriangleMarker::new((a + 13, y - 2), 6, c.filled()))?;
            }
            Mark::Cross(c) => area.draw(&Cross::new(((a + b) / 2, y), 4, c))?,
        }
        area.draw_text(label, &font, (b + 8, y))?;
    }
    Ok(())
}

/// A log axis label: the power of ten as `1e-3`.
fn log_label(v: f64) -> String {
    format!("{v:.0e}")
}

/// A value as the error plot draws it: |v|, at least [`PLOT_FLOOR`]; None if not finite.
fn floored(v: f64) -> Option<f64> {
    v.is_finite().then(|| v.abs().max(PLOT_FLOOR))
}

/// The range of a log axis holding `values` (each already [`floored`]): whole decades, at
/// least three of them (so that the axis is labelled by powers of ten alone: over fewer,
/// plotters adds 2×, 3×, … 9× labels).
fn log_range(values: impl Iterator<Item = f64>) -> (f64, f64) {
    let (mut min, mut max) = (f64::INFINITY, f64::NEG_INFINITY);
    for v in values.filter(|v| v.is_finite() && *v > 0.0) {
        min = min.min(v);
        max = max.max(v);
    }
    if !min.is_finite() {
        return (PLOT_FLOOR / 10.0, PLOT_FLOOR * 100.0);
    }
    let lo = 10f64.powi((min * 0.99).log10().floor() as i32);
    let hi = 10f64.powi((max * 1.01).log10().ceil() as i32);
    (lo.min(hi / 1000.0), hi)
}

/// Draws the error against time on log axes, like the paper's Figs 4–8 but with the steady
/// error visible: |e_i| of each position axis and |e| (m, left axis; values below
/// [`PLOT_FLOOR`], zeros among them, at the floor), for a pose task (`d` = 6) the orientation
/// angle (rad, right axis), the safe stops as shaded spans (a line where each begins) and the
/// re-arms as green lines with a triangle; the legend beside the chart.
pub fn write_plot(path: &Path, title: &str, d: usize, plot: &PlotPoints) -> std::io::Result<()> {
    use plotters::prelude::*;
    let p = d.min(3);
    let pose = d == 6;
    let points = &plot.points();
    let t_end = points.last().map_or(1.0, |r| r.t).max(1e-3);
    let (lo, hi) = log_range(points.iter().flat_map(|r| {
        r.e.iter()
            .take(p)
            .chain(std::iter::once(&r.norm))
            .filter_map(|v| floored(*v))
    }));
    let (olo, ohi) = log_range(
        points
            .iter()
            .filter_map(|r| r.orientation.and_then(floored)),
    );
    let colors = [BLUE, RED, GREEN];
    let names = axis_names(d);
    let mut legend: Vec<(String, Mark)> = (0..p)
        .map(|i| (format!("|e_{}|", names[i]), Mark::Line(colors[i], 1)))
        .collect();
    legend.push(("|e|".into(), Mark::Line(BLACK, 2)));
    if pose {
        legend.push((
            "orientation angle (right axis)".into(),
            Mark::Line(ORIENTATION_COLOR, 1),
        ));
    }
    if plot.safe_stop_count() > 0 {
        legend.push((
            format!("safe stop ({})", plot.safe_stop_count()),
            Mark::Span(SAFE_STOP_COLOR),
        ));
    }
    if plot.rearm_count() > 0 {
        let more = plot.rearm_count() - plot.rearms().len() as u64;
        legend.push((
            if more > 0 {
                format!("re-arm ({}, {more} not drawn)", plot.rearm_count())
            } else {
                format!("re-arm ({})", plot.rearm_count())
            },
            Mark::Triangle(REARM_COLOR),
        ));
    }
    let lw = legend_width(&legend);
    let w = 900 + lw;
    let mut svg = String::new();
    let root = SVGBackend::with_string(&mut svg, (w, 500)).into_drawing_area();
    let draw = || -> Result<(), Box<dyn std::error::Error>> {
        root.fill(&WHITE)?;
        let body = root.titled(title, ("sans-serif", 20))?;
        let (area, side) = body.split_horizontally(w - lw);
        let label = |v: &f64| log_label(*v);
        let mut chart = ChartBuilder::on(&area)
            .margin(10)
            .x_label_area_size(40)
            .y_label_area_size(70)
            .right_y_label_area_size(if pose { 70 } else { 0 })
            .build_cartesian_2d(0.0..t_end, (lo..hi).log_scale())?
            .set_secondary_coord(0.0..t_end, (olo..ohi).log_scale());
        chart
            .configure_mesh()
            .x_desc("t [s]")
            .y_desc(format!(
                "position error [m], log (floor {})",
                log_label(PLOT_FLOOR)
            ))
            .y_label_formatter(&label)
            .draw()?;
        if pose {
            chart
                .configure_secondary_axes()
                .y_desc("orientation error [rad], log")
                .y_label_formatter(&label)
                .draw()?;
        }
        for &(a, b) in plot.safe_stops() {
            chart.draw_series(std::iter::once(Rectangle::new(
                [(a, lo), (b, hi)],
                SAFE_STOP_COLOR.mix(0.25).filled(),
            )))?;
            chart.draw_series(std::iter::once(PathElement::new(
                vec![(a, lo), (a, hi)],
                SAFE_STOP_COLOR,
            )))?;
        }
        for (i, color) in colors.iter().enumerate().take(p) {
            chart.draw_series(LineSeries::new(
                points
                    .iter()
                    .filter_map(move |r| floored(r.e[i]).map(|v| (r.t, v))),
                *color,
            ))?;
        }
        chart.draw_series(LineSeries::new(
            points
                .iter()
                .filter_map(|r| floored(r.norm).map(|v| (r.t, v))),
            BLACK.stroke_width(2),
        ))?;
        if pose {
            chart.draw_secondary_series(LineSeries::new(
                points
                    .iter()
                    .filter_map(|r| r.orientation.and_then(floored).map(|v| (r.t, v))),
                ORIENTATION_COLOR,
            ))?;
        }
        // The triangles just under the top edge.
        let mark_y = 10f64.powf(hi.log10() - 0.03 * (hi.log10() - lo.log10()));
        for &t in plot.rearms() {
            chart.draw_series(std::iter::once(PathElement::new(
                vec![(t, lo), (t, hi)],
                REARM_COLOR.stroke_width(2),
            )))?;
            chart.draw_series(std::iter::once(TriangleMarker::new(
                (t, mark_y),
                6,
                REARM_COLOR.filled(),
            )))?;
        }
        draw_legend(&side, &legend, 10)?;
        root.present()?;
        Ok(())
    };
    draw().map_err(|e| std::io::Error::other(e.to_string()))?;
    drop(root);
    crate::write_report(path, svg.as_bytes())
}

/// Draws latency histograms (log-spaced buckets, µs on a log axis) as SVG: one series per
/// named histogram, counts on a log axis so the tail stays visible, the deadline (µs after
/// the start of each slot, where there is one) as a vertical line, and the legend beside the
/// chart.
pub fn write_latency_plot(
    path: &Path,
    title: &str,
    series: &[(&str, &[(f64, u64)])],
    deadline_us: Option<f64>,
) -> std::io::Result<()> {
    use plotters::prelude::*;
    let deadline = deadline_us.filter(|d| d.is_finite() && *d > 0.0);
    let (mut lo, mut hi, mut top) = (f64::MAX, 1.0f64, 1u64);
    for (_, b) in series {
        for (x, c) in b.iter() {
            lo = lo.min(*x);
            hi = hi.max(*x);
            top = top.max(*c);
        }
    }
    if let Some(d) = deadline {
        lo = lo.min(d);
        hi = hi.max(d);
    }
    if lo == f64::MAX {
        lo = 0.1;
    }
    let colors = [BLUE, RED, BLACK, GREEN, MAGENTA];
    let mut legend: Vec<(String, Mark)> = series
        .iter()
        .enumerate()
        .map(|(i, (name, _))| (name.to_string(), Mark::Line(colors[i % colors.len()], 1)))
        .collect();
    if let Some(d) = deadline {
        legend.push((
            format!("deadline, {d} µs after the slot"),
            Mark::Line(DEADLINE_COLOR, 2),
        ));
    }
    let lw = legend_width(&legend);
    let w = 900 + lw;
    let mut svg = String::new();
    let root = SVGBackend::with_string(&mut svg, (w, 500)).into_drawing_area();
    let draw = || -> Result<(), Box<dyn std::error::Error>> {
        root.fill(&WHITE)?;
        let body = root.titled(title, ("sans-serif", 20))?;
        let (area, side) = body.split_horizontally(w - lw);
        let (y0, y1) = (0.8, top as f64 * 2.0);
        let mut chart = ChartBuilder::on(&area)
            .margin(10)
            .x_label_area_size(40)
            .y_label_area_size(60)
            .build_cartesian_2d(
                (lo.max(0.01) * 0.8..hi * 1.25).log_scale(),
                (y0..y1).log_scale(),
            )?;
        chart
            .configure_mesh()
            .x_desc("latency [µs]")
            .y_desc("count")
            .draw()?;
        for (i, (_, b)) in series.iter().enumerate() {
            let color = colors[i % colors.len()];
            chart.draw_series(LineSeries::new(
                b.iter().map(|(x, c)| (*x, *c as f64)),
                color,
            ))?;
        }
        if let Some(d) = deadline {
            chart.draw_series(std::iter::once(PathElement::new(
                vec![(d, y0), (d, y1)],
                DEADLINE_COLOR.stroke_width(2),
            )))?;
        }
        draw_legend(&side, &legend, 10)?;
        root.present()?;
        Ok(())
    };
    draw().map_err(|e| std::io::Error::other(e.to_string()))?;
    drop(root);
    crate::write_report(path, svg.as_bytes())
}

/// The name of a swept field on a map's axis, with its unit: `jacobian_error.k` is
/// "k (Jacobian error)", `controller.relaxation` "λ (relaxation)", `noise.xd`
/// "Ẋ noise σ [m/s]" (and the other sensor noises alike); any other path as it is.
pub fn axis_label(path: &str) -> String {
    match path {
        "jacobian_error.k" => "k (Jacobian error)",
        "controller.relaxation" => "λ (relaxation)",
        "controller.k_max" => "k_max (λ = 1 − k_max)",
        "noise.q" => "q noise σ [rad]",
        "noise.qd" => "q̇ noise σ [rad/s]",
        "noise.qdd" => "q̈ noise σ [rad/s²]",
        "noise.x" => "X noise σ [m]",
        "noise.xd" => "Ẋ noise σ [m/s]",
        "noise.xdd" => "Ẍ noise σ [m/s²]",
        other => other,
    }
    .to_string()
}

/// The cells of a sweep map: (x, y, RMS error over the last second, finished `ok`) of each
/// row whose two map axes are numbers.
fn map_cells(
    grid: &armloop_sweep::grid::Grid,
    rows: &[(usize, Vec<String>)],
    (xi, yi): (usize, usize),
) -> Vec<(f64, f64, f64, bool)> {
    let n_axes = grid.axes.len();
    let cell = |r: &(usize, Vec<String>)| -> Option<(f64, f64, f64, bool)> {
        let c = &r.1;
        let x = c.get(xi)?.parse::<f64>().ok()?;
        let y = c.get(yi)?.parse::<f64>().ok()?;
        let ok = c.get(n_axes).is_some_and(|s| s == "ok");
        let rms = c
            .get(n_axes + 5)
            .and_then(|s| s.parse::<f64>().ok())
            .unwrap_or(f64::NAN);
        Some((x, y, rms, ok))
    };
    rows.iter().filter_map(cell).collect()
}

/// The range of log₁₀ of the RMS error over the points of a sweep map that finished `ok` with
/// an error above 0 (None: no such point): what [`write_sweep_map`] colours by without a
/// `scale`. The union of two maps' ranges is the shared scale that makes them comparable.
pub fn sweep_map_range(
    grid: &armloop_sweep::grid::Grid,
    rows: &[(usize, Vec<String>)],
    axes: (usize, usize),
) -> Option<(f64, f64)> {
    map_cells(grid, rows, axes)
        .iter()
        .filter(|c| c.3 && c.2 > 0.0 && c.2.is_finite())
        .map(|c| c.2.log10())
        .fold(None, |r, l| match r {
            None => Some((l, l)),
            Some((a, b)) => Some((l.min(a), l.max(b))),
        })
}

/// The colour of log₁₀ RMS `l` on the scale `(lo, hi)`: blue at `lo` and below, red at `hi`
/// and above.
fn map_color(l: f64, (lo, hi): (f64, f64)) -> plotters::style::RGBAColor {
    use plotters::style::{Color, HSLColor};
    let t = ((l - lo) / (hi - lo)).clamp(0.0, 1.0);
    let t = if t.is_finite() { t } else { 0.0 };
    HSLColor(0.66 * (1.0 - t), 0.8, 0.5).to_rgba()
}

/// The map of a sweep over two numeric axes (`axes`: their indices in the grid): each point a
/// cell coloured by log₁₀ of its RMS error over the last second (blue small, red large; the
/// colour bar beside the map gives the scale, in log₁₀ m), a black cross on grey where the run
/// did not finish `ok` (diverged, or the reflex's safe stop), and, with `boundary` = (k, λ)
/// axes, the analytic stability boundary k = 1 − λ/2 of the causal law. The axes are named
/// by [`axis_label`]; the legend is above the map. `scale`: the colour range of log₁₀ RMS
/// (low, high), shared by maps meant to be compared (cells beyond it take its end colours);
/// None: this map's own range ([`sweep_map_range`]). With more than two axes, the first point
/// of each cell is drawn.
///
/// # Errors
/// A `scale` that is not two finite numbers, low below high; a map that cannot be written.
pub fn write_sweep_map(
    path: &Path,
    title: &str,
    grid: &armloop_sweep::grid::Grid,
    rows: &[(usize, Vec<String>)],
    axes: (usize, usize),
    boundary: Option<(usize, usize)>,
    scale: Option<(f64, f64)>,
) -> std::io::Result<()> {
    use plotters::prelude::*;
    if let Some((a, b)) = scale {
        if !(a.is_finite() && b.is_finite() && a < b) {
            return Err(std::io::Error::new(
                std::io::ErrorKind::InvalidInput,
                format!("map scale ({a}, {b}): need two finite numbers, low below high"),
            ));
        }
    }
    let (xi, yi) = axes;
    let nums = |i: usize| -> Vec<f64> {
        grid.axes[i]
            .values
            .iter()
            .filter_map(|v| match v {
                armloop_sweep::grid::Value::Num(x) => Some(*x),
                armloop_sweep::grid::Value::Text(_) => None,
            })
            .collect()
    };
    let (xs, ys) = (nums(xi), nums(yi));
    let step = |v: &[f64]| {
        v.windows(2)
            .map(|w| (w[1] - w[0]).abs())
            .filter(|d| *d > 0.0)
            .fold(f64::INFINITY, f64::min)
    };
    let (dx, dy) = (step(&xs), step(&ys));
    let dx = if dx.is_finite() { dx } else { 1.0 };
    let dy = if dy.is_finite() { dy } else { 1.0 };
    let lo = |v: &[f64]| v.iter().cloned().fold(f64::INFINITY, f64::min);
    let hi = |v: &[f64]| v.iter().cloned().fold(f64::NEG_INFINITY, f64::max);
    let cells = map_cells(grid, rows, axes);
    let range = scale.or_else(|| sweep_map_range(grid, rows, axes));
    // A bar of some height even for one value (or none).
    let range = match range {
        Some((a, b)) if b > a => (a, b),
        Some((a, _)) => (a - 0.5, a + 0.5),
        None => (-6.0, -3.0),
    };
    let mut legend: Vec<(String, Mark)> = Vec::new();
    if boundary.is_some() {
        legend.push((
            "k = 1 − λ/2 (|1 − g| = 1, g = λ/(1 − k))".into(),
            Mark::Line(BLACK, 2),
        ));
    }
    if cells.iter().any(|c| !c.3) {
        legend.push((
            "not ok: diverged, safe stop or off track".into(),
            Mark::Cross(BLACK),
        ));
    }
    let strip = if legend.is_empty() {
        0
    } else {
        legend_height(legend.len()) as u32 + 10
    };
    let (map_w, bar_w) = (800u32, 140u32);
    let mut svg = String::new();
    let root = SVGBackend::with_string(&mut svg, (map_w + bar_w, 700 + strip)).into_drawing_area();
    let draw = || -> Result<(), Box<dyn std::error::Error>> {
        root.fill(&WHITE)?;
        let body = root.titled(title, ("sans-serif", 18))?;
        let body = if legend.is_empty() {
            body
        } else {
            let (top, rest) = body.split_vertically(strip);
            draw_legend(&top, &legend, 5)?;
            rest
        };
        let (area, side) = body.split_horizontally(map_w);
        let mut chart = ChartBuilder::on(&area)
            .margin(10)
            .x_label_area_size(45)
            .y_label_area_size(60)
            .build_cartesian_2d(
                lo(&xs) - dx / 2.0..hi(&xs) + dx / 2.0,
                lo(&ys) - dy / 2.0..hi(&ys) + dy / 2.0,
            )?;
        chart
            .configure_mesh()
            .x_desc(axis_label(&grid.axes[xi].path))
            .y_desc(axis_label(&grid.axes[yi].path))
            .disable_mesh()
            .draw()?;
        let mut seen = std::collections::HashSet::new();
        for &(x, y, rms, ok) in &cells {
            if !seen.insert((x.to_bits(), y.to_bits())) {
                continue;
            }
            let color = if ok && rms > 0.0 && rms.is_finite() {
                map_color(rms.log10(), range)
            } else if ok {
                // No error at all: the bottom of the scale.
                map_color(range.0, range)
            } else {
                RGBColor(235, 235, 235).to_rgba()
            };
            chart.draw_series(std::iter::once(Rectangle::new(
                [(x - dx / 2.0, y - dy / 2.0), (x + dx / 2.0, y + dy / 2.0)],
                color.filled(),
            )))?;
            if !ok {
                chart.draw_series(std::iter::once(Cross::new((x, y), 4, BLACK)))?;
            }
        }
        if let Some((k, l)) = boundary {
            // k = 1 − λ/2, drawn in the map's axes (k and λ may be either).
            let pts: Vec<(f64, f64)> = (0..=200)
                .map(|i| {
                    let lam = lo(&nums(l)) - dy
                        + i as f64 / 200.0 * (hi(&nums(l)) - lo(&nums(l)) + 2.0 * dy);
                    let kv = 1.0 - lam / 2.0;
                    if (k, l) == (xi, yi) {
                        (kv, lam)
                    } else {
                        (lam, kv)
                    }
                })
                .collect();
            chart.draw_series(LineSeries::new(pts, BLACK.stroke_width(2)))?;
        }
        // The colour bar, its plotting area level with the map's (same margins and bottom
        // label area).
        // Its ticks and unit on its left: plotters draws a chart's own y labels there.
        let mut bar = ChartBuilder::on(&side)
            .margin(10)
            .margin_right(30)
            .x_label_area_size(45)
            .y_label_area_size(70)
            .build_cartesian_2d(0.0..1.0, range.0..range.1)?;
        let tick = |v: &f64| format!("{v:.1}");
        bar.configure_mesh()
            .disable_mesh()
            .disable_x_axis()
            .y_desc(if scale.is_some() {
                "log₁₀ RMS error [m], shared scale"
            } else {
                "log₁₀ RMS error [m]"
            })
            .y_label_formatter(&tick)
            .y_label_style(("sans-serif", 14))
            .axis_desc_style(("sans-serif", 15))
            .draw()?;
        const STEPS: usize = 128;
        let at = |i: usize| range.0 + (range.1 - range.0) * i as f64 / STEPS as f64;
        bar.draw_series((0..STEPS).map(|i| {
            Rectangle::new(
                [(0.0, at(i)), (1.0, at(i + 1))],
                map_color((at(i) + at(i + 1)) / 2.0, range).filled(),
            )
        }))?;
        bar.draw_series(std::iter::once(Rectangle::new(
            [(0.0, range.0), (1.0, range.1)],
            BLACK,
        )))?;
        root.present()?;
        Ok(())
    };
    draw().map_err(|e| std::io::Error::other(e.to_string()))?;
    drop(root);
    crate::write_report(path, svg.as_bytes())
}
