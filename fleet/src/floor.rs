//! The machine's floor for a control loop: a raw iceoryx2
//! publish-subscribe round trip between two processes, with nothing of
//! fleet in it. `fleet bench` measures it beside the fleet's own step.
//!
//! The measuring process publishes a ping (a `u64`, its send time), the
//! peer (`fleet floor-peer`, started by the measurement) publishes it back,
//! and the measuring process takes the time from its send to the pong's
//! receipt. `busy`: both sides poll their subscriber in a loop. `event`:
//! each send is followed by an iceoryx2 event, and each side blocks on its
//! listener, as the fleet's processes do.

use anyhow::{Context, Result, anyhow, bail};
use clap::Args;
use fleet_services::channels;
use fleet_services::latency::{Quantiles, now_ns};
use iceoryx2::prelude::*;
use std::process::{Command, Stdio};
use std::time::{Duration, Instant};

/// How each side waits for the other.
#[derive(Clone, Copy, Debug, PartialEq, Eq, clap::ValueEnum, serde::Serialize)]
#[serde(rename_all = "lowercase")]
pub enum FloorMode {
    /// Poll the subscriber in a loop (one core busy per side).
    Busy,
    /// Block on an iceoryx2 event after each message.
    Event,
}

impl FloorMode {
    /// The name on the command line and in the tables.
    pub fn name(self) -> &'static str {
        match self {
            FloorMode::Busy => "busy",
            FloorMode::Event => "event",
        }
    }
}

/// The peer's options (`fleet floor-peer`, hidden).
#[derive(Args, Debug, Clone)]
pub struct PeerArgs {
    #[arg(long)]
    pub id: String,
    #[arg(long, value_enum)]
    pub mode: FloorMode,
}

/// The value that tells the peer to stop.
const STOP: u64 = u64::MAX;

struct Ends {
    _node: Node<channels::Ipc>,
    out: iceoryx2::port::publisher::Publisher<channels::Ipc, u64, ()>,
    inp: iceoryx2::port::subscriber::Subscriber<channels::Ipc, u64, ()>,
    notify: iceoryx2::port::notifier::Notifier<channels::Ipc>,
    listen: iceoryx2::port::listener::Listener<channels::Ipc>,
}

/// Open one side: publish on `out`, subscribe to `inp`.
fn ends(id: &str, side: &str, out_name: &str, inp_name: &str) -> Result<Ends> {
    let name = format!("fleet-{id}-floor-{side}");
    let node = NodeBuilder::new()
        .name(&NodeName::new(&name).map_err(|e| anyhow!("{e:?}"))?)
        .config(&channels::config())
        .create::<channels::Ipc>()
        .map_err(|e| anyhow!("cannot create node {name}: {e:?}"))?;
    let service = |s: &str| -> Result<ServiceName> {
        ServiceName::new(&format!("fleet/{id}/floor/{s}")).map_err(|e| anyhow!("{e:?}"))
    };
    let pubsub = |s: &str| {
        node.service_builder(&service(s)?)
            .publish_subscribe::<u64>()
            .open_or_create()
            .map_err(|e| anyhow!("cannot open fleet/{id}/floor/{s}: {e:?}"))
    };
    let event = |s: &str| {
        node.service_builder(&service(&format!("{s}-event"))?)
            .event()
            .open_or_create()
            .map_err(|e| anyhow!("cannot open fleet/{id}/floor/{s}-event: {e:?}"))
    };
    let out_ps = pubsub(out_name)?;
    let inp_ps = pubsub(inp_name)?;
    let out = out_ps.publisher_builder().create().map_err(|e| anyhow!("{e:?}"))?;
    let inp = inp_ps.subscriber_builder().create().map_err(|e| anyhow!("{e:?}"))?;
    let notify = event(out_name)?.notifier_builder().create().map_err(|e| anyhow!("{e:?}"))?;
    let listen = event(inp_name)?.listener_builder().create().map_err(|e| anyhow!("{e:?}"))?;
    Ok(Ends { _node: node, out, inp, notify, listen })
}

impl Ends {
    fn send(&self, v: u64, mode: FloorMode) -> Result<()> {
        self.out.send_copy(v).map_err(|e| anyhow!("cannot send: {e:?}"))?;
        if mode == FloorMode::Event {
            self.notify.notify().map_err(|e| anyhow!("cannot notify: {e:?}"))?;
        }
        Ok(())
    }

    /// The next value, waiting as `mode` says (at most `limit`).
    fn receive(&self, mode: FloorMode, limit: Duration) -> Result<Option<u64>> {
        let start = Instant::now();
        loop {
            if let Some(s) = self.inp.receive().map_err(|e| anyhow!("cannot receive: {e:?}"))? {
                return Ok(Some(*s.payload()));
            }
            if start.elapsed() >= limit {
                return Ok(None);
            }
            match mode {
                FloorMode::Busy => std::hint::spin_loop(),
                FloorMode::Event => {
                    let left = limit.saturating_sub(start.elapsed());
                    // Drain every notification: one per message, or one stale.
                    channels::wait_on(&self.listen, left, |_| {})?;
                }
            }
        }
    }
}

/// The peer: send every ping back until told to stop (or 30 s of silence).
pub fn peer(args: PeerArgs) -> Result<()> {
    let e = ends(&args.id, "b", "pong", "ping")?;
    loop {
        match e.receive(args.mode, Duration::from_secs(30))? {
            Some(STOP) | None => return Ok(()),
            Some(v) => e.send(v, args.mode)?,
        }
    }
}

/// The round trip in `mode`: `count` round trips after a warm-up of a
/// tenth as many, with a peer process of this executable.
pub fn round_trip(mode: FloorMode, count: u32) -> Result<Quantiles> {
    let id = format!("floor{}", std::process::id());
    let exe = std::env::current_exe().context("cannot find the fleet executable")?;
    let e = ends(&id, "a", "ping", "pong")?;
    let mut child = Command::new(exe)
        .args(["floor-peer", "--id", &id, "--mode", mode.name()])
        .stdin(Stdio::null())
        .stdout(Stdio::null())
        .spawn()
        .context("cannot start the floor peer")?;
    let result = (|| -> Result<Quantiles> {
        // Until the peer has subscribed, pings are lost: send until one comes back.
        let started = Instant::now();
        loop {
            e.send(0, mode)?;
            if e.receive(mode, Duration::from_millis(5))?.is_some() {
                break;
            }
            if started.elapsed() > Duration::from_secs(30) {
                bail!("the floor peer did not answer within 30 s");
            }
        }
        while e.receive(FloorMode::Busy, Duration::from_millis(20))?.is_some() {}
        let mut h = fleet_services::latency::histogram();
        for k in 0..count + count / 10 {
            let t0 = now_ns();
            e.send(t0, mode)?;
            let back =
                e.receive(mode, Duration::from_secs(10))?.ok_or_else(|| anyhow!("the floor peer went silent"))?;
            let t1 = now_ns();
            if back != t0 {
                bail!("the floor peer answered {back}, not {t0}");
            }
            if k >= count / 10 {
                h.saturating_record(t1 - t0);
            }
        }
        Ok(Quantiles::of(&h))
    })();
    let _ = e.send(STOP, mode);
    let deadline = Instant::now() + Duration::from_secs(5);
    while child.try_wait()?.is_none() {
        if Instant::now() > deadline {
            let _ = child.kill();
            let _ = child.wait();
            break;
        }
        std::thread::sleep(Duration::from_millis(2));
    }
    result
}
