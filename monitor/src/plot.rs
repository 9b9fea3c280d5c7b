//! `fleet plot`: the top-down picture of a recorded run, as in the paper's
//! figures: obstacles filled, attractors where they started, the home base,
//! and each robot's path, dashed while it wanders and solid otherwise.
//!
//! Everything comes from the recording itself (the fixed scene, the setup
//! and the world states), which is verified first: a truncated or corrupt
//! file is refused with the verifier's message.

use crate::check::{VerifyError, verify};
use crate::recorder::state_rgb;
use fleet_core::wire::RobotState;
use plotters::prelude::*;
use serde::Deserialize;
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

/// One robot's recorded path: positions, and whether it wandered on the way there.
struct Track {
    points: Vec<(f32, f32)>,
    wander: Vec<bool>,
    failed_at: Option<(f32, f32)>,
}

/// Distinct colours for robot paths (the states are told apart by the dashes).
const PATH_COLOURS: [RGBColor; 8] = [
    RGBColor(31, 119, 180),
    RGBColor(214, 39, 40),
    RGBColor(44, 160, 44),
    RGBColor(148, 103, 189),
    RGBColor(255, 127, 14),
    RGBColor(23, 190, 207),
    RGBColor(140, 86, 75),
    RGBColor(227, 119, 194),
];

/// Draw `recording`'s run into `out` (`.svg` or `.png`), `size` pixels square.
pub fn plot(recording: &Path, out: &Path, size: u32) -> Result<Drawn, PlotError> {
    let svg = match out.extension().and_then(|e| e.to_str()).map(str::to_ascii_lowercase).as_deref() {
        Some("svg") => true,
        Some("png") => false,
        _ => return Err(PlotError::Format { path: out.display().to_string() }),
    };
    let report = verify(recording)?;
    let p = recording.display().to_string();
    let content = |what: &str| PlotError::Content { path: p.clone(), what: what.to_string() };
    let setup = report.setup.as_ref().ok_or_else(|| content("it holds no run setup"))?;
    let world_param = |name: &str| setup["params"]["world"][name]["value"].clone();
    let arena = world_param("arena_size").as_f64().ok_or_else(|| content("its setup has no arena size"))? as f32;
    let home = world_param("home");
    let home = (home[0].as_f64().unwrap_or(0.0) as f32, home[1].as_f64().unwrap_or(0.0) as f32);
    let home_r = world_param("home_radius").as_f64().unwrap_or(0.0) as f32;

    let bytes = std::fs::read(recording).map_err(|e| content(&e.to_string()))?;
    let mut obstacles: Vec<(f32, f32, f32)> = Vec::new();
    let mut start: Option<Vec<Attractor>> = None;
    let mut paths: Vec<Track> = Vec::new();
    let mut steps = 0;
    let stream = mcap::MessageStream::new(&bytes).map_err(|e| content(&e.to_string()))?;
    for m in stream {
        let m = m.map_err(|e| content(&e.to_string()))?;
        match m.channel.topic.as_str() {
            "/scene/static" if obstacles.is_empty() => {
                let scene: Scene = serde_json::from_slice(&m.data).map_err(|e| content(&format!("/scene: {e}")))?;
                for e in scene.entities.iter().filter(|e| e.id == "obstacles") {
                    obstacles
                        .extend(e.cylinders.iter().map(|c| (c.pose.position.x, c.pose.position.y, c.size.x / 2.0)));
                }
            }
            "/world" => {
                let w: World = serde_json::from_slice(&m.data).map_err(|e| content(&format!("/world: {e}")))?;
                steps = steps.max(w.step);
                if paths.is_empty() {
                    paths = (0..w.robots.len())
                        .map(|_| Track { points: Vec::new(), wander: Vec::new(), failed_at: None })
                        .collect();
                }
                for (path, r) in paths.iter_mut().zip(&w.robots) {
                    if r.failed {
                        path.failed_at.get_or_insert((r.x, r.y));
                        continue;
                    }
                    path.failed_at = None;
                    path.points.push((r.x, r.y));
                    path.wander.push(r.state == RobotState::Wander.name());
                }
                if start.is_none() {
                    start = Some(w.attractors);
                }
            }
            _ => {}
        }
    }
    if paths.is_empty() {
        return Err(content("it holds no world state"));
    }
    let attractors = start.unwrap_or_default();
    let drawn = Drawn { out: out.to_path_buf(), robots: paths.len(), steps };
    let draw_err = |e: String| PlotError::Draw { path: out.display().to_string(), what: e };
    if svg {
        let root = SVGBackend::new(out, (size, size)).into_drawing_area();
        draw(&root, arena, home, home_r, &obstacles, &attractors, &paths).map_err(draw_err)?;
        root.present().map_err(|e| draw_err(e.to_string()))?;
    } else {
        let root = BitMapBackend::new(out, (size, size)).into_drawing_area();
        draw(&root, arena, home, home_r, &obstacles, &attractors, &paths).map_err(draw_err)?;
        root.present().map_err(|e| draw_err(e.to_string()))?;
    }
    Ok(drawn)
}

fn draw<DB: DrawingBackend>(
    root: &DrawingArea<DB, plotters::coord::Shift>,
    arena: f32,
    home: (f32, f32),
    home_r: f32,
    obstacles: &[(f32, f32, f32)],
    attractors: &[Attractor],
    paths: &[Track],
) -> Result<(), String> {
    let e = |e: DrawingAreaErrorKind<DB::ErrorType>| e.to_string();
    root.fill(&WHITE).map_err(e)?;
    let mut chart =
        ChartBuilder::on(root).margin(8).build_cartesian_2d(0f32..arena, 0f32..arena).map_err(|x| x.to_string())?;
    let area = chart.plotting_area();
    let (w, _) = area.dim_in_pixel();
    let px = |ft: f32| ((ft / arena) * w as f32).max(1.0) as i32;
    area.draw(&Rectangle::new([(0.0, 0.0), (arena, arena)], BLACK.stroke_width(1))).map_err(e)?;
    for &(x, y, r) in obstacles {
        area.draw(&Circle::new((x, y), px(r), RGBColor(70, 70, 80).filled())).map_err(e)?;
    }
    area.draw(&Circle::new(home, px(home_r), RGBColor(40, 150, 200).stroke_width(2))).map_err(e)?;
    let [r, g, b] = state_rgb(RobotState::Acquire);
    let attractor = RGBColor((r * 255.0) as u8, (g * 255.0) as u8, (b * 255.0) as u8);
    for a in attractors {
        let half = 0.2 + 0.08 * a.mass;
        area.draw(&Rectangle::new([(a.x - half, a.y - half), (a.x + half, a.y + half)], attractor.filled()))
            .map_err(e)?;
    }
    for (k, path) in paths.iter().enumerate() {
        let colour = PATH_COLOURS[k % PATH_COLOURS.len()];
        let style = colour.stroke_width(2);
        // Segment i runs from point i-1 to point i in the state of step i;
        // consecutive segments in the same kind of state make one line.
        let (pts, wander) = (&path.points, &path.wander);
        let mut i = 1;
        while i < pts.len() {
            let mut j = i;
            while j < pts.len() && wander[j] == wander[i] {
                j += 1;
            }
            let run = pts[i - 1..j].iter().copied();
            let drawn = if wander[i] {
                chart.draw_series(DashedLineSeries::new(run, 5, 4, style))
            } else {
                chart.draw_series(LineSeries::new(run, style))
            };
            drawn.map_err(|x| x.to_string())?;
            i = j;
        }
        if let Some(&p) = path.points.first() {
            chart.plotting_area().draw(&Circle::new(p, 4, colour.filled())).map_err(e)?;
        }
        if let Some((x, y)) = path.failed_at {
            let d = arena / 80.0;
            let cross = [[(x - d, y - d), (x + d, y + d)], [(x - d, y + d), (x + d, y - d)]];
            for seg in cross {
                chart.draw_series(LineSeries::new(seg, RED.stroke_width(3))).map_err(|x| x.to_string())?;
            }
        }
    }
    Ok(())
}
