//! What a tick of either built-in controller works out about its slice and
//! inbox, each at most once: the perceived attractors and ungrazed areas,
//! the ground ahead, the busy robots and goals heard, and how a target
//! tracked last step is tracked on (kept while it is there, else the
//! nearest of its kind).

use crate::control::Device;
use crate::graze::{GrazeView, Patches};
use fleet_core::wire::{Perception, RadioMsg};
use glam::Vec2;
use std::cell::{Cell, OnceCell};

/// One tick's perception slice and inbox, with what has been asked of them.
pub(crate) struct Senses<'a> {
    pub p: &'a Perception,
    pub pos: Vec2,
    pub inbox: &'a [RadioMsg],
    pub graze: Option<GrazeView<'a>>,
    /// The window's squares of ungrazed cells (areas wider than one cell),
    /// worked out when first asked for.
    patches: OnceCell<Patches>,
    ahead: Cell<Option<bool>>,
    nearest_attractor: Cell<Option<Option<i32>>>,
    nearest_area: Cell<Option<Option<Vec2>>>,
}

fn memo<T: Copy>(cell: &Cell<Option<T>>, f: impl FnOnce() -> T) -> T {
    if let Some(v) = cell.get() {
        return v;
    }
    let v = f();
    cell.set(Some(v));
    v
}

impl<'a> Senses<'a> {
    pub(crate) fn new(p: &'a Perception, inbox: &'a [RadioMsg]) -> Senses<'a> {
        Senses {
            p,
            pos: Vec2::from(p.position),
            inbox,
            graze: GrazeView::new(p),
            patches: OnceCell::new(),
            ahead: Cell::new(None),
            nearest_attractor: Cell::new(None),
            nearest_area: Cell::new(None),
        }
    }

    /// Where attractor `id` is, if the slice shows it.
    pub(crate) fn attractor_position(&self, id: i32) -> Option<Vec2> {
        self.p.attractors().iter().find(|a| a.id == id).map(|a| Vec2::from(a.position))
    }

    /// The nearest perceived attractor (ties by id).
    pub(crate) fn nearest_attractor(&self) -> Option<i32> {
        memo(&self.nearest_attractor, || {
            self.p
                .attractors()
                .iter()
                .min_by(|a, b| {
                    let da = Vec2::from(a.position).distance_squared(self.pos);
                    let db = Vec2::from(b.position).distance_squared(self.pos);
                    da.total_cmp(&db).then(a.id.cmp(&b.id))
                })
                .map(|a| a.id)
        })
    }

    /// The attractor to head for: `was` while it is seen, else the nearest.
    pub(crate) fn track_attractor(&self, was: Option<i32>) -> Option<i32> {
        match was {
            Some(k) if self.p.attractors().iter().any(|a| a.id == k) => Some(k),
            _ => self.nearest_attractor(),
        }
    }

    fn patches(&self, view: &GrazeView, side: usize) -> &Patches {
        self.patches.get_or_init(|| Patches::new(view, side))
    }

    /// Centre of the nearest ungrazed area of `d.graze_area` cells a side
    /// (the nearest ungrazed cell, or the nearest square of them all
    /// ungrazed); none without a graze window.
    pub(crate) fn nearest_area(&self, d: &Device) -> Option<Vec2> {
        memo(&self.nearest_area, || {
            let view = self.graze.as_ref()?;
            match d.graze_area {
                1 => view.nearest(self.pos),
                side => self.patches(view, side).nearest(self.pos),
            }
        })
    }

    /// The area to head for: `was` while it is all ungrazed (and seen),
    /// else the nearest; none without a graze window.
    pub(crate) fn track_area(&self, was: Option<Vec2>, d: &Device) -> Option<Vec2> {
        let view = self.graze.as_ref()?;
        let intact = |centre: Vec2| match d.graze_area {
            1 => view.ungrazed_at(centre),
            side => self.patches(view, side).whole_at(centre),
        };
        match was {
            Some(c) if intact(c) => Some(c),
            _ => self.nearest_area(d),
        }
    }

    /// Does ungrazed ground lie ahead within the swath?
    pub(crate) fn ahead(&self, d: &Device) -> bool {
        memo(&self.ahead, || {
            self.graze.as_ref().is_some_and(|v| {
                v.any_ahead(self.pos, Vec2::from(self.p.heading), d.graze_half_swath, d.attractor_range)
            })
        })
    }

    /// State communication: the nearest busy robot heard (ties by id).
    pub(crate) fn nearest_busy(&self) -> Option<(u32, Vec2)> {
        self.inbox
            .iter()
            .filter(|m| m.busy == 1)
            .min_by(|a, b| {
                let da = Vec2::from(a.position).distance_squared(self.pos);
                let db = Vec2::from(b.position).distance_squared(self.pos);
                da.total_cmp(&db).then(a.sender.cmp(&b.sender))
            })
            .map(|m| (m.sender, m.position.into()))
    }

    /// The robot to follow, and where it is: `was` while it is heard busy,
    /// else the nearest busy robot.
    pub(crate) fn track_leader(&self, was: Option<u32>) -> Option<(u32, Vec2)> {
        let heard = was.and_then(|leader| self.inbox.iter().find(|m| m.sender == leader && m.busy == 1));
        match heard {
            Some(m) => Some((m.sender, m.position.into())),
            None => self.nearest_busy(),
        }
    }

    /// Goal communication: the nearest goal heard farther than
    /// `d.arrival` (one within it is where this robot already stands and
    /// found nothing: not worth heading for), with its sender (ties by
    /// sender).
    pub(crate) fn nearest_goal(&self, d: &Device) -> Option<(u32, Vec2)> {
        let arrival2 = d.arrival * d.arrival;
        self.inbox
            .iter()
            .filter(|m| m.has_goal == 1 && Vec2::from(m.goal).distance_squared(self.pos) > arrival2)
            .min_by(|a, b| {
                let da = Vec2::from(a.goal).distance_squared(self.pos);
                let db = Vec2::from(b.goal).distance_squared(self.pos);
                da.total_cmp(&db).then(a.sender.cmp(&b.sender))
            })
            .map(|m| (m.sender, m.goal.into()))
    }

    /// The goal `sender` gave, as it gives it now, or `last` while it is silent.
    pub(crate) fn track_goal(&self, sender: u32, last: Vec2) -> Vec2 {
        self.inbox.iter().find(|m| m.sender == sender && m.has_goal == 1).map_or(last, |m| Vec2::from(m.goal))
    }
}
