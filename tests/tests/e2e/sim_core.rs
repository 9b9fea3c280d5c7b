//! The in-process core through its library: invariants over many seeds.

use fleet::sim::{Setup, Sim};
use fleet_core::config::{CommLevel, RunConfig, Task};
use fleet_core::params::Params;
use proptest::prelude::*;

fn sim(task: Task, comm: CommLevel, robots: usize, work: u32, seed: u64, run: u32, profile: &str) -> Sim {
    let mut config = RunConfig::new(&Params::builtin(), task, comm, robots, work, seed, run);
    config.obstacle_coverage_pct = 25.0;
    Sim::new(Setup::new(config, Params::builtin(), &[profile.to_string()]).unwrap()).unwrap()
}

proptest! {
    #![proptest_config(ProptestConfig::with_cases(48))]
    /// Under its own controllers, no robot ever enters an obstacle or leaves
    /// the arena, for every task, communication level and profile.
    #[test]
    fn robots_never_enter_an_obstacle_or_leave_the_arena(
        seed in 0u64..1_000_000,
        task in prop_oneof![Just(Task::Forage), Just(Task::Consume), Just(Task::Graze)],
        comm in prop_oneof![Just(CommLevel::None), Just(CommLevel::State), Just(CommLevel::Goal)],
        profile in prop_oneof![Just("baseline"), Just("drv1")],
        robots in 1usize..6,
    ) {
        let mut s = sim(task, comm, robots, 4, seed, (seed % 30) as u32, profile);
        for _ in 0..400 {
            if s.finished() { break; }
            s.step();
            let w = s.world();
            for (i, r) in w.robots().iter().enumerate() {
                let p = r.position;
                prop_assert!((0.0..=64.0).contains(&p.x) && (0.0..=64.0).contains(&p.y), "robot {i} left the arena: {p}");
                prop_assert!(!w.obstacles().inside_any(p, 0.0), "robot {i} inside an obstacle at {p}, step {}", w.step_count());
            }
        }
    }
}

#[test]
fn same_seed_same_run_step_for_step() {
    let mut a = sim(Task::Forage, CommLevel::Goal, 4, 5, 77, 3, "baseline");
    let mut b = sim(Task::Forage, CommLevel::Goal, 4, 5, 77, 3, "baseline");
    while !a.finished() {
        a.step();
        b.step();
        assert_eq!(a.world().robots(), b.world().robots());
        assert_eq!(a.world().digest(), b.world().digest());
    }
    assert!(b.finished());
}

#[test]
fn communication_is_heard_and_changes_the_run() {
    // Not a guarantee for every world, but across a handful of worlds state
    // and goal communication must differ from none somewhere, or the radio
    // is not wired in.
    let differs = (0..5).any(|run| {
        let none = sim(Task::Forage, CommLevel::None, 4, 3, 5, run, "baseline").run();
        let goal = sim(Task::Forage, CommLevel::Goal, 4, 3, 5, run, "baseline").run();
        none.digest != goal.digest
    });
    assert!(differs);
}

#[test]
fn delay_and_range_change_communicating_runs_only() {
    let run = |comm, delay: u32, range: f32| {
        let mut config = RunConfig::new(&Params::builtin(), Task::Forage, comm, 4, 4, 8, 2);
        config.degradation.delay = delay;
        config.degradation.range = range;
        Sim::new(Setup::new(config, Params::builtin(), &[]).unwrap()).unwrap().run()
    };
    let none = run(CommLevel::None, 0, 100.0);
    assert_eq!(run(CommLevel::None, 5, 10.0).digest, none.digest, "no radio, nothing to degrade");
    let goal = run(CommLevel::Goal, 0, 100.0);
    assert_eq!(run(CommLevel::Goal, 0, 0.0).digest, none.digest, "range 0 hears nobody");
    assert_ne!(run(CommLevel::Goal, 3, 100.0).digest, goal.digest, "a delay changes what is heard when");
}
