//! The robots' trails: each robot's whole path so far, in levelled topics
//! whose last messages together always hold all of it.
//!
//! A Foxglove-compatible app that seeks shows, of each topic, only the last
//! message before the time sought. A trail drawn step by step (each step's
//! segment a message) would show one segment after a seek; one rewritten
//! whole every step would cost its length every step. The trail is instead
//! kept as a binary counter of chunks. Level 0, drawn inside `/scene`
//! (written every step anyway), is the open chunk: the segments of the
//! steps since the last [`CHUNK_STEPS`] were done. Level `k` >= 1, on
//! `/scene/trail/k` ([`TRAIL_TOPICS`]), holds a chunk of
//! `CHUNK_STEPS * 2^(k-1)` steps' segments or nothing. When the open chunk
//! is done it enters at level 1; while the level it enters holds a chunk,
//! the two merge (the older first) and move up, leaving that level empty.
//! The level they land in is written at that step's time. The levels they
//! left keep their last message: what it draws is drawn again by the level
//! above, so it needs no message of its own (an app draws those segments
//! twice, on top of each other). The full levels hold disjoint runs of
//! steps that together make the whole path so far, and a level's stale
//! last message holds only segments of a higher level's, so the union of
//! the levels' last messages, what an app holds wherever it seeks or when
//! it plays on, is every robot's whole path. A done chunk writes one level
//! on average, and a segment is written about once for every second level
//! it passes through: `log2(n / CHUNK_STEPS) / 2` copies in a run of `n`
//! steps, besides the open chunk's `CHUNK_STEPS / 2` (as merged chunks are
//! their parts one after the other, the recording's compression finds most
//! copies again).
//!
//! Drawn as `fleet plot` draws paths: a colour per robot, its segments
//! dashed while it wanders (every other step's segment), solid otherwise,
//! none while it is down (nor across a restart's jump).
//!
//! A solid path is drawn simplified: a run of steps whose positions all lie
//! within [`TOLERANCE`] of the straight line from its first to its last is
//! one segment. A robot heading for a goal or home moves nearly straight, so
//! about a third of its steps start a new segment (measured on the README's
//! run: 1,352 of 4,115 steps), and every level is that much shorter. The
//! segment still growing (from the last vertex to the robot) is drawn in
//! level 0 alone, every step, so that the path reaches the robot wherever
//! one seeks. A wandering robot's steps are drawn as they are: every other
//! one makes the dashes.

use super::scene::{FRAME, at, grid, timestamp};
use fleet_core::wire::{RobotState, WorldState};
use foxglove::schemas::{Color, Duration, LinePrimitive, Point3, SceneEntity, line_primitive};

/// Levels above 0 at most: `/scene/trail/1` to `/scene/trail/20`. A run
/// of more than 2^21 steps keeps merging into the top level.
pub const MAX_TOPICS: usize = 20;

/// The topics of the trail's levels 1 to [`MAX_TOPICS`].
pub const TRAIL_TOPICS: [&str; MAX_TOPICS] = [
    "/scene/trail/1",
    "/scene/trail/2",
    "/scene/trail/3",
    "/scene/trail/4",
    "/scene/trail/5",
    "/scene/trail/6",
    "/scene/trail/7",
    "/scene/trail/8",
    "/scene/trail/9",
    "/scene/trail/10",
    "/scene/trail/11",
    "/scene/trail/12",
    "/scene/trail/13",
    "/scene/trail/14",
    "/scene/trail/15",
    "/scene/trail/16",
    "/scene/trail/17",
    "/scene/trail/18",
    "/scene/trail/19",
    "/scene/trail/20",
];

/// Level topics a run of at most `steps` steps needs: enough that the
/// counter never overflows its top level.
pub fn topics_for(steps: u32) -> usize {
    // Step 0 and each step after it: a counter of the (steps + 1) /
    // CHUNK_STEPS chunks done needs bit_length of that many levels.
    let chunks = steps.saturating_add(1) / CHUNK_STEPS;
    ((u32::BITS - chunks.leading_zeros()) as usize).clamp(1, MAX_TOPICS)
}

/// Steps in a chunk of level 0 (see the module): a step's `/scene` draws the
/// open chunk, half of it on average, so fewer steps cost less there, but
/// each done chunk is a message of its own with an entity and a line per
/// robot (about 100 bytes a robot before compression). 16 steps: the
/// README's run (5 robots, 823 steps) records 7 % smaller than at 1 step.
pub const CHUNK_STEPS: u32 = 16;

/// The colour of robot `k`'s path, in the scene and in `fleet plot`
/// (distinct; none near the attractors' gold or the obstacles' grey).
pub const PATH_RGB: [[u8; 3]; 8] = [
    [31, 119, 180],
    [214, 39, 40],
    [44, 160, 44],
    [148, 103, 189],
    [23, 190, 207],
    [130, 60, 20],
    [227, 119, 194],
    [0, 0, 0],
];

/// Robot `k`'s path colour.
pub fn path_rgb(k: usize) -> [u8; 3] {
    PATH_RGB[k % PATH_RGB.len()]
}

/// A trail's width, in feet.
const THICKNESS: f64 = 0.15;

/// How far, in feet, a position may lie off the straight segment a solid
/// path is drawn with: 0.02 ft (a quarter of an inch), under a tenth of the
/// trail's width and of a pixel when the whole arena is in view. The exact
/// positions are in `/world`.
pub const TOLERANCE: f64 = 0.02;

/// One drawn segment: from (x0, y0) to (x1, y1), on the scene's grid
/// ([`grid`]).
type Segment = [f64; 4];

/// The robots' trails of one scene (a recording's, or the live view's frames).
pub(super) struct Trails {
    /// Per robot: its position in the last state, if it was up.
    last: Vec<Option<[f64; 2]>>,
    /// Per robot: its wandering segments so far (every other one is drawn).
    wandered: Vec<u64>,
    /// Per robot: the solid segment still growing, its first vertex and the
    /// positions after it (the last one the robot's): see the module.
    growing: Vec<Vec<[f64; 2]>>,
    /// Per level (0 = this step's), per robot: the level's chunk; empty
    /// when `full[level]` is false.
    levels: Vec<Vec<Vec<Segment>>>,
    full: Vec<bool>,
    /// The segments moving up (reused).
    carry: Vec<Vec<Segment>>,
    /// Steps in the open chunk (level 0).
    open_steps: u32,
    /// The level above 0 the last step wrote, if any.
    changed: Vec<usize>,
    /// The entity a level is drawn into (reused).
    entity: SceneEntity,
}

impl Trails {
    /// The trails of `robots` robots over `topics` levels above 0 ([`topics_for`]).
    pub(super) fn new(robots: usize, topics: usize) -> Trails {
        let topics = topics.clamp(1, MAX_TOPICS);
        Trails {
            last: vec![None; robots],
            wandered: vec![0; robots],
            growing: vec![Vec::new(); robots],
            levels: vec![vec![Vec::new(); robots]; topics + 1],
            full: vec![false; topics + 1],
            carry: vec![Vec::new(); robots],
            open_steps: 0,
            changed: Vec::new(),
            entity: SceneEntity {
                frame_id: FRAME.into(),
                lifetime: Some(Duration::new(0, 0)),
                ..SceneEntity::default()
            },
        }
    }

    /// Level topics above 0.
    #[cfg(test)]
    fn topics(&self) -> usize {
        self.levels.len() - 1
    }

    /// Add the segments from the last state to `s` and carry them up the
    /// levels; [`Trails::changed`] names the levels above 0 that changed.
    pub(super) fn step(&mut self, s: &WorldState) {
        for (i, r) in s.robots[..(s.n_robots as usize).min(self.last.len())].iter().enumerate() {
            let p = r.position.map(f64::from);
            let up = r.failed == 0;
            let wander = RobotState::from_u8(r.state) == Some(RobotState::Wander);
            let moved = self.last[i].filter(|q| up && *q != p);
            if !up || wander {
                // A solid segment ends where a robot goes down or starts to wander.
                end_growing(&mut self.growing[i], &mut self.levels[0][i]);
            }
            match moved {
                Some(q) if wander => {
                    self.wandered[i] += 1;
                    if self.wandered[i] % 2 == 1 {
                        self.levels[0][i].push(segment(q, p));
                    }
                }
                Some(q) => grow(&mut self.growing[i], &mut self.levels[0][i], q, p),
                None => {}
            }
            self.last[i] = up.then_some(p);
        }
        self.changed.clear();
        self.open_steps += 1;
        if self.open_steps < CHUNK_STEPS {
            return;
        }
        // The open chunk is done: the binary counter's increment, merging
        // up while the level is full.
        self.open_steps = 0;
        for (open, carry) in self.levels[0].iter_mut().zip(&mut self.carry) {
            std::mem::swap(open, carry);
        }
        let top = self.levels.len() - 1;
        let mut k = 1;
        while self.full[k] && k < top {
            for (lower, carry) in self.levels[k].iter_mut().zip(&mut self.carry) {
                lower.append(carry);
                std::mem::swap(lower, carry);
            }
            // Its last message stays as it was: what it drew is drawn again
            // above, so the union of the last messages is unchanged.
            self.full[k] = false;
            k += 1;
        }
        for (level, carry) in self.levels[k].iter_mut().zip(&mut self.carry) {
            if !self.full[k] {
                level.clear();
            }
            // (The top level of a run longer than its levels keeps growing.)
            level.append(carry);
        }
        self.full[k] = true;
        self.changed.push(k);
    }

    /// The level above 0 the last step wrote (none, or one).
    pub(super) fn changed(&self) -> &[usize] {
        &self.changed
    }

    /// Level `level`'s entity (`trail-LEVEL`, at `ts` ns): one line list per
    /// robot with segments in it, in the robot's colour.
    pub(super) fn entity(&mut self, level: usize, ts: u64) -> &SceneEntity {
        let e = &mut self.entity;
        e.timestamp = Some(timestamp(ts));
        e.id.clear();
        use std::fmt::Write as _;
        let _ = write!(e.id, "trail-{level}");
        // Level 0 also draws each robot's growing segment (see the module).
        let tip = |robot: usize| match &self.growing[robot][..] {
            [a, .., b] if level == 0 => Some(segment(*a, *b)),
            _ => None,
        };
        let full = level == 0 || self.full[level];
        let drawn = |robot: usize, chunk: &Vec<Segment>| (full && !chunk.is_empty()) || tip(robot).is_some();
        let chunks = &self.levels[level];
        let n_drawn = chunks.iter().enumerate().filter(|(robot, c)| drawn(*robot, c)).count();
        e.lines.resize_with(n_drawn, LinePrimitive::default);
        let mut n = 0;
        for (robot, chunk) in chunks.iter().enumerate().filter(|(robot, c)| drawn(*robot, c)) {
            let segments = if full { &chunk[..] } else { &[] };
            lines(&mut e.lines[n], robot, segments.iter().chain(tip(robot).as_ref()));
            n += 1;
        }
        &self.entity
    }
}

/// A solid step from `q` to `p`: the growing segment takes `p` if every
/// position since its first vertex stays within [`TOLERANCE`] of the line
/// from there to `p`; otherwise the segment to `q` is done (into `done`) and
/// a new one grows from `q`.
fn grow(growing: &mut Vec<[f64; 2]>, done: &mut Vec<Segment>, q: [f64; 2], p: [f64; 2]) {
    if growing.is_empty() {
        growing.push(q);
    }
    let a = growing[0];
    let (dx, dy) = (p[0] - a[0], p[1] - a[1]);
    let length = dx.hypot(dy);
    let straight = length > 0.0
        && growing[1..].iter().all(|m| (dx * (a[1] - m[1]) - dy * (a[0] - m[0])).abs() <= TOLERANCE * length);
    if (!straight || growing.len() >= LONGEST_SEGMENT) && growing.len() > 1 {
        done.push(segment(a, q));
        growing.clear();
        growing.push(q);
    }
    growing.push(p);
}

/// Positions a growing segment holds at most: each step checks them all,
/// so a robot going straight for long costs a bounded time a step (and a
/// vertex every this many steps).
const LONGEST_SEGMENT: usize = 64;

/// The segment from `a` to `b` as drawn: on the scene's grid.
fn segment(a: [f64; 2], b: [f64; 2]) -> Segment {
    [a[0], a[1], b[0], b[1]].map(|v| grid(v as f32))
}

/// End the growing segment, if any: it is done (into `done`).
fn end_growing(growing: &mut Vec<[f64; 2]>, done: &mut Vec<Segment>) {
    if let (Some(a), Some(b)) = (growing.first(), growing.last())
        && growing.len() > 1
    {
        done.push(segment(*a, *b));
    }
    growing.clear();
}

/// Draw `segments` of `robot` into `line` (reused): a line list, two
/// points a segment. (Points shared through indices would be shorter raw,
/// but a merged chunk's indices differ from its parts': as plain pairs a
/// merged chunk is its parts one after the other, which the chunk's
/// compression finds again.)
fn lines<'a>(line: &mut LinePrimitive, robot: usize, segments: impl Iterator<Item = &'a Segment>) {
    let [r, g, b] = path_rgb(robot).map(|c| f64::from(c) / 255.0);
    line.r#type = line_primitive::Type::LineList as i32;
    // just above the floor, under the robots
    line.pose = at(0.0, 0.0, 0.05);
    line.thickness = THICKNESS;
    line.color = Some(Color { r, g, b, a: 1.0 });
    line.points.clear();
    line.indices.clear();
    for s in segments {
        line.points.push(Point3 { x: s[0], y: s[1], z: 0.0 });
        line.points.push(Point3 { x: s[2], y: s[3], z: 0.0 });
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    /// The segments a level's entity draws, per robot.
    fn drawn(e: &SceneEntity) -> Vec<Vec<Segment>> {
        e.lines
            .iter()
            .map(|l| {
                let p = |i: usize| [l.points[i].x, l.points[i].y];
                let pairs: Vec<(usize, usize)> = if l.indices.is_empty() {
                    (0..l.points.len() / 2).map(|k| (2 * k, 2 * k + 1)).collect()
                } else {
                    l.indices.chunks(2).map(|c| (c[0] as usize, c[1] as usize)).collect()
                };
                pairs.into_iter().map(|(a, b)| [p(a)[0], p(a)[1], p(b)[0], p(b)[1]]).collect()
            })
            .collect()
    }

    #[test]
    fn the_last_message_of_every_level_together_hold_the_whole_path_whenever_one_looks() {
        let mut s = Box::new(WorldState::EMPTY);
        s.n_robots = 2;
        let steps = 300u32;
        let mut trails = Trails::new(2, topics_for(steps));
        assert_eq!(trails.topics(), 5);
        // The last message of each level, as an app that seeks holds them.
        let mut last: Vec<Vec<Vec<Segment>>> = vec![Vec::new(); trails.topics() + 1];
        let mut whole: Vec<Segment> = Vec::new();
        let mut written = 0;
        for step in 0..=steps {
            s.step = step;
            // Robot 0 walks in a zigzag (every step a vertex, none simplified
            // away), wandering half the time; robot 1 stands still.
            s.robots[0].position = [step as f32 * 0.5, 1.0 + 2.0 * (step % 2) as f32];
            s.robots[0].state = if step % 40 < 20 { RobotState::Wander } else { RobotState::Deliver } as u8;
            s.robots[1].position = [3.0, 3.0];
            trails.step(&s);
            let changed: Vec<usize> = std::iter::once(0).chain(trails.changed().iter().copied()).collect();
            for level in changed {
                let e = trails.entity(level, step as u64);
                assert_eq!(e.id, format!("trail-{level}"));
                last[level] = drawn(e);
                written += last[level].iter().map(Vec::len).sum::<usize>();
            }
            if step > 0 {
                let wander = s.robots[0].state == RobotState::Wander as u8;
                let wandered = (1..=step).filter(|k| k % 40 < 20).count();
                if !wander || wandered % 2 == 1 {
                    let p = |k: u32| [grid(k as f32 * 0.5), grid(1.0 + 2.0 * (k % 2) as f32)];
                    let (a, b) = (p(step - 1), p(step));
                    whole.push([a[0], a[1], b[0], b[1]]);
                }
            }
            // The union of the last messages is the path, each segment of it
            // once or more.
            let key = |s: &Segment| s.map(f64::to_bits);
            let mut seen = std::collections::BTreeSet::new();
            for level in &last {
                assert!(level.len() <= 1, "only robot 0 moved");
                seen.extend(level.iter().flatten().map(key));
            }
            let want: std::collections::BTreeSet<_> = whole.iter().map(key).collect();
            assert_eq!(seen, want, "at step {step}");
        }
        // About CHUNK_STEPS / 2 copies of each segment in level 0 and
        // log2(n / CHUNK_STEPS) / 2 above it, not n / 2.
        let copies = written as f64 / whole.len() as f64;
        let bound = f64::from(CHUNK_STEPS) / 2.0 + f64::from(steps / CHUNK_STEPS).log2();
        assert!(copies < bound, "{copies} copies of each segment, more than {bound}");
        eprintln!("{copies:.2} copies of each segment in {steps} steps");
    }

    #[test]
    fn no_segment_while_a_robot_is_down_nor_across_its_restart() {
        let mut s = Box::new(WorldState::EMPTY);
        s.n_robots = 1;
        s.robots[0].state = RobotState::Deliver as u8;
        let mut trails = Trails::new(1, 4);
        for (step, x, failed) in [(0, 0.0, 0), (1, 1.0, 0), (2, 1.0, 1), (3, 9.0, 1), (4, 20.0, 0), (5, 21.0, 0)] {
            s.step = step;
            s.robots[0].position = [x, 0.0];
            s.robots[0].failed = failed;
            trails.step(&s);
        }
        let mut all: Vec<Segment> = Vec::new();
        for level in (0..=trails.topics()).rev() {
            all.extend(drawn(trails.entity(level, 0)).into_iter().flatten());
        }
        // Six states, one chunk each: levels 2 (steps 0-3) and 1 (steps 4, 5) full.
        assert_eq!(all, vec![[0.0, 0.0, 1.0, 0.0], [20.0, 0.0, 21.0, 0.0]]);
    }

    #[test]
    fn a_run_longer_than_its_levels_keeps_its_path_in_the_top_level() {
        let mut s = Box::new(WorldState::EMPTY);
        s.n_robots = 1;
        s.robots[0].state = RobotState::Deliver as u8;
        let mut trails = Trails::new(1, 1);
        // Three chunks and a half, turning every step: the one level above 0
        // takes the second chunk too, and the third.
        let states = 7 * CHUNK_STEPS / 2;
        for step in 0..states {
            s.robots[0].position = [step as f32, (step % 2) as f32];
            trails.step(&s);
        }
        let n: usize = (0..=1).map(|l| drawn(trails.entity(l, 0)).iter().map(Vec::len).sum::<usize>()).sum();
        assert_eq!(n, states as usize - 1, "every step's segment");
    }

    #[test]
    fn levels_cover_the_longest_run() {
        assert_eq!(topics_for(1), 1);
        assert_eq!(topics_for(8000), 9);
        assert_eq!(topics_for(u32::MAX), MAX_TOPICS);
    }
}
