"""What a person watches: the tree ticking live (rich), or a log of events, or nothing.

The live view fits a small terminal (80x24): idle branches of the tree fold into one line each so
the running branch stays on screen, and a top-down map shows the obstacles near the rover, the
route and the heading. Everything it draws comes from the run's latest snapshot, so the last frame
shows the node states as the last tick left them.
"""

from __future__ import annotations

import math
import sys
from typing import Sequence

import numpy as np
import py_trees
from rich.console import Console, Group
from rich.live import Live
from rich.panel import Panel
from rich.table import Table
from rich.text import Text

from aroa_bt.app.runner import QuietView, Result, Run
from aroa_bt.app.snapshot import NodeState, node_states
from aroa_bt.behaviours.path import distance
from aroa_bt.core.frames import advance, rover_to_mission
from aroa_bt.core.record import Event
from aroa_bt.core.localisation import DEGRADED, LOST
from aroa_bt.core.zones import KEEPOUT
from aroa_bt.drivers.rover import Command

Status = py_trees.common.Status

_STYLE = {Status.SUCCESS: ("✓", "green"), Status.FAILURE: ("✕", "red"), Status.RUNNING: ("*", "bold yellow"),
          Status.INVALID: ("-", "dim")}
_ARROWS = "↑↗→↘↓↙←↖"  # heading clockwise from +y, in 45 deg steps


def command_text(command, parameter: float) -> str:
    """A command with its parameter in its unit: ``TURN_RIGHT 19.8 deg``, ``FORWARD 0.10 m/s``, ``STOP``."""
    if command in (Command.TURN_LEFT, Command.TURN_RIGHT):
        return f"{command.name} {parameter:.1f} deg"
    if command in (Command.FORWARD, Command.BACKWARD):
        return f"{command.name} {parameter:.2f} m/s"
    return command.name


def plural(n: int, word: str) -> str:
    return f"{n} {word}" if n == 1 else f"{n} {word}s"


def metres(value: float | None) -> str:
    return "not known" if value is None else f"{value} m"


def short(name: str) -> str:
    return name.rsplit(".", 1)[-1]


# --------------------------------------------------------------------------- the tree


def _children(nodes: Sequence[NodeState]) -> list[list[int]]:
    """Indices of each node's children (``nodes`` depth first, as ``snapshot.node_states``)."""
    kids: list[list[int]] = [[] for _ in nodes]
    stack: list[int] = []
    for i, n in enumerate(nodes):
        while stack and nodes[stack[-1]].depth >= n.depth:
            stack.pop()
        if stack:
            kids[stack[-1]].append(i)
        stack.append(i)
    return kids


def tree_lines(nodes: Sequence[NodeState], max_lines: int | None = None) -> list[Text]:
    """The tree as lines of text, at most ``max_lines``: the running nodes always shown.

    Folded step by step until it fits: (1) a branch without a running node shows only its top
    (with the count of nodes hidden under it); (2) consecutive such siblings share one line;
    (3) lines far from the running nodes give way to a "⋮ N lines more" line. With no node running (the
    mission's end) the nodes the last tick visited count as running.
    """
    if not nodes:
        return []
    kids = _children(nodes)
    focus = [n.status == Status.RUNNING for n in nodes]
    if not any(focus):
        focus = [n.status != Status.INVALID for n in nodes]
    holds = list(focus)  # the subtree under i holds a focus node
    for i in range(len(nodes) - 1, -1, -1):
        holds[i] = holds[i] or any(holds[k] for k in kids[i])
    size = [1] * len(nodes)
    for i in range(len(nodes) - 1, -1, -1):
        size[i] += sum(size[k] for k in kids[i])

    # Each item: ("node", index, hidden) or ("group", [indices]).
    def layout(fold: bool, group: bool) -> list[tuple]:
        out: list[tuple] = []

        def visit(i: int) -> None:
            if fold and not holds[i] and kids[i]:
                out.append(("node", i, size[i] - 1))
                return
            out.append(("node", i, 0))
            run: list[int] = []
            for k in kids[i]:
                if group and not holds[k]:
                    run.append(k)
                    continue
                if run:
                    _flush(run)
                    run = []
                visit(k)
            if run:
                _flush(run)

        def _flush(run: list[int]) -> None:
            if len(run) == 1:
                out.append(("node", run[0], size[run[0]] - 1 if fold else 0))
                if not fold:
                    for k in kids[run[0]]:
                        visit(k)
            else:
                out.append(("group", run))

        visit(0)
        return out

    items = layout(False, False)
    for fold, group in ((True, False), (True, True)):
        if max_lines is None or len(items) <= max_lines:
            break
        items = layout(fold, group)
    lines = [_line(nodes, it) for it in items]
    if max_lines is None or len(lines) <= max_lines:
        return lines
    return _window(lines, [it[0] == "node" and focus[it[1]] for it in items], max_lines)


def _line(nodes: Sequence[NodeState], item: tuple) -> Text:
    if item[0] == "group":
        run = item[1]
        n0 = nodes[run[0]]
        text = Text("  " * n0.depth)
        for k in run:
            mark, style = _STYLE[nodes[k].status]
            text.append(mark, style=style)
        text.append(f" {len(run)} idle: " + ", ".join(nodes[k].name for k in run), style="dim")
        return text
    _, i, hidden = item
    n = nodes[i]
    mark, style = _STYLE[n.status]
    text = Text("  " * n.depth)
    text.append(f"{mark} {short(n.name)}", style=style)
    if hidden:
        text.append(f" +{hidden}", style="dim")
    if n.feedback and n.status != Status.INVALID:
        text.append(f"  {n.feedback}", style="yellow" if n.status == Status.RUNNING else "dim")
    return text


def _window(lines: list[Text], focus: list[bool], max_lines: int) -> list[Text]:
    """At most ``max_lines``: every focus line, then the lines nearest to them; each gap left
    becomes one "⋮ N lines more" line."""
    keep = {0} | {i for i, f in enumerate(focus) if f}
    order = sorted(range(len(lines)), key=lambda i: min(abs(i - j) for j in keep))

    def count(sel: set[int]) -> int:
        gaps = sum(1 for i in range(len(lines)) if i not in sel and (i == 0 or i - 1 in sel))
        return len(sel) + gaps

    deepest = sorted(keep - {0})
    while deepest and count({0} | set(deepest)) > max_lines:
        deepest.pop(0)  # too many running nodes: the deepest, where the action is, stay
    keep = {0} | set(deepest)
    chosen = set(keep)
    for i in order:
        if i not in chosen and count(chosen | {i}) <= max_lines:
            chosen.add(i)
    out: list[Text] = []
    i = 0
    while i < len(lines):
        if i in chosen:
            out.append(lines[i])
            i += 1
            continue
        j = i
        while j < len(lines) and j not in chosen:
            j += 1
        out.append(Text(f"⋮ {plural(j - i, 'line')} more", style="dim"))
        i = j
    return out


def tree_renderable(tree: py_trees.behaviour.Behaviour | Sequence[NodeState], max_lines: int | None = None) -> Text:
    """The tree (a root, or the ``nodes`` of a snapshot) with each node's status; at most
    ``max_lines`` lines, the running branch always among them."""
    nodes = node_states(tree) if isinstance(tree, py_trees.behaviour.Behaviour) else tuple(tree)
    return _block(tree_lines(nodes, max_lines))


def _block(lines: list[Text]) -> Text:
    """Lines as one text, each cut at the panel's edge rather than wrapped (a wrapped line would
    push the running branch off a small terminal)."""
    text = Text("\n").join(lines)
    text.no_wrap, text.overflow = True, "ellipsis"
    return text


# --------------------------------------------------------------------------- the map


def map_lines(snap, params, cols: int, rows: int, scale: float = 0.15, zones: tuple = ()) -> list[Text]:
    """A top-down map, ``cols`` x ``rows`` characters (``scale`` m per column, twice that per row:
    terminal cells are about twice as tall as wide), centred on the rover, +y up: obstacles ``#``
    (from the local map, or from the scan when the tree keeps none), free floor ``.``, the
    mission's ``zones`` under them (keepout ``x``, slow ``~``), the route (``o`` waypoints, ``*``
    inserted ones, ``·`` the legs), the rover as an arrow along its heading."""
    pose = snap.pose if snap is not None else None
    if pose is None or cols < 3 or rows < 3:
        return [Text("no pose", style="dim")]
    sx, sy = scale, 2 * scale
    # Centred a little ahead of the rover: what lies ahead matters more than what is behind.
    ahead = min(cols * sx, rows * sy) / 4
    cx, cy = advance(pose.x, pose.y, pose.heading, ahead)
    x0, y0 = cx - cols * sx / 2, cy + rows * sy / 2  # left edge, top edge

    def cell(x: float, y: float) -> tuple[int, int] | None:
        c, r = int(math.floor((x - x0) / sx)), int(math.floor((y0 - y) / sy))
        return (r, c) if 0 <= c < cols and 0 <= r < rows else None

    chars = [[" "] * cols for _ in range(rows)]
    styles = [[""] * cols for _ in range(rows)]
    # The map that lasts first (what the rover saw and left behind), the window's newest over it.
    maps = [m for m in (snap.lasting_map, snap.local_map) if m is not None]
    for m in maps:
        occ = 128 + params.map_occupied * 127 / params.map_logodds_max
        free = 128 - params.map_free * 128 / params.map_logodds_min
        g, res = m.grid, m.resolution
        for r in range(rows):
            ya, yb = y0 - (r + 1) * sy, y0 - r * sy
            iy0, iy1 = max(0, int((ya - m.origin[1]) / res)), min(g.shape[0], int(math.ceil((yb - m.origin[1]) / res)))
            for c in range(cols):
                xa, xb = x0 + c * sx, x0 + (c + 1) * sx
                ix0, ix1 = max(0, int((xa - m.origin[0]) / res)), min(g.shape[1], int(math.ceil((xb - m.origin[0]) / res)))
                if iy1 <= iy0 or ix1 <= ix0:
                    continue
                block = g[iy0:iy1, ix0:ix1]
                if block.max() >= occ:
                    chars[r][c], styles[r][c] = "#", "bold red"
                elif block.min() <= free:
                    chars[r][c], styles[r][c] = ".", "dim"
    if not maps and snap.scan is not None:
        scan = snap.scan
        if scan.wide is not None:
            off, fwd = scan.wide.hit_points()
        else:
            ok = np.isfinite(scan.column_nearest)
            off, fwd = scan.column_offsets[ok], scan.column_nearest[ok]
        for o, f in zip(np.asarray(off, float), np.asarray(fwd, float)):
            at = cell(*rover_to_mission(pose.x, pose.y, pose.heading, float(o), float(f)))
            if at is not None:
                chars[at[0]][at[1]], styles[at[0]][at[1]] = "#", "bold red"
    for z in zones:  # where the map shows nothing or free floor: the zone it lies in
        mark = ("x", "red") if z.type == KEEPOUT else ("~", "yellow")
        xs, ys = [q[0] for q in z.polygon], [q[1] for q in z.polygon]
        rs = range(max(0, int((y0 - max(ys)) / sy)), min(rows, int((y0 - min(ys)) / sy) + 1))
        cs = range(max(0, int((min(xs) - x0) / sx)), min(cols, int((max(xs) - x0) / sx) + 1))
        for r in rs:
            for c in cs:
                if chars[r][c] in " ." and z.contains(x0 + (c + 0.5) * sx, y0 - (r + 0.5) * sy):
                    chars[r][c], styles[r][c] = mark
    # The route: legs from the rover through every waypoint, then the waypoints over them.
    pts = [(pose.x, pose.y)] + [(w.x, w.y) for w in snap.route]
    for (ax, ay), (bx, by) in zip(pts, pts[1:]):
        n = max(1, int(math.hypot(bx - ax, by - ay) / (sx / 2)))
        for k in range(n + 1):
            at = cell(ax + (bx - ax) * k / n, ay + (by - ay) * k / n)
            if at is not None and chars[at[0]][at[1]] in " .":
                chars[at[0]][at[1]], styles[at[0]][at[1]] = "·", "blue"
    for w in snap.route:
        at = cell(w.x, w.y)
        if at is not None:
            chars[at[0]][at[1]], styles[at[0]][at[1]] = ("*", "bold magenta") if w.inserted else ("o", "bold blue")
    at = cell(pose.x, pose.y)
    if at is not None:
        chars[at[0]][at[1]] = _ARROWS[int(round(pose.heading / 45.0)) % 8]
        styles[at[0]][at[1]] = "bold green"
    out = []
    for r in range(rows):
        t = Text()
        for c in range(cols):
            t.append(chars[r][c], style=styles[r][c] or None)
        out.append(t)
    return out


# --------------------------------------------------------------------------- the summary


def laps_text(done: int, laps: int | None) -> str:
    """``lap 2 of 3`` (the lap under way), or of a patrol until stopped ``lap 2 (forever)``."""
    return f"lap {done + 1} of {laps}" if laps is not None else f"lap {done + 1} (forever)"


def summary_lines(result: Result, repeat: int | None = 1) -> list[str]:
    """The result in a few lines; ``repeat``: the mission's laps (None: forever), said when not 1."""
    lines = [("ARRIVED" if result.arrived else "NOT ARRIVED") + f": {result.reason}",
             f"sim time {result.sim_time_s:.1f} s, wall {result.wall_time_s:.1f} s, {result.ticks} ticks, "
             f"path {result.path_length_m:.2f} m"]
    err = f"final error: estimated {metres(result.final_error_est_m)}"
    if result.final_error_true_m is not None:
        err += (f", true {metres(result.final_error_true_m)}; collisions {result.collisions}, "
                f"min clearance {metres(result.min_clearance_m)}")
    lines.append(err)
    inserted = " ".join(f"({x:.2f}, {y:.2f})" for x, y, *_ in result.inserted_waypoints)
    lines.append(f"obstacle stops {result.stops}, static {result.static_confirmations}, inserted "
                 f"{len(result.inserted_waypoints)}{' ' + inserted if inserted else ''}, "
                 f"commands {sum(result.commands.values())}"
                 + (f" ({', '.join(f'{k} {v}' for k, v in result.commands.items())})" if result.commands else ""))
    if repeat != 1:
        lines.append(f"laps done {result.laps_done}" + (f" of {repeat}" if repeat is not None else " (forever)"))
    return lines


class LogView(QuietView):
    """One line per event, for logs and non-terminals: printed as the event happens (on the
    tick's thread), so it needs no snapshot."""

    def __init__(self, stream=None) -> None:
        self.stream = stream or sys.stdout

    def start(self, run: Run) -> None:
        print(f"mission {run.mission.name}: tree {run.mission.tree.name}, {plural(len(run.route), 'waypoint')}",
              file=self.stream, flush=True)
        run.record.subscribe(self._event)

    def _event(self, ev: Event) -> None:
        print(f"[{ev.t:8.2f} s] {ev.text}", file=self.stream, flush=True)

    def stop(self, run: Run, result: Result) -> None:
        for line in summary_lines(result, run.mission.repeat):
            print(line, file=self.stream)


# --------------------------------------------------------------------------- the live view


class LiveView(QuietView):
    """The tree redrawn beside the rover's state, a map and the latest events, fitted to the
    terminal's size. Frames are drawn on rich's refresh thread from the run's latest snapshot, up
    to ``max_fps``: the tick never waits for the terminal. Only the snapshot is read there (and
    the mission and parameters, fixed at the start)."""

    needs_snapshot = True

    def __init__(self, console: Console | None = None, max_fps: float = 10.0) -> None:
        self.console = console or Console()
        self.max_fps = max_fps
        self.live: Live | None = None
        self._run: Run | None = None
        self._result: Result | None = None

    def start(self, run: Run) -> None:
        self._run = run
        self.live = Live(console=self.console, get_renderable=self._frame, auto_refresh=True,
                         refresh_per_second=self.max_fps, transient=False, vertical_overflow="crop")
        self.live.start()

    def stop(self, run: Run, result: Result) -> None:
        if self.live is not None:
            # From the last snapshot: the node states as the last tick left them, not reset.
            self._result = result
            self.live.refresh()
            self.live.stop()
        for line in summary_lines(result, run.mission.repeat):
            self.console.print(line)

    def _frame(self):
        try:
            return self.render(self._run, self._result)
        except Exception as e:  # noqa: BLE001 - a drawing error must not end the refresh thread
            return Text(f"view error: {type(e).__name__}: {e}", style="red")

    def render(self, run: Run, result: Result | None = None) -> Table:
        """One frame, the terminal's size; ``result`` when the mission has ended."""
        width, height = self.console.size
        height = max(12, height - 1)  # a line for the cursor below the frame
        snap = run.snapshot
        if snap is None:
            return Text(f"tree {run.mission.tree.name}: waiting for the first tick", style="dim")
        nodes = snap.nodes
        right = max(38, min(56, width // 2 - 2))
        title = f"tree {run.mission.tree.name}  t={snap.t:.1f} s"
        if result is not None:
            title += "  ARRIVED" if result.arrived else "  NOT ARRIVED"
        tree = Panel(tree_renderable(nodes, max_lines=height - 2), title=title,
                     height=height, title_align="left")
        state = self._state(run, snap, right)
        state_h = len(state.renderable.rows) + 2 if isinstance(state.renderable, Table) else 8
        map_h = max(5, min(13, (height - state_h) * 2 // 3))
        events_h = height - state_h - map_h
        side: list = [state, self._map(run, snap, right - 4, map_h)]
        if events_h >= 3:
            side.append(self._events(snap, events_h))
        grid = Table.grid(expand=True)
        grid.add_column(ratio=1)
        grid.add_column(width=right)
        grid.add_row(tree, Group(*side))
        return grid

    def _state(self, run: Run, snap, width: int) -> Panel:
        t = Table.grid(padding=(0, 1))
        t.add_column(style="bold", no_wrap=True)
        t.add_column(no_wrap=True, overflow="ellipsis", max_width=max(10, width - 12))
        tel = snap.telemetry
        pose = snap.pose if snap.pose is not None else (tel.pose if tel is not None else None)
        if pose is not None:
            # The localisation's state on the pose's row: the 80 x 24 panel has no row to spare.
            loc = snap.localisation
            row = Text(f"{pose.x:+.2f}, {pose.y:+.2f} m {pose.heading:+.1f} deg")
            if loc is not None:
                row.append(f" {loc.state}" + (f": {loc.reason}" if loc.reason else ""),
                           style="red" if loc.state in (LOST, DEGRADED) else "green")
            t.add_row("pose", row)
        if tel is not None:
            t.add_row("state", f"{tel.state.name}, {snap.t - tel.stamp:.2f} s old")
        else:
            t.add_row("pose", "no telemetry")
        tp = snap.true_pose
        if tp is not None:
            t.add_row("true", f"{tp.x:+.2f}, {tp.y:+.2f} m {tp.heading:+.1f} deg")
        route = snap.route
        names = [f"({w.x:.2f}, {w.y:.2f})" + ("*" if w.inserted else "") for w in route]
        t.add_row("route", (plural(len(names), "waypoint") + ": " + " → ".join(names)) if names else "done")
        if route.patrol and route.laps != 1:
            t.add_row("patrol", laps_text(route.lap, route.laps) if names else f"{route.lap} laps done")
        scan = snap.scan
        if scan is not None:
            text = f"valid {scan.valid_fraction:.0%}" + (" BLIND" if scan.blind else "")
            front = route.front
            if front is not None and pose is not None:
                a = scan.assess(distance(pose, front), run.params.near_threshold, run.params.side_split_offset)
                text += (f", obstacle at {a.nearest_m:.2f} m ({a.nearest_offset_m:+.2f} m)" if a.obstacle
                         else f", clear to {distance(pose, front):.2f} m")
            t.add_row("scan", Text(text, style="red" if scan.blind else ""))
        else:
            t.add_row("scan", "no frame")
        sent = snap.sent
        t.add_row("command", command_text(sent.command, sent.parameter) if sent is not None and sent.command else "-")
        link, cam = snap.link, snap.camera
        health = Text()
        for name, h in (("link", link), ("camera", cam)):
            health.append(f"{name} ")
            health.append("-" if h is None else "ok" if h.ok else h.reason, style="green" if h and h.ok else "red")
            health.append("  ")
        t.add_row("health", health)
        return Panel(t, title="rover", title_align="left")

    def _map(self, run: Run, snap, cols: int, height: int) -> Panel:
        scale = 0.15
        lines = map_lines(snap, run.params, cols, height - 2, scale, run.mission.zones)
        src = "map" if snap.local_map is not None else "scan"
        return Panel(_block(lines), height=height, title_align="left", title=f"{src} {scale:g} m/char",
                     subtitle="# obstacle o waypoint", subtitle_align="right")

    def _events(self, snap, height: int) -> Panel:
        lines = [Text(f"{ev.t:6.1f} s {ev.text}") for ev in snap.events[-(height - 2):]]
        return Panel(_block(lines) if lines else Text("-"), title="events", height=height,
                     title_align="left")


def make_view(kind: str | None, console: Console | None = None):
    console = console or Console()
    if kind is None:
        kind = "live" if console.is_terminal else "log"
    return {"live": lambda: LiveView(console), "log": LogView, "quiet": QuietView}[kind]()
