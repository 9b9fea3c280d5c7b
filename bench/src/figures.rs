//! What the benchmarks measure, as values: each part's figures, printed
//! as tables by [`super::table`] or as one JSON object.

use serde::Serialize;

/// One floor measurement.
#[derive(Debug, Serialize)]
pub struct FloorFigure {
    pub mode: super::floor::FloorMode,
    pub round_trip: fleet_core::latency::Quantiles,
}

/// What one timed lockstep run gave, whatever carried it.
#[derive(Debug, Serialize)]
pub struct Stepping {
    pub robots: usize,
    pub steps: u32,
    pub steps_per_second: f64,
    /// From the first slice sent to the step applied.
    pub step: fleet_core::latency::Quantiles,
    /// The trajectory digest: the same run gives the same one.
    pub digest: String,
}

impl Stepping {
    /// Whether `other` ran the very run this did.
    pub fn same_run(&self, other: &Stepping) -> bool {
        self.digest == other.digest && self.steps == other.steps
    }
}

/// One fleet's lockstep step time.
#[derive(Debug, Serialize)]
pub struct LockstepFigure {
    #[serde(flatten)]
    pub run: Stepping,
    pub wait: String,
    /// How the agents wake the arena: `last` (they count their commands,
    /// and the last of a step notifies) or `every` (every command notifies:
    /// the baseline).
    pub notify: &'static str,
    /// Times the arena waited for commands, per step.
    pub wakeups_per_step: f64,
    /// Steps whose commands were all in when the arena's wait ran out its
    /// deadline (a wake-up that never came).
    pub unwoken_steps: u64,
    /// Run with `--pin`: the arena and each agent on a core of their own
    /// (round robin), so that every wake-up crosses cores.
    pub pinned: bool,
    /// Processes per core (the arena and one agent per robot).
    pub processes_per_core: f64,
    /// p50 step over the p50 floor round trip of the matching mode (event
    /// for event, busy for spin).
    pub vs_floor: Option<f64>,
}

/// iceoryx2 against Unix sockets with postcard, one fleet size.
#[derive(Debug, Serialize)]
pub struct SocketsFigure {
    pub iceoryx2: LockstepFigure,
    /// The same iceoryx2 fleet with every command notifying the arena (the
    /// baseline, measured beside it).
    pub iceoryx2_every: LockstepFigure,
    pub sockets: UdsFigure,
    /// Socket p50 step over iceoryx2's: above 1, iceoryx2 is faster.
    pub ratio: f64,
    /// Socket p50 step over the baseline's.
    pub every_ratio: f64,
    /// iceoryx2's p50 step over the floor's event round trip.
    pub iceoryx2_vs_floor: Option<f64>,
    /// The sockets' p50 step over the floor's socket round trip.
    pub sockets_vs_floor: Option<f64>,
}

/// How the step grows with the fleet: the p50 step of `robots` robots over
/// that of `of_robots`, per transport, measured in one invocation.
#[derive(Debug, Serialize)]
pub struct ScalingFigure {
    pub pinned: bool,
    pub robots: usize,
    pub of_robots: usize,
    pub iceoryx2: f64,
    pub iceoryx2_every: f64,
    pub sockets: f64,
}

/// What one fleet over Unix sockets measured.
#[derive(Debug, Serialize)]
pub struct UdsFigure {
    /// Its digest is the iceoryx2 fleet's for the same setup.
    #[serde(flatten)]
    pub run: Stepping,
    /// Mean serialized size of a slice, in bytes.
    pub slice_bytes: f64,
}

/// One payload size, polling or blocking: its round trip over iceoryx2
/// and over a Unix socket, measured one after the other.
#[derive(Debug, Serialize)]
pub struct PayloadFigure {
    pub bytes: usize,
    /// `polling` (iceoryx2 busy, socket-busy) or `blocking` (iceoryx2
    /// event, socket).
    pub wait: String,
    /// How much of each payload the peer read: `all` or `header`.
    pub reads: super::args::Reads,
    pub iceoryx2: fleet_core::latency::Quantiles,
    pub socket: fleet_core::latency::Quantiles,
    /// Socket p50 over iceoryx2's: above 1, iceoryx2 is faster.
    pub ratio: f64,
    /// The same of the p99s.
    pub ratio_p99: f64,
    /// p50 over the floor's 8-byte round trip of the same transport and wait.
    pub iceoryx2_vs_floor: Option<f64>,
    pub socket_vs_floor: Option<f64>,
}

/// A fleet whose robots carry a depth image, and the same fleet without,
/// over iceoryx2 and over Unix sockets (event wake-ups, blocking reads).
#[derive(Debug, Serialize)]
pub struct DepthFleetFigure {
    pub robots: usize,
    /// The size of one image on iceoryx2.
    pub image_bytes: usize,
    pub iceoryx2: LockstepFigure,
    pub iceoryx2_image: LockstepFigure,
    pub sockets: UdsFigure,
    pub sockets_image: UdsFigure,
    /// p50 step with images less without, in microseconds.
    pub image_cost_iceoryx2_us: f64,
    pub image_cost_sockets_us: f64,
    /// Socket p50 step with images over iceoryx2's.
    pub ratio: f64,
}

/// The wall time of a whole sweep with some number of jobs.
#[derive(Debug, Serialize)]
pub struct SweepFigure {
    pub preset: String,
    pub jobs: usize,
    pub runs: usize,
    pub robot_steps: u64,
    /// From the grid's expansion to the last record written.
    pub seconds: f64,
    pub robot_steps_per_second: f64,
}

/// A sweep preset timed on one core and on all cores.
#[derive(Debug, Serialize)]
pub struct SweepBench {
    pub one: SweepFigure,
    pub all: SweepFigure,
    /// Time on one core over `cores` times the time on `cores` cores (1:
    /// perfectly parallel).
    pub parallel_efficiency: f64,
}

/// The cost of recording a lockstep fleet of one size.
#[derive(Debug, Serialize)]
pub struct RecordingFigure {
    pub compression: String,
    pub robots: usize,
    /// Run with `--pin` (the arena and the agents each on a CPU of their own,
    /// as far as there are CPUs; the monitor where the scheduler puts it).
    pub pinned: bool,
    pub steps: u32,
    pub pairs: u32,
    /// Median steps per second without the monitor.
    pub off_steps_per_second: f64,
    /// Median steps per second recorded as before the perception slices
    /// were left out (`--record-perception`, JSON), and 1 - that / off: the
    /// baseline this recording's cost is held against.
    pub baseline_steps_per_second: f64,
    pub baseline_cost: f64,
    /// Median steps per second recorded as by default.
    pub on_steps_per_second: f64,
    /// 1 - on / off: the share of the step rate recording costs.
    pub cost: f64,
    /// Median steps per second recorded with the live view served (`--live`),
    /// without a client and with one subscribed to every channel.
    pub live_steps_per_second: f64,
    pub watched_steps_per_second: f64,
    /// 1 - live / on and 1 - watched / on: what the live view adds beside
    /// recording alone.
    pub live_cost: f64,
    pub watched_cost: f64,
    /// Data messages the client received per round.
    pub watched_messages: u64,
    /// Messages and bytes recorded per round, by default and in the baseline.
    pub messages: u64,
    pub bytes: u64,
    pub baseline_messages: u64,
    pub baseline_bytes: u64,
    /// The bulk channels' encodings held against each other, on messages
    /// of an in-process run of the same size (unpinned rounds only).
    pub encodings: Vec<EncodingFigure>,
}

/// One bulk channel's messages in JSON (the recorder's writer) and in
/// protobuf (`prost`): encoding time and size, raw and zstd-compressed in
/// chunks as the recorder compresses them.
#[derive(Debug, Serialize)]
pub struct EncodingFigure {
    pub channel: String,
    pub messages: u64,
    pub json_ns_per_message: f64,
    pub protobuf_ns_per_message: f64,
    pub json_bytes: u64,
    pub protobuf_bytes: u64,
    pub json_zstd_bytes: u64,
    pub protobuf_zstd_bytes: u64,
}

#[derive(Debug, Serialize)]
pub struct InProcessFigure {
    pub task: String,
    pub comm: String,
    pub robots: usize,
    pub work: u32,
    pub runs: u32,
    pub robot_steps: u64,
    /// The built-in controller.
    pub seconds: f64,
    pub robot_steps_per_second: f64,
    /// The same runs from the task's shipped behaviour file.
    pub behaviour_seconds: f64,
    pub behaviour_robot_steps_per_second: f64,
    /// How much slower the file is than the built-in controller, percent.
    pub behaviour_cost_pct: f64,
}

/// Everything one `fleet bench` measured, part by part (a part not asked
/// for is empty).
#[derive(Debug, Default, Serialize)]
pub struct Figures {
    pub in_process: Vec<InProcessFigure>,
    pub recording: Vec<RecordingFigure>,
    pub sweep: Option<SweepBench>,
    pub floor: Vec<FloorFigure>,
    pub lockstep: Vec<LockstepFigure>,
    pub sockets: Vec<SocketsFigure>,
    /// From `sockets`: the largest fleet's step over the smallest's.
    pub scaling: Vec<ScalingFigure>,
    pub payload: Vec<PayloadFigure>,
    pub depth_fleet: Vec<DepthFleetFigure>,
}

impl Figures {
    /// The p50 round trip of the floor in `mode`, if measured.
    pub fn floor_p50(&self, mode: super::floor::FloorMode) -> Option<f64> {
        self.floor.iter().find(|x| x.mode == mode).map(|x| x.round_trip.p50_us)
    }
}
