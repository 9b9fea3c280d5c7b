//! `fleet replay`: a recording's run carried out again, from its setup and
//! its recorded faults, and every step's world held against the recorded one.
//!
//! This module owns what a replay reads from a recording (the setup of the
//! `/run` channel, the world states of `/world`, the faults of `/faults`),
//! the fault plan it builds from them, and the comparison. The run itself
//! is [`crate::sim`]'s (in-process) or [`crate::launch`]'s (a fleet of
//! processes); either records the replay to a temporary MCAP file, through
//! the same feed as any recording, and the two files' `/world` streams are
//! compared step by step: every robot's position, heading, state, failure
//! and attachment, every attractor's position, mass, activity and carriers,
//! the task's counters and the world's digest (which covers what `/world`
//! does not spell out).
//!
//! The fault plan comes from the recorded faults, not from the setup: the
//! typed values of `/faults` (`fleet_core::fault::Fault`), or, in a
//! recording made before that channel, what [`fleet_monitor::legacy`]
//! reads from the words of its `/events` lines. A planned kill is a kill,
//! a rejoin a restart after the kill before it. Where the setup plans
//! kills too, the two must agree on every kill due within the recorded
//! steps. A failure that no plan made (an agent that died, hung or never
//! started) and an agent of one's own (`--agent-command`, which the setup
//! names since it records [`Setup::own_agents`]) cannot be reproduced from
//! the setup: such recordings are refused, with the reason.

use crate::launch::{LaunchOptions, Recording};
use crate::sim::Sim;
use crate::sweep::Transport;
use anyhow::{Context, Result, bail};
use fleet_core::config::{FaultPlan, Kill, Late, Rejoin, RunConfig, Setup};
use fleet_core::fault::{Fault, FaultKind, Source};
use fleet_core::wire::FailReason;
use fleet_monitor::check::Ending;
use fleet_monitor::recorded::{RecordedFault, World};
use fleet_monitor::recorder::Compression;
use serde::Serialize;
use std::collections::BTreeMap;
use std::path::{Path, PathBuf};

/// What a replay reads from a recording.
struct Recorded {
    setup: Setup,
    /// By step.
    worlds: BTreeMap<u32, World>,
    /// The recorded faults, in order.
    faults: Vec<Fault>,
    /// How the run ended, as recorded.
    ending: Option<Ending>,
    /// The `/perception` messages it holds (none: no such channel).
    perception: Option<u64>,
}

/// Read `path` through the recording reader ([`fleet_monitor::recorded`]:
/// verified first, a missing, truncated or corrupt file refused with the
/// verifier's words) for a replay.
fn read(path: &Path) -> Result<Recorded> {
    let mut r = fleet_monitor::recorded::read(path)?;
    let p = path.display();
    r.setup.config.validate().with_context(|| format!("{p}: its run setup is refused"))?;
    if r.worlds.is_empty() {
        bail!("{p} holds no world state (/world) to compare a replay with");
    }
    let robots = r.setup.config.robots;
    for RecordedFault { fault, line } in &r.faults {
        if let Some(robot) = fault.robot().filter(|&n| n >= robots) {
            let told = line.as_ref().map_or_else(
                || format!("fault '{}'", serde_json::to_string(fault).unwrap_or_default()),
                |line| format!("event '{line}'"),
            );
            bail!("{p}: its {told} names robot {robot}, but the recorded run has robots 0..{robots}");
        }
    }
    let perception = r.perception();
    Ok(Recorded {
        worlds: r.worlds.into_iter().map(|w| (w.step, w)).collect(),
        faults: r.faults.into_iter().map(|f| f.fault).collect(),
        ending: r.report.ended,
        perception,
        setup: r.setup,
    })
}

fn kills_text(kills: &[Kill]) -> String {
    if kills.is_empty() {
        return "none".into();
    }
    kills.iter().map(|k| format!("{}@{}", k.robot, k.step)).collect::<Vec<_>>().join(", ")
}

/// The fault plan of a recorded run: the recorded kills (planned, and
/// asked from the live view) and rejoins, the planned ones held against the
/// setup's plan for the steps recorded (up to `last`). A rejoin the restart
/// rule does not give (a restart asked from the live view, or after a kill
/// the plan does not restart) is planned at its own step.
fn fault_plan(planned: &FaultPlan, faults: &[Fault], last: u32) -> Result<FaultPlan> {
    let (mut kills, mut live, mut rejoins, mut late) = (Vec::new(), Vec::new(), Vec::new(), Vec::new());
    for &Fault { step, source, kind } in faults {
        match kind {
            FaultKind::Kill { robot, .. } => {
                let kill = Kill { robot: robot as usize, step };
                if source == Source::Live { live.push(kill) } else { kills.push(kill) }
            }
            FaultKind::Rejoined { robot, .. } => rejoins.push(Rejoin { robot: robot as usize, step }),
            // A planned kill's failure: the kill says it.
            FaultKind::Failed { cause: FailReason::Killed, .. } => {}
            FaultKind::Failed { robot, cause, .. } => bail!(
                "robot {robot} failed at step {step} ({}) without a planned kill: a replay cannot reproduce that",
                cause.name()
            ),
            FaultKind::Late { robot, .. } => late.push(Late { robot: robot as usize, step }),
            FaultKind::Restart { .. } | FaultKind::DropRate { .. } | FaultKind::Range { .. } => {}
            FaultKind::Pause | FaultKind::Resume | FaultKind::Stop => {}
        }
    }
    kills.sort_by_key(|k| (k.step, k.robot));
    let due: Vec<Kill> = planned.kills.iter().filter(|k| k.step.max(1) <= last).copied().collect();
    if due != kills {
        bail!(
            "the recorded planned kills ({}) disagree with the setup's fault plan ({}) within the {last} steps recorded",
            kills_text(&kills),
            kills_text(&due)
        );
    }
    kills.extend(live);
    kills.sort_by_key(|k| (k.step, k.robot));
    let mut plan = FaultPlan { kills, rejoins: Vec::new(), late, ..planned.clone() };
    for r in rejoins {
        let Some(kill) = plan.kills.iter().rfind(|k| k.robot == r.robot && k.step.max(1) < r.step).copied() else {
            bail!("robot {} rejoined at step {}, but no recorded kill comes before it", r.robot, r.step);
        };
        if plan.back_at(&kill) != Some(r.step) {
            plan.rejoins.push(r);
        }
    }
    Ok(plan)
}

/// The radio's changes from the live view, as recorded, put into `config`.
fn radio_changes(config: &mut RunConfig, faults: &[Fault]) {
    for &Fault { step, kind, .. } in faults {
        match kind {
            FaultKind::DropRate { rate } => config.drop_rate_from(step, rate),
            FaultKind::Range { range } => config.range_from(step, range),
            _ => {}
        }
    }
}

/// Where two runs first differ.
#[derive(Clone, Debug, PartialEq, Serialize)]
pub struct Difference {
    pub step: u32,
    /// The robot that differs (none: an attractor, the task or the run's length).
    pub robot: Option<usize>,
    /// What differs: "robot 1's position", "attractor 2's mass", ...
    pub what: String,
    pub recorded: String,
    pub replayed: String,
}

impl std::fmt::Display for Difference {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        write!(f, "step {} differs: {}: recorded {}, replayed {}", self.step, self.what, self.recorded, self.replayed)
    }
}

fn xy(x: f32, y: f32) -> String {
    format!("({x}, {y})")
}

/// The first of two lists of a message's fields (name, value) that
/// differs, among those `named` does not name: a field added to `/world`
/// is compared with no change here.
fn other_field(
    named: &[&str],
    a: Vec<(&'static str, String)>,
    b: Vec<(&'static str, String)>,
) -> Option<(String, String, String)> {
    let b: BTreeMap<&str, String> = b.into_iter().collect();
    a.into_iter()
        .filter(|(name, _)| !named.contains(name))
        .find(|(name, x)| b.get(name) != Some(x))
        .map(|(name, x)| (name.replace('_', " "), x, b.get(name).cloned().unwrap_or_default()))
}

/// The first difference between two world states of one step: the fields
/// named here first, under their names, then any other field of `/world`'s
/// messages ([`World::scalars`]).
fn differ(step: u32, rec: &World, rep: &World) -> Option<Difference> {
    let at = |robot, what: String, recorded: String, replayed: String| {
        Some(Difference { step, robot, what, recorded, replayed })
    };
    for (i, (a, b)) in rec.robots.iter().zip(&rep.robots).enumerate() {
        let fields = [
            ("position", xy(a.x, a.y), xy(b.x, b.y)),
            ("heading", a.heading.to_string(), b.heading.to_string()),
            ("state", a.state.clone(), b.state.clone()),
            ("failure", a.failed.to_string(), b.failed.to_string()),
            ("attached attractor", a.attached.to_string(), b.attached.to_string()),
        ];
        if let Some((what, x, y)) = fields.into_iter().find(|(_, x, y)| x != y) {
            return at(Some(i), format!("robot {i}'s {what}"), x, y);
        }
        let named = ["x", "y", "heading", "state", "failed", "attached"];
        if let Some((what, x, y)) = other_field(&named, a.scalars(), b.scalars()) {
            return at(Some(i), format!("robot {i}'s {what}"), x, y);
        }
    }
    if rec.robots.len() != rep.robots.len() {
        return at(None, "robots".into(), rec.robots.len().to_string(), rep.robots.len().to_string());
    }
    for (i, (a, b)) in rec.attractors.iter().zip(&rep.attractors).enumerate() {
        let fields = [
            ("position", xy(a.x, a.y), xy(b.x, b.y)),
            ("mass", a.mass.to_string(), b.mass.to_string()),
            ("activity", a.active.to_string(), b.active.to_string()),
            ("carriers", a.carriers.to_string(), b.carriers.to_string()),
        ];
        if let Some((what, x, y)) = fields.into_iter().find(|(_, x, y)| x != y) {
            return at(None, format!("attractor {i}'s {what}"), x, y);
        }
        let named = ["x", "y", "mass", "active", "carriers"];
        if let Some((what, x, y)) = other_field(&named, a.scalars(), b.scalars()) {
            return at(None, format!("attractor {i}'s {what}"), x, y);
        }
    }
    let task = [
        ("attractors", rec.attractors.len().to_string(), rep.attractors.len().to_string()),
        ("attractors removed", rec.removed.to_string(), rep.removed.to_string()),
        ("cells grazed", rec.grazed.to_string(), rep.grazed.to_string()),
        ("completion", rec.completed.to_string(), rep.completed.to_string()),
        ("world digest", rec.digest.clone(), rep.digest.clone()),
    ];
    if let Some((what, x, y)) = task.into_iter().find(|(_, x, y)| x != y) {
        return at(None, what.into(), x, y);
    }
    let named = ["removed", "grazed", "completed", "digest"];
    let (what, x, y) = other_field(&named, rec.scalars(), rep.scalars())?;
    at(None, what, x, y)
}

/// The first difference between a recording's world states and a
/// replay's; a recording of a run that ended (not one cut short or
/// stopped) must also end where the replay does.
fn first_difference(
    recorded: &BTreeMap<u32, World>,
    replayed: &BTreeMap<u32, World>,
    ended: bool,
) -> Option<Difference> {
    let (rec_last, rep_last) = (last_step(recorded), last_step(replayed));
    let length = |step| Difference {
        step,
        robot: None,
        what: "the run's end".into(),
        recorded: format!("after step {rec_last}"),
        replayed: format!("after step {rep_last}"),
    };
    for (step, rec) in recorded {
        match replayed.get(step) {
            Some(rep) => {
                if let Some(d) = differ(*step, rec, rep) {
                    return Some(d);
                }
            }
            None => return Some(length(*step)),
        }
    }
    (ended && rep_last > rec_last).then(|| length(rec_last + 1))
}

fn last_step(worlds: &BTreeMap<u32, World>) -> u32 {
    worlds.keys().next_back().copied().unwrap_or(0)
}

/// What a replay found.
#[derive(Clone, Debug, PartialEq, Serialize)]
pub struct Verdict {
    pub path: PathBuf,
    pub transport: Transport,
    /// The steps recorded (world states after step 0) and compared.
    pub steps: u32,
    /// The kills replayed (from the recorded events).
    pub kills: Vec<Kill>,
    pub restart: bool,
    /// The first difference, if any.
    pub difference: Option<Difference>,
}

impl Verdict {
    /// What `fleet replay` prints.
    pub fn summary(&self) -> String {
        let how = match self.transport {
            Transport::InProcess => "in-process",
            Transport::Ipc => "as a fleet of processes",
        };
        let faults = match (self.kills.is_empty(), self.restart) {
            (true, _) => String::new(),
            (false, restart) => {
                let again = if restart { ", restarted" } else { "" };
                format!(" with kills {}{again}", kills_text(&self.kills))
            }
        };
        let head = format!("{}: replayed {how}{faults}", self.path.display());
        match &self.difference {
            None => format!("{head}: all {} match", fleet_core::text::count(self.steps as u64, "step")),
            Some(d) => format!("{head}: {d}"),
        }
    }
}

/// A private folder for the replay's own recording (`mkdtemp`, mode
/// 0700), removed when dropped. It is named as a fleet's setup folder,
/// `fleet.replayPID.XXXXXX`, under a claim of `replayPID` held while the
/// replay lives: a killed replay's folder goes with the clean-up of dead
/// fleets that the next fleet command runs (this one runs it first).
struct TempDir {
    path: PathBuf,
    _claim: fleet_core::isolation::Claim,
}

impl TempDir {
    fn new() -> Result<TempDir> {
        fleet_core::isolation::sweep_dead();
        let id = format!("replay{}", std::process::id());
        let claim = fleet_core::isolation::Claim::take(&id, std::time::Duration::ZERO)
            .context("cannot claim the replay's scratch folder")?;
        let template = std::env::temp_dir().join(fleet_core::isolation::prefix(&id));
        let dir = fleet_core::process::private_dir(&template)
            .with_context(|| format!("cannot create a folder {}XXXXXX", template.display()))?;
        Ok(TempDir { path: dir, _claim: claim })
    }
}

impl Drop for TempDir {
    fn drop(&mut self) {
        let _ = std::fs::remove_dir_all(&self.path);
    }
}

/// Run `setup` again over `transport`, recorded to `out` (the perception
/// slices too if `perception`).
fn rerun(setup: &Setup, transport: Transport, fleet_id: Option<String>, out: &Path, perception: bool) -> Result<()> {
    match transport {
        Transport::InProcess => {
            crate::record::run_recorded(Sim::new(setup.clone())?, out, Compression::None, perception)?;
        }
        Transport::Ipc => {
            let options = LaunchOptions {
                fleet_id,
                record: Recording::To(out.to_path_buf()),
                compression: Compression::None,
                record_perception: perception,
                ..LaunchOptions::default()
            };
            let report = crate::launch::launch(setup, &options)?;
            let rec = report.recording.context("the replaying fleet recorded nothing")?;
            if let Some(problem) = rec.problem {
                bail!("the replaying fleet's recording is incomplete: {problem}");
            }
            if rec.gaps > 0 {
                bail!("the replaying fleet's recording has {}: {}", rec.gaps, rec.gap_notes.join("; "));
            }
        }
    }
    Ok(())
}

/// Replay the recording `path` over `transport` (a fleet of processes
/// named `fleet_id`, with `Ipc`) and compare it step by step.
pub fn replay(path: &Path, transport: Transport, fleet_id: Option<String>) -> Result<Verdict> {
    let dir = TempDir::new()?;
    replay_into(&read(path)?, path, transport, fleet_id, &dir.path.join("replay.mcap"), false)
}

/// Replay `recorded` (read from `path`), recorded to `out` (the perception
/// slices too if `perception`), and compare it step by step.
fn replay_into(
    recorded: &Recorded,
    path: &Path,
    transport: Transport,
    fleet_id: Option<String>,
    out: &Path,
    perception: bool,
) -> Result<Verdict> {
    let mut setup = recorded.setup.clone();
    if !setup.own_agents.is_empty() {
        let own: Vec<String> =
            setup.own_agents.iter().map(|a| format!("robot {} ('{}')", a.robot, a.command)).collect();
        bail!(
            "{} cannot be replayed: {} ran an agent of its own (--agent-command), whose commands are not the \
             built-in controller's, and the recording does not hold enough to run it again",
            path.display(),
            own.join(", ")
        );
    }
    let last = last_step(&recorded.worlds);
    setup.config.faults = fault_plan(&setup.config.faults, &recorded.faults, last)
        .with_context(|| format!("{} cannot be replayed", path.display()))?;
    radio_changes(&mut setup.config, &recorded.faults);
    let ended =
        !matches!(recorded.ending, None | Some(Ending::CutShort { .. } | Ending::Stopped { .. } | Ending::Died { .. }));
    if !ended {
        // Stopped (from the live view, say) or cut short: nothing after
        // the last step recorded is compared, so none is run, and a fault
        // of a step that was not finished (a stop during a step whose kill
        // was carried out) has nothing to change.
        let last = last.max(1);
        setup.config.max_steps = setup.config.max_steps.min(last);
        let f = &mut setup.config.faults;
        f.kills.retain(|k| k.step <= last);
        f.rejoins.retain(|r| r.step <= last);
        f.late.retain(|l| l.step <= last);
    }
    setup.config.validate().with_context(|| format!("{}: the recorded faults are refused", path.display()))?;
    rerun(&setup, transport, fleet_id, out, perception)?;
    let replayed = read(out).context("cannot read the replay's own recording")?;
    Ok(Verdict {
        path: path.to_path_buf(),
        transport,
        steps: last,
        kills: setup.config.faults.kills.clone(),
        restart: setup.config.faults.restart && !setup.config.faults.kills.is_empty(),
        difference: first_difference(&recorded.worlds, &replayed.worlds, ended),
    })
}

/// What `fleet replay FILE --perception` made.
#[derive(Clone, Debug, PartialEq, Serialize)]
pub struct Derived {
    /// The replay that derived the slices (it matched the recording).
    #[serde(flatten)]
    pub verdict: Verdict,
    /// The new recording: everything `path` holds, plus `/perception`.
    pub out: PathBuf,
    /// The perception slices derived.
    pub slices: u64,
}

impl Derived {
    /// What `fleet replay --perception` prints.
    pub fn summary(&self) -> String {
        format!(
            "{}\nderived {}: wrote {} (all of {}, plus /perception)",
            self.verdict.summary(),
            fleet_core::text::count(self.slices, "perception slice"),
            self.out.display(),
            self.verdict.path.display()
        )
    }
}

/// Where `fleet replay FILE --perception` writes by default: beside FILE,
/// `NAME.perception.mcap` for `NAME.mcap`.
pub fn derived_path(path: &Path) -> PathBuf {
    let stem = path.file_stem().map_or_else(|| "recording".into(), |s| s.to_string_lossy().into_owned());
    path.with_file_name(format!("{stem}.perception.mcap"))
}

/// Derive the perception slices of the recording `path`: replay it over
/// `transport` with the slices recorded, check that the replay matches the
/// recording step for step, and write `out` (by default
/// [`derived_path`]): a new recording holding everything `path` does plus
/// the replay's `/perception`, message for message as a recording made
/// with `--record-perception` holds it. Refused, before anything runs, when
/// `out` exists, when `path` holds perception already, or when its run
/// cannot be replayed (an agent of one's own, a failure no plan made).
pub fn derive_perception(
    path: &Path,
    transport: Transport,
    fleet_id: Option<String>,
    out: Option<PathBuf>,
) -> Result<Derived> {
    let out = out.unwrap_or_else(|| derived_path(path));
    if std::fs::symlink_metadata(&out).is_ok() {
        bail!(
            "{} exists already: the derived recording is written to a new file (remove it, or name another with --out)",
            out.display()
        );
    }
    let recorded = read(path)?;
    if let Some(n) = recorded.perception {
        bail!(
            "{} holds its perception slices already (/perception, {}): there is nothing to derive",
            path.display(),
            fleet_core::text::count(n, "message")
        );
    }
    let dir = TempDir::new()?;
    let replayed = dir.path.join("replay.mcap");
    let verdict = replay_into(&recorded, path, transport, fleet_id, &replayed, true)
        .with_context(|| format!("cannot derive the perception of {}", path.display()))?;
    if let Some(d) = &verdict.difference {
        bail!(
            "cannot derive the perception of {}: its replay differs from it, so the slices would not be the \
             recorded run's ({d})",
            path.display()
        );
    }
    let slices = fleet_monitor::splice::add_channel(path, &replayed, "/perception", &out)?;
    Ok(Derived { verdict, out, slices })
}

#[cfg(test)]
mod tests {
    use super::*;

    fn plan(kills: &[(usize, u32)], restart: bool) -> FaultPlan {
        FaultPlan {
            kills: kills.iter().map(|&(robot, step)| Kill { robot, step }).collect(),
            random: None,
            restart,
            restart_delay: 10,
            rejoins: Vec::new(),
            late: Vec::new(),
        }
    }

    fn killed(robot: u32, step: u32, live: bool) -> Fault {
        let source = if live { Source::Live } else { Source::Planned };
        Fault { step, source, kind: FaultKind::Kill { robot, incarnation: 0 } }
    }

    fn rejoined(robot: u32, step: u32) -> Fault {
        Fault { step, source: Source::Planned, kind: FaultKind::Rejoined { robot, incarnation: 1 } }
    }

    #[test]
    fn the_plan_comes_from_the_recorded_faults_and_must_agree_with_the_setups() {
        let kind = FaultKind::Failed { robot: 1, incarnation: 0, cause: FailReason::Killed };
        let failed = Fault { step: 31, source: Source::Planned, kind };
        let events = [killed(1, 30, false), failed, rejoined(1, 40)];
        let planned = plan(&[(1, 30)], true);
        assert_eq!(fault_plan(&planned, &events, 500).unwrap(), planned);
        // A kill after the recording's end never happened.
        assert_eq!(fault_plan(&plan(&[(1, 30), (0, 900)], true), &events, 500).unwrap().kills, planned.kills);
        let e = fault_plan(&plan(&[(0, 30)], true), &events, 500).unwrap_err().to_string();
        assert!(e.contains("recorded planned kills (1@30) disagree with the setup's fault plan (0@30)"), "{e}");
        // Steered from the live view: its kills join the plan, and a rejoin
        // the rule does not give is planned at its own step.
        let steered = [killed(1, 30, true), rejoined(1, 47)];
        let p = fault_plan(&plan(&[], false), &steered, 500).unwrap();
        assert_eq!((p.kills.clone(), p.rejoins.clone()), (planned.kills.clone(), vec![Rejoin { robot: 1, step: 47 }]));
        assert_eq!(p.rejoins_at(47).collect::<Vec<_>>(), vec![1]);
        let late = [events[0], rejoined(1, 45)];
        assert_eq!(fault_plan(&planned, &late, 500).unwrap().rejoins, vec![Rejoin { robot: 1, step: 45 }]);
        let e = fault_plan(&plan(&[], false), &steered[1..], 500).unwrap_err().to_string();
        assert!(e.contains("no recorded kill comes before it"), "{e}");
        let kind = FaultKind::Failed { robot: 2, incarnation: 0, cause: FailReason::Hung };
        let hung = [Fault { step: 7, source: Source::Arena, kind }];
        assert!(fault_plan(&plan(&[], false), &hung, 500).unwrap_err().to_string().contains("robot 2 failed"));
    }

    fn world(step: u32, x: f32) -> World {
        use fleet_monitor::messages::{Attractor, Robot};
        let robot = Robot { x, y: 2.0, heading: 0.5, state: "wander".into(), failed: false, attached: -1, id: 0 };
        let attractor = Attractor { x: 3.0, y: 4.0, mass: 2.0, active: true, carriers: 0, id: 0 };
        World {
            step,
            digest: "00".into(),
            completed: false,
            removed: 0,
            grazed: 0,
            grazable: 9,
            robots: vec![robot.clone(), Robot { id: 1, ..robot }],
            attractors: vec![attractor],
        }
    }

    #[test]
    fn the_first_difference_names_its_step_robot_and_values() {
        let rec: BTreeMap<u32, World> = (0..5).map(|s| (s, world(s, 1.0))).collect();
        assert_eq!(first_difference(&rec, &rec, true), None);
        let mut rep = rec.clone();
        rep.get_mut(&3).unwrap().robots[1].x = 1.5;
        rep.get_mut(&4).unwrap().robots[0].x = 9.0;
        let d = first_difference(&rec, &rep, true).unwrap();
        assert_eq!((d.step, d.robot), (3, Some(1)));
        assert_eq!(d.to_string(), "step 3 differs: robot 1's position: recorded (1, 2), replayed (1.5, 2)");
        let mut rep = rec.clone();
        rep.get_mut(&2).unwrap().attractors[0].carriers = 1;
        assert_eq!(first_difference(&rec, &rep, true).unwrap().what, "attractor 0's carriers");
        // A field the comparison does not name is compared all the same, under its name.
        let mut rep = rec.clone();
        rep.get_mut(&1).unwrap().grazable = 8;
        let d = first_difference(&rec, &rep, true).unwrap();
        assert_eq!(d.to_string(), "step 1 differs: grazable: recorded 9, replayed 8");
        let mut rep = rec.clone();
        rep.get_mut(&2).unwrap().robots[1].id = 7;
        assert_eq!(first_difference(&rec, &rep, true).unwrap().what, "robot 1's id");
        // A replay that goes on past a recorded end differs; past a cut-short one it does not.
        let mut longer = rec.clone();
        longer.insert(5, world(5, 1.0));
        assert_eq!(first_difference(&rec, &longer, true).unwrap().step, 5);
        assert_eq!(first_difference(&rec, &longer, false), None);
        assert_eq!(first_difference(&longer, &rec, false).unwrap().what, "the run's end");
    }
}
