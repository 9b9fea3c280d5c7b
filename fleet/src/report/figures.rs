//! The report's figures, as SVG: heat maps of a figure over robots and work
//! levels, and curves of a figure against a degraded factor.

use anyhow::{Result, anyhow};
use plotters::coord::Shift;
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
        let (mut x_lo, mut x_hi, mut y_hi) = (f64::INFINITY, f64::NEG_INFINITY, 0.0f64);
        for &(x, y, ci) in points {
            x_lo = x_lo.min(x);
            x_hi = x_hi.max(x);
            y_hi = y_hi.max(y + if ci.is_finite() { ci } else { 0.0 });
        }
        if !x_lo.is_finite() {
            continue;
        }
        if x_hi <= x_lo {
            x_hi = x_lo + 1.0;
        }
        let pad = (x_hi - x_lo) * 0.04;
        let y_hi = if y_hi > 0.0 { y_hi * 1.1 } else { 1.0 };
        // Enough decimals to tell the axis's ticks apart.
        let digits = (1.0 - y_hi.log10().floor()).clamp(0.0, 3.0) as usize;
        let mut c = ChartBuilder::on(area)
            .margin(12)
            .x_label_area_size(40)
            .y_label_area_size(58)
            .build_cartesian_2d(x_lo - pad..x_hi + pad, 0.0..y_hi)?;
        c.configure_mesh()
            .x_desc(x_label)
            .y_desc(chart.y_label.as_str())
            .x_label_formatter(&|x| format!("{}", (x * 100.0).round() / 100.0))
            .y_label_formatter(&|y| format!("{y:.digits$}"))
            .light_line_style(WHITE)
            .draw()?;
        for (i, s) in chart.series.iter().enumerate() {
            let colour = PALETTE[i % PALETTE.len()];
            let style = colour.stroke_width(2);
            c.draw_series(LineSeries::new(s.points.iter().map(|&(x, y, _)| (x, y)), style))?
                .label(s.name.as_str())
                .legend(move |(x, y)| PathElement::new(vec![(x, y), (x + 18, y)], colour.stroke_width(2)));
            c.draw_series(s.points.iter().map(|&(x, y, _)| Circle::new((x, y), 3, colour.filled())))?;
            c.draw_series(s.points.iter().filter(|p| p.2.is_finite() && p.2 > 0.0).map(|&(x, y, ci)| {
                ErrorBar::new_vertical(x, (y - ci).max(0.0), y, y + ci, colour.stroke_width(1), 6)
            }))?;
        }
        c.configure_series_labels().border_style(BLACK).background_style(WHITE.mix(0.85)).draw()?;
    }
    Ok(())
}

/// The fonts PNG figures are drawn with: the system's, with a common sans
/// family as `sans-serif`.
pub struct Fonts(std::sync::Arc<resvg::usvg::fontdb::Database>);

/// Sans families looked for, in this order, for the figures' text.
const SANS: [&str; 6] = ["DejaVu Sans", "Liberation Sans", "Noto Sans", "Arial", "Helvetica", "FreeSans"];

impl Fonts {
    /// The system's fonts; an error if it has none (the SVG figures carry
    /// their text as text, a PNG needs glyphs).
    pub fn system() -> Result<Fonts> {
        let mut db = resvg::usvg::fontdb::Database::new();
        db.load_system_fonts();
        let families: Vec<String> = db.faces().flat_map(|f| f.families.iter().map(|(name, _)| name.clone())).collect();
        let sans = SANS.iter().find(|s| families.iter().any(|f| f == *s)).map(|s| s.to_string());
        let Some(sans) = sans.or_else(|| families.first().cloned()) else {
            anyhow::bail!(
                "PNG figures need a font for their text, and this system has none (install one, e.g. Debian's fonts-dejavu-core); the SVG figures need none"
            );
        };
        db.set_sans_serif_family(sans);
        Ok(Fonts(std::sync::Arc::new(db)))
    }
}

/// Draw an SVG file as a PNG file beside it, at twice its size.
pub fn png(svg: &Path, fonts: &Fonts) -> Result<std::path::PathBuf> {
    use resvg::{tiny_skia, usvg};
    let out = svg.with_extension("png");
    let text = std::fs::read_to_string(svg).map_err(|e| anyhow!("cannot read {}: {e}", svg.display()))?;
    let opts = usvg::Options { fontdb: fonts.0.clone(), ..Default::default() };
    let tree = usvg::Tree::from_str(&text, &opts).map_err(|e| anyhow!("cannot read {}: {e}", svg.display()))?;
    let size = tree.size().to_int_size().scale_by(2.0).ok_or_else(|| anyhow!("{} has no size", svg.display()))?;
    let mut pixmap = tiny_skia::Pixmap::new(size.width(), size.height())
        .ok_or_else(|| anyhow!("{} is too large to draw", svg.display()))?;
    pixmap.fill(tiny_skia::Color::WHITE);
    resvg::render(&tree, tiny_skia::Transform::from_scale(2.0, 2.0), &mut pixmap.as_mut());
    pixmap.save_png(&out).map_err(|e| anyhow!("cannot write {}: {e}", out.display()))?;
    Ok(out)
}
