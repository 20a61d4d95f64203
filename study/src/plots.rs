//! PNG plots of a study (plotters), each with the CSV of what it shows.

use crate::stats::Estimate;
use crate::study::{column, is_metric, label, PlotKind, PlotSpec, StudyResult};
use plotters::prelude::*;

const COLOURS: [RGBColor; 8] = [
    RGBColor(214, 39, 40),
    RGBColor(31, 119, 180),
    RGBColor(44, 160, 44),
    RGBColor(255, 127, 14),
    RGBColor(148, 103, 189),
    RGBColor(140, 86, 75),
    RGBColor(227, 119, 194),
    RGBColor(127, 127, 127),
];

fn colour(i: usize) -> RGBColor {
    COLOURS[i % COLOURS.len()]
}

type E = String;

fn err<T: std::fmt::Display>(e: T) -> E {
    e.to_string()
}

/// A label for a tick of a log axis: 1, 2 and 5 of each decade, as a whole
/// number, and none for the other ticks (300, 400 ... 900 crowd each other
/// near 1 000).
pub fn log_tick_label(v: &f64) -> String {
    if !v.is_finite() || *v <= 0.0 {
        return String::new();
    }
    let decade = 10f64.powf(v.log10().floor());
    let lead = (v / decade).round();
    if [1.0, 2.0, 5.0].contains(&lead) && (v / decade - lead).abs() < 1e-6 {
        format!("{}", lead * decade)
    } else {
        String::new()
    }
}

/// A log-log chart of the benches.
pub type LogLog<'a, 'b> = ChartContext<'a, BitMapBackend<'b>, Cartesian2d<LogCoord<f64>, LogCoord<f64>>>;

/// A bench's log-log chart over `xs` by `ys` (each a (min, max) with some room added), its
/// grid drawn and its x ticks labelled by `log_tick_label`.
pub fn log_log_chart<'a, 'b>(
    root: &'a DrawingArea<BitMapBackend<'b>, plotters::coord::Shift>,
    caption: &str,
    xs: (f64, f64),
    ys: (f64, f64),
    desc: (&str, &str),
) -> Result<LogLog<'a, 'b>, E> {
    let mut chart = ChartBuilder::on(root)
        .caption(caption, ("sans-serif", 22))
        .margin(12)
        .x_label_area_size(40)
        .y_label_area_size(70)
        .build_cartesian_2d((xs.0 * 0.8..xs.1 * 1.25).log_scale(), (ys.0 * 0.5..ys.1 * 2.0).log_scale())
        .map_err(err)?;
    chart.configure_mesh().x_desc(desc.0).y_desc(desc.1).x_label_formatter(&log_tick_label).draw().map_err(err)?;
    Ok(chart)
}

/// One measured series of a log-log chart: a line through its points, each point marked.
pub fn log_log_series(
    chart: &mut LogLog<'_, '_>,
    label: &str,
    colour: RGBColor,
    pts: Vec<(f64, f64)>,
) -> Result<(), E> {
    chart
        .draw_series(LineSeries::new(pts.clone(), colour.stroke_width(2)))
        .map_err(err)?
        .label(label)
        .legend(move |(x, y)| PathElement::new(vec![(x, y), (x + 20, y)], colour.stroke_width(2)));
    chart.draw_series(pts.into_iter().map(|p| Circle::new(p, 4, colour.filled()))).map_err(err)?;
    Ok(())
}

/// Draw a chart's legend at `position` and write the picture out.
pub fn finish<'a, DB: DrawingBackend + 'a, CT: CoordTranslate>(
    mut chart: ChartContext<'a, DB, CT>,
    root: &DrawingArea<DB, plotters::coord::Shift>,
    position: SeriesLabelPosition,
) -> Result<(), E> {
    chart
        .configure_series_labels()
        .position(position)
        .label_font(("sans-serif", 16))
        .background_style(WHITE.mix(0.85))
        .border_style(BLACK)
        .draw()
        .map_err(err)?;
    root.present().map_err(err)
}

/// Draw every plot of the study's `[[plot]]` list into its folder.
pub fn draw_all(r: &StudyResult) -> Result<(), String> {
    for spec in &r.study.plot {
        // Trials read back from trials.csv carry no time series: keep the plot drawn from them.
        if spec.kind == PlotKind::Timeseries && r.from_csv > 0 {
            continue;
        }
        let path = r.dir.join(&spec.file);
        match spec.kind {
            PlotKind::Timeseries => timeseries(r, spec, &path),
            PlotKind::Lines => lines(r, spec, &path),
            PlotKind::Stacked => stacked(r, spec, &path),
        }
        .map_err(|e| format!("plot {}: {e}", spec.file))?;
    }
    Ok(())
}

fn timeseries(r: &StudyResult, spec: &PlotSpec, path: &std::path::Path) -> Result<(), E> {
    let field = spec.y.first().map(String::as_str).unwrap_or("collected");
    let col = column(field);
    let f = |row: &ikt_world::metrics::Row| row.value(col).unwrap_or(0.0);
    let series: Vec<(String, Vec<(u64, Estimate)>)> =
        (0..r.points.len()).map(|p| (r.points[p].label(), r.series(p, f))).collect();
    let xmax = series.iter().flat_map(|(_, s)| s.last().map(|x| x.0)).max().unwrap_or(1).max(1) as f64;
    // The band is clipped to what can be collected at most.
    let cap = match col {
        "total" => r.trials.iter().map(|t| t.metrics.targets as f64).fold(1.0f64, f64::max),
        _ => f64::INFINITY,
    };
    let ymax = series.iter().flat_map(|(_, s)| s.iter().map(|x| x.1.hi())).fold(1.0f64, f64::max).min(cap) * 1.05;
    let root = BitMapBackend::new(path, (1000, 620)).into_drawing_area();
    root.fill(&WHITE).map_err(err)?;
    let mut chart = frame(&root, &spec.title).build_cartesian_2d(0f64..xmax, 0f64..ymax).map_err(err)?;
    chart
        .configure_mesh()
        .x_desc(if spec.xlabel.is_empty() { "tick" } else { &spec.xlabel })
        .y_desc(if spec.ylabel.is_empty() { "targets collected" } else { &spec.ylabel })
        .label_style(("sans-serif", 16))
        .draw()
        .map_err(err)?;
    for (i, (name, s)) in series.iter().enumerate() {
        let c = colour(i);
        let mut band: Vec<(f64, f64)> = s.iter().map(|(t, e)| (*t as f64, e.hi().min(cap))).collect();
        band.extend(s.iter().rev().map(|(t, e)| (*t as f64, e.lo().max(0.0))));
        chart.draw_series(std::iter::once(Polygon::new(band, c.mix(0.18)))).map_err(err)?;
        chart
            .draw_series(LineSeries::new(s.iter().map(|(t, e)| (*t as f64, e.mean)), c.stroke_width(2)))
            .map_err(err)?
            .label(name.clone())
            .legend(move |(x, y)| PathElement::new(vec![(x, y), (x + 24, y)], c.stroke_width(3)));
    }
    finish(chart, &root, SeriesLabelPosition::LowerRight)
}

/// Every plot's frame: title, margins, label areas.
fn frame<'a, 'b, DB: DrawingBackend>(
    root: &'a DrawingArea<DB, plotters::coord::Shift>,
    title: &'b str,
) -> ChartBuilder<'a, 'b, DB> {
    let mut b = ChartBuilder::on(root);
    b.caption(title, ("sans-serif", 26)).margin(15).x_label_area_size(45).y_label_area_size(70);
    b
}

/// A categorical x axis: category i sits at x = i.
fn categories(xs: &[String]) -> std::ops::Range<f64> {
    -0.5..(xs.len() as f64 - 0.5)
}

/// The label of category `v` (only at whole positions).
fn category(xs: &[String], v: f64) -> String {
    let i = v.round();
    if (v - i).abs() < 1e-6 && i >= 0.0 {
        xs.get(i as usize).cloned().unwrap_or_default()
    } else {
        String::new()
    }
}

/// Values of a grid key, in grid order.
fn values(r: &StudyResult, key: &str) -> Vec<String> {
    let mut v: Vec<String> = vec![];
    for p in &r.points {
        if let Some(x) = p.get(key) {
            if !v.iter().any(|y| y == x) {
                v.push(x.to_string());
            }
        }
    }
    v
}

/// The grid point at x (and series value s), among those the plot's `at` keeps.
fn lookup(r: &StudyResult, spec: &PlotSpec, x: (&str, &str), s: Option<(&str, &str)>) -> Option<usize> {
    let mut want = vec![x];
    want.extend(s);
    want.extend(spec.at.iter().map(|(k, v)| (k.as_str(), v.as_str())));
    r.find(&want)
}

fn lines(r: &StudyResult, spec: &PlotSpec, path: &std::path::Path) -> Result<(), E> {
    let xk = spec.x.as_deref().ok_or("lines need x")?;
    let m = spec.y.first().map(String::as_str).ok_or("lines need y")?;
    let xs = values(r, xk);
    let ss = spec.series.as_deref().map(|k| values(r, k)).unwrap_or_else(|| vec![String::new()]);
    let mut ymax = 1.0f64;
    let mut data = vec![];
    for s in &ss {
        let pts: Vec<(usize, Estimate)> = xs
            .iter()
            .enumerate()
            .filter_map(|(i, x)| {
                let sk = spec.series.as_deref().map(|k| (k, s.as_str()));
                lookup(r, spec, (xk, x), sk).map(|p| (i, r.estimate(p, m)))
            })
            .collect();
        ymax = pts.iter().map(|(_, e)| e.hi()).fold(ymax, f64::max);
        data.push((s.clone(), pts));
    }
    let root = BitMapBackend::new(path, (1000, 620)).into_drawing_area();
    root.fill(&WHITE).map_err(err)?;
    let mut chart = frame(&root, &spec.title).build_cartesian_2d(categories(&xs), 0f64..ymax * 1.08).map_err(err)?;
    let fmt = |v: &f64| category(&xs, *v);
    chart
        .configure_mesh()
        .x_labels(xs.len() * 2 + 1)
        .x_label_formatter(&fmt)
        .x_desc(if spec.xlabel.is_empty() { xk } else { &spec.xlabel })
        .y_desc(if spec.ylabel.is_empty() { label(m) } else { spec.ylabel.clone() })
        .label_style(("sans-serif", 16))
        .draw()
        .map_err(err)?;
    for (i, (name, pts)) in data.iter().enumerate() {
        let c = colour(i);
        let shift = (i as f64 - (data.len() as f64 - 1.0) / 2.0) * 0.03;
        chart
            .draw_series(LineSeries::new(pts.iter().map(|(x, e)| (*x as f64 + shift, e.mean)), c.stroke_width(2)))
            .map_err(err)?
            .label(if name.is_empty() { label(m) } else { name.clone() })
            .legend(move |(x, y)| PathElement::new(vec![(x, y), (x + 24, y)], c.stroke_width(3)));
        chart
            .draw_series(
                pts.iter()
                    .map(|(x, e)| ErrorBar::new_vertical(*x as f64 + shift, e.lo(), e.mean, e.hi(), c.filled(), 8)),
            )
            .map_err(err)?;
    }
    finish(chart, &root, SeriesLabelPosition::MiddleRight)
}

fn stacked(r: &StudyResult, spec: &PlotSpec, path: &std::path::Path) -> Result<(), E> {
    let xk = spec.x.as_deref().ok_or("stacked needs x")?;
    let xs = values(r, xk);
    let ss = spec.series.as_deref().map(|k| values(r, k)).unwrap_or_else(|| vec![String::new()]);
    let groups = ss.len() as f64;
    let width = 0.8 / groups;
    let mut bars = vec![];
    let mut ymax = 1.0f64;
    for (xi, x) in xs.iter().enumerate() {
        for (si, s) in ss.iter().enumerate() {
            let sk = spec.series.as_deref().map(|k| (k, s.as_str()));
            let Some(p) = lookup(r, spec, (xk, x), sk) else { continue };
            let parts: Vec<f64> = spec.y.iter().map(|m| r.estimate(p, m).mean).collect();
            ymax = ymax.max(parts.iter().sum());
            let x0 = xi as f64 - 0.4 + si as f64 * width;
            bars.push((x0, s.clone(), parts));
        }
    }
    let root = BitMapBackend::new(path, (1100, 640)).into_drawing_area();
    root.fill(&WHITE).map_err(err)?;
    // Headroom above the bars for the legend.
    let top = ymax * (1.15 + 0.08 * spec.y.len() as f64);
    let mut chart = frame(&root, &spec.title).build_cartesian_2d(categories(&xs), 0f64..top).map_err(err)?;
    let fmt = |v: &f64| category(&xs, *v);
    chart
        .configure_mesh()
        .disable_x_mesh()
        .x_labels(xs.len() * 2 + 1)
        .x_label_formatter(&fmt)
        .x_desc(if spec.xlabel.is_empty() { xk } else { &spec.xlabel })
        .y_desc(if spec.ylabel.is_empty() { "mean over trials" } else { &spec.ylabel })
        .label_style(("sans-serif", 16))
        .draw()
        .map_err(err)?;
    for (ci, m) in spec.y.iter().enumerate() {
        let c = colour(ci + 1);
        let rects: Vec<Rectangle<(f64, f64)>> = bars
            .iter()
            .map(|(x0, _, parts)| {
                let base: f64 = parts[..ci].iter().sum();
                Rectangle::new([(x0 + 0.01, base), (x0 + width - 0.01, base + parts[ci])], c.filled())
            })
            .collect();
        chart
            .draw_series(rects)
            .map_err(err)?
            .label(label(m))
            .legend(move |(x, y)| Rectangle::new([(x, y - 6), (x + 16, y + 6)], c.filled()));
    }
    if spec.series.is_some() {
        // Name each bar's series above it.
        chart
            .draw_series(bars.iter().map(|(x0, s, parts)| {
                Text::new(s.clone(), (x0 + width * 0.15, parts.iter().sum::<f64>() + ymax * 0.02), ("sans-serif", 14))
            }))
            .map_err(err)?;
    }
    finish(chart, &root, SeriesLabelPosition::UpperLeft)
}

/// The numbers behind a lines/stacked plot: one row per point, mean and CI of each y.
pub fn write_plot_csv(r: &StudyResult, spec: &PlotSpec) -> Result<(), String> {
    let file = r.dir.join(spec.file.replace(".png", ".csv"));
    let mut w = csv::Writer::from_path(file).map_err(|e| e.to_string())?;
    let keys = r.keys();
    let ys: Vec<&str> = spec.y.iter().map(String::as_str).filter(|m| is_metric(m)).collect();
    let mut head = keys.clone();
    for m in &ys {
        head.push(format!("{m}_mean"));
        head.push(format!("{m}_ci95"));
    }
    w.write_record(&head).map_err(|e| e.to_string())?;
    for (pi, p) in r.points.iter().enumerate() {
        let mut rec: Vec<String> = p.0.iter().map(|(_, v)| v.clone()).collect();
        for m in &ys {
            let e = r.estimate(pi, m);
            rec.push(format!("{:.4}", e.mean));
            rec.push(format!("{:.4}", e.ci));
        }
        w.write_record(&rec).map_err(|e| e.to_string())?;
    }
    w.flush().map_err(|e| e.to_string())
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn a_log_axis_labels_one_two_and_five_of_each_decade() {
        let shown: Vec<String> = [40.0, 100.0, 200.0, 300.0, 500.0, 900.0, 1000.0, 2000.0, 0.5, 0.0, f64::NAN]
            .iter()
            .map(log_tick_label)
            .collect();
        assert_eq!(shown, ["", "100", "200", "", "500", "", "1000", "2000", "0.5", "", ""]);
    }
}
