//! No heap allocation per step: a counting allocator watches this thread
//! while whole steps of the in-process runner execute.

use fleet::sim::{Setup, Sim};
use fleet_core::alloc::{Counting, ENV, TRACE_ENV, WARM_UP_STEPS, allocations};
use fleet_core::config::{CommLevel, RunConfig, Task};
use fleet_core::params::Params;

#[global_allocator]
static GLOBAL: Counting = Counting;

/// Step `sim` once (its first step may set things up), then to its end
/// or 2000 steps: the steps taken after the first, and the allocations
/// they made.
fn allocations_while_stepping(mut sim: Sim) -> (u32, u64) {
    sim.step();
    let before = allocations();
    let mut steps = 0;
    while !sim.finished() && steps < 2000 {
        sim.step();
        steps += 1;
    }
    (steps, allocations() - before)
}

#[test]
fn steps_do_not_allocate() {
    for task in [Task::Forage, Task::Consume, Task::Graze] {
        for comm in [CommLevel::None, CommLevel::State, CommLevel::Goal] {
            for profile in ["baseline", "drv1"] {
                let mut config = RunConfig::new(&Params::builtin(), task, comm, 5, 7, 3, 1);
                config.degradation.drop_rate = 0.2;
                config.degradation.delay = 2;
                let sim = Sim::new(Setup::new(config, Params::builtin(), &[profile.to_string()]).unwrap()).unwrap();
                let (steps, during) = allocations_while_stepping(sim);
                assert!(steps > 10, "{task}/{comm}/{profile}: only {steps} steps");
                assert_eq!(during, 0, "{task}/{comm}/{profile}: {during} allocations in {steps} steps");
            }
        }
    }
}

/// The readings of the specification moved off their baseline (squares of
/// 4 x 4 cells, the follower's bit 1, spheres from the surface) allocate
/// nothing either: a window's squares are worked out on the stack.
#[test]
fn steps_with_the_readings_moved_do_not_allocate() {
    let mut params = Params::builtin();
    params.task.graze_area_cells.value = 4;
    params.task.follower_state_bit.value = 1;
    params.schema.obstacle_sphere_from.value = "surface".into();
    for task in [Task::Forage, Task::Graze] {
        for profile in ["baseline", "drv1"] {
            let config = RunConfig::new(&params, task, CommLevel::State, 5, 7, 3, 1);
            let sim = Sim::new(Setup::new(config, params.clone(), &[profile.to_string()]).unwrap()).unwrap();
            let (steps, during) = allocations_while_stepping(sim);
            assert!(steps > 10, "{task}/{profile}: only {steps} steps");
            assert_eq!(during, 0, "{task}/{profile}: {during} allocations in {steps} steps");
        }
    }
}

#[test]
fn the_counter_counts() {
    let before = allocations();
    let v: Vec<u64> = std::hint::black_box(Vec::with_capacity(10));
    drop(v);
    assert!(allocations() > before);
}

/// In real fleet processes, recorded, profiled, in both wait modes, the
/// arena's and the agents' step loops make no heap allocation at all, fleet's
/// or iceoryx2's (whose per-sample bookkeeping the fleet's service variant
/// recycles). The loops report their counts, and the stacks of any
/// allocation, through `fleet_core::alloc`; a failure shows the stacks.
#[test]
fn the_fleet_step_loops_do_not_allocate() {
    use crate::harness::{assert_clean, exclusive, fleet_id, start_with_env};
    let _alone = exclusive();
    const STEPS: u32 = 200;
    let steps = STEPS.to_string();
    // The graze fleet's robots carry depth cameras: their images are
    // rendered and read in place, with no allocation either.
    for (task, wait, profile) in [("consume", "event", "baseline"), ("graze", "spin:20", "depth64")] {
        let id = fleet_id(&format!("alloc-{task}"));
        let record = std::env::temp_dir().join(format!("fleet-alloc-{}-{task}.mcap", std::process::id()));
        let args = [
            "run",
            "--fleet-id",
            &id,
            "--task",
            task,
            "--comm",
            "goal",
            "--robots",
            "2",
            "--work",
            "3",
            "--latency",
            "--max-steps",
            &steps,
            // No deadline is missed on a loaded machine: the liveness check
            // after a missed deadline is no step of the loop.
            "--deadline-ms",
            "120000",
            "--wait",
            wait,
            "--profile",
            profile,
            "--record",
            record.to_str().unwrap(),
        ];
        let traces = std::env::temp_dir().join(format!("fleet-alloc-{}-{task}", std::process::id()));
        std::fs::create_dir_all(&traces).unwrap();
        let env = [(ENV, "1"), (TRACE_ENV, traces.to_str().unwrap())];
        let r = start_with_env(&args, &env, std::time::Duration::from_secs(240)).wait();
        let _ = std::fs::remove_file(&record);
        let mut text = String::new();
        let mut files = 0;
        for e in std::fs::read_dir(&traces).unwrap().flatten() {
            text += &std::fs::read_to_string(e.path()).unwrap();
            files += 1;
        }
        std::fs::remove_dir_all(&traces).unwrap();
        r.ok();
        assert_clean(&id);
        let reports: Vec<&str> = r.stderr.lines().filter(|l| l.contains(" allocations in ")).collect();
        assert_eq!(reports.len(), 3, "the arena and two agents report: {}", r.stderr);
        assert_eq!(files, 3, "a trace per process");
        for l in &reports {
            // `WHO: N allocations in M steps (K before)`
            let words: Vec<&str> = l.rsplit(": ").next().unwrap().split_whitespace().collect();
            let number = |k: usize| words[k].trim_start_matches('(').parse::<u64>().unwrap_or_else(|_| panic!("{l}"));
            assert_eq!(number(3), (STEPS - WARM_UP_STEPS) as u64, "{l}");
            assert!(number(5) > 0, "start-up allocated nothing: is the allocator counting? {l}");
            assert_eq!(number(0), 0, "{task}/{wait}: {l}; their stacks:\n{text}");
        }
    }
}

/// The recorder's encoding of the bulk channels (`/world`, `/commands`,
/// `/radio`, protobuf) reuses its messages and buffers: once they have grown
/// to a run's messages (a first pass over them), encoding those messages
/// again allocates nothing. (The monitor process is not among the step
/// loops counted above: its MCAP writer grows its chunk and indexes.)
#[test]
fn encoding_the_bulk_channels_does_not_allocate() {
    use fleet_core::wire::{Command, RadioMsg, WorldState};
    use fleet_monitor::recorder::{Encoding, Encodings};
    #[derive(Default)]
    struct Radio(Vec<RadioMsg>);
    impl fleet::sim::StepObserver for Radio {
        fn radio(&mut self, m: &RadioMsg) {
            self.0.push(*m);
        }
    }
    let params = Params::builtin();
    let mut config = RunConfig::new(&params, Task::Forage, CommLevel::Goal, 6, 5, 3, 0);
    config.max_steps = 400;
    let mut sim = Sim::new(Setup::new(config, params, &[]).unwrap()).unwrap();
    let (mut worlds, mut commands, mut radio): (Vec<WorldState>, Vec<Command>, Radio) = Default::default();
    let mut state = Box::new(WorldState::EMPTY);
    while !sim.finished() {
        let step = sim.step_observed(&mut radio).step;
        commands.extend(sim.commands().iter().filter(|c| c.step == step));
        sim.world().fill_state(&mut state);
        worlds.push(*state);
    }
    assert!(worlds.len() > 100 && !radio.0.is_empty(), "{} steps, {} radio messages", worlds.len(), radio.0.len());
    let fates: Vec<u32> = (0..6).collect();
    let mut enc = Encodings::default();
    let all = |enc: &mut Encodings| {
        let mut bytes = 0;
        for (w, m) in worlds.iter().zip(radio.0.iter().cycle()) {
            bytes += enc.world(Encoding::Protobuf, w).len();
            let k = m.sender as usize;
            bytes += enc
                .radio(Encoding::Protobuf, m, Some(m.step + 1), [&fates[..k], &fates[k..k + 1], &fates[k + 1..]])
                .len();
        }
        for c in &commands {
            bytes += enc.command(Encoding::Protobuf, c).len();
        }
        bytes
    };
    let first = all(&mut enc);
    let before = allocations();
    let again = all(&mut enc);
    let during = allocations() - before;
    assert_eq!(again, first, "the same messages, the same bytes");
    assert_eq!(during, 0, "{during} allocations encoding {} steps again", worlds.len());
}
