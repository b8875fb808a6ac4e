"""Missions in YAML: which tree, which route, which rover and camera, which world, which parameters.

    tree: aroa                     # a packaged tree by name, or a path to an XML file
    waypoints: [[0, 2], [1, 2]]    # mission frame, m (or waypoints_file: route.txt, `x y` per line);
                                   # a waypoint may be {x, y, heading, wait, action: snapshot, name}
    repeat: 3                      # laps of the waypoints (a patrol); `forever`: until stopped
    home: {x: 0, y: 0, via: retrace}   # default: the start; via plan: straight, planned on the map
    on_failure: stop               # or home: a mission given up turns for home (a low battery always does)
    zones: [{type: keepout, polygon: [[1, 0], [2, 0], [2, 1]]}, {type: slow, polygon: [...], speed: 0.05}]
    start: {x: 0, y: 0, heading: 0}   # uncertain: true: searched for round there before moving
    rover: {driver: sim}           # or {driver: arduino, port: /dev/ttyUSB0, baud: 57600}
    camera: {driver: sim}          # or {driver: kinect2} / {driver: replay, source: frames/, ...};
                                   # calibration: ir.yaml and depth_correction: depth.yaml from `aroa calibrate`
    world: worlds/box.yaml         # for the simulator, relative to this file
    map: office.yaml               # a ROS map_server map to start from and localise against
    params: {confirm_wait: 1.0}    # overrides of `aroa params`
    ros2: {namespace: /rover1}     # on a ROS 2 graph over Zenoh (aroa_bt.app.ros2.config)

Every key, what it takes and what it means: ``aroa_bt.app.mission_schema`` (``aroa mission
schema``). Everything is checked when the file is loaded; an error names the file, the key and
what was expected, and nothing runs.
"""

from __future__ import annotations

import json
from dataclasses import dataclass, field, replace
from pathlib import Path
from typing import Any, Mapping

from aroa_bt.app.ros2.config import Ros2Config
from aroa_bt.app.ros2.config import from_mapping as ros2_config
from aroa_bt.app.tree import Pin, aroa_nodes, handlers, packaged_trees, resolve_tree, validate
from aroa_bt.core.errors import InputError
from aroa_bt.core.home import HOME, PLAN, RETRACE, STOP, Home
from aroa_bt.core.inputs import COORDINATE_LIMIT_M, known_keys, mapping, number, read_text, read_yaml
from aroa_bt.core.params import Params
from aroa_bt.core.route import Route
from aroa_bt.core.zones import KEEPOUT, Zone, zones_from
from aroa_bt.core.waypoints import Waypoint, read_waypoints_file, waypoint_from
from aroa_bt.drivers.rover import Pose
from aroa_bt.perception.map_file import MapFileContents, read_map

MISSION_KEYS = ("name", "description", "tree", "waypoints", "waypoints_file", "start", "rover", "camera",
                "world", "params", "ros2", "map", "repeat", "home", "on_failure", "zones")
#: The most laps a patrol may be given by number (more is ``forever``).
REPEAT_LIMIT = 100_000
ROVER_DRIVERS = {"sim": (), "arduino": ("port", "baud")}
CAMERA_DRIVERS = {"sim": (), "kinect2": ("serial", "calibration", "depth_correction"),
                  "replay": ("source", "topic", "depth_scale", "rate", "loop", "calibration", "depth_correction")}


@dataclass(frozen=True)
class Mission:
    file: Path
    name: str
    tree: Path
    waypoints: tuple[Waypoint, ...]
    start: Pose
    rover: Mapping[str, Any]
    camera: Mapping[str, Any]
    world: Path | None
    params: Params
    description: str = ""
    uses_sim: bool = field(default=False)
    #: The ``ros2:`` block (None: no ROS 2 unless ``--ros2``).
    ros2: Ros2Config | None = None
    #: The ``map:`` loaded (None without one).
    map: MapFileContents | None = None
    #: ``start.uncertain``: the start pose is only roughly known (the localisation searches round it).
    start_uncertain: bool = False
    #: Laps of the waypoints (``repeat:``; None: until stopped).
    repeat: int | None = 1
    #: Home (``home:``, the start unless given) and what a failed mission does (``on_failure:``).
    home: Home | None = None
    #: Keepout and slow zones (``zones:``).
    zones: tuple[Zone, ...] = ()
    #: A resumed mission's laps done and the waypoint it carries on from (``resumed``).
    resume_from: tuple[int, int] = (0, 0)

    def route(self) -> Route:
        """The route the mission starts with."""
        laps, first = self.resume_from
        return Route.patrolling(self.waypoints, self.repeat, lap=laps, first=first)


def resumed(mission: Mission, path: str | Path) -> Mission:
    """``mission`` carried on from where the run that wrote the result ``path`` (``aroa run
    --result``) left it: from the first of its waypoints not reached in the lap under way, the
    laps done counted, from the pose it ended at. The checks name the file and the key."""
    file = Path(path)
    f = str(file)
    try:
        data = json.loads(read_text(file, "result"))
    except json.JSONDecodeError as e:
        raise InputError(f, f"line {e.lineno}", f"not a result file (JSON): {e.msg}") from None
    data = mapping(data, f, "", "a result written by `aroa run --result`")
    if data.get("mission", mission.name) != mission.name:
        raise InputError(f, "mission", f"the result of mission {data['mission']!r}, not of {mission.name!r}; "
                         "expected the result of this mission's run")
    if data.get("arrived") is True:
        raise InputError(f, "arrived", "that run arrived: nothing is left to resume")
    n = len(mission.waypoints)
    nxt = data.get("next_waypoint")
    if isinstance(nxt, bool) or not isinstance(nxt, int) or not 0 <= nxt < n:
        raise InputError(f, "next_waypoint", f"expected the index of one of the mission's {n} waypoints "
                         f"(0 to {n - 1}), got {nxt!r}")
    laps = data.get("laps_done", 0)
    if isinstance(laps, bool) or not isinstance(laps, int) or laps < 0 or (
            mission.repeat is not None and laps >= mission.repeat):
        raise InputError(f, "laps_done", f"expected the laps done, 0 to {(mission.repeat or laps + 1) - 1}, "
                         f"got {laps!r}")
    pose = data.get("final_pose")
    if not (isinstance(pose, list) and len(pose) == 3):
        raise InputError(f, "final_pose", f"expected [x, y, heading], got {pose!r}")
    x, y = (number(v, f, f"final_pose[{i}]", "m", limit=COORDINATE_LIMIT_M) for i, v in enumerate(pose[:2]))
    heading = number(pose[2], f, "final_pose[2]", "deg", low=-180.0, high=180.0)
    return replace(mission, start=Pose(x, y, heading), start_uncertain=False, resume_from=(laps, nxt))


def load_mission(path: str | Path) -> Mission:
    file = Path(path)
    data = read_yaml(file, "mission")
    f = str(file)
    data = mapping(data, f, "", "a mission: tree, waypoints, start, rover, camera, world, params")
    known_keys(data, MISSION_KEYS, f, "")
    base = file.resolve().parent

    tree = _tree(data, f, base)
    pins = validate(tree)
    waypoints = _waypoints(data, f, base)
    _asks_handled(waypoints, data, tree, f)
    start, start_uncertain = _start(data.get("start"), f)
    prior = read_map(base / _text(data["map"], f, "map")) if "map" in data else None
    rover = _driver(data.get("rover"), f, "rover", ROVER_DRIVERS)
    camera = _driver(data.get("camera"), f, "camera", CAMERA_DRIVERS)
    if camera["driver"] == "replay" and "source" not in camera:
        raise InputError(f, "camera.source", "missing; expected the folder or file of recorded depth frames "
                         "to replay, relative to the mission")
    if rover["driver"] == "arduino" and "port" not in rover:
        raise InputError(f, "rover.port", "missing; expected the serial port of the rover, e.g. /dev/ttyUSB0")
    uses_sim = rover["driver"] == "sim" or camera["driver"] == "sim"
    if uses_sim and rover["driver"] != camera["driver"]:
        raise InputError(f, "camera.driver", "the simulated camera sees the simulated rover's world: "
                         "use `sim` for both rover and camera, or neither")
    world = None
    if "world" in data:
        world = (base / _text(data["world"], f, "world")).resolve()
        if not world.is_file():
            raise InputError(f, "world", f"world file not found: {world}")
        if uses_sim:
            from aroa_bt.drivers.sim.world import load_world
            load_world(world)  # checked now, so a bad world stops the mission before anything moves
    zones = zones_from(data["zones"], f) if "zones" in data else ()
    home = _home(data, start, f)
    # A home given; the start (home by default) may be in one: the rover leaves it first.
    _tree_does(zones, home, tree, data, f)
    params = Params.from_mapping(data.get("params"), file=f)
    _outside_keepout(waypoints, home if "home" in data else None, zones, params, f)
    _not_pinned(data.get("params") or {}, pins, f)
    return Mission(file=file, name=_text(data.get("name", file.stem), f, "name"), tree=tree,
                   waypoints=tuple(waypoints), start=start, rover=rover, camera=camera, world=world,
                   params=params, description=str(data.get("description") or ""),
                   uses_sim=uses_sim, ros2=ros2_config(data["ros2"], f) if "ros2" in data else None,
                   map=prior, start_uncertain=start_uncertain, repeat=_repeat(data.get("repeat", 1), f),
                   home=home, zones=zones)


def _not_pinned(overrides: Mapping[str, Any], pins: list[Pin], f: str) -> None:
    """A parameter the tree pins (a constant on the node's port) would not reach that node: setting
    it in the mission is a mistake, not a silent no-op."""
    pins = [p for p in pins if p.param in overrides]
    if pins:
        name = pins[0].param
        where = "; ".join(str(p) for p in pins if p.param == name)
        raise InputError(f, f"params.{name}", f"the tree pins it ({where}), so the mission's value would not "
                         "reach it; expected a parameter the tree reads (remove it here, or run a copy of the "
                         "tree without the pin)")


def _text(value: Any, f: str, key: str) -> str:
    if not isinstance(value, str) or not value.strip():
        raise InputError(f, key, f"expected text, got {value!r}")
    return value


def _tree(data: Mapping[str, Any], f: str, base: Path) -> Path:
    name = _text(data.get("tree", "aroa"), f, "tree")
    try:
        return resolve_tree(name, relative_to=base)
    except InputError as e:
        raise InputError(f, "tree", f"no tree {name!r} ({e.file} not found); expected a packaged tree "
                         f"({', '.join(packaged_trees())}) or the path of an XML file") from None


def _waypoints(data: Mapping[str, Any], f: str, base: Path) -> list[Waypoint]:
    if ("waypoints" in data) == ("waypoints_file" in data):
        raise InputError(f, "waypoints", "expected exactly one of `waypoints` (a list of [x, y] or {x, y, heading, wait, "
                         "action}) or `waypoints_file`")
    if "waypoints_file" in data:
        return read_waypoints_file(base / _text(data["waypoints_file"], f, "waypoints_file"))
    raw = data["waypoints"]
    if not isinstance(raw, list) or not raw:
        raise InputError(f, "waypoints", f"expected a non-empty list of [x, y] in m, got {raw!r}")
    return [waypoint_from(p, f, f"waypoints[{i}]", i) for i, p in enumerate(raw)]


def _asks_handled(waypoints: list[Waypoint], data: Mapping[str, Any], tree: Path, f: str) -> None:
    """Every heading, wait and action a waypoint asks for has a node of the tree to do it."""
    if not any(w.asks for w in waypoints):
        return  # a plain route: the tree need not be read again
    done_by = handlers(tree)
    actions = sorted(a for a in {getattr(c, "HANDLES", None) for c in aroa_nodes().values()} - {None, "heading", "wait"})
    for w in waypoints:
        for ask in w.asks:
            if ask in done_by:
                continue
            key = f"waypoints[{w.index}].{ask if ask in ('heading', 'wait') else 'action'}"
            if ask not in actions and ask not in ("heading", "wait"):
                raise InputError(f, key, f"unknown action {ask!r}; expected one of: {', '.join(actions)}")
            raise InputError(f, key, f"the tree {data.get('tree', 'aroa')!r} ({tree.name}) has no node that does "
                             f"{ask!r} at a waypoint; expected a tree with one (the aroa tree does "
                             f"heading, wait and {', '.join(actions)})")


def _outside_keepout(waypoints: list[Waypoint], home: Home | None, zones: tuple[Zone, ...], p: Params,
                     f: str) -> None:
    """No waypoint, nor ``home``, inside a keepout zone: the rover could never get there. Nor a
    waypoint so near one that the rover, arrived within the waypoint radius, would sweep into it
    turning in place for the next leg."""
    from aroa_bt.perception.planner import turn_radius

    room = turn_radius(p) + p.waypoint_radius
    for z in zones:
        if z.type != KEEPOUT:
            continue
        for w in waypoints:
            if z.contains(w.x, w.y):
                raise InputError(f, f"waypoints[{w.index}]", f"({w.x:g}, {w.y:g}) is inside the keepout zone "
                                 f"{z.label}; expected waypoints outside every keepout zone")
            if z.reaches(w.x, w.y, room):
                raise InputError(f, f"waypoints[{w.index}]", f"({w.x:g}, {w.y:g}) is {z.boundary_distance(w.x, w.y):.2f} m "
                                 f"from the keepout zone {z.label}: the rover turning in place there would sweep "
                                 f"into it; expected waypoints at least {room:.2f} m from every keepout zone "
                                 "(its turning circle and the waypoint radius)")
        if home is not None and z.contains(home.x, home.y):
            raise InputError(f, "home", f"({home.x:g}, {home.y:g}) is inside the keepout zone {z.label}; "
                             "expected home outside every keepout zone (it is the start unless given)")


def _tree_does(zones: tuple[Zone, ...], home: Home, tree: Path, data: Mapping[str, Any], f: str) -> None:
    """Zones and ``on_failure: home`` have a node of the tree to honour them: a keepout zone a tree
    ignored would be driven into."""
    needs = {z.type: f"zones[{z.index}]" for z in reversed(zones)}
    if home.on_failure == HOME:
        needs["home"] = "on_failure"
    if not needs:
        return
    done_by = handlers(tree)
    for what, key in needs.items():
        if what not in done_by:
            raise InputError(f, key, f"the tree {data.get('tree', 'aroa')!r} ({tree.name}) has no node for "
                             f"{'going home' if what == 'home' else what + ' zones'}; expected a tree with one "
                             "(the aroa tree has them)")


def _repeat(raw: Any, f: str) -> int | None:
    if raw == "forever":
        return None
    if isinstance(raw, bool) or not isinstance(raw, int) or not 1 <= raw <= REPEAT_LIMIT:
        raise InputError(f, "repeat", f"expected a whole number of laps, 1 to {REPEAT_LIMIT}, or `forever`, "
                         f"got {raw!r}")
    return raw


def _home(data: Mapping[str, Any], start: Pose, f: str) -> Home:
    on_failure = data.get("on_failure", STOP)
    if on_failure not in (STOP, HOME):
        raise InputError(f, "on_failure", f"expected stop or home, got {on_failure!r}")
    raw = mapping(data.get("home", {}), f, "home", "x and y in m (default: the start), via: retrace or plan")
    known_keys(raw, ("x", "y", "via"), f, "home")
    via = raw.get("via", RETRACE)
    if via not in (RETRACE, PLAN):
        raise InputError(f, "home.via", f"expected retrace (back along the track driven) or plan (straight, "
                         f"planned round what the map holds), got {via!r}")
    x = number(raw.get("x", start.x), f, "home.x", "m", limit=COORDINATE_LIMIT_M)
    y = number(raw.get("y", start.y), f, "home.y", "m", limit=COORDINATE_LIMIT_M)
    return Home(x, y, via, on_failure)


def _start(raw: Any, f: str) -> tuple[Pose, bool]:
    if raw is None:
        return Pose(0.0, 0.0, 0.0), False
    raw = mapping(raw, f, "start", "x and y in m, heading in deg, uncertain: true or false")
    known_keys(raw, ("x", "y", "heading", "uncertain"), f, "start")
    uncertain = raw.get("uncertain", False)
    if not isinstance(uncertain, bool):
        raise InputError(f, "start.uncertain", f"expected true or false, got {uncertain!r}")
    return (Pose(number(raw.get("x", 0.0), f, "start.x", "m"), number(raw.get("y", 0.0), f, "start.y", "m"),
                 number(raw.get("heading", 0.0), f, "start.heading", "deg", low=-180.0, low_open=True, high=180.0)),
            uncertain)


#: What each driver setting is: text (a port or a file, relative to the mission), a number, a flag.
_TEXT = ("port", "serial", "source", "topic", "calibration", "depth_correction")
_NUMBERS = {"baud": ("baud", 1200.0, False), "rate": ("Hz", 0.0, True), "depth_scale": ("m per unit", 0.0, True)}


def _driver(raw: Any, f: str, key: str, drivers: Mapping[str, tuple[str, ...]]) -> dict[str, Any]:
    if raw is None:
        return {"driver": "sim"}
    raw = mapping(raw, f, key, f"`driver:` one of {', '.join(drivers)}")
    name = raw.get("driver", "sim")
    if not isinstance(name, str) or name not in drivers:
        raise InputError(f, f"{key}.driver", f"expected one of {', '.join(drivers)}, got {name!r}")
    known_keys(raw, ("driver",) + drivers[name], f, key)
    out = dict(raw)
    out["driver"] = name
    for k in _TEXT:
        if k in out:
            out[k] = _text(out[k], f, f"{key}.{k}")
    for k, (unit, low, open_) in _NUMBERS.items():
        if k in out:
            out[k] = number(out[k], f, f"{key}.{k}", unit, low=low, low_open=open_)
    if "baud" in out:
        out["baud"] = int(out["baud"])
    if "loop" in out and not isinstance(out["loop"], bool):
        raise InputError(f, f"{key}.loop", f"expected true or false, got {out['loop']!r}")
    return out
