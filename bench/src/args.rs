//! The options of `fleet bench`.

use clap::Args;
use fleet_core::config::{CommLevel, Task};

/// A part of the benchmark suite.
#[derive(Clone, Copy, Debug, PartialEq, Eq, clap::ValueEnum)]
pub enum Section {
    /// Robot-steps per second of whole runs in-process, per task and level.
    InProcess,
    /// Lockstep step rate of real fleets with and without recording.
    Recording,
    /// Wall time of a whole sweep preset on one core and on all of them.
    Sweep,
    /// The floor: a raw round trip between two processes on two CPUs over
    /// iceoryx2 (polling, and with event wake-ups), over a Unix stream
    /// socket (polling, and blocking), and through a futex.
    Floor,
    /// The fleet's lockstep step time (p50, p99) for several sizes, in
    /// event and in spin-then-block mode, against the floor.
    Lockstep,
    /// The same lockstep loop over Unix domain sockets with postcard,
    /// against iceoryx2, for the same fleet sizes, each against its floor.
    Sockets,
    /// Where zero-copy pays: payload round trips from 64 B to 4 MB over
    /// iceoryx2 and a Unix socket, polling and blocking, each against its
    /// floor; and a fleet carrying 64 x 64 depth images over both.
    Payload,
}

#[derive(Args, Debug)]
pub struct BenchArgs {
    /// Only these parts (comma-separated) [default: all].
    #[arg(long, value_delimiter = ',', value_enum)]
    pub only: Vec<Section>,
    /// Robots per run.
    #[arg(long, default_value_t = 5)]
    pub robots: usize,
    /// Work level (attractors, or graze level).
    #[arg(long, default_value_t = 7)]
    pub work: u32,
    /// Scenarios per task and communication level.
    #[arg(long, default_value_t = 30)]
    pub runs: u32,
    /// Time each cell this many times and report the fastest (the least
    /// disturbed by whatever else the machine does).
    #[arg(long, default_value_t = 5)]
    pub repeat: u32,
    /// Only these tasks (comma-separated) [default: all].
    #[arg(long, value_delimiter = ',')]
    pub task: Vec<Task>,
    /// Only these communication levels (comma-separated) [default: all].
    #[arg(long, value_delimiter = ',')]
    pub comm: Vec<CommLevel>,
    /// Recording: fleet sizes to measure (comma-separated).
    #[arg(long, value_delimiter = ',', default_value = "1,5,16")]
    pub fleet_robots: Vec<usize>,
    /// Recording: steps per round of measurements (forage, goal
    /// communication, work 7; as many scenarios as it takes).
    #[arg(long, default_value_t = 3000)]
    pub fleet_steps: u32,
    /// Recording: rounds of runs per fleet size and placement (unpinned,
    /// pinned), each unrecorded, recorded, recorded with the live view
    /// served (`--live`, no client) and with one client watching every
    /// channel, in turn; the medians count.
    #[arg(long, default_value_t = 5)]
    pub fleet_pairs: u32,
    /// Recording: chunk compression of the recordings (zstd, lz4, none).
    #[arg(long, default_value = "zstd")]
    pub fleet_compression: fleet_monitor::recorder::Compression,
    /// Floor: round trips per mode.
    #[arg(long, default_value_t = 20_000)]
    pub floor_count: u32,
    /// Lockstep: fleet sizes (comma-separated).
    #[arg(long, value_delimiter = ',', default_value = "1,5,16,64")]
    pub lockstep_robots: Vec<usize>,
    /// Lockstep: steps per fleet (forage, goal communication, work 7, seed 1).
    #[arg(long, default_value_t = 2000)]
    pub lockstep_steps: u32,
    /// Lockstep: the spin budget of spin-then-block mode, in microseconds.
    #[arg(long, default_value_t = 50)]
    pub lockstep_spin: u32,
    /// Payload: the payload sizes (bytes, or with K or M; multiples of 8).
    #[arg(long, value_delimiter = ',', default_value = "64,1K,16K,64K,256K,1M,4M")]
    pub payload_sizes: Vec<PayloadSize>,
    /// Payload: round trips per size, transport and wait [default: a tenth
    /// of --floor-count, at least 100].
    #[arg(long)]
    pub payload_count: Option<u32>,
    /// Payload: how much of each payload the peer reads (comma-separated):
    /// `all` (a word of every cache line) and `header` (its first line only).
    #[arg(long, value_delimiter = ',', value_enum, default_value = "all,header")]
    pub payload_reads: Vec<Reads>,
    /// Payload: robots of the depth-image fleet (0: none); its steps are
    /// --lockstep-steps.
    #[arg(long, default_value_t = 5)]
    pub payload_robots: usize,
    /// Sweep: the preset to time.
    #[arg(long, default_value = "paper")]
    pub sweep_preset: String,
    /// Print one JSON object instead of the table.
    #[arg(long)]
    pub json: bool,
    /// No progress on stderr (which measurement, of how many: a bar on a
    /// terminal, otherwise a line every 5 s and one at the end).
    #[arg(long, short)]
    pub quiet: bool,
}

impl BenchArgs {
    /// Is part `s` asked for (all are when none is named)?
    pub fn wants(&self, s: Section) -> bool {
        self.only.is_empty() || self.only.contains(&s)
    }
}

/// How much of a payload the peer of `--only payload` reads.
#[derive(Clone, Copy, Debug, PartialEq, Eq, clap::ValueEnum, serde::Serialize)]
#[serde(rename_all = "lowercase")]
pub enum Reads {
    /// One word of every 64-byte cache line: all of the payload crosses to
    /// the peer's core, as for a consumer that uses all of it.
    All,
    /// The first cache line only: a consumer that forwards the payload or
    /// looks at a part of it (a header, a region of an image).
    Header,
}

impl Reads {
    pub fn name(self) -> &'static str {
        match self {
            Reads::All => "all",
            Reads::Header => "header",
        }
    }
}

/// A payload size of `--payload-sizes`: bytes, or with `K` (1024) or `M`
/// (1024 x 1024), a multiple of 8 from 8 B to 64 MB.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub struct PayloadSize(pub usize);

impl std::str::FromStr for PayloadSize {
    type Err = String;
    fn from_str(s: &str) -> Result<PayloadSize, String> {
        let (digits, unit) = match s.strip_suffix(['K', 'k']) {
            Some(d) => (d, 1024),
            None => s.strip_suffix(['M', 'm']).map_or((s, 1), |d| (d, 1024 * 1024)),
        };
        let n: usize =
            digits.parse().map_err(|_| format!("'{s}' is not a size: write bytes, or a number with K or M"))?;
        let bytes = n.saturating_mul(unit);
        if !(8..=64 << 20).contains(&bytes) || !bytes.is_multiple_of(8) {
            return Err(format!("'{s}' ({bytes} bytes) is not a payload size: a multiple of 8 from 8 to 64M"));
        }
        Ok(PayloadSize(bytes))
    }
}

impl std::fmt::Display for PayloadSize {
    fn fmt(&self, f: &mut std::fmt::Formatter) -> std::fmt::Result {
        match self.0 {
            b if b >= 1 << 20 && b % (1 << 20) == 0 => write!(f, "{}M", b >> 20),
            b if b >= 1 << 10 && b % (1 << 10) == 0 => write!(f, "{}K", b >> 10),
            b => write!(f, "{b}"),
        }
    }
}
