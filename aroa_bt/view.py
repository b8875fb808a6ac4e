"""What a person watches: the tree ticking live (rich), or a log of events, or nothing."""

from __future__ import annotations

import sys
import time

import py_trees
from rich.console import Console, Group
from rich.live import Live
from rich.panel import Panel
from rich.table import Table
from rich.text import Text
from rich.tree import Tree

from aroa_bt.behaviours.path import distance
from aroa_bt.record import Event
from aroa_bt.runner import QuietView, Result, Run

Status = py_trees.common.Status

_STYLE = {Status.SUCCESS: ("✓", "green"), Status.FAILURE: ("✕", "red"), Status.RUNNING: ("*", "bold yellow"),
          Status.INVALID: ("-", "dim")}


def short(name: str) -> str:
    return name.rsplit(".", 1)[-1]


def tree_renderable(root: py_trees.behaviour.Behaviour) -> Tree:
    """The tree with each node's status; the running branch in bold yellow."""

    def label(node: py_trees.behaviour.Behaviour) -> Text:
        mark, style = _STYLE[node.status]
        text = Text(f"{mark} {short(node.name)}", style=style)
        if node.feedback_message and node.status != Status.INVALID:
            text.append(f"  {node.feedback_message}", style="dim" if node.status != Status.RUNNING else "yellow")
        return text

    def add(branch: Tree, node: py_trees.behaviour.Behaviour) -> None:
        for child in node.children:
            add(branch.add(label(child)), child)

    top = Tree(label(root), guide_style="dim")
    add(top, root)
    return top


def summary_lines(result: Result) -> list[str]:
    lines = [("ARRIVED" if result.arrived else "NOT ARRIVED") + f": {result.reason}",
             f"sim time {result.sim_time_s:.1f} s, wall {result.wall_time_s:.1f} s, {result.ticks} ticks, "
             f"path {result.path_length_m:.2f} m"]
    err = f"final error: estimated {result.final_error_est_m} m"
    if result.final_error_true_m is not None:
        err += f", true {result.final_error_true_m} m; collisions {result.collisions}, min clearance {result.min_clearance_m} m"
    lines.append(err)
    lines.append(f"obstacle stops {result.stops}, static {result.static_confirmations}, inserted "
                 f"{result.inserted_waypoints}, commands {result.commands}")
    return lines


class LogView(QuietView):
    """One line per event, for logs and non-terminals."""

    def __init__(self, stream=None) -> None:
        self.stream = stream or sys.stdout

    def start(self, run: Run) -> None:
        print(f"mission {run.mission.name}: tree {run.mission.tree.name}, {len(run.route)} waypoints", file=self.stream,
              flush=True)
        run.record.subscribe(self._event)

    def _event(self, ev: Event) -> None:
        print(f"[{ev.t:8.2f} s] {ev.text}", file=self.stream, flush=True)

    def stop(self, run: Run, result: Result) -> None:
        for line in summary_lines(result):
            print(line, file=self.stream)


class LiveView(QuietView):
    """The tree redrawn every tick beside the pose, route, scan, command, health and events."""

    def __init__(self, console: Console | None = None, max_fps: float = 10.0) -> None:
        self.console = console or Console()
        self.min_period = 1.0 / max_fps
        self._last = 0.0
        self.live: Live | None = None

    def start(self, run: Run) -> None:
        self.live = Live(self._render(run), console=self.console, auto_refresh=False, transient=False)
        self.live.start()

    def update(self, run: Run) -> None:
        now = time.monotonic()
        # Each tick is drawn, up to the terminal's sensible rate (fast simulated runs tick faster).
        if self.live is not None and now - self._last >= self.min_period:
            self._last = now
            self.live.update(self._render(run), refresh=True)

    def stop(self, run: Run, result: Result) -> None:
        if self.live is not None:
            self.live.update(self._render(run), refresh=True)
            self.live.stop()
        for line in summary_lines(result):
            self.console.print(line)

    def _render(self, run: Run):
        grid = Table.grid(expand=True)
        grid.add_column(ratio=3)
        grid.add_column(ratio=2)
        grid.add_row(Panel(tree_renderable(run.root), title=f"tree {run.mission.tree.name}  t={run.clock.now():.1f} s"),
                     Group(self._state(run), self._events(run)))
        return grid

    def _state(self, run: Run) -> Panel:
        t = Table.grid(padding=(0, 1))
        t.add_column(style="bold")
        t.add_column()
        tel = run.link.telemetry()
        if tel is not None:
            age = run.clock.now() - tel.stamp
            t.add_row("pose est", f"({tel.pose.x:+.2f}, {tel.pose.y:+.2f}) {tel.pose.heading:+.1f} deg  {tel.state.name}  age {age:.2f} s")
        else:
            t.add_row("pose est", "no telemetry")
        if run.sim is not None:
            tp = run.sim.true_pose
            t.add_row("pose true", f"({tp.x:+.2f}, {tp.y:+.2f}) {tp.heading:+.1f} deg")
        route = [f"[magenta]({w.x:.2f}, {w.y:.2f})*[/]" if w.inserted else f"({w.x:.2f}, {w.y:.2f})" for w in run.route]
        t.add_row("route", " → ".join(route) or "[green]done[/]")
        scan = run.ctx.obstacles.latest_scan()
        if scan is not None:
            front = run.route.front
            text = f"valid {scan.valid_fraction:.0%}"
            if scan.blind:
                text += " [red]BLIND[/]"
            if front is not None and tel is not None:
                d = distance(tel.pose, front)
                a = scan.assess(d, run.params.near_threshold, run.params.side_split_offset)
                text += (f", obstacle {a.nearest_m:.2f} m ({a.nearest_offset_m:+.2f}), L {a.weight_left:.1f} / "
                         f"R {a.weight_right:.1f} -> {a.turn.value}" if a.obstacle else f", clear to {d:.2f} m")
            t.add_row("scan", text)
        else:
            t.add_row("scan", "no frame")
        cmd = run.link.last_command
        t.add_row("command", f"{cmd.name} {run.link.last_parameter:.1f}" if cmd is not None else "-")
        link, cam = run.link.health(), run.ctx.obstacles.health()
        t.add_row("link", "[green]ok[/]" if link.ok else f"[red]{link.reason}[/]")
        t.add_row("camera", "[green]ok[/]" if cam.ok else f"[red]{cam.reason}[/]")
        return Panel(t, title="rover")

    def _events(self, run: Run) -> Panel:
        lines = [f"{ev.t:7.2f} s  {ev.text}" for ev in run.record.events[-12:]]
        return Panel("\n".join(lines) or "-", title="events")


def make_view(kind: str | None, console: Console | None = None):
    console = console or Console()
    if kind is None:
        kind = "live" if console.is_terminal else "log"
    return {"live": lambda: LiveView(console), "log": LogView, "quiet": QuietView}[kind]()
