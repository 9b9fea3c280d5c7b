//! Progress of long work, on stderr: a sweep's runs, a real-time fleet's
//! steps, the benchmark's measurements.
//!
//! On a terminal it is an indicatif bar, cleared at the end. Anywhere else
//! (a log file, a CI job, a pipe) it is plain lines: a sweep one each time
//! it passes another [`LINE_PERCENT`] % of its runs (so it ends with a line
//! at 100 %), a run and the benchmark one every [`LINE_INTERVAL`] and one at
//! the end. Nothing here writes to stdout, so summaries and `--json` are
//! the same with progress or without, and a line stderr does not take (a
//! closed pipe) is dropped, never an error. `--quiet` shows none.
//!
//! This module only shows how far work has come; what the work is belongs
//! to its caller. [`RunProgress`] is the one place that learns it from
//! outside the process: the step a fleet is at, read from the fleet's own
//! services without touching its step loop.

use fleet_core::channels::{self, Ipc};
use fleet_core::config::Setup;
use fleet_core::wire::{MonitorStatus, WorldState};
use iceoryx2::node::Node;
use std::io::{IsTerminal, Write};
use std::time::{Duration, Instant};

/// Without a terminal, a sweep prints a line each time it passes another
/// this many percent of its runs (chosen: 20 lines for any sweep, enough
/// to see it move in a log, few enough to read).
pub const LINE_PERCENT: u64 = 5;
/// Without a terminal, a run and the benchmark print a line this often
/// (chosen: a log shows life well within a minute, and a run of a few
/// seconds shows one).
pub const LINE_INTERVAL: Duration = Duration::from_secs(5);
/// How often a bar is redrawn while nothing moves (its clock runs).
const BAR_TICK: Duration = Duration::from_millis(200);

/// What is counted, which decides the wording and when a line is due.
#[derive(Clone, Copy, Debug, PartialEq)]
pub enum Kind {
    /// A sweep's runs: a line per [`LINE_PERCENT`] %.
    Sweep,
    /// A fleet's steps, the timeout being the total; real time at `rate`
    /// steps per second, or lockstep. A line per [`LINE_INTERVAL`].
    Run { rate: Option<f64> },
    /// The benchmark's measurements: a line per [`LINE_INTERVAL`].
    Bench,
}

/// Where progress goes.
enum Out {
    Hidden,
    Bar(indicatif::ProgressBar),
    Lines {
        sink: Box<dyn Write + Send>,
        /// When the last line was printed (or the work began).
        last: Instant,
        /// The last multiple of [`LINE_PERCENT`] a sweep's line showed.
        shown: u64,
    },
}

/// How far one piece of work has come, shown on stderr as the module says.
pub struct Progress {
    kind: Kind,
    total: u64,
    done: u64,
    /// What is being done now (the benchmark's measurement).
    label: String,
    began: Instant,
    out: Out,
}

impl Progress {
    /// Progress of `total` units of `kind`: hidden unless `show`, a bar when
    /// stderr is a terminal, lines otherwise.
    pub fn new(kind: Kind, total: u64, show: bool) -> Progress {
        if !show {
            return Progress::with(kind, total, Out::Hidden);
        }
        if std::io::stderr().is_terminal() {
            return Progress::with(kind, total, Out::Bar(bar(kind, total)));
        }
        Progress::lines(kind, total, Box::new(std::io::stderr()))
    }

    /// Progress printed as lines into `sink`, whatever it is.
    pub fn lines(kind: Kind, total: u64, sink: Box<dyn Write + Send>) -> Progress {
        Progress::with(kind, total, Out::Lines { sink, last: Instant::now(), shown: 0 })
    }

    fn with(kind: Kind, total: u64, out: Out) -> Progress {
        Progress { kind, total, done: 0, label: String::new(), began: Instant::now(), out }
    }

    /// Is anything shown at all?
    pub fn shown(&self) -> bool {
        !matches!(self.out, Out::Hidden)
    }

    /// Would a new position be shown now? A bar takes one at any time;
    /// lines by time only when the next line is due. A caller for whom
    /// learning the position costs something asks first.
    pub fn wants_news(&self) -> bool {
        match &self.out {
            Out::Hidden => false,
            Out::Bar(_) => true,
            Out::Lines { last, .. } => self.kind == Kind::Sweep || last.elapsed() >= LINE_INTERVAL,
        }
    }

    /// `done` units of the total are done.
    pub fn set(&mut self, done: u64) {
        self.done = done.min(self.total);
        if let Out::Bar(b) = &self.out {
            b.set_position(self.done);
        }
        self.tick();
    }

    /// The benchmark: measurement `index` (from 0) begins, named `label`.
    pub fn begin(&mut self, index: u64, label: &str) {
        self.label = label.to_string();
        if let Out::Bar(b) = &self.out {
            b.set_message(format!("measurement {} of {}: {label}", index + 1, self.total));
        }
        self.set(index);
    }

    /// Print a line if one is due (a bar draws itself).
    pub fn tick(&mut self) {
        let pct = self.percent();
        let due = match &self.out {
            Out::Lines { last, shown, .. } => match self.kind {
                Kind::Sweep => self.total > 0 && pct / LINE_PERCENT > *shown,
                Kind::Run { .. } | Kind::Bench => last.elapsed() >= LINE_INTERVAL,
            },
            _ => false,
        };
        if due {
            let text = self.line(false);
            if let Out::Lines { sink, last, shown } = &mut self.out {
                let _ = sink.write_all(format!("{text}\n").as_bytes()); // one piece: see fleet_core::text
                *last = Instant::now();
                *shown = pct / LINE_PERCENT;
            }
        }
    }

    /// The work is over, `done` units of it done (a run that completed
    /// early ends short of its total): a bar is cleared, lines end with
    /// one saying where it ended (a sweep's 100 % line is that line).
    pub fn finish(mut self, done: u64) {
        self.set(done);
        let text = self.line(true);
        match std::mem::replace(&mut self.out, Out::Hidden) {
            Out::Bar(b) => b.finish_and_clear(),
            Out::Lines { mut sink, shown, .. } => {
                let said = self.kind == Kind::Sweep && (self.total == 0 || shown * LINE_PERCENT >= 100);
                if !said {
                    let _ = sink.write_all(format!("{text}\n").as_bytes()); // one piece: see fleet_core::text
                }
            }
            Out::Hidden => {}
        }
    }

    /// Percent done, rounded down (100 only when all is done).
    fn percent(&self) -> u64 {
        (self.done * 100).checked_div(self.total).unwrap_or(100)
    }

    /// The line for the present position; `end`: the work is over.
    fn line(&self, end: bool) -> String {
        let elapsed = self.began.elapsed();
        let (done, total, pct) = (self.done, self.total, self.percent());
        let took = duration(elapsed);
        match self.kind {
            Kind::Sweep => {
                let left = if done == 0 || done == total {
                    String::new()
                } else {
                    let left = elapsed.mul_f64((total - done) as f64 / done as f64);
                    format!(", about {} left", duration(left))
                };
                format!("sweep: {pct} % ({done}/{total} runs), {took} elapsed{left}")
            }
            Kind::Run { .. } if end => format!("run: ended at step {done} of {total} ({pct} %), {took} elapsed"),
            Kind::Run { rate } => {
                // A run may complete early: the time left is at most this.
                let left = rate.map_or(String::new(), |hz| {
                    format!(", at most {} left", duration(Duration::from_secs_f64((total - done) as f64 / hz)))
                });
                format!("run: step {done} of {total} ({pct} %), {took} elapsed{left}")
            }
            Kind::Bench if end => format!("bench: {done} of {total} measurements done, {took} elapsed"),
            Kind::Bench => {
                let k = (done + 1).min(total);
                format!("bench: measurement {k} of {total} ({}), {took} elapsed", self.label)
            }
        }
    }
}

impl Drop for Progress {
    /// Work that ends without [`Progress::finish`] (an error) leaves no bar.
    fn drop(&mut self) {
        if let Out::Bar(b) = &self.out {
            b.finish_and_clear();
        }
    }
}

/// The bar of `kind`, on stderr.
fn bar(kind: Kind, total: u64) -> indicatif::ProgressBar {
    let template = match kind {
        Kind::Sweep => "{elapsed_precise} [{bar:30}] {pos}/{len} runs ({percent} %), ETA {eta}",
        Kind::Run { .. } => "{elapsed_precise} [{bar:30}] step {pos}/{len} ({percent} %)",
        Kind::Bench => "{elapsed_precise} [{bar:30}] {msg}",
    };
    let b = indicatif::ProgressBar::new(total);
    b.set_style(indicatif::ProgressStyle::with_template(template).expect("a valid template").progress_chars("=> "));
    if kind != Kind::Sweep {
        // Its clock runs while a step or a measurement takes its time.
        b.enable_steady_tick(BAR_TICK);
    }
    b
}

/// "4.2 s", "3 min 5 s", "2 h 10 min".
pub fn duration(d: Duration) -> String {
    let s = d.as_secs_f64();
    if s < 60.0 {
        format!("{s:.1} s")
    } else if s < 3600.0 {
        format!("{} min {} s", (s / 60.0) as u64, (s % 60.0) as u64)
    } else {
        format!("{} h {} min", (s / 3600.0) as u64, ((s % 3600.0) / 60.0) as u64)
    }
}

/// The benchmark's progress, shown by a thread of its own as well (a
/// measurement can take minutes and says nothing meanwhile): it prints a
/// due line at most [`BAR_TICK`] late.
pub struct Ticking {
    progress: std::sync::Arc<std::sync::Mutex<Progress>>,
    stop: std::sync::mpsc::Sender<()>,
    thread: std::thread::JoinHandle<()>,
}

impl Ticking {
    pub fn new(progress: Progress) -> Ticking {
        let progress = std::sync::Arc::new(std::sync::Mutex::new(progress));
        let (stop, stopped) = std::sync::mpsc::channel::<()>();
        let shared = progress.clone();
        let thread = std::thread::spawn(move || {
            while let Err(std::sync::mpsc::RecvTimeoutError::Timeout) = stopped.recv_timeout(BAR_TICK) {
                shared.lock().unwrap_or_else(|e| e.into_inner()).tick();
            }
        });
        Ticking { progress, stop, thread }
    }

    /// Measurement `index` (from 0) begins, named `label`.
    pub fn begin(&self, index: u64, label: &str) {
        self.progress.lock().unwrap_or_else(|e| e.into_inner()).begin(index, label);
    }

    /// All `done` measurements are done.
    pub fn finish(self, done: u64) {
        let _ = self.stop.send(());
        let _ = self.thread.join();
        if let Ok(p) = std::sync::Arc::try_unwrap(self.progress) {
            p.into_inner().unwrap_or_else(|e| e.into_inner()).finish(done);
        }
    }
}

/// Where a fleet's step is read from.
enum StepSource {
    /// The world state the arena publishes after every step: a subscriber
    /// of one sample (a new state replaces the unread one, as every
    /// service of a fleet overflows safely: the arena never waits for it).
    World(channels::Subscriber<WorldState>),
    /// The monitor's status (the last step recorded), which the monitor
    /// publishes anyway and the step loop never sees.
    Monitor(channels::Subscriber<MonitorStatus>),
}

/// A `fleet run`'s progress: the step its fleet is at, of the timeout.
///
/// A real-time run (`--rate`) reads the world state, at most once per
/// round of the launcher's watch and only when the progress wants news (a
/// line every [`LINE_INTERVAL`], a bar's redraw): at a fixed rate one
/// subscriber more costs the arena nothing it would miss. A lockstep run
/// shows a bar on a terminal only, and only when recorded: it reads the
/// monitor's status, so its step loop does not gain a subscriber. When no
/// progress is shown nothing is opened.
pub struct RunProgress {
    progress: Progress,
    source: StepSource,
}

impl RunProgress {
    /// The progress of fleet `fleet`'s run of `setup`, opened before its
    /// arena starts (so that the arena connects to it before its first
    /// step); `None` when none is shown: not `show`, or a lockstep run
    /// without a terminal or without a monitor.
    pub fn open(
        node: &Node<Ipc>,
        fleet: &str,
        setup: &Setup,
        rate: Option<f64>,
        recorded: bool,
        show: bool,
    ) -> anyhow::Result<Option<RunProgress>> {
        let lockstep = rate.is_none();
        if !show || (lockstep && (!recorded || !std::io::stderr().is_terminal())) {
            return Ok(None);
        }
        let source = if lockstep {
            let service = channels::monitor_status(node, fleet)?;
            StepSource::Monitor(service.subscriber_builder().buffer_size(1).create().map_err(port("status"))?)
        } else {
            let service = channels::world(node, fleet)?;
            StepSource::World(service.subscriber_builder().buffer_size(1).create().map_err(port("world"))?)
        };
        let progress = Progress::new(Kind::Run { rate }, setup.config.max_steps as u64, true);
        Ok(Some(RunProgress { progress, source }))
    }

    /// One round of the launcher's watch: the latest step, if the progress
    /// wants it, and a line if one is due.
    pub fn poll(&mut self) {
        if !self.progress.wants_news() {
            return;
        }
        let step = match &self.source {
            StepSource::World(s) => latest(s, |w| Some(w.step)),
            StepSource::Monitor(s) => latest(s, |m| (m.recorded != MonitorStatus::NOTHING).then_some(m.recorded)),
        };
        match step {
            Some(step) => self.progress.set(step as u64),
            None => self.progress.tick(),
        }
    }

    /// The run is over after `steps` steps (`None`: it failed; the bar is
    /// cleared, no line).
    pub fn finish(self, steps: Option<u32>) {
        match steps {
            Some(steps) => self.progress.finish(steps as u64),
            None => drop(self.progress),
        }
    }
}

/// The newest sample `sub` holds, read through `step`; a failed receive
/// is no news.
fn latest<T: std::fmt::Debug + iceoryx2::prelude::ZeroCopySend>(
    sub: &channels::Subscriber<T>,
    step: impl Fn(&T) -> Option<u32>,
) -> Option<u32> {
    let mut found = None;
    while let Ok(Some(sample)) = sub.receive() {
        found = step(sample.payload()).or(found);
    }
    found
}

fn port<E: std::fmt::Debug>(what: &'static str) -> impl FnOnce(E) -> anyhow::Error {
    move |e| anyhow::anyhow!("cannot open the launcher's progress subscriber ({what}): {e:?}")
}

#[cfg(test)]
mod tests {
    use super::*;
    use std::sync::{Arc, Mutex};

    /// A sink the test reads back.
    #[derive(Clone, Default)]
    struct Captured(Arc<Mutex<Vec<u8>>>);

    impl Write for Captured {
        fn write(&mut self, b: &[u8]) -> std::io::Result<usize> {
            self.0.lock().unwrap().extend_from_slice(b);
            Ok(b.len())
        }
        fn flush(&mut self) -> std::io::Result<()> {
            Ok(())
        }
    }

    impl Captured {
        fn lines(&self) -> Vec<String> {
            String::from_utf8(self.0.lock().unwrap().clone()).unwrap().lines().map(str::to_string).collect()
        }
    }

    #[test]
    fn a_sweep_prints_a_line_per_five_percent_ending_at_100() {
        let sink = Captured::default();
        let mut p = Progress::lines(Kind::Sweep, 40, Box::new(sink.clone()));
        for done in 1..=40 {
            p.set(done);
        }
        p.finish(40);
        let lines = sink.lines();
        let pcts: Vec<u64> = lines.iter().map(|l| l.split_whitespace().nth(1).unwrap().parse().unwrap()).collect();
        assert_eq!(pcts, (1..=20).map(|k| k * 5).collect::<Vec<_>>(), "{lines:?}");
        assert!(lines[0].starts_with("sweep: 5 % (2/40 runs), ") && lines[0].contains(" left"), "{lines:?}");
        assert!(lines[19].starts_with("sweep: 100 % (40/40 runs), ") && !lines[19].contains("left"));
    }

    #[test]
    fn a_small_sweep_prints_a_line_per_run_and_an_empty_one_none() {
        let sink = Captured::default();
        let mut p = Progress::lines(Kind::Sweep, 3, Box::new(sink.clone()));
        for done in 1..=3 {
            p.set(done);
        }
        p.finish(3);
        let starts: Vec<String> = sink.lines().iter().map(|l| l[..l.find('(').unwrap()].to_string()).collect();
        assert_eq!(starts, ["sweep: 33 % ", "sweep: 66 % ", "sweep: 100 % "]);
        let empty = Captured::default();
        Progress::lines(Kind::Sweep, 0, Box::new(empty.clone())).finish(0);
        assert!(empty.lines().is_empty());
    }

    #[test]
    fn a_run_ends_with_the_step_it_ended_at() {
        let sink = Captured::default();
        let mut p = Progress::lines(Kind::Run { rate: Some(50.0) }, 8000, Box::new(sink.clone()));
        p.set(100);
        // Within the first interval no line is due.
        assert!(sink.lines().is_empty());
        assert!(!p.wants_news());
        p.finish(425);
        let lines = sink.lines();
        assert_eq!(lines.len(), 1);
        assert!(lines[0].starts_with("run: ended at step 425 of 8000 (5 %), "), "{lines:?}");
    }

    #[test]
    fn lines_say_the_step_and_the_measurement() {
        let mut p = Progress::lines(Kind::Run { rate: Some(50.0) }, 1000, Box::new(std::io::sink()));
        p.set(250);
        assert!(p.line(false).starts_with("run: step 250 of 1000 (25 %), "), "{}", p.line(false));
        assert!(p.line(false).ends_with(", at most 15.0 s left"), "{}", p.line(false));
        let mut b = Progress::lines(Kind::Bench, 26, Box::new(std::io::sink()));
        b.begin(2, "lockstep, 16 robots, event wait, pinned");
        let line = b.line(false);
        assert!(line.starts_with("bench: measurement 3 of 26 (lockstep, 16 robots, event wait, pinned), "), "{line}");
        assert!(b.line(true).starts_with("bench: 2 of 26 measurements done, "));
    }

    #[test]
    fn hidden_progress_says_nothing_and_wants_no_news() {
        let mut p = Progress::new(Kind::Run { rate: Some(10.0) }, 100, false);
        assert!(!p.shown() && !p.wants_news());
        p.set(50);
        p.finish(100);
    }

    #[test]
    fn durations_read_as_a_person_says_them() {
        assert_eq!(duration(Duration::from_millis(4200)), "4.2 s");
        assert_eq!(duration(Duration::from_secs(185)), "3 min 5 s");
        assert_eq!(duration(Duration::from_secs(7800)), "2 h 10 min");
    }
}
