//! The live view's frames: the world drawn at the moments the live view
//! shows it, in the recording's own encodings.
//!
//! A recording draws every step; the live view shows at most a few dozen
//! frames a second of a fleet that may step thousands of times a second. A
//! [`Frames`] keeps a scene of its own, so that each frame's trail runs from
//! the robots' positions in the frame before (a recorded step draws the
//! segment of its step only, and frames that skipped steps would show a
//! broken trail), and the free attractors are drawn when they changed since
//! the last frame.

use super::records::{self, describe};
use super::scene::{self, Scene, TRAIL_STEPS};
use super::writer::{Topic, period_ns};
use crate::messages::{self, Encoder};
use fleet_arena::scenario::Scenario;
use fleet_core::config::Setup;
use fleet_core::wire::{FleetEvent, WorldState};

/// The frames of one run's live view.
pub struct Frames {
    scene: Scene,
    proto: Encoder,
    json: Vec<u8>,
    period_ns: u64,
}

impl Frames {
    /// The frames of a run of `setup`, none drawn yet.
    pub fn new(setup: &Setup) -> Frames {
        Frames {
            scene: Scene::new(setup.config.robots),
            proto: Encoder::default(),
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
    /// frame, then `/scene`.
    pub fn frame(&mut self, s: &WorldState, mut emit: impl FnMut(Topic, &[u8])) {
        let ts = self.time_ns(s.step);
        messages::protobuf(self.proto.world(s), &mut self.json);
        emit(Topic::World, &self.json);
        if self.scene.attractors(&mut self.json, s, ts) {
            emit(Topic::SceneAttractors, &self.json);
        }
        self.scene.robots(&mut self.json, s, ts, TRAIL_STEPS * self.period_ns);
        emit(Topic::Scene, &self.json);
    }
}
