//! The live view's frames: the world drawn at the moments the live view
//! shows it, in the recording's own encodings.
//!
//! A recording draws every step; the live view shows at most a few dozen
//! frames a second of a fleet that may step thousands of times a second. A
//! [`Frames`] keeps a scene of its own, so that each frame's trail runs from
//! the robots' positions in the frame before (a recorded step draws the
//! segment of its step only, and frames that skipped steps would show a
//! broken trail), and the free attractors are drawn when they changed since
//! the last frame. The trail's levels ([`super::trail`]) count frames, not
//! steps; each level's last message is kept, for a client that comes late
//! (the SDK's server keeps no message for a new subscriber).

use super::proto;
use super::records::{self, describe};
use super::scene::{self, Scene};
use super::trail::topics_for;
use super::writer::{Topic, period_ns};
use fleet_arena::scenario::Scenario;
use fleet_core::config::Setup;
use fleet_core::wire::{FleetEvent, WorldState};

/// The frames of one run's live view.
pub struct Frames {
    scene: Scene,
    /// Per trail level above 0 (index level - 1): its last message's step and bytes.
    trail_last: Vec<(u32, Vec<u8>)>,
    proto: proto::Encoder,
    json: Vec<u8>,
    period_ns: u64,
}

impl Frames {
    /// The frames of a run of `setup`, none drawn yet.
    pub fn new(setup: &Setup) -> Frames {
        let topics = topics_for(setup.config.max_steps);
        Frames {
            scene: Scene::new(setup.config.robots, topics),
            trail_last: vec![(0, Vec::new()); topics],
            proto: proto::Encoder::default(),
            json: Vec::new(),
            period_ns: period_ns(setup),
        }
    }

    /// Simulation time of `step`, in ns (the recording's).
    pub fn time_ns(&self, step: u32) -> u64 {
        step as u64 * self.period_ns
    }

    /// The scene's fixed part (`/scene/static`), as recorded.
    pub fn static_scene(setup: &Setup, scenario: &Scenario) -> Vec<u8> {
        let mut o = Vec::new();
        scene::encode_static(&mut o, setup, scenario);
        o
    }

    /// The trail's level topics above 0 (`/scene/trail/1`, ...).
    pub fn trail_topics(&self) -> usize {
        self.trail_last.len()
    }

    /// The last message of each trail level above 0 that has one: (level, step, message).
    pub fn trail_last(&self) -> impl Iterator<Item = (usize, u32, &[u8])> {
        self.trail_last.iter().enumerate().filter(|(_, (_, m))| !m.is_empty()).map(|(k, (s, m))| (k + 1, *s, &m[..]))
    }

    /// The arena's frame (`/tf`), as recorded.
    pub fn frame_transform(setup: &Setup) -> Vec<u8> {
        let mut o = Vec::new();
        scene::encode_frame(&mut o, setup);
        o
    }

    /// The `/events` line of fleet event `ev`, as recorded (shown as it
    /// comes: a recording writes it with its step, which a paused run has
    /// not reached).
    pub fn event(&mut self, ev: &FleetEvent) -> &[u8] {
        let (level, text) = describe(ev);
        let ts = self.time_ns(ev.step);
        records::log(&mut self.json, ts, level, "fleet", &text);
        &self.json
    }

    /// Draw the frame of world state `s`: `emit` gets `/world`, then
    /// `/scene/attractors` if the free attractors changed since the last
    /// frame, then `/scene`, then each trail level above 0 that changed
    /// ([`Sent::Trail`], lowest first).
    pub fn frame(&mut self, s: &WorldState, mut emit: impl FnMut(Sent, &[u8])) {
        let ts = self.time_ns(s.step);
        self.proto.world(&mut self.json, s);
        emit(Sent::Topic(Topic::World), &self.json);
        if self.scene.attractors(&mut self.json, s, ts) {
            emit(Sent::Topic(Topic::SceneAttractors), &self.json);
        }
        self.scene.robots(&mut self.json, s, ts);
        emit(Sent::Topic(Topic::Scene), &self.json);
        for k in 0..self.scene.trail_changed().len() {
            let level = self.scene.trail_changed()[k];
            let (step, last) = &mut self.trail_last[level - 1];
            self.scene.trail(last, level, ts);
            *step = s.step;
            emit(Sent::Trail(level), last);
        }
    }
}

/// Where a frame's message goes.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum Sent {
    /// A topic of the recording's.
    Topic(Topic),
    /// The trail's level topic (1 and up: `/scene/trail/LEVEL`).
    Trail(usize),
}
