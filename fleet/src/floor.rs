//! The machine's floor for a control loop: a raw iceoryx2
//! publish-subscribe round trip between two processes, with nothing of
//! fleet in it. `fleet bench` measures it beside the fleet's own step.
//!
//! The measuring process publishes a ping (a `u64`, its send time), the
//! peer (`fleet floor-peer`, started by the measurement) publishes it back,
//! and the measuring process takes the time from its send to the pong's
//! receipt. `busy`: both sides poll their subscriber in a loop. `event`:
//! each send is followed by an iceoryx2 event, and each side blocks on its
//! listener, as the fleet's processes do. `socket` and `socket-busy`: the
//! same ping over a Unix stream socket, each side blocking in `read` or
//! polling non-blocking reads: the floor of the transport the socket
//! benchmark compares with ([`crate::uds`]).

use anyhow::{Context, Result, anyhow, bail};
use clap::Args;
use fleet_services::channels;
use fleet_services::latency::{Quantiles, now_ns};
use iceoryx2::prelude::*;
use std::io::{Read, Write};
use std::os::unix::net::{UnixListener, UnixStream};
use std::process::{Command, Stdio};
use std::time::{Duration, Instant};

/// How each side waits for the other.
#[derive(Clone, Copy, Debug, PartialEq, Eq, clap::ValueEnum, serde::Serialize)]
#[serde(rename_all = "kebab-case")]
pub enum FloorMode {
    /// Poll the subscriber in a loop (one core busy per side).
    Busy,
    /// Block on an iceoryx2 event after each message.
    Event,
    /// No iceoryx2: a Unix stream socket, each side blocking in `read`.
    Socket,
    /// A Unix stream socket, each side polling non-blocking reads.
    SocketBusy,
}

impl FloorMode {
    /// The name on the command line and in the tables.
    pub fn name(self) -> &'static str {
        match self {
            FloorMode::Busy => "busy",
            FloorMode::Event => "event",
            FloorMode::Socket => "socket",
            FloorMode::SocketBusy => "socket-busy",
        }
    }

    /// For the socket modes, whether they poll.
    fn socket_polls(self) -> Option<bool> {
        match self {
            FloorMode::Socket => Some(false),
            FloorMode::SocketBusy => Some(true),
            FloorMode::Busy | FloorMode::Event => None,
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
    /// `socket` mode: the socket to connect to.
    #[arg(long)]
    pub socket: Option<std::path::PathBuf>,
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
                // (The socket modes never come here.)
                FloorMode::Event | FloorMode::Socket | FloorMode::SocketBusy => {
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
    if let Some(polls) = args.mode.socket_polls() {
        let path = args.socket.ok_or_else(|| anyhow!("the socket modes need --socket PATH"))?;
        return socket_peer(&path, polls);
    }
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
    if mode.socket_polls().is_some() {
        return socket_round_trip(mode, count);
    }
    let id = format!("floor{}", std::process::id());
    let exe = std::env::current_exe().context("cannot find the fleet executable")?;
    let e = ends(&id, "a", "ping", "pong")?;
    let child = Command::new(exe)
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
    reap(child)?;
    result
}

/// The socket peer: write every ping back until told to stop, the socket
/// closes, or 30 s of silence.
fn socket_peer(path: &std::path::Path, polls: bool) -> Result<()> {
    let mut s = UnixStream::connect(path).with_context(|| format!("cannot connect to {}", path.display()))?;
    s.set_nonblocking(polls)?;
    s.set_read_timeout(Some(Duration::from_secs(30)))?;
    let mut v = [0u8; 8];
    loop {
        match read_ping(&mut s, &mut v, polls, Duration::from_secs(30)) {
            Ok(()) if u64::from_le_bytes(v) == STOP => return Ok(()),
            Ok(()) => s.write_all(&v)?,
            Err(e) if e.kind() == std::io::ErrorKind::UnexpectedEof => return Ok(()),
            Err(e) => return Err(e).context("the floor socket failed"),
        }
    }
}

/// Read one ping: blocking (the socket's read timeout applies), or polling
/// a non-blocking socket for up to `limit`.
fn read_ping(s: &mut UnixStream, v: &mut [u8; 8], polls: bool, limit: Duration) -> std::io::Result<()> {
    if !polls {
        return s.read_exact(v);
    }
    let start = Instant::now();
    let mut got = 0;
    while got < v.len() {
        match s.read(&mut v[got..]) {
            Ok(0) => return Err(std::io::ErrorKind::UnexpectedEof.into()),
            Ok(n) => got += n,
            Err(e) if e.kind() == std::io::ErrorKind::WouldBlock => {
                if start.elapsed() >= limit {
                    return Err(std::io::ErrorKind::TimedOut.into());
                }
                std::hint::spin_loop();
            }
            Err(e) => return Err(e),
        }
    }
    Ok(())
}

/// The socket's file, removed when the measurement ends.
struct SocketFile(std::path::PathBuf);

impl Drop for SocketFile {
    fn drop(&mut self) {
        let _ = std::fs::remove_file(&self.0);
    }
}

/// The round trip over a Unix stream socket (`mode`: blocking or polling),
/// measured as the iceoryx2 modes are: `count` after a warm-up of a tenth
/// as many.
fn socket_round_trip(mode: FloorMode, count: u32) -> Result<Quantiles> {
    let polls = mode.socket_polls() == Some(true);
    let file = SocketFile(std::env::temp_dir().join(format!("fleet-floor-{}.sock", std::process::id())));
    let _ = std::fs::remove_file(&file.0);
    let listener = UnixListener::bind(&file.0).with_context(|| format!("cannot listen on {}", file.0.display()))?;
    let exe = std::env::current_exe().context("cannot find the fleet executable")?;
    let child = Command::new(exe)
        .args(["floor-peer", "--id", "socket", "--mode", mode.name(), "--socket"])
        .arg(&file.0)
        .stdin(Stdio::null())
        .stdout(Stdio::null())
        .spawn()
        .context("cannot start the floor peer")?;
    let result = (|| -> Result<Quantiles> {
        listener.set_nonblocking(true)?;
        let started = Instant::now();
        let mut s = loop {
            match listener.accept() {
                Ok((s, _)) => break s,
                Err(e) if e.kind() == std::io::ErrorKind::WouldBlock => {
                    if started.elapsed() > Duration::from_secs(30) {
                        bail!("the floor peer did not connect within 30 s");
                    }
                    std::thread::sleep(Duration::from_millis(1));
                }
                Err(e) => return Err(e).context("cannot accept the floor peer"),
            }
        };
        s.set_nonblocking(polls)?;
        s.set_read_timeout(Some(Duration::from_secs(10)))?;
        let mut h = fleet_services::latency::histogram();
        let mut back = [0u8; 8];
        for k in 0..count + count / 10 {
            let t0 = now_ns();
            s.write_all(&t0.to_le_bytes())?;
            read_ping(&mut s, &mut back, polls, Duration::from_secs(10)).context("the floor peer went silent")?;
            let t1 = now_ns();
            if u64::from_le_bytes(back) != t0 {
                bail!("the floor peer answered {}, not {t0}", u64::from_le_bytes(back));
            }
            if k >= count / 10 {
                h.saturating_record(t1 - t0);
            }
        }
        let _ = s.write_all(&STOP.to_le_bytes());
        Ok(Quantiles::of(&h))
    })();
    reap(child)?;
    result
}

/// Wait up to 5 s for the peer to end on its own (it was told to stop), then
/// kill it.
fn reap(mut child: std::process::Child) -> Result<()> {
    let deadline = Instant::now() + Duration::from_secs(5);
    while child.try_wait()?.is_none() {
        if Instant::now() > deadline {
            let _ = child.kill();
            let _ = child.wait();
            break;
        }
        std::thread::sleep(Duration::from_millis(2));
    }
    Ok(())
}
