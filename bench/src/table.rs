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
        (!f.sockets.is_empty()).then(|| sockets(args, &f.sockets, &f.scaling)),
        (!f.payload.is_empty()).then(|| payload(&f.payload)),
        (!f.depth_fleet.is_empty()).then(|| depth_fleet(args, &f.depth_fleet)),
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
        "{:>6} {:>9} {:>6} {:>9} {:>9} {:>11} {:>10} {:>9} {:>10}\n",
        "robots", "wait", "pinned", "p50", "p99", "steps/s", "procs/core", "vs floor", "wakes/step"
    );
    for f in figures {
        let r = &f.run;
        text += &format!(
            "{:>6} {:>9} {:>6} {:>9.1} {:>9.1} {:>11.0} {:>10.1} {:>9} {:>10.2}\n",
            r.robots,
            f.wait,
            yes_no(f.pinned),
            r.step.p50_us,
            r.step.p99_us,
            r.steps_per_second,
            f.processes_per_core,
            times(f.vs_floor),
            f.wakeups_per_step
        );
    }
    text += "(wakes/step: times the arena waited for commands per step; its agents count their commands and only the last of a step notifies)\n";
    text
}

fn sockets(args: &BenchArgs, figures: &[SocketsFigure], scaling: &[ScalingFigure]) -> String {
    let mut text = format!(
        "iceoryx2 vs Unix sockets + postcard, lockstep (forage, no communication, work 7, {} steps), us; iox2: the agents count their commands (one wake-up a step), every: each command notifies (the baseline):\n",
        args.lockstep_steps
    );
    text += &format!(
        "{:>6} {:>6} {:>11} {:>10} {:>10} {:>10} {:>10} {:>10} {:>10} {:>9} {:>9} {:>11} {:>10} {:>10}\n",
        "robots",
        "pinned",
        "slice bytes",
        "iox2 p50",
        "iox2 p99",
        "every p50",
        "every p99",
        "uds p50",
        "uds p99",
        "uds/iox2",
        "uds/every",
        "wakes/step",
        "iox2/floor",
        "uds/floor"
    );
    for f in figures {
        text += &format!(
            "{:>6} {:>6} {:>11.0} {:>10.1} {:>10.1} {:>10.1} {:>10.1} {:>10.1} {:>10.1} {:>8.2}x {:>8.2}x {:>5.2}/{:<5.2} {:>10} {:>10}\n",
            f.sockets.run.robots,
            yes_no(f.iceoryx2.pinned),
            f.sockets.slice_bytes,
            f.iceoryx2.run.step.p50_us,
            f.iceoryx2.run.step.p99_us,
            f.iceoryx2_every.run.step.p50_us,
            f.iceoryx2_every.run.step.p99_us,
            f.sockets.run.step.p50_us,
            f.sockets.run.step.p99_us,
            f.ratio,
            f.every_ratio,
            f.iceoryx2.wakeups_per_step,
            f.iceoryx2_every.wakeups_per_step,
            times(f.iceoryx2_vs_floor),
            times(f.sockets_vs_floor)
        );
    }
    text += "(wakes/step: times the arena waited for commands per step, iox2/every)\n";
    for s in scaling {
        text += &format!(
            "{} robots over {}, p50 step, {}: iox2 {:.1}x, every {:.1}x, uds {:.1}x\n",
            s.robots,
            s.of_robots,
            if s.pinned { "pinned" } else { "unpinned" },
            s.iceoryx2,
            s.iceoryx2_every,
            s.sockets
        );
    }
    text
}

fn payload(figures: &[PayloadFigure]) -> String {
    let mut text = String::from(
        "where zero-copy pays: a payload's round trip between two processes on two CPUs, written whole, read by the peer (all: a word of every cache line; header: its first line) (us):\n",
    );
    text += &format!(
        "{:>6} {:>8} {:>6} {:>10} {:>10} {:>10} {:>10} {:>9} {:>9} {:>10} {:>10}\n",
        "bytes",
        "wait",
        "reads",
        "iox2 p50",
        "iox2 p99",
        "uds p50",
        "uds p99",
        "uds/iox2",
        "p99 x",
        "iox2/floor",
        "uds/floor"
    );
    for f in figures {
        text += &format!(
            "{:>6} {:>8} {:>6} {:>10.1} {:>10.1} {:>10.1} {:>10.1} {:>8.2}x {:>8.2}x {:>10} {:>10}\n",
            super::args::PayloadSize(f.bytes).to_string(),
            f.wait,
            f.reads.name(),
            f.iceoryx2.p50_us,
            f.iceoryx2.p99_us,
            f.socket.p50_us,
            f.socket.p99_us,
            f.ratio,
            f.ratio_p99,
            times(f.iceoryx2_vs_floor),
            times(f.socket_vs_floor)
        );
    }
    text += "(polling: iceoryx2 busy against socket-busy; blocking: iceoryx2 event against socket; floor: the 8-byte round trip of the same mode)\n";
    text
}

fn depth_fleet(args: &BenchArgs, figures: &[DepthFleetFigure]) -> String {
    let mut text = format!(
        "a fleet with 64 x 64 depth images (depth64) and without, lockstep (forage, no communication, work 7, {} steps), event wake-ups, us:\n",
        args.lockstep_steps
    );
    text += &format!(
        "{:>6} {:>9} {:>10} {:>10} {:>10} {:>10} {:>8}\n",
        "robots", "transport", "plain p50", "image p50", "image p99", "image +", "x iox2"
    );
    for f in figures {
        let rows = [
            ("iceoryx2", &f.iceoryx2.run, &f.iceoryx2_image.run, f.image_cost_iceoryx2_us, 1.0),
            ("sockets", &f.sockets.run, &f.sockets_image.run, f.image_cost_sockets_us, f.ratio),
        ];
        for (name, plain, image, cost, ratio) in rows {
            text += &format!(
                "{:>6} {:>9} {:>10.1} {:>10.1} {:>10.1} {:>10.1} {:>7.2}x\n",
                f.robots, name, plain.step.p50_us, image.step.p50_us, image.step.p99_us, cost, ratio
            );
        }
    }
    text += "(image +: what the images add to the p50 step; x iox2: the p50 step with images over iceoryx2's)\n";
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
