//! The launcher's iceoryx2 ports on its fleet ([`Ports`]): the arena's
//! events and wake-ups in, controls to the arena out, and the agents'
//! announcements, of which it keeps those of the agents it started.

use anyhow::{Result, anyhow};
use fleet_core::channels::{self, CONTROL_EVENT, event_id};
use fleet_core::wire::{Control, ControlKind, FleetEvent, Hello};
use iceoryx2::prelude::*;

/// The launcher's ports on its fleet, opened with one error path.
pub(super) struct Ports {
    pub(super) events_in: iceoryx2::port::subscriber::Subscriber<channels::Ipc, FleetEvent, ()>,
    pub(super) control_out: iceoryx2::port::publisher::Publisher<channels::Ipc, Control, ()>,
    to_arena: iceoryx2::port::notifier::Notifier<channels::Ipc>,
    pub(super) woken: iceoryx2::port::listener::Listener<channels::Ipc>,
    hellos: iceoryx2::port::subscriber::Subscriber<channels::Ipc, Hello, ()>,
}

impl Ports {
    pub(super) fn open(node: &Node<channels::Ipc>, id: &str) -> Result<Ports> {
        fn port<E: std::fmt::Debug>(what: &'static str) -> impl FnOnce(E) -> anyhow::Error {
            move |e| anyhow!("cannot open the launcher's {what}: {e:?}")
        }
        Ok(Ports {
            events_in: channels::fleet_events(node, id)?.subscriber_builder().create().map_err(port("events"))?,
            control_out: channels::control(node, id)?.publisher_builder().create().map_err(port("control"))?,
            to_arena: channels::to_arena(node, id)?.notifier_builder().create().map_err(port("notifier"))?,
            woken: channels::to_launcher(node, id)?.listener_builder().create().map_err(port("listener"))?,
            hellos: channels::hello(node, id)?.subscriber_builder().create().map_err(port("hellos"))?,
        })
    }

    pub(super) fn tell_arena(&self, kind: ControlKind, robot: usize) -> Result<()> {
        self.send(Control::new(kind, robot, 0, 0.0))
    }

    pub(super) fn send(&self, control: Control) -> Result<()> {
        self.control_out.send_copy(control).map_err(|e| anyhow!("{e:?}"))?;
        self.to_arena.notify_with_custom_event_id(event_id(CONTROL_EVENT)).map_err(|e| anyhow!("{e:?}"))?;
        Ok(())
    }

    /// Note every announcement that has come from the agent the launcher
    /// started for its robot and incarnation (`started`: per robot, the
    /// session and incarnation of the agent in charge): per robot, the
    /// latest incarnation that announced itself. Any other is not the
    /// launcher's to judge (the arena names it) and is let be.
    pub(super) fn hear(&self, announced: &mut [Option<u32>], started: &[Option<(u32, u32)>]) -> Result<()> {
        while let Some(h) = self.hellos.receive().map_err(|e| anyhow!("{e:?}"))? {
            let Hello { robot, incarnation, .. } = *h.payload();
            let pid = channels::publisher_pid(h.header().publisher_id());
            let session = fleet_core::process::lineage(pid).map(|l| l.session);
            let own = started.get(robot as usize).copied().flatten() == session.map(|s| (s, incarnation));
            if let Some(latest) = announced.get_mut(robot as usize)
                && own
                && latest.is_none_or(|k| incarnation > k)
            {
                *latest = Some(incarnation);
            }
        }
        Ok(())
    }
}
