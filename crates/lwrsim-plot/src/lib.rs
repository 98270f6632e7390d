//! A run's grid figures without matplotlib: panels of time series over one time
//! axis (a row per joint or coordinate, a column per quantity), laid out by
//! plotters as SVG and rasterised by resvg (anti-aliased, its text in the font
//! given) into a PNG, in tens of milliseconds where matplotlib takes a second
//! to import and another to draw.
//!
//! What the panels show (data, units, labels, colours) is the caller's
//! (lwrsim.viz.grids); this crate only draws it. The layout follows the
//! matplotlib figures drawn from the same description (lwrsim.viz.plots):
//! margins in inches, text sizes in points, scaled by the pixels per point.

use std::sync::Arc;

use plotters::coord::Shift;
use plotters::prelude::*;
use plotters::style::text_anchor::{HPos, Pos, VPos};
use resvg::tiny_skia;
use resvg::usvg;
pub use resvg::usvg::fontdb::Database;

/// How a line is stroked.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum Dash {
    Solid,
    Dashed,
    Dotted,
}

/// A stroke: colour (sRGB), opacity, width in pixels, dash.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Stroke {
    pub color: [u8; 3],
    pub alpha: f64,
    pub width: f64,
    pub dash: Dash,
}

/// y(x) as a polyline (already reduced to what the pixels show).
#[derive(Clone, Debug)]
pub struct Line {
    pub x: Vec<f64>,
    pub y: Vec<f64>,
    pub stroke: Stroke,
    pub label: Option<String>,
}

/// Filled dots at (x, y), radius in pixels.
#[derive(Clone, Debug)]
pub struct Dots {
    pub x: Vec<f64>,
    pub y: Vec<f64>,
    pub color: [u8; 3],
    pub radius: f64,
    pub label: Option<String>,
}

/// A line across the panel at a constant y (horizontal) or x (vertical).
#[derive(Clone, Debug)]
pub struct Rule {
    pub at: f64,
    pub stroke: Stroke,
    pub label: Option<String>,
}

/// One panel: its series, its y label, and whether it shows the legend.
#[derive(Clone, Debug, Default)]
pub struct Panel {
    pub lines: Vec<Line>,
    pub dots: Vec<Dots>,
    pub hlines: Vec<Rule>,
    pub vlines: Vec<Rule>,
    pub ylabel: String,
    pub legend: bool,
}

/// A figure of rows × cols panels over the x range, row by row.
#[derive(Clone, Debug)]
pub struct Grid {
    pub width: u32,
    pub height: u32,
    /// Pixels per typographic point (dpi / 72).
    pub point: f64,
    pub rows: usize,
    pub cols: usize,
    pub title: String,
    /// Above each column ("" for none).
    pub column_titles: Vec<String>,
    pub xlabel: String,
    pub x_range: (f64, f64),
    /// Lines written in red at the bottom (the run's warnings).
    pub footer: Vec<String>,
    pub panels: Vec<Panel>,
}

/// A drawn figure: the PNG file's bytes, and each panel's plotting area in
/// pixels (x0, y0, x1, y1; rows grow downward), for whoever checks the pixels.
#[derive(Clone, Debug)]
pub struct Drawn {
    pub png: Vec<u8>,
    pub boxes: Vec<[i32; 4]>,
}

/// A font database holding one TrueType font, the figures' sans-serif.
pub fn fonts(ttf: Vec<u8>) -> Arc<Database> {
    let mut db = Database::new();
    db.load_font_data(ttf);
    let family = db.faces().next().and_then(|face| face.families.first()).map(|(family, _)| family.clone());
    if let Some(family) = family {
        db.set_sans_serif_family(family);
    }
    Arc::new(db)
}

/// The grid as a PNG ([`svg`], rasterised).
pub fn png(grid: &Grid, fonts: &Arc<Database>) -> Result<Drawn, String> {
    let (svg, boxes) = svg(grid)?;
    let options = usvg::Options { fontdb: Arc::clone(fonts), ..usvg::Options::default() };
    let tree = usvg::Tree::from_str(&svg, &options).map_err(|e| format!("the figure's SVG: {e}"))?;
    let mut pixmap = tiny_skia::Pixmap::new(grid.width, grid.height)
        .ok_or_else(|| format!("a figure of {} x {} pixels", grid.width, grid.height))?;
    pixmap.fill(tiny_skia::Color::WHITE);
    resvg::render(&tree, tiny_skia::Transform::default(), &mut pixmap.as_mut());
    let png = pixmap.encode_png().map_err(|e| format!("encoding the PNG: {e}"))?;
    Ok(Drawn { png, boxes })
}

fn colour(c: [u8; 3], alpha: f64) -> RGBAColor {
    RGBAColor(c[0], c[1], c[2], alpha)
}

fn shape(s: &Stroke) -> ShapeStyle {
    ShapeStyle { color: colour(s.color, s.alpha), filled: false, stroke_width: s.width.round().max(1.0) as u32 }
}

/// The data's y range with matplotlib's 5 % margins (an interval around a constant).
fn y_range(p: &Panel) -> (f64, f64) {
    let ys = p.lines.iter().flat_map(|l| l.y.iter()).chain(p.dots.iter().flat_map(|d| d.y.iter()));
    let (mut lo, mut hi) = ys
        .chain(p.hlines.iter().map(|r| &r.at))
        .filter(|v| v.is_finite())
        .fold((f64::INFINITY, f64::NEG_INFINITY), |(lo, hi), &v| (lo.min(v), hi.max(v)));
    if !lo.is_finite() {
        (lo, hi) = (-1.0, 1.0);
    } else if hi - lo <= 1e-12 * lo.abs().max(hi.abs()) {
        let pad = if lo == 0.0 { 0.05 } else { 0.05 * lo.abs() };
        (lo, hi) = (lo - pad, hi + pad);
    }
    let m = 0.05 * (hi - lo);
    (lo - m, hi + m)
}

/// The legend's corner: the one of the four over the fewest data points
/// (matplotlib's "best", by the points), upper right on a tie.
fn legend_corner(p: &Panel, x: (f64, f64), y: (f64, f64)) -> SeriesLabelPosition {
    let mut count = [0usize; 4]; // upper right, upper left, lower left, lower right
    let (fx, fy) = (0.4, 0.35);
    for l in &p.lines {
        for (&px, &py) in l.x.iter().zip(&l.y) {
            let u = (px - x.0) / (x.1 - x.0);
            let v = (py - y.0) / (y.1 - y.0);
            let (right, left, up, down) = (u > 1.0 - fx, u < fx, v > 1.0 - fy, v < fy);
            count[0] += (right && up) as usize;
            count[1] += (left && up) as usize;
            count[2] += (left && down) as usize;
            count[3] += (right && down) as usize;
        }
    }
    match (0..4).min_by_key(|&k| count[k]) {
        Some(1) => SeriesLabelPosition::UpperLeft,
        Some(2) => SeriesLabelPosition::LowerLeft,
        Some(3) => SeriesLabelPosition::LowerRight,
        _ => SeriesLabelPosition::UpperRight,
    }
}

type Err = String;

/// Tick labels with as many decimals as the ticks' step needs and no "-0": at
/// most `n` ticks over `range` puts them at least range / n apart, and plotters
/// steps by 1, 2 or 5 times a power of ten, so by at least the first such step
/// past range / n.
fn tick_format(range: (f64, f64), n: usize) -> impl Fn(&f64) -> String {
    let least = (range.1 - range.0).abs() / n as f64;
    let decimals = if least > 0.0 && least.is_finite() {
        let power = 10f64.powf(least.log10().floor());
        let step =
            [1.0, 2.0, 5.0, 10.0].iter().map(|m| m * power).find(|s| *s >= least * (1.0 - 1e-9)).unwrap_or(power);
        (-step.log10().floor()).clamp(0.0, 12.0) as usize
    } else {
        1
    };
    move |v: &f64| {
        let s = format!("{v:.decimals$}");
        match s.strip_prefix('-') {
            Some(rest) if rest.bytes().all(|b| b == b'0' || b == b'.') => rest.to_string(),
            _ => s,
        }
    }
}

fn err<E: std::fmt::Debug>(e: E) -> Err {
    format!("drawing the figure: {e:?}")
}

/// The grid as SVG text, with each panel's plotting area in pixels.
pub fn svg(grid: &Grid) -> Result<(String, Vec<[i32; 4]>), Err> {
    if grid.panels.len() != grid.rows * grid.cols || grid.rows == 0 || grid.cols == 0 {
        return Err(format!("{} panels for a grid of {} x {}", grid.panels.len(), grid.rows, grid.cols));
    }
    let (x0, x1) = grid.x_range;
    if !(x0.is_finite() && x1.is_finite() && x1 > x0) {
        return Err(format!("the x range {x0}..{x1} is empty or not finite"));
    }
    let mut text = String::new();
    let mut boxes = Vec::with_capacity(grid.panels.len());
    {
        let root = SVGBackend::with_string(&mut text, (grid.width, grid.height)).into_drawing_area();
        root.fill(&WHITE).map_err(err)?;
        draw_grid(grid, &root, &mut boxes)?;
        root.present().map_err(err)?;
    }
    Ok((text, boxes))
}

fn draw_grid(grid: &Grid, root: &DrawingArea<SVGBackend, Shift>, boxes: &mut Vec<[i32; 4]>) -> Result<(), Err> {
    let pt = grid.point;
    let inch = 72.0 * pt;
    let (w, h) = (grid.width as f64, grid.height as f64);
    let font = |size: f64| ("sans-serif", size * pt).into_font();
    // The matplotlib figures' margins (lwrsim.viz.plots.finish_figure), in inches.
    let (left, right, top, bottom, wspace, hspace) = (0.9 * inch, 0.15 * inch, 0.7 * inch, 0.55 * inch, 0.9, 0.22);
    let (rows, cols) = (grid.rows as f64, grid.cols as f64);
    let pw = (w - left - right - wspace * inch * (cols - 1.0)) / cols;
    let ph = (h - top - bottom - hspace * inch * (rows - 1.0)) / rows;
    if pw < 10.0 || ph < 10.0 {
        return Err(format!(
            "a figure of {} x {} pixels is too small for {} x {} panels",
            grid.width, grid.height, rows, cols
        ));
    }
    root.draw_text(
        &grid.title,
        &font(12.0).color(&BLACK).pos(Pos::new(HPos::Center, VPos::Center)),
        ((w / 2.0) as i32, (0.25 * inch) as i32),
    )
    .map_err(err)?;
    let tick = font(8.0).color(&BLACK);
    let desc = font(9.0).color(&BLACK);
    let grid_line = RGBAColor(176, 176, 176, 0.6).stroke_width(1);
    let x_range = grid.x_range;
    for (k, panel) in grid.panels.iter().enumerate() {
        let (r, c) = (k / grid.cols, k % grid.cols);
        let last = r + 1 == grid.rows;
        let px0 = left + c as f64 * (pw + wspace * inch);
        let py0 = top + r as f64 * (ph + hspace * inch);
        if r == 0 {
            if let Some(t) = grid.column_titles.get(c).filter(|t| !t.is_empty()) {
                root.draw_text(
                    t,
                    &font(10.0).color(&BLACK).pos(Pos::new(HPos::Center, VPos::Bottom)),
                    ((px0 + pw / 2.0) as i32, (py0 - 0.06 * inch) as i32),
                )
                .map_err(err)?;
            }
        }
        // The cell: the y label area left of the plotting area, the x label area under the last row's.
        let label_w = (0.72 * inch) as u32;
        let label_h = if last { (0.5 * inch) as u32 } else { 0 };
        let cell = root
            .clone()
            .shrink(((px0 - label_w as f64) as i32, py0 as i32), ((pw + label_w as f64) as u32, ph as u32 + label_h));
        let y = y_range(panel);
        let mut chart = ChartBuilder::on(&cell)
            .y_label_area_size(label_w)
            .x_label_area_size(label_h)
            .build_cartesian_2d(x_range.0..x_range.1, y.0..y.1)
            .map_err(err)?;
        let ylabel = panel.ylabel.replace('\n', " ");
        let mut mesh = chart.configure_mesh();
        let (x_fmt, y_fmt) = (tick_format(x_range, 8), tick_format(y, 5));
        mesh.x_labels(8)
            .y_labels(5)
            .x_label_formatter(&x_fmt)
            .y_label_formatter(&y_fmt)
            .label_style(tick.clone())
            .axis_desc_style(desc.clone())
            .bold_line_style(grid_line)
            .light_line_style(TRANSPARENT)
            .axis_style(BLACK.stroke_width(1))
            .y_desc(ylabel);
        if last {
            mesh.x_desc(grid.xlabel.as_str()).axis_desc_style(font(10.0).color(&BLACK));
        }
        mesh.draw().map_err(err)?;
        // The box's other two sides (matplotlib's spines).
        chart
            .draw_series(std::iter::once(PathElement::new(
                vec![(x_range.0, y.1), (x_range.1, y.1), (x_range.1, y.0)],
                BLACK.stroke_width(1),
            )))
            .map_err(err)?;
        let (xs, ys) = chart.plotting_area().get_pixel_range();
        boxes.push([xs.start, ys.start, xs.end, ys.end]);
        for line in &panel.lines {
            let pts: Vec<(f64, f64)> = line.x.iter().copied().zip(line.y.iter().copied()).collect();
            series(&mut chart, &pts, &line.stroke, line.label.as_deref(), pt)?;
        }
        for rule in &panel.hlines {
            let pts = [(x_range.0, rule.at), (x_range.1, rule.at)];
            series(&mut chart, &pts, &rule.stroke, rule.label.as_deref(), pt)?;
        }
        for rule in &panel.vlines {
            let pts = [(rule.at, y.0), (rule.at, y.1)];
            series(&mut chart, &pts, &rule.stroke, rule.label.as_deref(), pt)?;
        }
        for dots in &panel.dots {
            let style = colour(dots.color, 1.0).filled();
            let radius = dots.radius.ceil().max(1.0) as i32; // a dot a pixel across would vanish under its line
            let anno = chart
                .draw_series(dots.x.iter().zip(&dots.y).map(|(&x, &y)| Circle::new((x, y), radius, style)))
                .map_err(err)?;
            if let Some(label) = &dots.label {
                anno.label(label.as_str()).legend(move |(x, y)| Circle::new((x + 10, y), radius, style));
            }
        }
        if panel.legend {
            chart
                .configure_series_labels()
                .position(legend_corner(panel, x_range, y))
                .label_font(font(8.0).color(&BLACK))
                .background_style(WHITE.mix(0.85))
                .border_style(RGBAColor(204, 204, 204, 1.0))
                .margin((0.1 * inch) as i32)
                .legend_area_size((0.3 * inch) as i32)
                .draw()
                .map_err(err)?;
        }
    }
    for (i, line) in grid.footer.iter().rev().enumerate() {
        root.draw_text(
            line,
            &font(8.0).color(&RED).pos(Pos::new(HPos::Center, VPos::Bottom)),
            ((w / 2.0) as i32, (h - 2.0 - i as f64 * 10.0 * pt) as i32),
        )
        .map_err(err)?;
    }
    Ok(())
}

type Chart<'a, 'b> = ChartContext<
    'a,
    SVGBackend<'b>,
    Cartesian2d<plotters::coord::types::RangedCoordf64, plotters::coord::types::RangedCoordf64>,
>;

/// One polyline in the panel, dashed or dotted as its stroke says (the dash
/// lengths of matplotlib's "--" and ":" in line widths), and its legend entry
/// (a short solid stroke of its colour).
fn series(chart: &mut Chart, pts: &[(f64, f64)], stroke: &Stroke, label: Option<&str>, pt: f64) -> Result<(), Err> {
    let style = shape(stroke);
    let lw = stroke.width.max(pt);
    let anno = match stroke.dash {
        Dash::Solid => chart.draw_series(LineSeries::new(pts.iter().copied(), style)).map_err(err)?,
        Dash::Dashed => chart
            .draw_series(DashedLineSeries::new(
                pts.iter().copied(),
                (3.7 * lw).round() as u32,
                (1.6 * lw).round().max(1.0) as u32,
                style,
            ))
            .map_err(err)?,
        Dash::Dotted => chart
            .draw_series(DashedLineSeries::new(
                pts.iter().copied(),
                lw.round().max(1.0) as u32,
                (1.65 * lw).round().max(1.0) as u32,
                style,
            ))
            .map_err(err)?,
    };
    if let Some(label) = label {
        anno.label(label).legend(move |(x, y)| PathElement::new(vec![(x, y), (x + 20, y)], style));
    }
    Ok(())
}

#[cfg(test)]
mod tests {
    use super::*;

    fn stroke(color: [u8; 3]) -> Stroke {
        Stroke { color, alpha: 1.0, width: 2.0, dash: Dash::Solid }
    }

    #[test]
    fn a_rising_line_is_drawn_inside_its_panel() {
        let x: Vec<f64> = (0..100).map(|i| i as f64 / 99.0).collect();
        let panel = Panel {
            lines: vec![Line { x: x.clone(), y: x.clone(), stroke: stroke([255, 0, 0]), label: Some("up".into()) }],
            ylabel: "q (deg)".into(),
            legend: true,
            ..Panel::default()
        };
        let grid = Grid {
            width: 600,
            height: 400,
            point: 100.0 / 72.0,
            rows: 1,
            cols: 1,
            title: "t".into(),
            column_titles: vec!["c".into()],
            xlabel: "time (s)".into(),
            x_range: (0.0, 1.0),
            footer: vec![],
            panels: vec![panel],
        };
        let (svg, boxes) = svg(&grid).unwrap();
        assert!(svg.contains("q (deg)") && svg.contains("time (s)"));
        let [x0, y0, x1, y1] = boxes[0];
        assert!(0 < x0 && x0 < x1 && x1 <= 600 && 0 < y0 && y0 < y1 && y1 <= 400);
    }

    #[test]
    fn tick_labels_have_the_decimals_of_their_step_and_no_negative_zero() {
        let f = tick_format((0.0, 12.0), 8);
        assert_eq!((f(&2.0), f(&10.0)), ("2".to_string(), "10".to_string()));
        let f = tick_format((-0.2, 0.25), 5);
        assert_eq!((f(&-0.1), f(&-1e-17), f(&0.2)), ("-0.1".to_string(), "0.0".to_string(), "0.2".to_string()));
        assert_eq!(tick_format((-0.003, 0.001), 5)(&-0.002), "-0.002");
    }

    #[test]
    fn a_grid_of_the_wrong_size_is_refused() {
        let grid = Grid {
            width: 600,
            height: 400,
            point: 1.0,
            rows: 2,
            cols: 1,
            title: String::new(),
            column_titles: vec![],
            xlabel: String::new(),
            x_range: (0.0, 1.0),
            footer: vec![],
            panels: vec![Panel::default()],
        };
        assert!(svg(&grid).unwrap_err().contains("1 panels for a grid of 2 x 1"));
    }
}
