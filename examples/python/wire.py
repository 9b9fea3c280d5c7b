"""The fleet's wire, in ctypes: the payloads a foreign agent reads and
writes, the names and settings of the services it opens, and the event ids.

This module imports nothing but the standard library, so that the layout
can be checked without iceoryx2 installed: `python3 wire.py` prints every
structure's type name, size, alignment and field offsets, and every
service's settings, as JSON. The Rust test `python_agent::layout` compares
that output with `core/src/wire.rs` and `core/src/channels.rs`: a change to
the wire fails the test, not a user. docs/wire.md describes the same
structures in prose and tables (checked against the Rust layout too).

Every structure mirrors a `#[repr(C)]` Rust struct field for field;
ctypes lays it out by the same C rules (natural alignment, no packing).
Each carries the iceoryx2 type name of its Rust twin (`type_name()`):
iceoryx2 refuses to connect two ports whose payload type name, size or
alignment differ.
"""

import ctypes
import json

# Bumped on every change to a payload's layout or meaning, or to the
# services (core/src/wire.rs PROTOCOL_VERSION). Services carry it as the
# attribute `fleet-protocol`, and the agent's Hello carries it too.
PROTOCOL_VERSION = 8
PROTOCOL_ATTRIBUTE = "fleet-protocol"

MAX_ROBOTS = 128
MAX_OBSTACLES = 256
MAX_ATTRACTORS = 16
SONAR_RAYS = 24
GRAZE_WINDOW_RADIUS = 40
GRAZE_WINDOW = 2 * GRAZE_WINDOW_RADIUS + 1

# "No attractor" in i32 attractor fields.
NONE = -1

# RobotState, the u8 `state` of a Command.
WANDER, ACQUIRE, FOLLOW, SEEK_GOAL, DELIVER, CONSUME, GRAZE, FAILED = range(8)

# Event ids (core/src/channels.rs).
TICK_EVENT = 0  # on `tick`: a new step's slices are out
SHUTDOWN_EVENT = 1  # on `tick`: the run is over, exit
# On `to-arena` an agent notifies with its robot index as the event id.

Vec2 = ctypes.c_float * 2


def _named(name):
    """Give a structure the iceoryx2 type name of its Rust twin."""

    def mark(cls):
        cls.type_name = staticmethod(lambda: name)
        return cls

    return mark


@_named("fleet.ObstacleSeen.v2")
class ObstacleSeen(ctypes.Structure):
    _fields_ = [("centre", Vec2), ("radius", ctypes.c_float)]


@_named("fleet.AttractorSeen.v2")
class AttractorSeen(ctypes.Structure):
    _fields_ = [
        ("id", ctypes.c_int32),
        ("position", Vec2),
        ("mass", ctypes.c_float),
        ("carried", ctypes.c_uint32),
    ]


@_named("fleet.RobotSeen.v2")
class RobotSeen(ctypes.Structure):
    _fields_ = [("id", ctypes.c_uint32), ("position", Vec2)]


@_named("fleet.Perception.v5")
class Perception(ctypes.Structure):
    """One robot's slice for one step (arena -> agent)."""

    _fields_ = [
        ("t_published", ctypes.c_uint64),
        ("step", ctypes.c_uint32),
        ("robot", ctypes.c_uint32),
        ("position", Vec2),
        ("heading", Vec2),
        ("home", Vec2),
        ("attached", ctypes.c_int32),
        ("n_obstacles", ctypes.c_uint32),
        ("n_attractors", ctypes.c_uint32),
        ("n_robots", ctypes.c_uint32),
        ("n_sonar", ctypes.c_uint32),
        ("n_graze_rows", ctypes.c_uint32),
        ("graze_origin", ctypes.c_int32 * 2),
        ("graze_cell", ctypes.c_float),
        ("radio_drop_rate", ctypes.c_float),
        ("radio_range", ctypes.c_float),
        ("obstacles", ObstacleSeen * MAX_OBSTACLES),
        ("attractors", AttractorSeen * MAX_ATTRACTORS),
        ("robots", RobotSeen * MAX_ROBOTS),
        ("sonar", ctypes.c_float * SONAR_RAYS),
        ("sonar_max_range", ctypes.c_float),
        ("graze", (ctypes.c_uint64 * 2) * GRAZE_WINDOW),
    ]


@_named("fleet.Command.v2")
class Command(ctypes.Structure):
    """One robot's motor command for one step (agent -> arena)."""

    _fields_ = [
        ("t_published", ctypes.c_uint64),
        ("t_received", ctypes.c_uint64),
        ("t_computed", ctypes.c_uint64),
        ("t_sent", ctypes.c_uint64),
        ("step", ctypes.c_uint32),
        ("robot", ctypes.c_uint32),
        ("velocity", Vec2),
        ("state", ctypes.c_uint8),
        ("radio", ctypes.c_uint8),
        ("_pad", ctypes.c_uint8 * 2),
        ("target", ctypes.c_int32),
    ]


@_named("fleet.RadioMsg.v2")
class RadioMsg(ctypes.Structure):
    """One robot's radio message for one step (agent -> every agent)."""

    _fields_ = [
        ("step", ctypes.c_uint32),
        ("sender", ctypes.c_uint32),
        ("position", Vec2),
        ("goal", Vec2),
        ("busy", ctypes.c_uint8),
        ("has_goal", ctypes.c_uint8),
        ("_pad", ctypes.c_uint8 * 2),
    ]


@_named("fleet.Hello.v3")
class Hello(ctypes.Structure):
    """An agent announcing itself (agent -> arena). `flags` 0: it notifies
    the arena after every command (HELLO_COUNTS: it counts its commands in
    the fleet's step count instead, as the built-in agent does)."""

    _fields_ = [
        ("robot", ctypes.c_uint32),
        ("incarnation", ctypes.c_uint32),
        ("pid", ctypes.c_uint32),
        ("protocol", ctypes.c_uint32),
        ("flags", ctypes.c_uint32),
    ]


# In Hello.flags: the agent counts its commands (docs/wire.md). This agent does not.
HELLO_COUNTS = 1


# Every payload of this module, by its Rust name.
STRUCTURES = {
    cls.__name__: cls
    for cls in (ObstacleSeen, AttractorSeen, RobotSeen, Perception, Command, RadioMsg, Hello)
}

# Ports a service is built for (core/src/channels.rs): every robot twice
# over (a killed agent's replacement beside its not yet cleaned-up ports),
# and the other processes with spares.
_AGENT_PORTS = 2 * MAX_ROBOTS
_OTHER_PORTS = 6
MAX_NODES = _AGENT_PORTS + _OTHER_PORTS
# A subscriber buffer of the monitor's window of steps and some.
_RECORDED_BUFFER = 64 + 4
# Highest event id an event service carries.
EVENT_ID_MAX = MAX_ROBOTS + 2


def _pubsub(payload, publishers, subscribers, buffer, history):
    return {
        "kind": "publish_subscribe",
        "payload": payload.__name__,
        "max_publishers": publishers,
        "max_subscribers": subscribers,
        "subscriber_max_buffer_size": max(buffer, history),
        "history_size": history,
        "max_nodes": MAX_NODES,
    }


def _event(notifiers, listeners):
    return {
        "kind": "event",
        "max_notifiers": notifiers,
        "max_listeners": listeners,
        "event_id_max_value": EVENT_ID_MAX,
        "max_nodes": MAX_NODES,
    }


# The services an agent opens, by the name after `fleet/ID/` (`perception/I`
# for robot I), with the settings every process asks for: the first process
# to open a service creates it with these, and iceoryx2 takes settings given
# on open as minimums, so an agent asks for exactly what the Rust processes do.
SERVICES = {
    "perception/I": _pubsub(Perception, 2, 4 + _OTHER_PORTS, _RECORDED_BUFFER, 0),
    "command": _pubsub(Command, _AGENT_PORTS, _OTHER_PORTS, _RECORDED_BUFFER, 0),
    "radio": _pubsub(RadioMsg, _AGENT_PORTS, _AGENT_PORTS + _OTHER_PORTS, _RECORDED_BUFFER, 0),
    "hello": _pubsub(Hello, _AGENT_PORTS, _OTHER_PORTS, 4, 1),
    "tick": _event(2, _AGENT_PORTS + _OTHER_PORTS),
    "to-arena": _event(_AGENT_PORTS + _OTHER_PORTS, 2),
}


def service_name(fleet, service, robot=None):
    """`fleet/ID/SERVICE`, with `I` of `perception/I` replaced by `robot`."""
    if service.endswith("/I"):
        service = f"{service[:-1]}{robot}"
    return f"fleet/{fleet}/{service}"


def prefix(fleet):
    """The prefix of every iceoryx2 file of fleet `fleet` (core/src/isolation.rs)."""
    return f"fleet.{fleet}."


def node_name(fleet, robot):
    """The node name of robot `robot`'s agent: the arena and the launcher know it by this."""
    return f"fleet-{fleet}-agent-{robot}"


def arena_node_name(fleet):
    return f"fleet-{fleet}-arena"


def layout():
    """Every structure's type name, size, alignment and field offsets and
    sizes, and every service's settings."""
    structures = {}
    for name, cls in STRUCTURES.items():
        fields = {}
        for field, _ in cls._fields_:
            d = getattr(cls, field)
            fields[field] = {"offset": d.offset, "size": d.size}
        structures[name] = {
            "type_name": cls.type_name(),
            "size": ctypes.sizeof(cls),
            "align": ctypes.alignment(cls),
            "fields": fields,
        }
    return {
        "protocol": PROTOCOL_VERSION,
        "structures": structures,
        "services": SERVICES,
        "events": {"tick": TICK_EVENT, "shutdown": SHUTDOWN_EVENT},
        "none": NONE,
        "states": {
            "wander": WANDER,
            "acquire": ACQUIRE,
            "follow": FOLLOW,
            "seek_goal": SEEK_GOAL,
            "deliver": DELIVER,
            "consume": CONSUME,
            "graze": GRAZE,
            "failed": FAILED,
        },
    }


if __name__ == "__main__":
    print(json.dumps(layout(), indent=1, sort_keys=True))
