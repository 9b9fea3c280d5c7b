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
//! benchmark compares with ([`crate::bench::uds`]). `futex`: a counter in shared
//! memory, each side blocking on a futex, the least a blocking wake-up can
//! cost.
//!
//! The two processes are placed as `fleet run --pin` places a one-robot
//! fleet: this thread on the first CPU it may use, the peer on the next,
//! so every wake-up crosses from one core to another.

use anyhow::{Context, Result, anyhow, bail};
use clap::Args;
use fleet_core::channels;
use fleet_core::latency::{Quantiles, now_ns};
use fleet_core::process;
use iceoryx2::prelude::*;
use std::io::{Read, Write};
use std::os::unix::net::{UnixListener, UnixStream};
use std::path::{Path, PathBuf};
use std::process::{Child, Command, Stdio};
use std::sync::atomic::{AtomicU32, Ordering};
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
    /// No socket: a counter in shared memory, each side blocking on a futex.
    Futex,
}

impl FloorMode {
    /// The name on the command line and in the tables.
    pub fn name(self) -> &'static str {
        match self {
            FloorMode::Busy => "busy",
            FloorMode::Event => "event",
            FloorMode::Socket => "socket",
            FloorMode::SocketBusy => "socket-busy",
            FloorMode::Futex => "futex",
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
    /// The socket modes: the socket to connect to; `futex`: the shared file.
    #[arg(long)]
    pub path: Option<PathBuf>,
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
        .config(&channels::config(id)?)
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
                // (The other modes never come here.)
                FloorMode::Event | FloorMode::Socket | FloorMode::SocketBusy | FloorMode::Futex => {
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
    let path = || args.path.clone().ok_or_else(|| anyhow!("mode {} needs --path PATH", args.mode.name()));
    match args.mode {
        FloorMode::Socket | FloorMode::SocketBusy => return socket_peer(&path()?, args.mode == FloorMode::SocketBusy),
        FloorMode::Futex => return futex_peer(&path()?),
        FloorMode::Busy | FloorMode::Event => {}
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
/// tenth as many, with a peer process of this executable, this thread and
/// the peer each on a CPU (the thread's CPUs are given back afterwards).
pub fn round_trip(mode: FloorMode, count: u32) -> Result<Quantiles> {
    let cpus = process::allowed_cpus()?;
    process::pin(0, &[process::placement(&cpus, 0)?])?;
    let peer_cpu = process::placement(&cpus, 1)?;
    let result = match mode {
        FloorMode::Busy | FloorMode::Event => iceoryx2_round_trip(mode, count, peer_cpu),
        FloorMode::Socket | FloorMode::SocketBusy => socket_round_trip(mode, count, peer_cpu),
        FloorMode::Futex => futex_round_trip(count, peer_cpu),
    };
    process::pin(0, &cpus)?;
    result
}

/// Start the peer for `mode` on `cpu`.
fn spawn_peer(mode: FloorMode, id: &str, path: Option<&Path>, cpu: usize) -> Result<Child> {
    let exe = std::env::current_exe().context("cannot find the fleet executable")?;
    let mut cmd = Command::new(exe);
    cmd.args(["floor-peer", "--id", id, "--mode", mode.name()]);
    if let Some(p) = path {
        cmd.arg("--path").arg(p);
    }
    let mut child = cmd.stdin(Stdio::null()).stdout(Stdio::null()).spawn().context("cannot start the floor peer")?;
    if let Err(e) = process::pin(child.id(), &[cpu]) {
        let _ = child.kill();
        let _ = child.wait();
        return Err(e).context("cannot place the floor peer");
    }
    Ok(child)
}

fn iceoryx2_round_trip(mode: FloorMode, count: u32, peer_cpu: usize) -> Result<Quantiles> {
    let id = format!("floor{}", std::process::id());
    // Its iceoryx2 files are a fleet's of their own, removed afterwards.
    let claim = fleet_core::isolation::Claim::take(&id, Duration::ZERO)?;
    let e = ends(&id, "a", "ping", "pong")?;
    let child = spawn_peer(mode, &id, None, peer_cpu)?;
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
        let mut h = fleet_core::latency::histogram();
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
    let reaped = reap(child);
    drop(e);
    claim.wipe();
    reaped?;
    result
}

/// The socket peer: write every ping back until told to stop, the socket
/// closes, or 30 s of silence.
fn socket_peer(path: &Path, polls: bool) -> Result<()> {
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

/// A file of the measurement (the socket, the shared memory), removed when
/// it ends.
struct TempFile(PathBuf);

impl TempFile {
    fn new(suffix: &str) -> TempFile {
        let f = TempFile(std::env::temp_dir().join(format!("fleet-floor-{}.{suffix}", std::process::id())));
        let _ = std::fs::remove_file(&f.0);
        f
    }
}

impl Drop for TempFile {
    fn drop(&mut self) {
        let _ = std::fs::remove_file(&self.0);
    }
}

/// The round trip over a Unix stream socket (`mode`: blocking or polling),
/// measured as the iceoryx2 modes are: `count` after a warm-up of a tenth
/// as many.
fn socket_round_trip(mode: FloorMode, count: u32, peer_cpu: usize) -> Result<Quantiles> {
    let polls = mode == FloorMode::SocketBusy;
    let file = TempFile::new("sock");
    let listener = UnixListener::bind(&file.0).with_context(|| format!("cannot listen on {}", file.0.display()))?;
    let child = spawn_peer(mode, "socket", Some(&file.0), peer_cpu)?;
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
        let mut h = fleet_core::latency::histogram();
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

/// Two counters in a shared file, each on a cache line of its own: the
/// ping (word 0) and the pong (word 1).
struct Shared {
    base: *mut libc::c_void,
    _file: std::fs::File,
}

/// The mapping's size: two cache lines.
const SHARED_BYTES: usize = 128;

impl Shared {
    fn map(path: &Path, create: bool) -> Result<Shared> {
        let file = std::fs::OpenOptions::new()
            .read(true)
            .write(true)
            .create(create)
            .truncate(create)
            .open(path)
            .with_context(|| format!("cannot open {}", path.display()))?;
        if create {
            file.set_len(SHARED_BYTES as u64)?;
        }
        use std::os::fd::AsRawFd;
        // SAFETY: a fresh shared mapping of the file's first bytes, which exist.
        let base = unsafe {
            libc::mmap(
                std::ptr::null_mut(),
                SHARED_BYTES,
                libc::PROT_READ | libc::PROT_WRITE,
                libc::MAP_SHARED,
                file.as_raw_fd(),
                0,
            )
        };
        if base == libc::MAP_FAILED {
            return Err(std::io::Error::last_os_error()).context("cannot map the shared file");
        }
        Ok(Shared { base, _file: file })
    }

    fn word(&self, k: usize) -> &AtomicU32 {
        // SAFETY: the mapping is page-aligned and SHARED_BYTES long, so word
        // k < 2 (at k * 64 bytes) is aligned and inside it; it lives as long
        // as `self`, and the other process only touches it atomically.
        unsafe { &*(self.base.cast::<u8>().add(k * 64).cast::<AtomicU32>()) }
    }
}

impl Drop for Shared {
    fn drop(&mut self) {
        // SAFETY: the mapping made in `map`, no longer borrowed.
        unsafe { libc::munmap(self.base, SHARED_BYTES) };
    }
}

/// Block until `w` satisfies `done`, for at most `limit`; false on timeout.
fn futex_wait(w: &AtomicU32, done: impl Fn(u32) -> bool, limit: Duration) -> bool {
    let start = Instant::now();
    loop {
        let v = w.load(Ordering::Acquire);
        if done(v) {
            return true;
        }
        let left = limit.saturating_sub(start.elapsed());
        if left.is_zero() {
            return false;
        }
        let ts =
            libc::timespec { tv_sec: left.as_secs() as libc::time_t, tv_nsec: left.subsec_nanos() as libc::c_long };
        // SAFETY: a valid word and timespec; the kernel sleeps only while the
        // word still holds `v` (a change or a signal wakes it, and the loop
        // looks again).
        unsafe { libc::syscall(libc::SYS_futex, w.as_ptr(), libc::FUTEX_WAIT, v, &ts as *const libc::timespec) };
    }
}

fn futex_wake(w: &AtomicU32) {
    // SAFETY: a valid word; wakes at most one waiter.
    unsafe { libc::syscall(libc::SYS_futex, w.as_ptr(), libc::FUTEX_WAKE, 1) };
}

/// The futex peer: copy every new ping into the pong until told to stop
/// (`u32::MAX`) or 30 s of silence.
fn futex_peer(path: &Path) -> Result<()> {
    let m = Shared::map(path, false)?;
    let (ping, pong) = (m.word(0), m.word(1));
    let mut last = 0;
    loop {
        if !futex_wait(ping, |v| v != last, Duration::from_secs(30)) {
            return Ok(());
        }
        last = ping.load(Ordering::Acquire);
        if last == u32::MAX {
            return Ok(());
        }
        pong.store(last, Ordering::Release);
        futex_wake(pong);
    }
}

/// The round trip through a futex: ping k written and woken, then a wait
/// until the pong is k.
fn futex_round_trip(count: u32, peer_cpu: usize) -> Result<Quantiles> {
    let file = TempFile::new("futex");
    let m = Shared::map(&file.0, true)?;
    let child = spawn_peer(FloorMode::Futex, "futex", Some(&file.0), peer_cpu)?;
    let (ping, pong) = (m.word(0), m.word(1));
    let result = (|| -> Result<Quantiles> {
        let mut h = fleet_core::latency::histogram();
        for k in 1..=count + count / 10 {
            let t0 = now_ns();
            ping.store(k, Ordering::Release);
            futex_wake(ping);
            // The first ping also waits for the peer to start.
            let limit = Duration::from_secs(if k == 1 { 30 } else { 10 });
            if !futex_wait(pong, |v| v == k, limit) {
                bail!("the floor peer went silent");
            }
            let t1 = now_ns();
            if k > count / 10 {
                h.saturating_record(t1 - t0);
            }
        }
        Ok(Quantiles::of(&h))
    })();
    ping.store(u32::MAX, Ordering::Release);
    futex_wake(ping);
    reap(child)?;
    result
}
