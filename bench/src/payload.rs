//! Where zero-copy pays: the round trip of a payload of some size between
//! two processes, over iceoryx2 (loaned from shared memory, written in
//! place, read in place) and over a Unix stream socket (written into the
//! kernel, read out of it into the peer's buffer), each polling and
//! blocking; and a fleet whose robots carry a depth image, over both.
//!
//! Each round trip: the measuring process fills the payload (every 8-byte
//! word, with the ping's send time: a producer writes all of its data),
//! sends it, and waits for the peer's 8-byte answer; the peer reads one
//! word of every 64-byte cache line of it (`all`: the whole payload crosses
//! to the peer's core, as for a consumer that uses all of it), or of its
//! first line only (`header`: a consumer that forwards the payload or looks
//! at a part of it), and answers their sum, which the measuring side checks. The same on both transports; only the
//! carrying differs. iceoryx2: a `[u8]` slice service whose publisher's
//! largest slice is the size measured, the ping loaned and filled in
//! place, the answer a `u64` service, with an iceoryx2 event after each
//! send in blocking mode ([`super::floor`]'s machinery, `fleet floor-peer
//! --payload BYTES`). Socket: the payload written whole, the peer reading
//! all of it before it answers.

use super::args::Reads;
use super::figures::PayloadFigure;
use super::floor::{self, FloorMode, Link};
use anyhow::{Context, Result, anyhow, bail};
use fleet_core::channels;
use fleet_core::latency::Quantiles;
use iceoryx2::port::listener::Listener;
use iceoryx2::port::notifier::Notifier;
use iceoryx2::port::publisher::Publisher;
use iceoryx2::port::subscriber::Subscriber;
use iceoryx2::prelude::*;
use std::mem::MaybeUninit;
use std::time::Duration;

/// Write `v` into every 8-byte word of `dst` (whose length is a multiple of 8).
fn fill(dst: &mut [MaybeUninit<u8>], v: u64) {
    let words = dst.as_mut_ptr().cast::<u64>();
    for k in 0..dst.len() / 8 {
        // SAFETY: word k lies inside `dst`; unaligned writes of plain bytes.
        unsafe { words.add(k).write_unaligned(v.to_le()) };
    }
}

/// The peer's reading: the sum of the first word of every cache line it
/// reads.
fn touch(src: &[u8], reads: Reads) -> u64 {
    let lines = match reads {
        Reads::All => src.len(),
        Reads::Header => src.len().min(64),
    };
    src[..lines]
        .chunks(64)
        .fold(0u64, |sum, line| sum.wrapping_add(u64::from_le_bytes(line[..8].try_into().unwrap_or([0; 8]))))
}

/// What the peer answers a payload of `bytes` filled with `v`.
fn answer(bytes: usize, v: u64, reads: Reads) -> u64 {
    let lines = match reads {
        Reads::All => bytes.div_ceil(64),
        Reads::Header => 1,
    };
    v.wrapping_mul(lines as u64)
}

type Ipc = channels::Ipc;

/// The measurement's `[u8]` service of payloads.
fn payloads(
    node: &Node<Ipc>,
    id: &str,
) -> Result<iceoryx2::service::port_factory::publish_subscribe::PortFactory<Ipc, [u8], ()>> {
    node.service_builder(&floor::service(id, "payload")?)
        .publish_subscribe::<[u8]>()
        .open_or_create()
        .map_err(|e| anyhow!("cannot open fleet/{id}/floor/payload: {e:?}"))
}

/// The measuring side over iceoryx2: pings of `bytes`, answers as `u64`.
struct Pinging {
    out: Publisher<Ipc, [u8], ()>,
    inp: Subscriber<Ipc, u64, ()>,
    notify: Notifier<Ipc>,
    listen: Listener<Ipc>,
    mode: FloorMode,
    bytes: usize,
    _node: Node<Ipc>,
}

impl Pinging {
    fn open(id: &str, mode: FloorMode, bytes: usize) -> Result<Pinging> {
        let node = floor::node(id, "a")?;
        let out = payloads(&node, id)?
            .publisher_builder()
            .initial_max_slice_len(bytes)
            .create()
            .map_err(|e| anyhow!("cannot publish {bytes} bytes: {e:?}"))?;
        let inp =
            floor::pubsub::<u64>(&node, id, "sum")?.subscriber_builder().create().map_err(|e| anyhow!("{e:?}"))?;
        let (notify, listen) = floor::events(&node, id, "payload", "sum")?;
        Ok(Pinging { out, inp, notify, listen, mode, bytes, _node: node })
    }

    /// Send a payload of `len` bytes filled with `v` (0 bytes: stop).
    fn send(&self, len: usize, v: u64) -> Result<()> {
        let mut sample = self.out.loan_slice_uninit(len).map_err(|e| anyhow!("cannot loan {len} bytes: {e:?}"))?;
        fill(sample.payload_mut(), v);
        // SAFETY: `fill` wrote every byte (the length is a multiple of 8).
        let sample = unsafe { sample.assume_init() };
        sample.send().map_err(|e| anyhow!("cannot send: {e:?}"))?;
        if self.mode == FloorMode::Event {
            self.notify.notify().map_err(|e| anyhow!("cannot notify: {e:?}"))?;
        }
        Ok(())
    }
}

impl Link for Pinging {
    fn ping(&mut self, v: u64) -> Result<()> {
        self.send(self.bytes, v)
    }
    fn pong(&mut self, limit: Duration) -> Result<Option<u64>> {
        floor::wait_for(&self.listen, self.mode, limit, || {
            Ok(self.inp.receive().map_err(|e| anyhow!("cannot receive: {e:?}"))?.map(|s| *s.payload()))
        })
    }
}

/// The peer of a payload round trip (`fleet floor-peer --payload BYTES`):
/// answer every payload with its reading until told to stop (an empty
/// payload, or the socket's end) or 30 s of silence.
pub fn peer(args: &floor::PeerArgs, bytes: usize) -> Result<()> {
    let reads = args.payload_reads;
    let limit = Duration::from_secs(30);
    if let FloorMode::Socket | FloorMode::SocketBusy = args.mode {
        let polls = args.mode == FloorMode::SocketBusy;
        let path = args.path.as_ref().ok_or_else(|| anyhow!("a socket peer needs --path PATH"))?;
        let mut s = floor::connect(path, polls)?;
        let mut buf = vec![0u8; bytes];
        loop {
            match floor::read_all(&mut s, &mut buf, polls, limit) {
                Ok(()) => floor::write_all(&mut s, &touch(&buf, reads).to_le_bytes(), polls, limit)?,
                Err(e) if e.kind() == std::io::ErrorKind::UnexpectedEof => return Ok(()),
                Err(e) => return Err(e).context("the payload socket failed"),
            }
        }
    }
    let id = &args.id;
    let node = floor::node(id, "b")?;
    let inp = payloads(&node, id)?.subscriber_builder().create().map_err(|e| anyhow!("{e:?}"))?;
    let out = floor::pubsub::<u64>(&node, id, "sum")?.publisher_builder().create().map_err(|e| anyhow!("{e:?}"))?;
    let (notify, listen) = floor::events(&node, id, "sum", "payload")?;
    loop {
        let read = floor::wait_for(&listen, args.mode, limit, || {
            Ok(inp
                .receive()
                .map_err(|e| anyhow!("cannot receive: {e:?}"))?
                .map(|s| (s.payload().len(), touch(s.payload(), reads))))
        })?;
        match read {
            Some((0, _)) | None => return Ok(()),
            Some((_, sum)) => {
                out.send_copy(sum).map_err(|e| anyhow!("cannot send: {e:?}"))?;
                if args.mode == FloorMode::Event {
                    notify.notify().map_err(|e| anyhow!("cannot notify: {e:?}"))?;
                }
            }
        }
    }
}

/// The round trip of `bytes` over iceoryx2 in `mode` (busy or event).
fn iceoryx2_round_trip(mode: FloorMode, bytes: usize, reads: Reads, count: u32, peer_cpu: usize) -> Result<Quantiles> {
    floor::with_iceoryx2_peer(
        "pay",
        |id| Pinging::open(id, mode, bytes),
        |id| floor::spawn_peer(mode, id, None, peer_cpu, Some((bytes, reads))),
        |e| floor::time_link(e, count, |v| answer(bytes, v, reads)),
        |e| {
            let _ = e.send(0, 0);
        },
    )
}

/// The round trip of `bytes` over a Unix socket in `mode` (socket-busy or
/// socket).
fn socket_round_trip(mode: FloorMode, bytes: usize, reads: Reads, count: u32, peer_cpu: usize) -> Result<Quantiles> {
    let polls = mode == FloorMode::SocketBusy;
    let limit = Duration::from_secs(10);
    floor::with_socket_peer(mode, peer_cpu, Some((bytes, reads)), |s| {
        let mut buf = vec![0u8; bytes];
        let mut back = [0u8; 8];
        floor::timed(count, |t0| {
            // SAFETY: u8 and MaybeUninit<u8> share their layout; only
            // initialized bytes are written.
            fill(unsafe { &mut *(buf.as_mut_slice() as *mut [u8] as *mut [MaybeUninit<u8>]) }, t0);
            floor::write_all(s, &buf, polls, limit)?;
            floor::read_all(s, &mut back, polls, limit).context("the payload peer went silent")?;
            let sum = u64::from_le_bytes(back);
            if sum != answer(bytes, t0, reads) {
                bail!("the payload peer read {sum}, not {}", answer(bytes, t0, reads));
            }
            Ok(())
        })
    })
}

/// One size, polling or blocking, the peer reading all of each payload or
/// its first line: the iceoryx2 round trip, then the socket's, each against
/// its floor's 8-byte round trip (`floor_p50`).
pub fn measure(
    bytes: usize,
    polling: bool,
    reads: Reads,
    count: u32,
    floor_p50: impl Fn(FloorMode) -> Option<f64>,
) -> Result<PayloadFigure> {
    let (iox_mode, uds_mode) =
        if polling { (FloorMode::Busy, FloorMode::SocketBusy) } else { (FloorMode::Event, FloorMode::Socket) };
    let iceoryx2 = floor::placed(|cpu| iceoryx2_round_trip(iox_mode, bytes, reads, count, cpu))?;
    let socket = floor::placed(|cpu| socket_round_trip(uds_mode, bytes, reads, count, cpu))?;
    let over = |mode, q: &Quantiles| floor_p50(mode).filter(|&f| f > 0.0).map(|f| q.p50_us / f);
    Ok(PayloadFigure {
        bytes,
        wait: if polling { "polling" } else { "blocking" }.into(),
        reads,
        ratio: socket.p50_us / iceoryx2.p50_us,
        ratio_p99: socket.p99_us / iceoryx2.p99_us,
        iceoryx2_vs_floor: over(iox_mode, &iceoryx2),
        socket_vs_floor: over(uds_mode, &socket),
        iceoryx2,
        socket,
    })
}
