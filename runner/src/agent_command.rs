//! `fleet run --agent-command`: programs of one's own that the launcher
//! starts in place of the built-in robot-agent, for all robots or some.
//!
//! This module owns the option's values (`[ROBOT=]CMD`, split into words
//! as a shell would, without one), their checks against the fleet, and
//! what such a program is started with: its own words, then the built-in
//! agent's arguments (`--fleet-id ID --setup FILE --robot N --incarnation
//! K`, and `--latency` when profiling), and the same values in the
//! environment ([`ENV_ID`], [`ENV_SETUP`], [`ENV_ROBOT`],
//! [`ENV_INCARNATION`], [`ENV_LATENCY`]). How it is supervised is
//! [`crate::launch`]'s: exactly as the built-in agent.

use anyhow::{Result, bail};
use fleet_core::config::{OwnAgent, Setup};
use std::path::Path;
use std::process::Command;

/// The fleet id (`--fleet-id`).
pub const ENV_ID: &str = "FLEET_ID";
/// The run's setup file, JSON (`--setup`).
pub const ENV_SETUP: &str = "FLEET_SETUP";
/// The robot's index, from 0 (`--robot`).
pub const ENV_ROBOT: &str = "FLEET_ROBOT";
/// 0 for the robot's first agent, then 1, 2, ... for restarts (`--incarnation`).
pub const ENV_INCARNATION: &str = "FLEET_INCARNATION";
/// `1` when latency profiling is on (`--latency`), else `0`.
pub const ENV_LATENCY: &str = "FLEET_LATENCY";

/// One program to run as a robot's agent, as given and as words.
#[derive(Clone, Debug, PartialEq, Eq)]
pub struct AgentCommand {
    /// The command line as given, for messages.
    pub text: String,
    /// Program and arguments, at least the program.
    pub words: Vec<String>,
}

impl AgentCommand {
    /// Split `text` into words as a POSIX shell would (quotes, backslashes;
    /// no variables, globs or pipes: there is no shell).
    pub fn parse(text: &str) -> Result<AgentCommand, String> {
        let words = shlex::split(text).ok_or_else(|| format!("the agent command '{text}' has an unclosed quote"))?;
        if words.is_empty() {
            return Err(format!("the agent command '{text}' is empty"));
        }
        Ok(AgentCommand { text: text.to_string(), words })
    }

    /// The command to start it as robot `robot`'s agent of fleet `fleet` in
    /// its `incarnation`; stdin, stdout and the rest are the caller's.
    pub fn command(&self, fleet: &str, setup: &Path, robot: usize, incarnation: u32, latency: bool) -> Command {
        let (robot, incarnation) = (robot.to_string(), incarnation.to_string());
        let mut cmd = Command::new(&self.words[0]);
        cmd.args(&self.words[1..])
            .args(["--fleet-id", fleet])
            .arg("--setup")
            .arg(setup)
            .args(["--robot", &robot, "--incarnation", &incarnation])
            .env(ENV_ID, fleet)
            .env(ENV_SETUP, setup)
            .env(ENV_ROBOT, &robot)
            .env(ENV_INCARNATION, &incarnation)
            .env(ENV_LATENCY, if latency { "1" } else { "0" });
        if latency {
            cmd.arg("--latency");
        }
        cmd
    }
}

impl std::fmt::Display for AgentCommand {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        match self.text.contains('\'') {
            true => write!(f, "\"{}\"", self.text),
            false => write!(f, "'{}'", self.text),
        }
    }
}

/// Which robots run a program of their own instead of the built-in agent:
/// the `--agent-command` values in their order, each `(Some(ROBOT), CMD)`
/// or `(None, CMD)` for every robot not named.
#[derive(Clone, Debug, Default, PartialEq, Eq)]
pub struct AgentCommands(pub Vec<(Option<usize>, AgentCommand)>);

/// One `--agent-command` value: `ROBOT=CMD` (ROBOT all digits) or `CMD`.
pub fn parse_value(s: &str) -> Result<(Option<usize>, AgentCommand), String> {
    match s.split_once('=') {
        Some((r, cmd)) if !r.is_empty() && r.bytes().all(|b| b.is_ascii_digit()) => {
            let robot = r.parse().map_err(|_| format!("'{r}' in '{s}' is not a robot"))?;
            Ok((Some(robot), AgentCommand::parse(cmd)?))
        }
        _ => Ok((None, AgentCommand::parse(s)?)),
    }
}

impl AgentCommands {
    /// Refuse commands a fleet of `robots` robots cannot run: a robot out
    /// of range, a robot named twice, two commands for all robots.
    pub fn check(&self, robots: usize) -> Result<()> {
        for (k, (r, cmd)) in self.0.iter().enumerate() {
            let before = self.0[..k].iter().find(|(o, _)| o == r).map(|(_, c)| c);
            match (r, before) {
                (None, Some(first)) => {
                    bail!(
                        "--agent-command gives two commands for all robots, {first} and {cmd}; name robots with ROBOT=CMD"
                    )
                }
                (Some(r), _) if *r >= robots => {
                    bail!("--agent-command {r}={} names robot {r}, but the fleet has robots 0..{robots}", cmd.text)
                }
                (Some(r), Some(first)) => bail!("--agent-command names robot {r} twice, with {first} and {cmd}"),
                _ => {}
            }
        }
        Ok(())
    }

    /// `setup` saying which of its robots run a program of their own
    /// ([`Setup::own_agents`]).
    pub fn in_setup(&self, setup: &Setup) -> Setup {
        let mut setup = setup.clone();
        setup.own_agents = (0..setup.config.robots)
            .filter_map(|robot| Some(OwnAgent { robot, command: self.of(robot)?.text.clone() }))
            .collect();
        setup
    }

    /// Robot `robot`'s own program, if it has one (a ROBOT=CMD before the
    /// one for all).
    pub fn of(&self, robot: usize) -> Option<&AgentCommand> {
        let named = self.0.iter().find(|(r, _)| *r == Some(robot));
        named.or_else(|| self.0.iter().find(|(r, _)| r.is_none())).map(|(_, c)| c)
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn values(v: &[&str]) -> AgentCommands {
        AgentCommands(v.iter().map(|s| parse_value(s).unwrap()).collect())
    }

    #[test]
    fn values_split_as_a_shell_would() {
        let (robot, cmd) = parse_value("2=python3 'my agent.py' --gain \"0.5\"").unwrap();
        assert_eq!(robot, Some(2));
        assert_eq!(cmd.words, ["python3", "my agent.py", "--gain", "0.5"]);
        let (robot, cmd) = parse_value("env GAIN=1 ./agent").unwrap();
        assert_eq!(robot, None, "only digits before '=' name a robot");
        assert_eq!(cmd.words, ["env", "GAIN=1", "./agent"]);
        assert!(parse_value("1=").unwrap_err().contains("is empty"));
        assert!(parse_value("  ").unwrap_err().contains("is empty"));
        assert!(parse_value("a 'b").unwrap_err().contains("unclosed quote"));
    }

    #[test]
    fn a_robot_of_its_own_comes_before_the_one_for_all() {
        let c = values(&["./all", "1=./one"]);
        assert_eq!(c.of(0).unwrap().text, "./all");
        assert_eq!(c.of(1).unwrap().text, "./one");
        assert_eq!(values(&["1=./one"]).of(0), None);
        c.check(2).unwrap();
        let config = fleet_core::config::RunConfig::new(
            &fleet_core::params::Params::builtin(),
            fleet_core::config::Task::Forage,
            fleet_core::config::CommLevel::None,
            3,
            1,
            1,
            0,
        );
        let setup = Setup::new(config, fleet_core::params::Params::builtin(), &[]).unwrap();
        let own: Vec<_> = values(&["1=./one"]).in_setup(&setup).own_agents;
        assert_eq!(own, vec![OwnAgent { robot: 1, command: "./one".into() }]);
        assert_eq!(c.in_setup(&setup).own_agents.len(), 3);
        assert!(AgentCommands::default().in_setup(&setup).own_agents.is_empty());
    }

    #[test]
    fn bad_robots_are_named() {
        let e = values(&["3=./a"]).check(3).unwrap_err().to_string();
        assert!(e.contains("names robot 3, but the fleet has robots 0..3"), "{e}");
        let e = values(&["1=./a", "1=./b"]).check(3).unwrap_err().to_string();
        assert!(e.contains("names robot 1 twice, with './a' and './b'"), "{e}");
        let e = values(&["./a", "./b"]).check(3).unwrap_err().to_string();
        assert!(e.contains("two commands for all robots, './a' and './b'"), "{e}");
    }

    #[test]
    fn the_program_gets_the_agents_arguments_and_environment() {
        let (_, c) = parse_value("agent --mine").unwrap();
        let cmd = c.command("f1", Path::new("/tmp/s.json"), 2, 1, true);
        let args: Vec<_> = cmd.get_args().map(|a| a.to_str().unwrap()).collect();
        let want = ["--mine", "--fleet-id", "f1", "--setup", "/tmp/s.json", "--robot", "2", "--incarnation", "1"];
        assert_eq!(args, [&want[..], &["--latency"]].concat());
        let env: Vec<_> = cmd.get_envs().map(|(k, v)| (k.to_str().unwrap(), v.unwrap().to_str().unwrap())).collect();
        for pair in [("FLEET_ID", "f1"), ("FLEET_ROBOT", "2"), ("FLEET_INCARNATION", "1"), ("FLEET_LATENCY", "1")] {
            assert!(env.contains(&pair), "{pair:?} in {env:?}");
        }
    }
}
