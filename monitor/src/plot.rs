//! `fleet plot`: the top-down picture of a recorded run, as in the paper's
//! figures: obstacles filled, attractors where they started, each robot's
//! path (dashed while it wanders, solid otherwise), the home base above the
//! paths, a cross where a robot went down and a ring where it rejoined, and
//! for Graze the ground the robots grazed, shaded. A title names the run
//! (task, communication, robots, work, seed, steps), the axes are in feet
//! at the arena's scale, and a legend below the arena names the robots and
//! the marks.
//!
//! Everything comes from the recording itself (the setup, the fixed scene,
//! the world states and the run's faults), which is verified first: a
//! truncated or corrupt file is refused with the verifier's message. The
//! picture is drawn as SVG; a PNG is that SVG rasterised with the system's
//! fonts (plotters' bitmap backend has no fonts of its own here).

use crate::check::{VerifyError, verify};
use fleet_core::text::count;
use fleet_core::wire::RobotState;
use plotters::coord::Shift;
use plotters::prelude::*;
use plotters::style::text_anchor::{HPos, Pos, VPos};
use serde::Deserialize;
use serde_json::Value;
use std::path::{Path, PathBuf};

/// Why a picture could not be drawn.
#[derive(Debug, thiserror::Error)]
pub enum PlotError {
    #[error(transparent)]
    Recording(#[from] VerifyError),
    #[error("{path}: {what}")]
    Content { path: String, what: String },
    #[error("cannot draw {path}: use a .svg or .png file name")]
    Format { path: String },
    #[error("cannot draw {path}: {what}")]
    Draw { path: String, what: String },
    #[error(
        "PNG pictures need a font for their text, and this system has none (install one, e.g. Debian's fonts-dejavu-core); SVG pictures need none"
    )]
    NoFont,
}

/// What was drawn.
#[derive(Clone, Debug, PartialEq)]
pub struct Drawn {
    pub out: PathBuf,
    pub robots: usize,
    pub steps: u32,
}

#[derive(Deserialize)]
struct Xyz {
    x: f32,
    y: f32,
}

#[derive(Deserialize)]
struct Pose {
    position: Xyz,
}

#[derive(Deserialize)]
struct Cylinder {
    pose: Pose,
    size: Xyz,
}

#[derive(Deserialize)]
struct Entity {
    id: String,
    #[serde(default)]
    cylinders: Vec<Cylinder>,
}

#[derive(Deserialize)]
struct Scene {
    entities: Vec<Entity>,
}

#[derive(Deserialize)]
struct Robot {
    x: f32,
    y: f32,
    state: String,
    failed: bool,
}

#[derive(Deserialize)]
struct Attractor {
    x: f32,
    y: f32,
    mass: f32,
}

#[derive(Deserialize)]
struct World {
    step: u32,
    robots: Vec<Robot>,
    attractors: Vec<Attractor>,
}

/// How a path segment is drawn: the state the robot was in at its end.
#[derive(Clone, Copy, Debug, PartialEq)]
enum Stroke {
    Wander,
    Graze,
    Other,
}

/// Where a robot went down (`rejoined` false) or came back, and what the
/// run's faults call it (`killed`, `died`, `hung`, `rejoined`).
#[derive(Clone, Debug, PartialEq)]
struct Mark {
    step: u32,
    at: (f32, f32),
    rejoined: bool,
    label: String,
}

/// One robot's recorded path: one piece per life (a rejoined robot starts a
/// new piece), each point with the stroke of the segment that ends there.
#[derive(Default)]
struct Track {
    lives: Vec<Vec<((f32, f32), Stroke)>>,
    marks: Vec<Mark>,
    down: bool,
}

/// What the picture shows.
struct Picture {
    title: String,
    arena: f32,
    home: (f32, f32),
    home_r: f32,
    /// The graze swath's width, in a Graze run.
    swath: Option<f32>,
    obstacles: Vec<(f32, f32, f32)>,
    attractors: Vec<Attractor>,
    tracks: Vec<Track>,
    steps: u32,
}

/// Distinct colours for robot paths (the states are told apart by the
/// dashes), the scene's trails' own ([`crate::recorder::PATH_RGB`]). None
/// is near [`ATTRACTOR`] or the obstacles' grey.
const PATH_COLOURS: [RGBColor; 8] = {
    let p = crate::recorder::PATH_RGB;
    let mut out = [RGBColor(0, 0, 0); 8];
    let mut k = 0;
    while k < 8 {
        out[k] = RGBColor(p[k][0], p[k][1], p[k][2]);
        k += 1;
    }
    out
};

/// Attractors: gold, a colour no robot's path has.
const ATTRACTOR: RGBColor = RGBColor(255, 190, 0);
const OBSTACLE: RGBColor = RGBColor(110, 110, 120);
const HOME: RGBColor = RGBColor(0, 90, 140);
const GRAZED: RGBColor = RGBColor(150, 210, 120);
const KILLED: RGBColor = RGBColor(200, 0, 0);

/// Draw `recording`'s run into `out` (`.svg` or `.png`), `size` pixels square.
pub fn plot(recording: &Path, out: &Path, size: u32) -> Result<Drawn, PlotError> {
    let svg = match out.extension().and_then(|e| e.to_str()).map(str::to_ascii_lowercase).as_deref() {
        Some("svg") => true,
        Some("png") => false,
        _ => return Err(PlotError::Format { path: out.display().to_string() }),
    };
    let picture = read(recording)?;
    let drawn = Drawn { out: out.to_path_buf(), robots: picture.tracks.len(), steps: picture.steps };
    let draw_err = |what: String| PlotError::Draw { path: out.display().to_string(), what };
    let text = render(&picture, size).map_err(draw_err)?;
    if svg {
        std::fs::write(out, text).map_err(|e| draw_err(e.to_string()))?;
    } else {
        png(&text, out, 1.0, &Fonts::system()?)?;
    }
    Ok(drawn)
}

/// Read what the picture shows from a verified recording.
fn read(recording: &Path) -> Result<Picture, PlotError> {
    let report = verify(recording)?;
    let p = recording.display().to_string();
    let content = |what: &str| PlotError::Content { path: p.clone(), what: what.to_string() };
    let setup = report.setup.as_ref().ok_or_else(|| content("it holds no run setup"))?;
    let world_param = |name: &str| setup["params"]["world"][name]["value"].clone();
    let arena = world_param("arena_size").as_f64().ok_or_else(|| content("its setup has no arena size"))? as f32;
    let home = world_param("home");
    let home = (home[0].as_f64().unwrap_or(0.0) as f32, home[1].as_f64().unwrap_or(0.0) as f32);
    let home_r = world_param("home_radius").as_f64().unwrap_or(0.0) as f32;
    let config = &setup["config"];
    let swath = (config["task"] == "graze")
        .then(|| setup["params"]["task"]["graze_swath"]["value"].as_f64())
        .flatten()
        .map(|s| s as f32);

    let stream = crate::read::Messages::of(recording, (!report.closed).then_some(report.read_bytes))?;
    let mut obstacles: Vec<(f32, f32, f32)> = Vec::new();
    let mut start: Option<Vec<Attractor>> = None;
    let mut tracks: Vec<Track> = Vec::new();
    let mut steps = 0;
    // `/world` and the scene are protobuf (JSON in older recordings): read by their channel's encoding.
    let mut decoder = crate::decode::Decoder::default();
    for m in stream {
        let m = m?;
        match m.channel.topic.as_str() {
            "/scene/static" if obstacles.is_empty() => {
                let scene: Scene = decoder
                    .value(&m.channel, &m.data)
                    .map_err(|e| e.to_string())
                    .and_then(|v| serde_json::from_value(v).map_err(|e| e.to_string()))
                    .map_err(|e| content(&format!("/scene/static: {e}")))?;
                for e in scene.entities.iter().filter(|e| e.id == "obstacles") {
                    obstacles
                        .extend(e.cylinders.iter().map(|c| (c.pose.position.x, c.pose.position.y, c.size.x / 2.0)));
                }
            }
            "/world" => {
                let w: World = decoder
                    .value(&m.channel, &m.data)
                    .map_err(|e| e.to_string())
                    .and_then(|v| serde_json::from_value(v).map_err(|e| e.to_string()))
                    .map_err(|e| content(&format!("/world: {e}")))?;
                steps = steps.max(w.step);
                if tracks.is_empty() {
                    tracks = (0..w.robots.len()).map(|_| Track::default()).collect();
                }
                follow(&mut tracks, &w);
                if start.is_none() {
                    start = Some(w.attractors);
                }
            }
            _ => {}
        }
    }
    if tracks.is_empty() {
        return Err(content("it holds no world state"));
    }
    let faults = report.result.as_ref().and_then(|r| r["faults"].as_array().cloned()).unwrap_or_default();
    name_marks(&mut tracks, &faults);
    Ok(Picture {
        title: title(config, tracks.len(), steps),
        arena,
        home,
        home_r,
        swath,
        obstacles,
        attractors: start.unwrap_or_default(),
        tracks,
        steps,
    })
}

/// Add one world state to the robots' tracks: a point per robot that is up,
/// a mark where one goes down or comes back.
fn follow(tracks: &mut [Track], w: &World) {
    for (t, r) in tracks.iter_mut().zip(&w.robots) {
        if r.failed {
            if !t.down {
                t.down = true;
                t.marks.push(Mark { step: w.step, at: (r.x, r.y), rejoined: false, label: "failed".into() });
            }
            continue;
        }
        if t.down || t.lives.is_empty() {
            if t.down {
                t.marks.push(Mark { step: w.step, at: (r.x, r.y), rejoined: true, label: "rejoined".into() });
            }
            t.down = false;
            t.lives.push(Vec::new());
        }
        let stroke = if r.state == RobotState::Wander.name() {
            Stroke::Wander
        } else if r.state == RobotState::Graze.name() {
            Stroke::Graze
        } else {
            Stroke::Other
        };
        if let Some(life) = t.lives.last_mut() {
            life.push(((r.x, r.y), stroke));
        }
    }
}

/// Name each mark by the run's fault at its robot and step (`killed`,
/// `died`, `hung`, `rejoined`); a mark without one keeps `failed`.
fn name_marks(tracks: &mut [Track], faults: &[Value]) {
    for (robot, t) in tracks.iter_mut().enumerate() {
        for m in &mut t.marks {
            let fault = faults.iter().find(|f| {
                f["robot"].as_u64() == Some(robot as u64)
                    && f["step"].as_u64() == Some(m.step as u64)
                    && (f["event"] == "rejoined") == m.rejoined
            });
            if let Some(event) = fault.and_then(|f| f["event"].as_str()) {
                m.label = event.to_string();
            }
        }
    }
}

/// "Forage, goal communication: 5 robots, work 7, seed 1, 823 steps".
fn title(config: &Value, robots: usize, steps: u32) -> String {
    let task = config["task"].as_str().unwrap_or("run");
    let mut task_name: Vec<char> = task.chars().collect();
    if let Some(c) = task_name.first_mut() {
        *c = c.to_ascii_uppercase();
    }
    let task_name: String = task_name.into_iter().collect();
    let comm = config["comm"].as_str().map(|c| format!(", {c} communication")).unwrap_or_default();
    let work = config["work"].as_u64().map(|w| format!(", work {w}")).unwrap_or_default();
    let seed = config["seed"].as_u64().map(|s| format!(", seed {s}")).unwrap_or_default();
    format!("{task_name}{comm}: {}{work}{seed}, {}", count(robots as u64, "robot"), count(steps as u64, "step"))
}

/// Axis ticks from 0 to the arena's side at a round step (8 ft in the
/// paper's 64 ft arena), at most 10 intervals.
fn ticks(arena: f32) -> Vec<f32> {
    let step = [1.0, 2.0, 4.0, 5.0, 8.0, 10.0, 16.0, 20.0, 25.0, 50.0, 100.0, 200.0, 500.0, 1000.0]
        .into_iter()
        .find(|s| arena / s <= 10.0)
        .unwrap_or(arena.max(1.0));
    (0..).map(|k| k as f32 * step).take_while(|&v| v <= arena + 1e-3).collect()
}

/// The picture as SVG text.
fn render(picture: &Picture, size: u32) -> Result<String, String> {
    let mut text = String::new();
    {
        let root = SVGBackend::with_string(&mut text, (size, size)).into_drawing_area();
        draw(&root, picture).map_err(|e| e.to_string())?;
        root.present().map_err(|e| e.to_string())?;
    }
    Ok(text)
}

/// Consecutive segments of one stroke, each run starting at the point
/// before its first segment.
fn runs(life: &[((f32, f32), Stroke)]) -> Vec<(Stroke, Vec<(f32, f32)>)> {
    let mut out: Vec<(Stroke, Vec<(f32, f32)>)> = Vec::new();
    for i in 1..life.len() {
        let (p, stroke) = life[i];
        match out.last_mut() {
            Some((s, pts)) if *s == stroke => pts.push(p),
            _ => out.push((stroke, vec![life[i - 1].0, p])),
        }
    }
    out
}

fn draw<DB: DrawingBackend>(
    root: &DrawingArea<DB, Shift>,
    picture: &Picture,
) -> Result<(), DrawingAreaErrorKind<DB::ErrorType>> {
    root.fill(&WHITE)?;
    let full = root;
    let (width, _) = root.dim_in_pixel();
    let font = (width as f64 / 48.0).clamp(11.0, 17.0);
    let root = root.titled(&picture.title, ("sans-serif", font))?;
    let entries = legend_entries(picture);
    let (w, h) = root.dim_in_pixel();
    let per_row = (w as usize / 130).max(1);
    let legend_h = (entries.len().div_ceil(per_row) as i32) * 20 + 10;
    let (top, bottom) = root.split_vertically(h as i32 - legend_h);
    // A square arena: the plotting area is as wide as it is high.
    let (y_label, x_label, m) = (48i32, 40i32, 10i32);
    let (aw, ah) = top.dim_in_pixel();
    let side = (ah as i32 - x_label - 2 * m).min(aw as i32 - y_label - 2 * m).max(10);
    let arena = picture.arena;
    let mut chart = ChartBuilder::on(&top)
        .margin(m)
        .margin_right((aw as i32 - y_label - m - side).max(m))
        .x_label_area_size(x_label)
        .y_label_area_size(y_label)
        .build_cartesian_2d(0f32..arena, 0f32..arena)?;
    let at = |x: f32, y: f32| chart.backend_coord(&(x, y));
    draw_axes(full, &at, &ticks(arena), font * 0.85)?;
    let (pw, _) = chart.plotting_area().dim_in_pixel();
    let px = |ft: f32| ((ft / arena) * pw as f32).max(1.0).round() as u32;
    let area = chart.plotting_area().clone();
    area.draw(&Rectangle::new([(0.0, 0.0), (arena, arena)], BLACK.stroke_width(1)))?;
    if let Some(swath) = picture.swath {
        let style = GRAZED.mix(0.45).stroke_width(px(swath));
        for life in picture.tracks.iter().flat_map(|t| &t.lives) {
            for (_, pts) in runs(life).into_iter().filter(|(s, _)| *s == Stroke::Graze) {
                chart.draw_series(LineSeries::new(pts, style))?;
            }
        }
    }
    for &(x, y, r) in &picture.obstacles {
        area.draw(&Circle::new((x, y), px(r), OBSTACLE.filled()))?;
    }
    for a in &picture.attractors {
        let half = 0.2 + 0.08 * a.mass;
        let corners = [(a.x - half, a.y - half), (a.x + half, a.y + half)];
        area.draw(&Rectangle::new(corners, ATTRACTOR.filled()))?;
        area.draw(&Rectangle::new(corners, BLACK.stroke_width(1)))?;
    }
    for (k, track) in picture.tracks.iter().enumerate() {
        let style = PATH_COLOURS[k % PATH_COLOURS.len()].stroke_width(2);
        for life in &track.lives {
            for (stroke, pts) in runs(life) {
                if stroke == Stroke::Wander {
                    chart.draw_series(DashedLineSeries::new(pts, 5, 4, style))?;
                } else {
                    chart.draw_series(LineSeries::new(pts, style))?;
                }
            }
        }
        if let Some(&(p, _)) = track.lives.first().and_then(|l| l.first()) {
            area.draw(&Circle::new(p, 4, style.color.filled()))?;
        }
    }
    // The home base above the paths, so that it is never hidden by them.
    area.draw(&Circle::new(picture.home, px(picture.home_r), HOME.mix(0.12).filled()))?;
    area.draw(&Circle::new(picture.home, px(picture.home_r), HOME.stroke_width(3)))?;
    draw_marks(&area, picture, font * 0.8)?;
    draw_legend(&bottom, &entries, per_row, font * 0.85)
}

/// The axes, in feet: a faint line, a tick and a label at each of `ticks`
/// along the bottom and the left side, and each axis's name. `at` maps
/// arena coordinates to the picture's pixels (the root's own).
fn draw_axes<DB: DrawingBackend>(
    full: &DrawingArea<DB, Shift>,
    at: &dyn Fn(f32, f32) -> (i32, i32),
    ticks: &[f32],
    font: f64,
) -> Result<(), DrawingAreaErrorKind<DB::ErrorType>> {
    let style = TextStyle::from(("sans-serif", font).into_font());
    let (hi, lo) = (ticks.last().copied().unwrap_or(0.0), 0.0);
    let faint = RGBColor(230, 230, 230).stroke_width(1);
    for &t in ticks {
        let (x, y0) = at(t, lo);
        let (_, y1) = at(t, hi);
        full.draw(&PathElement::new([(x, y0), (x, y1)], faint))?;
        full.draw(&PathElement::new([(x, y0), (x, y0 + 5)], BLACK.stroke_width(1)))?;
        let label = format!("{t}");
        let centre = Pos::new(HPos::Center, VPos::Top);
        full.draw(&Text::new(label.clone(), (x, y0 + 7), style.clone().pos(centre)))?;
        let (x0, y) = at(lo, t);
        let (x1, _) = at(hi, t);
        full.draw(&PathElement::new([(x0, y), (x1, y)], faint))?;
        full.draw(&PathElement::new([(x0 - 5, y), (x0, y)], BLACK.stroke_width(1)))?;
        full.draw(&Text::new(label, (x0 - 7, y), style.clone().pos(Pos::new(HPos::Right, VPos::Center))))?;
    }
    let ((x0, y0), (x1, y1)) = (at(lo, lo), at(hi, hi));
    let below = Pos::new(HPos::Center, VPos::Top);
    full.draw(&Text::new("x (ft)", ((x0 + x1) / 2, y0 + 9 + font as i32), style.clone().pos(below)))?;
    let side = TextStyle::from(("sans-serif", font).into_font().transform(FontTransform::Rotate270))
        .pos(Pos::new(HPos::Center, VPos::Bottom));
    full.draw(&Text::new("y (ft)", (x0 - 12 - 2 * font as i32, (y0 + y1) / 2), side))?;
    Ok(())
}

/// A cross where a robot went down, a ring where it rejoined, each named
/// with its fault and step ("killed 50", "rejoined 60").
fn draw_marks<DB: DrawingBackend, X: Ranged<ValueType = f32>, Y: Ranged<ValueType = f32>>(
    area: &DrawingArea<DB, Cartesian2d<X, Y>>,
    picture: &Picture,
    font: f64,
) -> Result<(), DrawingAreaErrorKind<DB::ErrorType>> {
    let d = picture.arena / 90.0;
    for (k, track) in picture.tracks.iter().enumerate() {
        for m in &track.marks {
            let (x, y) = m.at;
            if m.rejoined {
                area.draw(&Circle::new(m.at, 7, PATH_COLOURS[k % PATH_COLOURS.len()].stroke_width(3)))?;
            } else {
                for seg in [[(x - d, y - d), (x + d, y + d)], [(x - d, y + d), (x + d, y - d)]] {
                    area.draw(&PathElement::new(seg, KILLED.stroke_width(3)))?;
                }
            }
            let label = format!("{} {}", m.label, m.step);
            area.draw(&Text::new(label, (x + 1.5 * d, y + 1.5 * d), ("sans-serif", font).into_font()))?;
        }
    }
    Ok(())
}

/// What a legend entry shows beside its name.
#[derive(Clone, Copy, Debug)]
enum Glyph {
    Robot(RGBColor),
    Wander,
    Other,
    Attractor,
    Obstacle,
    Home,
    Killed,
    Rejoined,
    Grazed,
}

/// The legend: the robots by colour, the states by stroke, then the scene
/// and the marks the picture holds.
fn legend_entries(picture: &Picture) -> Vec<(Glyph, String)> {
    let mut out: Vec<(Glyph, String)> = (0..picture.tracks.len())
        .map(|k| (Glyph::Robot(PATH_COLOURS[k % PATH_COLOURS.len()]), format!("robot {k}")))
        .collect();
    out.push((Glyph::Wander, "wander".into()));
    out.push((Glyph::Other, "other states".into()));
    out.push((Glyph::Attractor, "attractor".into()));
    out.push((Glyph::Obstacle, "obstacle".into()));
    out.push((Glyph::Home, "home base".into()));
    let marks = || picture.tracks.iter().flat_map(|t| &t.marks);
    if marks().any(|m| !m.rejoined) {
        out.push((Glyph::Killed, "killed or failed".into()));
    }
    if marks().any(|m| m.rejoined) {
        out.push((Glyph::Rejoined, "rejoined".into()));
    }
    if picture.swath.is_some() {
        out.push((Glyph::Grazed, "grazed".into()));
    }
    out
}

fn draw_legend<DB: DrawingBackend>(
    area: &DrawingArea<DB, Shift>,
    entries: &[(Glyph, String)],
    per_row: usize,
    font: f64,
) -> Result<(), DrawingAreaErrorKind<DB::ErrorType>> {
    let (w, _) = area.dim_in_pixel();
    let cell = w as i32 / per_row as i32;
    let style = ("sans-serif", font).into_font();
    for (i, (glyph, name)) in entries.iter().enumerate() {
        let (x, y) = (10 + (i % per_row) as i32 * cell, 10 + (i / per_row) as i32 * 20);
        let line = [(x, y), (x + 22, y)];
        match *glyph {
            Glyph::Robot(c) => area.draw(&PathElement::new(line, c.stroke_width(2)))?,
            Glyph::Wander => {
                for k in 0..3 {
                    area.draw(&PathElement::new([(x + 9 * k, y), (x + 9 * k + 5, y)], BLACK.stroke_width(2)))?;
                }
            }
            Glyph::Other => area.draw(&PathElement::new(line, BLACK.stroke_width(2)))?,
            Glyph::Attractor => area.draw(&Rectangle::new([(x + 6, y - 5), (x + 16, y + 5)], ATTRACTOR.filled()))?,
            Glyph::Obstacle => area.draw(&Circle::new((x + 11, y), 6, OBSTACLE.filled()))?,
            Glyph::Home => area.draw(&Circle::new((x + 11, y), 6, HOME.stroke_width(3)))?,
            Glyph::Killed => {
                area.draw(&PathElement::new([(x + 6, y - 5), (x + 16, y + 5)], KILLED.stroke_width(3)))?;
                area.draw(&PathElement::new([(x + 6, y + 5), (x + 16, y - 5)], KILLED.stroke_width(3)))?;
            }
            Glyph::Rejoined => area.draw(&Circle::new((x + 11, y), 6, BLACK.stroke_width(2)))?,
            Glyph::Grazed => area.draw(&Rectangle::new([(x, y - 6), (x + 22, y + 6)], GRAZED.mix(0.45).filled()))?,
        }
        area.draw(&Text::new(name.clone(), (x + 28, y - (font / 2.0) as i32), style.clone()))?;
    }
    Ok(())
}

/// The fonts PNG pictures are drawn with: the system's, with a common sans
/// family as `sans-serif`.
pub struct Fonts(std::sync::Arc<resvg::usvg::fontdb::Database>);

/// Sans families looked for, in this order, for the pictures' text.
const SANS: [&str; 6] = ["DejaVu Sans", "Liberation Sans", "Noto Sans", "Arial", "Helvetica", "FreeSans"];

impl Fonts {
    /// The system's fonts; an error if it has none (an SVG carries its text
    /// as text, a PNG needs glyphs).
    pub fn system() -> Result<Fonts, PlotError> {
        let mut db = resvg::usvg::fontdb::Database::new();
        db.load_system_fonts();
        let families: Vec<String> = db.faces().flat_map(|f| f.families.iter().map(|(name, _)| name.clone())).collect();
        let sans = SANS.iter().find(|s| families.iter().any(|f| f == *s)).map(|s| s.to_string());
        let sans = sans.or_else(|| families.first().cloned()).ok_or(PlotError::NoFont)?;
        db.set_sans_serif_family(sans);
        Ok(Fonts(std::sync::Arc::new(db)))
    }
}

/// Draw SVG text as a PNG file, `scale` times its size.
pub fn png(svg: &str, out: &Path, scale: f32, fonts: &Fonts) -> Result<(), PlotError> {
    use resvg::{tiny_skia, usvg};
    let err = |what: String| PlotError::Draw { path: out.display().to_string(), what };
    let opts = usvg::Options { fontdb: fonts.0.clone(), ..Default::default() };
    let tree = usvg::Tree::from_str(svg, &opts).map_err(|e| err(e.to_string()))?;
    let size = tree.size().to_int_size().scale_by(scale).ok_or_else(|| err("the picture has no size".into()))?;
    let mut pixmap =
        tiny_skia::Pixmap::new(size.width(), size.height()).ok_or_else(|| err("it is too large to draw".into()))?;
    pixmap.fill(tiny_skia::Color::WHITE);
    resvg::render(&tree, tiny_skia::Transform::from_scale(scale, scale), &mut pixmap.as_mut());
    pixmap.save_png(out).map_err(|e| err(e.to_string()))
}

#[cfg(test)]
mod tests {
    use super::*;

    /// Two robots in a Graze run: robot 1 is killed at step 3 and rejoins at
    /// step 5.
    fn picture() -> Picture {
        let life = |pts: &[(f32, f32, Stroke)]| pts.iter().map(|&(x, y, s)| ((x, y), s)).collect::<Vec<_>>();
        let mark = |step, at, rejoined, label: &str| Mark { step, at, rejoined, label: label.into() };
        let a = Track {
            lives: vec![life(&[
                (32.0, 32.0, Stroke::Other),
                (30.0, 30.0, Stroke::Wander),
                (20.0, 25.0, Stroke::Graze),
            ])],
            ..Track::default()
        };
        let b = Track {
            lives: vec![
                life(&[(32.0, 32.0, Stroke::Other), (40.0, 36.0, Stroke::Graze)]),
                life(&[(41.0, 36.0, Stroke::Wander), (50.0, 50.0, Stroke::Wander)]),
            ],
            marks: vec![mark(3, (40.0, 36.0), false, "killed"), mark(5, (41.0, 36.0), true, "rejoined")],
            down: false,
        };
        let config = serde_json::json!({"task": "graze", "comm": "goal", "work": 5, "seed": 7});
        Picture {
            title: title(&config, 2, 9),
            arena: 64.0,
            home: (32.0, 32.0),
            home_r: 2.0,
            swath: Some(1.0),
            obstacles: vec![(10.0, 10.0, 3.0)],
            attractors: vec![Attractor { x: 5.0, y: 50.0, mass: 2.0 }],
            tracks: vec![a, b],
            steps: 9,
        }
    }

    fn texts(svg: &str) -> Vec<String> {
        svg.split("<text")
            .skip(1)
            .filter_map(|t| Some(t.split_once('>')?.1.split_once("</text>")?.0.trim().to_string()))
            .collect()
    }

    #[test]
    fn the_picture_names_the_run_its_axes_its_legend_and_its_marks() {
        let svg = render(&picture(), 800).unwrap();
        let texts = texts(&svg);
        let has = |t: &str| texts.iter().any(|x| x == t);
        assert!(has("Graze, goal communication: 2 robots, work 5, seed 7, 9 steps"), "{texts:?}");
        assert!(has("x (ft)") && has("y (ft)"), "{texts:?}");
        for tick in ["0", "8", "16", "32", "56", "64"] {
            assert_eq!(texts.iter().filter(|x| *x == tick).count(), 2, "tick {tick} on both axes: {texts:?}");
        }
        for entry in ["robot 0", "robot 1", "wander", "other states", "attractor", "obstacle", "home base"] {
            assert!(has(entry), "legend entry {entry:?}: {texts:?}");
        }
        for entry in ["killed or failed", "rejoined", "grazed", "killed 3", "rejoined 5"] {
            assert!(has(entry), "{entry:?}: {texts:?}");
        }
        let RGBColor(r, g, b) = GRAZED;
        assert!(svg.contains(&format!("<polyline fill=\"none\" opacity=\"0.45\" stroke=\"#{r:02X}{g:02X}{b:02X}\"")));
    }

    #[test]
    fn marks_and_graze_shading_appear_only_when_the_run_has_them() {
        let mut p = picture();
        p.swath = None;
        p.tracks[1].marks.clear();
        let texts = texts(&render(&p, 400).unwrap());
        for absent in ["killed or failed", "rejoined", "grazed", "killed 3", "rejoined 5"] {
            assert!(!texts.iter().any(|t| t == absent), "{absent:?} in {texts:?}");
        }
    }

    /// The home base is drawn after every path, so no path hides it.
    #[test]
    fn the_home_base_lies_above_the_paths() {
        let svg = render(&picture(), 800).unwrap();
        let RGBColor(r, g, b) = HOME;
        let home = svg.find(&format!("stroke=\"#{r:02X}{g:02X}{b:02X}\"")).expect("the home base's outline");
        let marks = svg.find("killed 3").expect("the kill's label");
        let colour = |c: RGBColor| format!("stroke=\"#{:02X}{:02X}{:02X}\"", c.0, c.1, c.2);
        for c in &PATH_COLOURS[..2] {
            assert!(svg[..home].contains(&colour(*c)), "a path of {c:?} before the home base");
            assert!(!svg[home..marks].contains(&colour(*c)), "a path of {c:?} after the home base");
        }
    }

    #[test]
    fn no_robot_shares_the_attractors_colour() {
        let far = |a: RGBColor, b: RGBColor| {
            let d = |x: u8, y: u8| (x as i32 - y as i32).pow(2);
            d(a.0, b.0) + d(a.1, b.1) + d(a.2, b.2) > 60 * 60
        };
        for c in PATH_COLOURS {
            assert!(far(c, ATTRACTOR) && far(c, OBSTACLE), "{c:?}");
        }
    }

    #[test]
    fn a_killed_robot_leaves_a_mark_where_it_went_down_and_where_it_rejoined() {
        let w = |step, failed: bool, x: f32| World {
            step,
            robots: vec![Robot { x, y: 1.0, state: if failed { "failed" } else { "wander" }.into(), failed }],
            attractors: vec![],
        };
        let mut tracks = vec![Track::default()];
        for (step, failed, x) in [(0, false, 1.0), (1, false, 2.0), (2, true, 2.5), (3, true, 2.5), (4, false, 9.0)] {
            follow(&mut tracks, &w(step, failed, x));
        }
        let faults = [serde_json::json!({"event": "killed", "robot": 0, "step": 2})];
        name_marks(&mut tracks, &faults);
        let marks: Vec<(u32, f32, bool, &str)> =
            tracks[0].marks.iter().map(|m| (m.step, m.at.0, m.rejoined, m.label.as_str())).collect();
        assert_eq!(marks, [(2, 2.5, false, "killed"), (4, 9.0, true, "rejoined")]);
        assert_eq!(tracks[0].lives.len(), 2, "a rejoined robot's path starts afresh");
    }

    #[test]
    fn ticks_fall_every_8_feet_in_the_papers_arena() {
        assert_eq!(ticks(64.0), [0.0, 8.0, 16.0, 24.0, 32.0, 40.0, 48.0, 56.0, 64.0]);
        assert_eq!(ticks(100.0), [0.0, 10.0, 20.0, 30.0, 40.0, 50.0, 60.0, 70.0, 80.0, 90.0, 100.0]);
    }
}
