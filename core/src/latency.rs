//! Latency profiling of the lockstep loop (`fleet run --latency`).
//!
//! Every process stamps the messages of a step with the machine's monotonic
//! clock, which all processes share: the arena when it publishes a slice,
//! the agent when it receives the slice, when its controller is done and
//! when it publishes the command, the arena when it receives the command
//! and when it has applied the step. From these the arena keeps, per robot,
//! histograms of four stages, and one of the whole step:
//!
//! | stage | from | to |
//! | --- | --- | --- |
//! | `perception` | slice published | slice received by the agent |
//! | `compute` | slice received | controller done |
//! | `command` | command published | command received by the arena |
//! | `round_trip` | slice published | command received by the arena |
//! | `step` | the arena starts publishing the step's slices | step applied |
//!
//! (`round_trip` minus the other three is the agent's own work around its
//! controller: reading the radio, sending its message.) With profiling off
//! no stamp is taken and every one stays 0.

use crate::wire::{RobotStamps, StepLatency};
use hdrhistogram::Histogram;
use serde::{Deserialize, Serialize};

/// The monotonic clock (`CLOCK_MONOTONIC`) in ns: one clock for every
/// process of the machine, unlike [`std::time::Instant`], whose values
/// cannot leave their process.
#[inline]
pub fn now_ns() -> u64 {
    let mut ts = libc::timespec { tv_sec: 0, tv_nsec: 0 };
    // SAFETY: clock_gettime only writes the timespec it is given, and
    // CLOCK_MONOTONIC exists on every Linux.
    unsafe { libc::clock_gettime(libc::CLOCK_MONOTONIC, &mut ts) };
    ts.tv_sec as u64 * 1_000_000_000 + ts.tv_nsec as u64
}

/// The per-robot stages, in report order.
pub const STAGES: [&str; 4] = ["perception", "compute", "command", "round_trip"];

impl RobotStamps {
    /// The four stages in ns, if the robot answered in the step.
    pub fn stages(&self) -> Option<[u64; 4]> {
        if self.t_published == 0 || self.t_arrived == 0 {
            return None;
        }
        Some([
            self.t_received.saturating_sub(self.t_published),
            self.t_computed.saturating_sub(self.t_received),
            self.t_arrived.saturating_sub(self.t_sent),
            self.t_arrived.saturating_sub(self.t_published),
        ])
    }
}

/// Largest latency a histogram holds: a minute (larger values count as a
/// minute).
const MAX_NS: u64 = 60_000_000_000;
/// Significant digits kept: 2 (values within 1 %), so that a histogram
/// takes about 15 KB and a 128-robot fleet's a few MB.
const SIGFIGS: u8 = 2;

/// An empty histogram of nanoseconds, as every latency figure of fleet
/// (profiles and benchmarks) is kept, so that compared figures share one
/// resolution.
pub fn histogram() -> Histogram<u32> {
    Histogram::new_with_bounds(1, MAX_NS, SIGFIGS).expect("valid histogram bounds")
}

/// Quantiles of one stage, in microseconds.
#[derive(Clone, Copy, Debug, PartialEq, Serialize, Deserialize)]
pub struct Quantiles {
    pub count: u64,
    pub mean_us: f64,
    pub p50_us: f64,
    pub p90_us: f64,
    pub p99_us: f64,
    pub p999_us: f64,
    pub max_us: f64,
}

impl Quantiles {
    /// The quantiles of a histogram of nanoseconds.
    pub fn of(h: &Histogram<u32>) -> Quantiles {
        let us = |ns: u64| ns as f64 / 1000.0;
        Quantiles {
            count: h.len(),
            mean_us: h.mean() / 1000.0,
            p50_us: us(h.value_at_quantile(0.5)),
            p90_us: us(h.value_at_quantile(0.9)),
            p99_us: us(h.value_at_quantile(0.99)),
            p999_us: us(h.value_at_quantile(0.999)),
            max_us: us(h.max()),
        }
    }
}

/// One robot's stages.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct RobotLatency {
    pub robot: usize,
    pub perception: Quantiles,
    pub compute: Quantiles,
    pub command: Quantiles,
    pub round_trip: Quantiles,
    /// Deadlines this robot's agent missed (lockstep), or steps its command
    /// came late for (real time).
    pub missed_deadlines: u64,
}

/// What `fleet run --latency` reports.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct LatencyReport {
    pub step: Quantiles,
    /// Every robot's samples together.
    pub perception: Quantiles,
    pub compute: Quantiles,
    pub command: Quantiles,
    pub round_trip: Quantiles,
    pub missed_deadlines: u64,
    pub robots: Vec<RobotLatency>,
}

impl LatencyReport {
    /// The report as a table, in microseconds.
    pub fn table(&self) -> String {
        let row = |name: &str, q: &Quantiles| {
            format!(
                "{name:<11} {:>9.1} {:>9.1} {:>9.1} {:>9.1} {:>9.1} {:>9}\n",
                q.p50_us, q.p90_us, q.p99_us, q.p999_us, q.max_us, q.count
            )
        };
        let mut s = format!(
            "latency (us)      p50       p90       p99     p99.9       max   samples\n{}",
            row("step", &self.step)
        );
        for (name, q) in STAGES.iter().zip([&self.perception, &self.compute, &self.command, &self.round_trip]) {
            s += &row(name, q);
        }
        s += "per robot, round trip (us):    p50       p99       max   missed deadlines\n";
        for r in &self.robots {
            s += &format!(
                "  robot {:<3} {:>20.1} {:>9.1} {:>9.1} {:>18}\n",
                r.robot, r.round_trip.p50_us, r.round_trip.p99_us, r.round_trip.max_us, r.missed_deadlines
            );
        }
        s.trim_end().to_string()
    }
}

/// The arena's histograms. Made before the run; recording a step does not
/// allocate.
pub struct Profiler {
    step: Histogram<u32>,
    all: [Histogram<u32>; 4],
    robots: Vec<[Histogram<u32>; 4]>,
    missed: Vec<u64>,
}

impl Profiler {
    pub fn new(robots: usize) -> Profiler {
        let four = || [histogram(), histogram(), histogram(), histogram()];
        Profiler {
            step: histogram(),
            all: four(),
            robots: (0..robots).map(|_| four()).collect(),
            missed: vec![0; robots],
        }
    }

    /// Count a step's samples.
    pub fn record(&mut self, s: &StepLatency) {
        if s.t_applied > s.t_begin && s.t_begin > 0 {
            self.step.saturating_record(s.t_applied - s.t_begin);
        }
        for (i, hists) in self.robots.iter_mut().enumerate().take(s.n_robots as usize) {
            if let Some(stages) = s.robots[i].stages() {
                for (k, v) in stages.into_iter().enumerate() {
                    hists[k].saturating_record(v.max(1));
                    self.all[k].saturating_record(v.max(1));
                }
            }
        }
    }

    /// Robot `i` missed a deadline (or its command came late).
    pub fn missed(&mut self, i: usize) {
        if let Some(m) = self.missed.get_mut(i) {
            *m += 1;
        }
    }

    pub fn report(&self) -> LatencyReport {
        let q = |h: &Histogram<u32>| Quantiles::of(h);
        LatencyReport {
            step: q(&self.step),
            perception: q(&self.all[0]),
            compute: q(&self.all[1]),
            command: q(&self.all[2]),
            round_trip: q(&self.all[3]),
            missed_deadlines: self.missed.iter().sum(),
            robots: self
                .robots
                .iter()
                .enumerate()
                .map(|(robot, h)| RobotLatency {
                    robot,
                    perception: q(&h[0]),
                    compute: q(&h[1]),
                    command: q(&h[2]),
                    round_trip: q(&h[3]),
                    missed_deadlines: self.missed[robot],
                })
                .collect(),
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn the_clock_is_monotonic_and_in_nanoseconds() {
        let a = now_ns();
        std::thread::sleep(std::time::Duration::from_millis(20));
        let b = now_ns();
        assert!(b > a);
        assert!((15_000_000..2_000_000_000).contains(&(b - a)), "{} ns for a 20 ms sleep", b - a);
    }

    #[test]
    fn stages_come_from_the_stamps() {
        let s = RobotStamps { t_published: 1000, t_received: 1500, t_computed: 1800, t_sent: 1900, t_arrived: 2600 };
        assert_eq!(s.stages(), Some([500, 300, 700, 1600]));
        assert_eq!(RobotStamps::default().stages(), None);
    }

    #[test]
    fn a_profiler_reports_known_quantiles() {
        let mut p = Profiler::new(2);
        let mut step = StepLatency::EMPTY;
        step.n_robots = 2;
        // Robot 0 takes 10, 20, ..., 1000 us round trip; robot 1 never answers.
        for k in 1..=100u64 {
            step.step = k as u32;
            step.t_begin = 1_000_000 * k;
            step.t_applied = step.t_begin + 2_000_000;
            let t0 = step.t_begin + 100;
            step.robots[0] = RobotStamps {
                t_published: t0,
                t_received: t0 + 1000,
                t_computed: t0 + 3000,
                t_sent: t0 + 3500,
                t_arrived: t0 + 10_000 * k,
            };
            p.record(&step);
        }
        p.missed(1);
        let r = p.report();
        assert_eq!((r.step.count, r.round_trip.count), (100, 100));
        assert!((r.step.p50_us - 2000.0).abs() < 20.0, "{:?}", r.step);
        let rt = &r.robots[0].round_trip;
        assert!((rt.p50_us - 500.0).abs() <= 5.0, "{rt:?}");
        assert!((rt.p99_us - 990.0).abs() <= 10.0, "{rt:?}");
        assert!((rt.max_us - 1000.0).abs() <= 10.0, "{rt:?}");
        assert!((r.compute.p50_us - 2.0).abs() < 0.05, "{:?}", r.compute);
        assert_eq!(r.robots[1].round_trip.count, 0);
        assert_eq!((r.robots[1].missed_deadlines, r.missed_deadlines), (1, 1));
    }
}
