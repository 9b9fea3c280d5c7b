//! The fault bookkeeping of a run: which planned kills and rejoins are due,
//! which incarnation of its agent each robot runs, and the fault records of
//! the result. The in-process runner and the arena process both keep it
//! here, so that both mark the same robots failed at the same steps and
//! report the same faults. Each fault it takes is given back as a typed
//! [`Fault`] (step, robot, incarnation, who asked): what the arena
//! publishes, the in-process runner shows its recorder, and a recording
//! holds. It owns no transport and no clock: how a kill is carried out (at
//! once in-process; by the launcher, confirmed, across processes) and how a
//! restarted agent is noticed is the runner's.

use crate::world::World;
use fleet_core::config::{FaultPlan, Kill};
use fleet_core::fault::{Fault, FaultKind, Source};
use fleet_core::result::{FaultRecord, REJOINED};
use fleet_core::wire::FailReason;

/// A run's faults so far, and its plan of faults to come.
#[derive(Clone, Debug)]
pub struct Faults {
    plan: FaultPlan,
    /// Per robot: its agent's incarnation (restarts so far, or the latest
    /// a restarted agent announced).
    incarnation: Vec<u32>,
    records: Vec<FaultRecord>,
    /// The kills asked from the live view ([`Faults::add_kill`]).
    live: Vec<Kill>,
}

impl Faults {
    /// No faults yet in a fleet of `robots`, `plan` to come.
    pub fn new(plan: &FaultPlan, robots: usize) -> Faults {
        Faults {
            plan: plan.clone(),
            incarnation: vec![0; robots],
            // Every planned kill, and its rejoin: no allocation while stepping.
            records: Vec::with_capacity(2 * plan.kills.len()),
            live: Vec::new(),
        }
    }

    /// Are any faults planned?
    pub fn planned(&self) -> bool {
        !self.plan.kills.is_empty() || !self.plan.late.is_empty()
    }

    /// Does robot `robot` keep its previous command in step `t` (a
    /// real-time run's late command, replayed)?
    pub fn held(&self, robot: usize, t: u32) -> bool {
        self.plan.late_at(robot, t)
    }

    /// The `n`th (from 0) planned kill carried out at the start of step `t`
    /// ([`FaultPlan::kills_at`]). By index, so that a runner can act between
    /// two kills (and mark them here) without holding a borrow of the plan.
    pub fn kill_due(&self, t: u32, n: usize) -> Option<Kill> {
        self.plan.kills_at(t).nth(n).copied()
    }

    /// The `n`th (from 0) robot whose restarted agent rejoins at the start
    /// of step `t` ([`FaultPlan::rejoins_at`]).
    pub fn rejoin_due(&self, t: u32, n: usize) -> Option<usize> {
        self.plan.rejoins_at(t).nth(n)
    }

    /// Plan kill `k` too (one asked from the live view, for the step about
    /// to start): it is carried out, recorded and followed by a restart
    /// exactly as a kill planned from the start.
    pub fn add_kill(&mut self, k: Kill) {
        let at = self.plan.kills.partition_point(|e| (e.step, e.robot) <= (k.step, k.robot));
        self.plan.kills.insert(at, k);
        self.live.push(k);
    }

    /// The kill `k` as it is asked, before it is carried out: of the
    /// robot's current agent, planned or asked from the live view.
    pub fn kill_asked(&self, k: &Kill) -> Fault {
        let source = if self.live.contains(k) { Source::Live } else { Source::Planned };
        let kind = FaultKind::Kill { robot: k.robot as u32, incarnation: self.incarnation[k.robot] };
        Fault { step: k.step, source, kind }
    }

    /// A restart of robot `robot`'s agent asked from the live view before step `t`.
    pub fn restart_asked(&self, robot: usize, t: u32) -> Fault {
        let kind = FaultKind::Restart { robot: robot as u32, incarnation: self.incarnation[robot] };
        Fault { step: t, source: Source::Live, kind }
    }

    /// Robot `robot`'s command for step `t` came late (a real-time run's).
    pub fn late(&self, robot: usize, t: u32) -> Fault {
        let kind = FaultKind::Late { robot: robot as u32, incarnation: self.incarnation[robot] };
        Fault { step: t, source: Source::Arena, kind }
    }

    /// Is `robot` down from a planned kill and due to come back after step `t`?
    pub fn awaiting_rejoin(&self, robot: usize, t: u32) -> bool {
        self.plan.awaiting_rejoin(robot, t)
    }

    /// The incarnation robot `robot`'s agent runs.
    pub fn incarnation(&self, robot: usize) -> u32 {
        self.incarnation[robot]
    }

    /// Every fault so far, in the order they happened.
    pub fn records(&self) -> &[FaultRecord] {
        &self.records
    }

    /// Carry out planned kill `k` in `world` at the start of step `t`: it
    /// is recorded as killed at its planned step even if the robot was down
    /// already (it died on its own). The robot's failure, if it was up and
    /// fails now.
    pub fn kill(&mut self, world: &mut World, k: &Kill, t: u32) -> Option<Fault> {
        self.records.push(FaultRecord { robot: k.robot, step: k.step, event: FailReason::Killed.name().into() });
        let up = !world.robots()[k.robot].failed;
        world.fail_robot(k.robot);
        let source = self.kill_asked(k).source;
        up.then(|| self.failure(k.robot, t, FailReason::Killed, source))
    }

    fn failure(&self, robot: usize, step: u32, cause: FailReason, source: Source) -> Fault {
        let kind = FaultKind::Failed { robot: robot as u32, incarnation: self.incarnation[robot], cause };
        Fault { step, source, kind }
    }

    /// Mark robot `robot` failed from `step` on for `reason` (found by the
    /// arena), unless it is down already. The failure, if it fails now.
    pub fn fail(&mut self, world: &mut World, robot: usize, step: u32, reason: FailReason) -> Option<Fault> {
        if world.robots()[robot].failed {
            return None;
        }
        world.fail_robot(robot);
        self.records.push(FaultRecord { robot, step, event: reason.name().into() });
        Some(self.failure(robot, step, reason, Source::Arena))
    }

    /// Bring robot `robot` back at `step`, its agent running `incarnation`
    /// (restarted as `source` asked: the plan, the live view, or by the
    /// launcher after the agent died or hung).
    pub fn rejoin(&mut self, world: &mut World, robot: usize, step: u32, incarnation: u32, source: Source) -> Fault {
        world.restore_robot(robot);
        self.incarnation[robot] = incarnation;
        self.records.push(FaultRecord { robot, step, event: REJOINED.into() });
        Fault { step, source, kind: FaultKind::Rejoined { robot: robot as u32, incarnation } }
    }

    /// The incarnation in which robot `robot`'s agent came back unplanned
    /// (a crashed or hung agent the launcher restarted), if it did: the
    /// robot is down, not waiting for a planned rejoin after step `t`, and
    /// `announced` (the latest incarnation its agent announced) is newer
    /// than the one it runs.
    pub fn came_back(&self, world: &World, robot: usize, t: u32, announced: Option<u32>) -> Option<u32> {
        announced.filter(|&k| {
            k > self.incarnation[robot] && world.robots()[robot].failed && !self.plan.awaiting_rejoin(robot, t)
        })
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::outcome::scenario_spec;
    use crate::scenario::Scenario;
    use fleet_core::config::{CommLevel, RunConfig, Setup, Task};
    use fleet_core::params::Params;

    fn world_and_faults() -> (World, Faults) {
        let mut c = RunConfig::new(&Params::builtin(), Task::Forage, CommLevel::None, 2, 1, 1, 0);
        c.faults.kills = vec![Kill { robot: 0, step: 0 }, Kill { robot: 1, step: 1 }, Kill { robot: 1, step: 20 }];
        c.faults.restart = true;
        c.faults.restart_delay = 10;
        let setup = Setup::new(c, Params::builtin(), &[]).unwrap();
        let scenario = Scenario::generate(scenario_spec(&setup), &setup.params).unwrap();
        let world = World::new(&scenario, setup.profiles.clone(), &setup.params).unwrap();
        (world, Faults::new(&setup.config.faults, 2))
    }

    #[test]
    fn kills_and_rejoins_come_due_in_order() {
        let (_, faults) = world_and_faults();
        // A start-up kill (step 0) takes effect at step 1, beside step 1's.
        assert_eq!(
            (faults.kill_due(1, 0), faults.kill_due(1, 1)),
            (Some(Kill { robot: 0, step: 0 }), Some(Kill { robot: 1, step: 1 }))
        );
        assert_eq!(faults.kill_due(1, 2), None);
        assert_eq!((faults.rejoin_due(11, 0), faults.rejoin_due(11, 1)), (Some(0), Some(1)));
        assert_eq!((faults.rejoin_due(10, 0), faults.rejoin_due(11, 2)), (None, None));
        assert!(faults.planned());
    }

    #[test]
    fn a_kill_is_recorded_even_when_the_robot_is_down_and_a_failure_only_when_it_is_up() {
        let (mut world, mut faults) = world_and_faults();
        let (robot, incarnation) = (1, 0);
        let died = Fault {
            step: 1,
            source: Source::Arena,
            kind: FaultKind::Failed { robot, incarnation, cause: FailReason::Died },
        };
        assert_eq!(faults.fail(&mut world, 1, 1, FailReason::Died), Some(died));
        assert_eq!(faults.fail(&mut world, 1, 2, FailReason::Hung), None, "down already");
        let kill = Kill { robot: 1, step: 1 };
        let asked = Fault { step: 1, source: Source::Planned, kind: FaultKind::Kill { robot, incarnation } };
        assert_eq!(faults.kill_asked(&kill), asked);
        assert_eq!(faults.kill(&mut world, &kill, 1), None, "down already, killed all the same");
        let kind = FaultKind::Failed { robot: 0, incarnation, cause: FailReason::Killed };
        let killed = Fault { step: 1, source: Source::Planned, kind };
        assert_eq!(
            faults.kill(&mut world, &Kill { robot: 0, step: 0 }, 1),
            Some(killed),
            "at the step it takes effect"
        );
        let events: Vec<_> = faults.records().iter().map(|f| (f.robot, f.step, f.event.as_str())).collect();
        assert_eq!(events, vec![(1, 1, "died"), (1, 1, "killed"), (0, 0, "killed")]);
        assert!(world.all_failed());

        // Robot 1 waits for its planned rejoin at step 11: an agent that
        // announces itself earlier does not bring it back.
        assert_eq!(faults.came_back(&world, 1, 5, Some(1)), None);
        assert_eq!(faults.came_back(&world, 1, 11, Some(1)), Some(1));
        let back = faults.rejoin(&mut world, 1, 11, 1, Source::Planned);
        let incarnation = 1;
        assert_eq!(back, Fault { step: 11, source: Source::Planned, kind: FaultKind::Rejoined { robot, incarnation } });
        assert_eq!((faults.incarnation(1), faults.records().last().unwrap().event.as_str()), (1, REJOINED));
        assert_eq!(
            faults.late(1, 12),
            Fault { step: 12, source: Source::Arena, kind: FaultKind::Late { robot, incarnation } }
        );
        assert!(!world.robots()[1].failed);
        assert_eq!(faults.came_back(&world, 1, 12, Some(2)), None, "it is up");
        // A kill asked from the live view says so, and so does its failure.
        let live = Kill { robot: 1, step: 14 };
        faults.add_kill(live);
        assert_eq!(
            faults.kill_asked(&live),
            Fault { step: 14, source: Source::Live, kind: FaultKind::Kill { robot, incarnation } }
        );
        assert_eq!(faults.kill(&mut world, &live, 14).map(|f| f.source), Some(Source::Live));
    }
}
