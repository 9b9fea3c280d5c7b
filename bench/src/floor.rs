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
//! benchmark compares with ([`crate::uds`]). `futex`: a counter in shared
//! memory, each side blocking on a futex, the least a blocking wake-up can
//! cost.
//!
//! The two processes are placed as `fleet run --pin` places a one-robot
//! fleet: this thread on the first CPU it may use, the peer on the next,
//! so every wake-up crosses from one core to another.

use super::args::Reads;
use anyhow::{Context, Result, anyhow, bail};
use clap::Args;
use fleet_core::channels;
use fleet_core::latency::{Quantiles, now_ns};
use fleet_core::mapping::Mapping;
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
    /// The payload benchmark's peer: bytes per ping (`fleet floor-peer`
    /// runs `crate::bench::payload::peer` then).
    #[arg(long)]
    pub payload: Option<usize>,
    /// The payload benchmark's peer: how much of each payload it reads.
    #[arg(long, value_enum, default_value = "all")]
    pub payload_reads: Reads,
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

/// A node of one side of a measurement of fleet `id`.
pub(super) fn node(id: &str, side: &str) -> Result<Node<channels::Ipc>> {
    let name = format!("fleet-{id}-floor-{side}");
    NodeBuilder::new()
        .name(&NodeName::new(&name).map_err(|e| anyhow!("{e:?}"))?)
        .config(&channels::config(id)?)
        .create::<channels::Ipc>()
        .map_err(|e| anyhow!("cannot create node {name}: {e:?}"))
}

/// The name of the measurement's service `s`.
pub(super) fn service(id: &str, s: &str) -> Result<ServiceName> {
    ServiceName::new(&format!("fleet/{id}/floor/{s}")).map_err(|e| anyhow!("{e:?}"))
}

/// A publish-subscribe service of the measurement.
pub(super) fn pubsub<T: std::fmt::Debug + ZeroCopySend + 'static>(
    node: &Node<channels::Ipc>,
    id: &str,
    s: &str,
) -> Result<iceoryx2::service::port_factory::publish_subscribe::PortFactory<channels::Ipc, T, ()>> {
    node.service_builder(&service(id, s)?)
        .publish_subscribe::<T>()
        .open_or_create()
        .map_err(|e| anyhow!("cannot open fleet/{id}/floor/{s}: {e:?}"))
}

/// The notifier of the event that goes with `out` and the listener of
/// the one that goes with `inp`.
pub(super) fn events(
    node: &Node<channels::Ipc>,
    id: &str,
    out: &str,
    inp: &str,
) -> Result<(iceoryx2::port::notifier::Notifier<channels::Ipc>, iceoryx2::port::listener::Listener<channels::Ipc>)> {
    let event = |s: &str| {
        node.service_builder(&service(id, &format!("{s}-event"))?)
            .event()
            .open_or_create()
            .map_err(|e| anyhow!("cannot open fleet/{id}/floor/{s}-event: {e:?}"))
    };
    let notify = event(out)?.notifier_builder().create().map_err(|e| anyhow!("{e:?}"))?;
    let listen = event(inp)?.listener_builder().create().map_err(|e| anyhow!("{e:?}"))?;
    Ok((notify, listen))
}

/// Open one side: publish on `out`, subscribe to `inp`.
fn ends(id: &str, side: &str, out_name: &str, inp_name: &str) -> Result<Ends> {
    let node = node(id, side)?;
    let out = pubsub::<u64>(&node, id, out_name)?.publisher_builder().create().map_err(|e| anyhow!("{e:?}"))?;
    let inp = pubsub::<u64>(&node, id, inp_name)?.subscriber_builder().create().map_err(|e| anyhow!("{e:?}"))?;
    let (notify, listen) = events(&node, id, out_name, inp_name)?;
    Ok(Ends { _node: node, out, inp, notify, listen })
}

/// Wait as `mode` says, for at most `limit`, until `take` gives a value:
/// polling it in a loop, or blocking on `listen` between tries.
pub(super) fn wait_for<T>(
    listen: &iceoryx2::port::listener::Listener<channels::Ipc>,
    mode: FloorMode,
    limit: Duration,
    mut take: impl FnMut() -> Result<Option<T>>,
) -> Result<Option<T>> {
    let start = Instant::now();
    loop {
        if let Some(v) = take()? {
            return Ok(Some(v));
        }
        if start.elapsed() >= limit {
            return Ok(None);
        }
        match mode {
            FloorMode::Busy | FloorMode::SocketBusy => std::hint::spin_loop(),
            FloorMode::Event | FloorMode::Socket | FloorMode::Futex => {
                let left = limit.saturating_sub(start.elapsed());
                // Drain every notification: one per message, or one stale.
                channels::wait_on(listen, left, |_| {})?;
            }
        }
    }
}

/// The sending and answering of an iceoryx2 round trip.
pub(super) trait Link {
    /// Send the ping that carries `v`.
    fn ping(&mut self, v: u64) -> Result<()>;
    /// The next pong, waiting at most `limit`.
    fn pong(&mut self, limit: Duration) -> Result<Option<u64>>;
}

/// Time `count` round trips over `link` after a warm-up of a tenth as
/// many: the peer is first pinged until it answers (until it has
/// subscribed, pings are lost) and its stale answers drained; each ping
/// carries its send time, and `answer(v)` is the pong the peer owes it.
pub(super) fn time_link(link: &mut impl Link, count: u32, answer: impl Fn(u64) -> u64) -> Result<Quantiles> {
    let started = Instant::now();
    loop {
        link.ping(1)?;
        if link.pong(Duration::from_millis(5))?.is_some() {
            break;
        }
        if started.elapsed() > Duration::from_secs(30) {
            bail!("the floor peer did not answer within 30 s");
        }
    }
    while link.pong(Duration::from_millis(20))?.is_some() {}
    let stale = answer(1);
    timed(count, |t0| {
        link.ping(t0)?;
        let back = loop {
            let back = link.pong(Duration::from_secs(10))?.ok_or_else(|| anyhow!("the floor peer went silent"))?;
            // A warm-up ping's answer later than the drain waited (a loaded
            // machine) is not this ping's: wait on for this one's.
            if back != stale || answer(t0) == stale {
                break back;
            }
        };
        if back != answer(t0) {
            bail!("the floor peer answered {back}, not {}", answer(t0));
        }
        Ok(())
    })
}

/// Time `count` calls of `once(t0)` (`t0`: the clock when it starts) after
/// a warm-up of a tenth as many.
pub(super) fn timed(count: u32, mut once: impl FnMut(u64) -> Result<()>) -> Result<Quantiles> {
    let mut h = fleet_core::latency::histogram();
    for k in 0..count + count / 10 {
        let t0 = now_ns();
        once(t0)?;
        let t1 = now_ns();
        if k >= count / 10 {
            h.saturating_record(t1 - t0);
        }
    }
    Ok(Quantiles::of(&h))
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
        wait_for(&self.listen, mode, limit, || {
            Ok(self.inp.receive().map_err(|e| anyhow!("cannot receive: {e:?}"))?.map(|s| *s.payload()))
        })
    }
}

/// The measuring side's ends in a mode.
struct Measuring<'a>(&'a Ends, FloorMode);

impl Link for Measuring<'_> {
    fn ping(&mut self, v: u64) -> Result<()> {
        self.0.send(v, self.1)
    }
    fn pong(&mut self, limit: Duration) -> Result<Option<u64>> {
        self.0.receive(self.1, limit)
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
    placed(|peer_cpu| match mode {
        FloorMode::Busy | FloorMode::Event => iceoryx2_round_trip(mode, count, peer_cpu),
        FloorMode::Socket | FloorMode::SocketBusy => socket_round_trip(mode, count, peer_cpu),
        FloorMode::Futex => futex_round_trip(count, peer_cpu),
    })
}

/// Run `measure(peer_cpu)` with this thread on the first CPU it may use
/// and the peer's CPU the next; the thread's CPUs are given back after.
pub(super) fn placed<T>(measure: impl FnOnce(usize) -> Result<T>) -> Result<T> {
    let cpus = process::allowed_cpus()?;
    process::pin(0, &[process::placement(&cpus, 0)?])?;
    let result = process::placement(&cpus, 1).map_err(anyhow::Error::from).and_then(measure);
    process::pin(0, &cpus)?;
    result
}

/// Start the peer for `mode` on `cpu` (with `payload`: the payload
/// benchmark's, pinged with that many bytes, reading that much of each).
pub(super) fn spawn_peer(
    mode: FloorMode,
    id: &str,
    path: Option<&Path>,
    cpu: usize,
    payload: Option<(usize, Reads)>,
) -> Result<Child> {
    let exe = std::env::current_exe().context("cannot find the fleet executable")?;
    let mut cmd = Command::new(exe);
    cmd.args(["floor-peer", "--id", id, "--mode", mode.name()]);
    if let Some(p) = path {
        cmd.arg("--path").arg(p);
    }
    if let Some((bytes, reads)) = payload {
        cmd.args(["--payload", &bytes.to_string(), "--payload-reads", reads.name()]);
    }
    // It dies with the benchmark, however that ends; one forked just before
    // the benchmark died (whose death signal was asked too late) exits at once.
    let bench = std::process::id() as libc::pid_t;
    // SAFETY: only prctl, getppid and _exit run between fork and exec.
    unsafe {
        use std::os::unix::process::CommandExt as _;
        cmd.pre_exec(move || {
            if libc::prctl(libc::PR_SET_PDEATHSIG, libc::SIGKILL as libc::c_ulong, 0, 0, 0) != 0 {
                return Err(std::io::Error::last_os_error());
            }
            if libc::getppid() != bench {
                libc::_exit(1);
            }
            Ok(())
        });
    }
    let mut child = cmd.stdin(Stdio::null()).stdout(Stdio::null()).spawn().context("cannot start the floor peer")?;
    if let Err(e) = process::pin(child.id(), &[cpu]) {
        let _ = child.kill();
        let _ = child.wait();
        return Err(e).context("cannot place the floor peer");
    }
    Ok(child)
}

/// Run `measure` with a fleet id of its own (its iceoryx2 files are a
/// fleet's, removed afterwards) and the peer `spawn` starts with that id;
/// `stop` tells the peer to end, which is then reaped.
pub(super) fn with_iceoryx2_peer<E, T>(
    prefix: &str,
    open: impl FnOnce(&str) -> Result<E>,
    spawn: impl FnOnce(&str) -> Result<Child>,
    measure: impl FnOnce(&mut E) -> Result<T>,
    stop: impl FnOnce(&E),
) -> Result<T> {
    let id = format!("{prefix}{}", std::process::id());
    let claim = fleet_core::isolation::Claim::take(&id, Duration::ZERO)?;
    let result = open(&id).and_then(|mut e| {
        let child = spawn(&id)?;
        let result = measure(&mut e);
        stop(&e);
        let reaped = reap(child);
        drop(e);
        reaped.and(result)
    });
    claim.wipe();
    result
}

fn iceoryx2_round_trip(mode: FloorMode, count: u32, peer_cpu: usize) -> Result<Quantiles> {
    with_iceoryx2_peer(
        "floor",
        |id| ends(id, "a", "ping", "pong"),
        |id| spawn_peer(mode, id, None, peer_cpu, None),
        |e| time_link(&mut Measuring(&*e, mode), count, |v| v),
        |e| {
            let _ = e.send(STOP, mode);
        },
    )
}

/// The socket peer: write every ping back until told to stop, the socket
/// closes, or 30 s of silence.
fn socket_peer(path: &Path, polls: bool) -> Result<()> {
    let mut s = connect(path, polls)?;
    let mut v = [0u8; 8];
    loop {
        match read_all(&mut s, &mut v, polls, Duration::from_secs(30)) {
            Ok(()) if u64::from_le_bytes(v) == STOP => return Ok(()),
            Ok(()) => write_all(&mut s, &v, polls, Duration::from_secs(30))?,
            Err(e) if e.kind() == std::io::ErrorKind::UnexpectedEof => return Ok(()),
            Err(e) => return Err(e).context("the floor socket failed"),
        }
    }
}

/// The peer's end of the measurement's socket, blocking (with a read
/// timeout of 30 s) or not.
pub(super) fn connect(path: &Path, polls: bool) -> Result<UnixStream> {
    let s = UnixStream::connect(path).with_context(|| format!("cannot connect to {}", path.display()))?;
    s.set_nonblocking(polls)?;
    s.set_read_timeout(Some(Duration::from_secs(30)))?;
    Ok(s)
}

/// Fill `buf` from the socket: blocking (the socket's read timeout
/// applies), or polling a non-blocking socket for up to `limit`.
pub(super) fn read_all(s: &mut UnixStream, buf: &mut [u8], polls: bool, limit: Duration) -> std::io::Result<()> {
    if !polls {
        return s.read_exact(buf);
    }
    let start = Instant::now();
    let mut got = 0;
    while got < buf.len() {
        match s.read(&mut buf[got..]) {
            Ok(0) => return Err(std::io::ErrorKind::UnexpectedEof.into()),
            Ok(n) => got += n,
            Err(e) if e.kind() == std::io::ErrorKind::WouldBlock => poll_again(start, limit)?,
            Err(e) => return Err(e),
        }
    }
    Ok(())
}

/// Write all of `buf`: blocking, or polling a non-blocking socket (whose
/// buffer may take only part of it at a time) for up to `limit`.
pub(super) fn write_all(s: &mut UnixStream, buf: &[u8], polls: bool, limit: Duration) -> std::io::Result<()> {
    if !polls {
        return s.write_all(buf);
    }
    let start = Instant::now();
    let mut sent = 0;
    while sent < buf.len() {
        match s.write(&buf[sent..]) {
            Ok(n) => sent += n,
            Err(e) if e.kind() == std::io::ErrorKind::WouldBlock => poll_again(start, limit)?,
            Err(e) => return Err(e),
        }
    }
    Ok(())
}

/// A poll found nothing: spin once more, unless `limit` has passed since `start`.
fn poll_again(start: Instant, limit: Duration) -> std::io::Result<()> {
    if start.elapsed() >= limit {
        return Err(std::io::ErrorKind::TimedOut.into());
    }
    std::hint::spin_loop();
    Ok(())
}

/// A file of the measurement (the socket, the shared memory), removed when
/// it ends.
struct TempFile(PathBuf);

impl TempFile {
    fn new(suffix: &str) -> TempFile {
        let f = TempFile(super::scratch::path(&format!("floor.{suffix}")));
        let _ = std::fs::remove_file(&f.0);
        f
    }
}

impl Drop for TempFile {
    fn drop(&mut self) {
        let _ = std::fs::remove_file(&self.0);
    }
}

/// Run `measure` on the measuring end of a Unix stream socket whose other
/// end is a peer in `mode` (polling or blocking) on `peer_cpu` (with
/// `payload`: the payload benchmark's); the peer is reaped afterwards.
pub(super) fn with_socket_peer<T>(
    mode: FloorMode,
    peer_cpu: usize,
    payload: Option<(usize, Reads)>,
    measure: impl FnOnce(&mut UnixStream) -> Result<T>,
) -> Result<T> {
    let file = TempFile::new("sock");
    let listener = UnixListener::bind(&file.0).with_context(|| format!("cannot listen on {}", file.0.display()))?;
    let child = spawn_peer(mode, "socket", Some(&file.0), peer_cpu, payload)?;
    let result = (|| -> Result<T> {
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
        s.set_nonblocking(mode == FloorMode::SocketBusy)?;
        s.set_read_timeout(Some(Duration::from_secs(10)))?;
        measure(&mut s)
    })();
    reap(child)?;
    result
}

/// The round trip over a Unix stream socket (`mode`: blocking or polling),
/// measured as the iceoryx2 modes are: `count` after a warm-up of a tenth
/// as many.
fn socket_round_trip(mode: FloorMode, count: u32, peer_cpu: usize) -> Result<Quantiles> {
    let polls = mode == FloorMode::SocketBusy;
    with_socket_peer(mode, peer_cpu, None, |s| {
        let mut back = [0u8; 8];
        let q = timed(count, |t0| {
            write_all(s, &t0.to_le_bytes(), polls, Duration::from_secs(10))?;
            read_all(s, &mut back, polls, Duration::from_secs(10)).context("the floor peer went silent")?;
            if u64::from_le_bytes(back) != t0 {
                bail!("the floor peer answered {}, not {t0}", u64::from_le_bytes(back));
            }
            Ok(())
        })?;
        let _ = write_all(s, &STOP.to_le_bytes(), polls, Duration::from_secs(1));
        Ok(q)
    })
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
struct Shared(Mapping);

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
        Ok(Shared(Mapping::of(&file, SHARED_BYTES).context("cannot map the shared file")?))
    }

    fn word(&self, k: usize) -> &AtomicU32 {
        // SAFETY: the mapping is page-aligned and SHARED_BYTES long, so word
        // k < 2 (at k * 64 bytes) is aligned and inside it; it lives as long
        // as `self`, and the other process only touches it atomically.
        unsafe { self.0.base().add(k * 64).cast::<AtomicU32>().as_ref() }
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
    let child = spawn_peer(FloorMode::Futex, "futex", Some(&file.0), peer_cpu, None)?;
    let (ping, pong) = (m.word(0), m.word(1));
    let mut k = 0;
    let result = timed(count, |_| {
        k += 1;
        ping.store(k, Ordering::Release);
        futex_wake(ping);
        // The first ping also waits for the peer to start.
        let limit = Duration::from_secs(if k == 1 { 30 } else { 10 });
        if !futex_wait(pong, |v| v == k, limit) {
            bail!("the floor peer went silent");
        }
        Ok(())
    });
    ping.store(u32::MAX, Ordering::Release);
    futex_wake(ping);
    reap(child)?;
    result
}
