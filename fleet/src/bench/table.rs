//! The benchmark's figures as the tables `fleet bench` prints.

use super::args::BenchArgs;
use super::figures::*;

fn yes_no(b: bool) -> &'static str {
    if b { "yes" } else { "no" }
}

/// A ratio as `2.41x`, or `-` when there is none.
fn times(r: Option<f64>) -> String {
    r.map_or("-".to_string(), |r| format!("{r:.2}x"))
}

/// Every measured part as its table, in the suite's order.
pub fn text(args: &BenchArgs, f: &Figures) -> String {
    let parts = [
        (!f.in_process.is_empty()).then(|| in_process(args, &f.in_process)),
        (!f.recording.is_empty()).then(|| recording(args, &f.recording)),
        (!f.floor.is_empty()).then(|| floor(args, &f.floor)),
        (!f.lockstep.is_empty()).then(|| lockstep(args, &f.lockstep)),
        (!f.sockets.is_empty()).then(|| sockets(args, &f.sockets)),
        f.sweep.as_ref().map(|b| sweep(args, b)),
    ];
    let text: Vec<String> = parts.into_iter().flatten().collect();
    text.join("\n").trim().to_string()
}

fn in_process(args: &BenchArgs, figures: &[InProcessFigure]) -> String {
    let mut text = format!(
        "in-process, one core: {} robots, work {}, {} scenarios per cell, fastest of {}; built-in controller, then behaviours/TASK.toml\n",
        args.robots, args.work, args.runs, args.repeat
    );
    text += &format!(
        "{:8} {:5} {:>12} {:>9} {:>16} {:>16} {:>7}\n",
        "task", "comm", "robot-steps", "seconds", "robot-steps/s", "file steps/s", "cost"
    );
    for f in figures {
        text += &format!(
            "{:8} {:5} {:>12} {:>9.3} {:>16.0} {:>16.0} {:>6.1}%\n",
            f.task,
            f.comm,
            f.robot_steps,
            f.seconds,
            f.robot_steps_per_second,
            f.behaviour_robot_steps_per_second,
            f.behaviour_cost_pct
        );
    }
    text
}

fn recording(args: &BenchArgs, figures: &[RecordingFigure]) -> String {
    let mut text = format!(
        "recording ({}), lockstep fleets (forage, goal, work 7), median of {} off / baseline / recorded / live view / watched:\n",
        args.fleet_compression,
        fleet_core::text::count(args.fleet_pairs as u64, "round")
    );
    text += &format!(
        "{:>6} {:>9} {:>6} {:>12} {:>12} {:>7} {:>9} {:>12} {:>7} {:>9} {:>9} {:>12} {:>7} {:>12} {:>7} {:>9}\n",
        "robots",
        "placement",
        "steps",
        "off steps/s",
        "base st/s",
        "cost",
        "base MB",
        "on steps/s",
        "cost",
        "messages",
        "MB",
        "live steps/s",
        "+live",
        "watched st/s",
        "+watch",
        "received"
    );
    for f in figures {
        text += &format!(
            "{:>6} {:>9} {:>6} {:>12.0} {:>12.0} {:>6.1}% {:>9.2} {:>12.0} {:>6.1}% {:>9} {:>9.2} {:>12.0} {:>6.1}% {:>12.0} {:>6.1}% {:>9}\n",
            f.robots,
            if f.pinned { "pinned" } else { "unpinned" },
            f.steps,
            f.off_steps_per_second,
            f.baseline_steps_per_second,
            100.0 * f.baseline_cost,
            f.baseline_bytes as f64 / 1e6,
            f.on_steps_per_second,
            100.0 * f.cost,
            f.messages,
            f.bytes as f64 / 1e6,
            f.live_steps_per_second,
            100.0 * f.live_cost,
            f.watched_steps_per_second,
            100.0 * f.watched_cost,
            f.watched_messages
        );
    }
    for f in figures.iter().filter(|f| !f.encodings.is_empty()) {
        text += &format!(
            "bulk channels' encodings, {} robots (an in-process run's messages):\n{:>10} {:>8} {:>9} {:>9} {:>9} {:>9} {:>9} {:>9}\n",
            f.robots, "channel", "messages", "json ns", "pb ns", "json KB", "pb KB", "json zKB", "pb zKB"
        );
        for e in &f.encodings {
            text += &format!(
                "{:>10} {:>8} {:>9.0} {:>9.0} {:>9.1} {:>9.1} {:>9.1} {:>9.1}\n",
                e.channel,
                e.messages,
                e.json_ns_per_message,
                e.protobuf_ns_per_message,
                e.json_bytes as f64 / 1e3,
                e.protobuf_bytes as f64 / 1e3,
                e.json_zstd_bytes as f64 / 1e3,
                e.protobuf_zstd_bytes as f64 / 1e3
            );
        }
    }
    text +=
        "(base: recorded with --record-perception, as before the slices were left out; on: recorded as by default)\n";
    text += "(+live, +watch: what serving the live view, without a client and with one subscribed to every channel, adds beside recording alone)\n";
    text
}

fn floor(args: &BenchArgs, figures: &[FloorFigure]) -> String {
    let mut text = format!(
        "floor: a raw round trip between two processes on two CPUs (iceoryx2 polling and with events; a Unix stream socket polling and blocking; a futex), {} round trips (us):\n",
        args.floor_count
    );
    text += &format!("{:>11} {:>9} {:>9} {:>9} {:>9}\n", "mode", "p50", "p90", "p99", "max");
    for f in figures {
        let q = &f.round_trip;
        text +=
            &format!("{:>11} {:>9.1} {:>9.1} {:>9.1} {:>9.1}\n", f.mode.name(), q.p50_us, q.p90_us, q.p99_us, q.max_us);
    }
    text
}

fn lockstep(args: &BenchArgs, figures: &[LockstepFigure]) -> String {
    let mut text =
        format!("lockstep step time, profiled fleets (forage, goal, work 7, {} steps), us:\n", args.lockstep_steps);
    text += &format!(
        "{:>6} {:>9} {:>6} {:>9} {:>9} {:>11} {:>10} {:>9}\n",
        "robots", "wait", "pinned", "p50", "p99", "steps/s", "procs/core", "vs floor"
    );
    for f in figures {
        let r = &f.run;
        text += &format!(
            "{:>6} {:>9} {:>6} {:>9.1} {:>9.1} {:>11.0} {:>10.1} {:>9}\n",
            r.robots,
            f.wait,
            yes_no(f.pinned),
            r.step.p50_us,
            r.step.p99_us,
            r.steps_per_second,
            f.processes_per_core,
            times(f.vs_floor)
        );
    }
    text
}

fn sockets(args: &BenchArgs, figures: &[SocketsFigure]) -> String {
    let mut text = format!(
        "iceoryx2 vs Unix sockets + postcard, lockstep (forage, no communication, work 7, {} steps), us:\n",
        args.lockstep_steps
    );
    text += &format!(
        "{:>6} {:>6} {:>11} {:>10} {:>10} {:>10} {:>10} {:>9} {:>10} {:>10}\n",
        "robots",
        "pinned",
        "slice bytes",
        "iox2 p50",
        "iox2 p99",
        "uds p50",
        "uds p99",
        "uds/iox2",
        "iox2/floor",
        "uds/floor"
    );
    for f in figures {
        text += &format!(
            "{:>6} {:>6} {:>11.0} {:>10.1} {:>10.1} {:>10.1} {:>10.1} {:>8.2}x {:>10} {:>10}\n",
            f.sockets.run.robots,
            yes_no(f.iceoryx2.pinned),
            f.sockets.slice_bytes,
            f.iceoryx2.run.step.p50_us,
            f.iceoryx2.run.step.p99_us,
            f.sockets.run.step.p50_us,
            f.sockets.run.step.p99_us,
            f.ratio,
            times(f.iceoryx2_vs_floor),
            times(f.sockets_vs_floor)
        );
    }
    text
}

fn sweep(args: &BenchArgs, b: &SweepBench) -> String {
    let mut text = format!("sweep --preset {}, in-process, whole grid:\n", args.sweep_preset);
    text += &format!("{:>5} {:>7} {:>14} {:>9} {:>16}\n", "jobs", "runs", "robot-steps", "seconds", "robot-steps/s");
    for f in [&b.one, &b.all] {
        text += &format!(
            "{:>5} {:>7} {:>14} {:>9.2} {:>16.0}\n",
            f.jobs, f.runs, f.robot_steps, f.seconds, f.robot_steps_per_second
        );
    }
    text += &format!(
        "parallel efficiency {:.2} (time on 1 core / ({} x time on {}))\n",
        b.parallel_efficiency, b.all.jobs, b.all.jobs
    );
    text
}
