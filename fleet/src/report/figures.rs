//! The report's figures, as SVG: heat maps of a figure over robots and work
//! levels, and curves of a figure against a degraded factor.

use anyhow::{Result, anyhow};
use plotters::coord::Shift;
use plotters::coord::types::RangedCoordf64;
use plotters::element::DashedPathElement;
use plotters::prelude::*;
use plotters::style::colors::colormaps::ViridisRGB;
use plotters::style::text_anchor::{HPos, Pos, VPos};
use std::path::Path;

/// How a heat map colours its values.
#[derive(Clone, Copy, Debug)]
pub enum Scale {
    /// From the smallest to the largest value (viridis): light is large.
    Sequential,
    /// Around 1, on a log scale: green above (better), red below.
    AroundOne,
}

/// A figure over robots (rows) and work levels (columns).
pub struct Heatmap<'a> {
    pub title: String,
    pub robots: &'a [usize],
    pub work: &'a [u32],
    /// `values[r][w]`, `None` where the cell has no runs.
    pub values: Vec<Vec<Option<f64>>>,
    pub scale: Scale,
    /// How a value is written in its cell.
    pub format: fn(f64) -> String,
}

fn draw_err<E: std::fmt::Debug>(path: &Path) -> impl Fn(E) -> anyhow::Error + '_ {
    move |e| anyhow!("cannot draw {}: {e:?}", path.display())
}

fn colour(scale: Scale, v: f64, lo: f64, hi: f64) -> RGBColor {
    match scale {
        Scale::Sequential => {
            if hi > lo {
                ViridisRGB::get_color_normalized(v, lo, hi)
            } else {
                ViridisRGB::get_color(0.5)
            }
        }
        Scale::AroundOne => {
            let span = lo.ln().abs().max(hi.ln().abs()).max(1e-9);
            let t = (v.ln() / span).clamp(-1.0, 1.0);
            let (white, good, bad) = ((247.0, 247.0, 247.0), (26.0, 152.0, 80.0), (215.0, 48.0, 39.0));
            let to = if t >= 0.0 { good } else { bad };
            let t = t.abs();
            let mix = |a: f64, b: f64| (a + (b - a) * t).round() as u8;
            RGBColor(mix(white.0, to.0), mix(white.1, to.1), mix(white.2, to.2))
        }
    }
}

fn dark(c: RGBColor) -> bool {
    0.299 * c.0 as f64 + 0.587 * c.1 as f64 + 0.114 * c.2 as f64 <= 128.0
}

/// Draw a heat map into an SVG file.
pub fn heatmap(path: &Path, map: &Heatmap) -> Result<()> {
    let (w, h) = (90 + 80 * map.work.len() as u32 + 20, 60 + 56 * map.robots.len() as u32 + 60);
    let root = SVGBackend::new(path, (w, h)).into_drawing_area();
    draw_heatmap(&root, map).map_err(draw_err(path))?;
    root.present().map_err(draw_err(path))?;
    Ok(())
}

fn draw_heatmap<DB: DrawingBackend>(
    root: &DrawingArea<DB, Shift>,
    map: &Heatmap,
) -> Result<(), DrawingAreaErrorKind<DB::ErrorType>> {
    root.fill(&WHITE)?;
    let font = |size: f64| TextStyle::from(("sans-serif", size).into_font());
    let centre = Pos::new(HPos::Center, VPos::Center);
    root.draw(&Text::new(map.title.clone(), (20, 12), font(17.0)))?;
    let (x0, y0, cw, ch) = (90i32, 60i32, 80i32, 56i32);
    let present: Vec<f64> = map.values.iter().flatten().flatten().copied().filter(|v| v.is_finite()).collect();
    let lo = present.iter().copied().fold(f64::INFINITY, f64::min);
    let hi = present.iter().copied().fold(f64::NEG_INFINITY, f64::max);
    let rows = map.robots.len() as i32;
    for (r, &robots) in map.robots.iter().enumerate() {
        // One robot at the bottom, as on a y axis.
        let y = y0 + (rows - 1 - r as i32) * ch;
        root.draw(&Text::new(robots.to_string(), (x0 - 16, y + ch / 2), font(14.0).pos(centre)))?;
        for (c, _) in map.work.iter().enumerate() {
            let x = x0 + c as i32 * cw;
            let cell = [(x, y), (x + cw - 2, y + ch - 2)];
            match map.values.get(r).and_then(|row| row.get(c)).copied().flatten() {
                Some(v) if v.is_finite() => {
                    let fill = colour(map.scale, v, lo, hi);
                    root.draw(&Rectangle::new(cell, fill.filled()))?;
                    let ink = if dark(fill) { WHITE } else { BLACK };
                    let text = (map.format)(v);
                    root.draw(&Text::new(text, (x + cw / 2, y + ch / 2), font(14.0).color(&ink).pos(centre)))?;
                }
                _ => {
                    root.draw(&Rectangle::new(cell, RGBColor(230, 230, 230).filled()))?;
                    root.draw(&Text::new("-", (x + cw / 2, y + ch / 2), font(14.0).pos(centre)))?;
                }
            }
        }
    }
    let bottom = y0 + rows * ch;
    for (c, work) in map.work.iter().enumerate() {
        root.draw(&Text::new(work.to_string(), (x0 + c as i32 * cw + cw / 2, bottom + 14), font(14.0).pos(centre)))?;
    }
    let mid = x0 + map.work.len() as i32 * cw / 2;
    root.draw(&Text::new("work level", (mid, bottom + 38), font(14.0).pos(centre)))?;
    root.draw(&Text::new("robots", (x0 - 16, y0 - 12), font(13.0).pos(centre)))?;
    Ok(())
}

/// One line of a curve figure: `(x, y, half-width of y's interval)`.
pub struct Series {
    pub name: String,
    pub points: Vec<(f64, f64, f64)>,
}

/// One chart of a curve figure.
pub struct Chart {
    pub y_label: String,
    pub series: Vec<Series>,
}

/// Curves against a factor: charts side by side, one line per series (in
/// a fixed palette), with error bars where an interval is given.
pub fn curves(path: &Path, title: &str, x_label: &str, charts: &[Chart]) -> Result<()> {
    let root = SVGBackend::new(path, (460 * charts.len() as u32, 400)).into_drawing_area();
    draw_curves(&root, title, x_label, charts).map_err(draw_err(path))?;
    root.present().map_err(draw_err(path))?;
    Ok(())
}

/// Line colours, by series index (none, state, goal, ...).
const PALETTE: [RGBColor; 4] =
    [RGBColor(120, 120, 120), RGBColor(31, 119, 180), RGBColor(214, 39, 40), RGBColor(44, 160, 44)];

/// Dash and gap lengths (pixels) by series index: lines that lie on top of
/// each other still show each other's colour in the gaps.
const DASHES: [(u32, u32); 4] = [(1000, 0), (9, 5), (3, 4), (14, 4)];

/// The value axis fitted to the data with their intervals: a tenth of the
/// span beyond each end; for data that are never negative (steps, shares)
/// the intervals are cut at 0 and so is the axis. A flat line gets an axis
/// around it.
fn y_range(chart: &Chart) -> (f64, f64) {
    let points = || chart.series.iter().flat_map(|s| s.points.iter());
    let floor = if points().all(|p| p.1 >= 0.0) { 0.0 } else { f64::NEG_INFINITY };
    let (mut lo, mut hi) = (f64::INFINITY, f64::NEG_INFINITY);
    for &(_, y, ci) in points() {
        let ci = if ci.is_finite() { ci } else { 0.0 };
        lo = lo.min((y - ci).max(floor));
        hi = hi.max(y + ci);
    }
    if !lo.is_finite() {
        return (0.0, 1.0);
    }
    let pad = if hi > lo { (hi - lo) * 0.1 } else { hi.abs().max(1.0) / 2.0 };
    ((lo - pad).max(floor), hi + pad)
}

/// One marker per series index, so that points on top of each other show
/// both shapes.
fn marker<DB: DrawingBackend>(
    c: &mut ChartContext<'_, DB, Cartesian2d<RangedCoordf64, RangedCoordf64>>,
    i: usize,
    points: &[(f64, f64)],
    colour: RGBColor,
) -> Result<(), DrawingAreaErrorKind<DB::ErrorType>> {
    match i % 4 {
        0 => c.draw_series(points.iter().map(|&p| Circle::new(p, 4, colour.filled())))?,
        1 => c.draw_series(points.iter().map(|&p| TriangleMarker::new(p, 6, colour.stroke_width(2))))?,
        2 => c.draw_series(points.iter().map(|&p| Cross::new(p, 5, colour.stroke_width(2))))?,
        _ => c.draw_series(points.iter().map(|&p| Circle::new(p, 6, colour.stroke_width(2))))?,
    };
    Ok(())
}

fn draw_curves<DB: DrawingBackend>(
    root: &DrawingArea<DB, Shift>,
    title: &str,
    x_label: &str,
    charts: &[Chart],
) -> Result<(), DrawingAreaErrorKind<DB::ErrorType>> {
    root.fill(&WHITE)?;
    let root = root.titled(title, ("sans-serif", 17))?;
    let areas = root.split_evenly((1, charts.len().max(1)));
    for (area, chart) in areas.iter().zip(charts) {
        let points = chart.series.iter().flat_map(|s| s.points.iter());
        let (mut x_lo, mut x_hi) = (f64::INFINITY, f64::NEG_INFINITY);
        for &(x, _, _) in points {
            x_lo = x_lo.min(x);
            x_hi = x_hi.max(x);
        }
        if !x_lo.is_finite() {
            continue;
        }
        if x_hi <= x_lo {
            x_hi = x_lo + 1.0;
        }
        let pad = (x_hi - x_lo) * 0.06;
        let (y_lo, y_hi) = y_range(chart);
        let floor = if chart.series.iter().flat_map(|s| &s.points).all(|p| p.1 >= 0.0) { 0.0 } else { f64::MIN };
        // Enough decimals to tell the axis's ticks apart.
        let digits = (1.0 - (y_hi - y_lo).log10().floor()).clamp(0.0, 3.0) as usize;
        let mut c = ChartBuilder::on(area)
            .margin(12)
            .x_label_area_size(40)
            .y_label_area_size(58)
            .build_cartesian_2d(x_lo - pad..x_hi + pad, y_lo..y_hi)?;
        c.configure_mesh()
            .x_desc(x_label)
            .y_desc(chart.y_label.as_str())
            .x_label_formatter(&|x| format!("{}", (x * 100.0).round() / 100.0))
            .y_label_formatter(&|y| format!("{y:.digits$}"))
            .light_line_style(WHITE)
            .draw()?;
        // Series side by side at each x (a fraction of the spacing), so
        // that equal values do not hide one another.
        let n = chart.series.len() as f64;
        let dodge = (x_hi - x_lo) * 0.012;
        for (i, s) in chart.series.iter().enumerate() {
            let colour = PALETTE[i % PALETTE.len()];
            let (dash, gap) = DASHES[i % DASHES.len()];
            let style = colour.stroke_width(2);
            let shift = (i as f64 - (n - 1.0) / 2.0) * dodge;
            let pts: Vec<(f64, f64)> = s.points.iter().map(|&(x, y, _)| (x + shift, y)).collect();
            c.draw_series(DashedLineSeries::new(pts.clone(), dash, gap, style))?
                .label(s.name.as_str())
                .legend(move |(x, y)| DashedPathElement::new(vec![(x, y), (x + 24, y)], dash.min(24), gap, style));
            marker(&mut c, i, &pts, colour)?;
            c.draw_series(s.points.iter().filter(|p| p.2.is_finite() && p.2 > 0.0).map(|&(x, y, ci)| {
                ErrorBar::new_vertical(x + shift, (y - ci).max(floor), y, y + ci, colour.stroke_width(1), 6)
            }))?;
        }
        c.configure_series_labels().border_style(BLACK).background_style(WHITE.mix(0.85)).draw()?;
    }
    Ok(())
}

/// The fonts PNG figures are drawn with (those of `fleet plot`).
pub use fleet_monitor::plot::Fonts;

/// Draw an SVG file as a PNG file beside it, at twice its size.
pub fn png(svg: &Path, fonts: &Fonts) -> Result<std::path::PathBuf> {
    let out = svg.with_extension("png");
    let text = std::fs::read_to_string(svg).map_err(|e| anyhow!("cannot read {}: {e}", svg.display()))?;
    fleet_monitor::plot::png(&text, &out, 2.0, fonts)?;
    Ok(out)
}

#[cfg(test)]
mod tests {
    use super::*;

    fn chart(series: &[&[(f64, f64, f64)]]) -> Chart {
        let series = series
            .iter()
            .enumerate()
            .map(|(i, p)| Series { name: ["none", "state", "goal"][i].to_string(), points: p.to_vec() })
            .collect();
        Chart { y_label: "P (mean steps)".into(), series }
    }

    #[test]
    fn the_value_axis_is_fitted_to_the_data() {
        let (lo, hi) = y_range(&chart(&[&[(0.0, 740.0, 19.0), (1.0, 777.0, 20.0)]]));
        assert!((700.0..721.0).contains(&lo) && (797.0..810.0).contains(&hi), "{lo}..{hi}");
        // Intervals wider than the values are cut at 0: steps are never negative.
        assert_eq!(y_range(&chart(&[&[(0.0, 300.0, 400.0), (1.0, 310.0, 0.0)]])).0, 0.0);
        assert_eq!(y_range(&chart(&[&[(0.0, 0.0, 0.0), (1.0, 0.0, 0.0)]])), (0.0, 0.5));
        let (lo, _) = y_range(&chart(&[&[(0.0, -2.0, 0.0), (1.0, 2.0, 0.0)]]));
        assert!(lo < -2.0);
    }

    /// Three series with the same values: each is drawn in its own colour,
    /// with its own marker and stroke, at its own small offset.
    #[test]
    fn lines_on_top_of_each_other_stay_distinguishable() {
        let same: &[(f64, f64, f64)] = &[(0.0, 300.0, 10.0), (0.5, 310.0, 10.0), (1.0, 320.0, 10.0)];
        let mut svg = String::new();
        {
            let root = SVGBackend::with_string(&mut svg, (460, 400)).into_drawing_area();
            draw_curves(&root, "forage: drop rate", "message drop rate", &[chart(&[same, same, same])]).unwrap();
            root.present().unwrap();
        }
        for c in &PALETTE[..3] {
            let colour = format!("#{:02X}{:02X}{:02X}", c.0, c.1, c.2);
            assert!(svg.contains(&colour), "no {colour}");
        }
        // Markers: filled circles (none), triangles (state), crosses (goal).
        assert!(svg.contains("<polygon"), "no triangle marker");
        let dashes = |c: RGBColor| {
            let colour = format!("stroke=\"#{:02X}{:02X}{:02X}\"", c.0, c.1, c.2);
            svg.lines().filter(|l| l.starts_with("<polyline") && l.contains(&colour)).count()
        };
        assert!(dashes(PALETTE[1]) > 2 * dashes(PALETTE[0]), "state's line is not dashed");
        for name in ["none", "state", "goal"] {
            assert!(svg.contains(&format!("\n{name}\n</text>")), "no legend entry {name}");
        }
    }
}
