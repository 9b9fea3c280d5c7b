#!/usr/bin/env python3
"""A fleet robot agent in Python: Forage without communication over the
fleet's iceoryx2 services, in place of the built-in `robot-agent`.

    fleet run --comm none --agent-command 1='.venv/bin/python examples/python/agent.py'

`fleet run` starts it as it starts the built-in agent, with
`--fleet-id ID --setup FILE --robot N --incarnation K [--latency]` (and
`--wait MODE --startup-timeout S`, honoured as far as they apply); each
option can also come from the environment (FLEET_ID, FLEET_SETUP,
FLEET_ROBOT, FLEET_INCARNATION, FLEET_LATENCY), the command line winning.

It follows the built-in agent's protocol (robot-agent/src/node.rs;
docs/wire.md has the contract):

1. Announce itself (`Hello` on `hello`, with `flags` 0: it does not count
   its commands, so it notifies after every one; then event id ROBOT on
   `to-arena`), again every 20 ms until its first slice arrives.
2. Wait on the `tick` listener. For each new slice (a step it has not
   answered): tick the controller, publish the command, notify `to-arena`
   with its robot index. At communication level none it sends no radio
   message.
3. Exit 0 on the shutdown event (id 1 on `tick`) or SIGTERM / SIGINT; exit 1
   with a message when the arena has died or gone, or never came.

The controller is forage.py (pure); the wire is wire.py (ctypes only).
"""

import argparse
import json
import os
import signal
import stat
import sys
import time

import iceoryx2 as iox2

import wire
from forage import Forage

# How often an agent repeats its announcement until the arena answers.
ANNOUNCE_INTERVAL = 0.020


class AgentError(Exception):
    """A reason to end the agent with exit status 1 and a message."""


def env_flag(name):
    return os.environ.get(name, "").lower() in ("1", "true", "yes", "on")


def parse_args(argv):
    env = os.environ.get
    p = argparse.ArgumentParser(prog="agent.py", description=__doc__.split("\n\n")[0])
    p.add_argument("--fleet-id", default=env("FLEET_ID"), help="the fleet to join (FLEET_ID)")
    p.add_argument("--setup", default=env("FLEET_SETUP"), help="the run setup the launcher wrote (FLEET_SETUP)")
    p.add_argument("--robot", type=int, default=env("FLEET_ROBOT"), help="the robot this agent drives (FLEET_ROBOT)")
    p.add_argument("--incarnation", type=int, default=int(env("FLEET_INCARNATION", "0")),
                   help="0 for the robot's first agent, then 1, 2, ... for restarts (FLEET_INCARNATION)")
    p.add_argument("--latency", action="store_true", default=env_flag("FLEET_LATENCY"),
                   help="stamp every command with the monotonic clock (FLEET_LATENCY=1)")
    p.add_argument("--wait", default="event",
                   help="`event` or `spin:MICROS`; this agent always blocks on events")
    p.add_argument("--startup-timeout", type=float, default=60.0,
                   help="seconds to wait for the arena's first step")
    p.add_argument("--liveness-ms", type=int, default=200,
                   help="how often an idle agent checks that the arena is alive, in ms")
    args = p.parse_args(argv)
    for name in ("fleet_id", "setup", "robot"):
        if getattr(args, name) is None:
            flag = "--" + name.replace("_", "-")
            p.error(f"{flag} (or FLEET_{name.upper().removeprefix('FLEET_')}) is required")
    if not all(c.isascii() and (c.isalnum() or c in "-_") for c in args.fleet_id) or not 1 <= len(args.fleet_id) <= 32:
        p.error(f"fleet id '{args.fleet_id}' is invalid: use 1-32 letters, digits, '-' or '_'")
    return args


def read_setup(path):
    """The run setup, refused unless it is this user's own as the launcher
    makes it: a regular file, not a link, in a folder this user owns and
    nobody else may write (core/src/config.rs `Setup::from_file`)."""
    me = os.geteuid()
    folder = os.path.dirname(path) or "."
    try:
        d = os.lstat(folder)
    except OSError as e:
        raise AgentError(f"cannot read run setup {path}: {e.strerror}") from e
    if not stat.S_ISDIR(d.st_mode):
        raise AgentError(f"refusing the run setup {path}: its folder {folder} is a link, not a folder")
    if d.st_uid != me:
        raise AgentError(f"refusing the run setup {path}: its folder {folder} belongs to user {d.st_uid}, not to user {me}")
    if d.st_mode & 0o022:
        raise AgentError(f"refusing the run setup {path}: others may write its folder {folder}")
    try:
        fd = os.open(path, os.O_RDONLY | os.O_NOFOLLOW)
    except OSError as e:
        raise AgentError(f"cannot read run setup {path}: {e.strerror}") from e
    with os.fdopen(fd) as f:
        m = os.fstat(f.fileno())
        if not stat.S_ISREG(m.st_mode) or m.st_uid != me:
            raise AgentError(f"refusing the run setup {path}: it is not a regular file of user {me}")
        return json.load(f)


def fleet_config(fleet):
    """iceoryx2's defaults with the fleet's changes (core/src/channels.rs
    `config`): the fleet's own prefix, and no clean-up of dead nodes by any
    process but the launcher."""
    c = iox2.config.default()
    c.global_cfg.prefix = iox2.FileName.new(wire.prefix(fleet))
    c.global_cfg.node.cleanup_dead_nodes_on_creation = False
    c.global_cfg.node.cleanup_dead_nodes_on_destruction = False
    c.global_cfg.service.cleanup_dead_nodes_on_open = False
    return c


class Ports:
    """The agent's ports on its fleet, each service opened (or created)
    with the settings of wire.SERVICES, which every fleet process asks for."""

    def __init__(self, fleet, robot):
        self.config = fleet_config(fleet)
        # The fleet's processes run on `ipc::Service`'s files and mechanisms
        # (their own variant differs only in process-local bookkeeping,
        # core/src/ipc.rs): Python's `ServiceType.Ipc` opens the same services.
        self.node = (
            iox2.NodeBuilder.new()
            .name(iox2.NodeName.new(wire.node_name(fleet, robot)))
            .config(self.config)
            .signal_handling_mode(iox2.SignalHandlingMode.Disabled)
            .create(iox2.ServiceType.Ipc)
        )
        self.protocol = iox2.AttributeVerifier.new().require(
            iox2.AttributeKey.new(wire.PROTOCOL_ATTRIBUTE), iox2.AttributeValue.new(str(wire.PROTOCOL_VERSION))
        )
        self.slices = self.pubsub(fleet, "perception/I", robot).subscriber_builder().create()
        self.commands = self.pubsub(fleet, "command").publisher_builder().create()
        self.hello = self.pubsub(fleet, "hello").publisher_builder().create()
        self.tick = self.event(fleet, "tick").listener_builder().create()
        self.to_arena = self.event(fleet, "to-arena").notifier_builder().create()

    def builder(self, fleet, service, robot=None):
        return self.node.service_builder(iox2.ServiceName.new(wire.service_name(fleet, service, robot)))

    def pubsub(self, fleet, service, robot=None):
        s = wire.SERVICES[service]
        return (
            self.builder(fleet, service, robot)
            .publish_subscribe(wire.STRUCTURES[s["payload"]])
            .max_publishers(s["max_publishers"])
            .max_subscribers(s["max_subscribers"])
            .subscriber_max_buffer_size(s["subscriber_max_buffer_size"])
            .history_size(s["history_size"])
            .max_nodes(s["max_nodes"])
            .open_or_create_with_attributes(self.protocol)
        )

    def event(self, fleet, service):
        s = wire.SERVICES[service]
        return (
            self.builder(fleet, service)
            .event()
            .max_notifiers(s["max_notifiers"])
            .max_listeners(s["max_listeners"])
            .event_id_max_value(s["event_id_max_value"])
            .max_nodes(s["max_nodes"])
            .open_or_create_with_attributes(self.protocol)
        )

    def notify_arena(self, robot):
        self.to_arena.notify_with_custom_event_id(iox2.EventId.new(robot))

    def arena(self, fleet):
        """'alive', 'dead' or 'absent': the arena's node as iceoryx2 lists it."""
        name = wire.arena_node_name(fleet)
        for state in iox2.Node.list(iox2.ServiceType.Ipc, self.config):
            if isinstance(state, (iox2.NodeState.Alive, iox2.NodeState.Dead)):
                details = state[0].details
                if details is not None and details.name.as_str() == name:
                    return "alive" if isinstance(state, iox2.NodeState.Alive) else "dead"
        return "absent"


class Agent:
    def __init__(self, args):
        self.args = args
        setup = read_setup(args.setup)
        c = setup["config"]
        if not 0 <= args.robot < min(c["robots"], wire.MAX_ROBOTS):
            raise AgentError(f"robot {args.robot} is not in this fleet of {c['robots']} robots")
        if (c["task"], c["comm"]) != ("forage", "none"):
            raise AgentError(
                f"this agent implements Forage without communication; the run is {c['task']} with comm {c['comm']}"
            )
        self.controller = Forage(setup, args.robot, args.incarnation)
        self.ports = Ports(args.fleet_id, args.robot)
        # flags 0: this agent does not count its commands; it notifies the
        # arena after every one (docs/wire.md, "One wake-up a step").
        self.me = wire.Hello(robot=args.robot, incarnation=args.incarnation, pid=os.getpid(),
                             protocol=wire.PROTOCOL_VERSION, flags=0)
        self.idle = max(args.liveness_ms, 10) / 1000.0
        self.last_step = 0
        self.seen_arena = False
        self.ending = False

    def announce(self):
        self.ports.hello.send_copy(self.me)
        self.ports.notify_arena(self.args.robot)

    def run(self):
        self.announce()
        now = time.monotonic()
        started = last_slice = now
        next_announce = now + ANNOUNCE_INTERVAL
        next_check = now + self.idle
        while not self.ending:
            until = min(next_check, next_announce) if next_announce is not None else next_check
            timeout = max(0.0, until - time.monotonic())
            if self.wait_for_tick(timeout) or self.ending:
                return
            now = time.monotonic()
            check = now >= next_check
            if check:
                next_check = now + self.idle
            if next_announce is not None and now >= next_announce:
                next_announce = now + ANNOUNCE_INTERVAL
                self.announce()
            while (sample := self.ports.slices.receive()) is not None:
                t_received = time.monotonic_ns() if self.args.latency else 0
                p = sample.payload().contents
                if p.step > self.last_step:
                    self.seen_arena = True
                    last_slice = now
                    next_announce = None
                    self.last_step = p.step
                    self.answer(p, t_received)
                del p, sample
            # Only an idle agent asks after the arena: a fleet that steps is alive.
            if check and now - last_slice >= self.idle:
                self.check_arena(time.monotonic() - started)

    def wait_for_tick(self, timeout):
        """Block on the tick listener for up to `timeout` seconds; true if
        the shutdown event came. A signal ends the wait early (its handler
        has set `ending`)."""
        try:
            woken = self.ports.tick.timed_wait(iox2.Duration.from_secs_f64(timeout))
        except iox2.ListenerWaitError as e:
            if "InterruptSignal" in str(e):
                return False
            raise
        return any(a.id.as_value == wire.SHUTDOWN_EVENT for a in woken)

    def answer(self, p, t_received):
        """Tick the controller on slice `p` (in shared memory, read in place)
        and send its command, then wake the arena."""
        vx, vy, state, target = self.controller.tick(p)
        latency = self.args.latency
        cmd = wire.Command(step=p.step, robot=self.args.robot, state=state, target=target, radio=0)
        cmd.velocity[0], cmd.velocity[1] = vx, vy
        if latency:
            cmd.t_published = p.t_published
            cmd.t_received = t_received
            cmd.t_computed = time.monotonic_ns()
        sample = self.ports.commands.loan_uninit()
        if latency:
            cmd.t_sent = time.monotonic_ns()
        sample.write_payload(cmd).send()
        self.ports.notify_arena(self.args.robot)

    def check_arena(self, waited):
        fleet, robot = self.args.fleet_id, self.args.robot
        state = self.ports.arena(fleet)
        if state == "alive":
            self.seen_arena = True
        elif state == "dead":
            raise AgentError(f"the arena of fleet '{fleet}' died; robot-agent {robot} exits")
        elif self.seen_arena:
            raise AgentError(f"the arena of fleet '{fleet}' is gone; robot-agent {robot} exits")
        elif waited > self.args.startup_timeout:
            raise AgentError(f"no arena for fleet '{fleet}' after {self.args.startup_timeout:g} s; robot-agent {robot} exits")


def main(argv=None):
    args = parse_args(sys.argv[1:] if argv is None else argv)
    iox2.set_log_level_from_env_or(iox2.LogLevel.Error)
    agent = None

    def stop(signum, frame):
        if agent is not None:
            agent.ending = True
        else:
            raise KeyboardInterrupt

    try:
        agent = Agent(args)
        # After the node: SIGTERM and SIGINT end the loop (its waits are
        # bounded, so a request is seen within one liveness interval).
        signal.signal(signal.SIGTERM, stop)
        signal.signal(signal.SIGINT, stop)
        agent.run()
    except KeyboardInterrupt:
        return 0
    except AgentError as e:
        print(f"robot-agent {args.robot}: {e}", file=sys.stderr)
        return 1
    except Exception as e:  # an iceoryx2 failure: name it and exit 1
        print(f"robot-agent {args.robot}: iceoryx2: {type(e).__name__}: {e}", file=sys.stderr)
        return 1
    return 0


if __name__ == "__main__":
    sys.exit(main())
