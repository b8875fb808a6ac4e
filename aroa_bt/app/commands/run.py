"""aroa run MISSION: drive a mission (on the simulator unless the mission names hardware)."""

from __future__ import annotations

import _thread
import argparse
import json
import os
import select
import signal
import stat
import sys
import threading
from pathlib import Path
from typing import TYPE_CHECKING, Any, TextIO

from aroa_bt.app.console import options as console_options
from aroa_bt.app.groot import options as groot_options
from aroa_bt.app.recording import options as recording_options
from aroa_bt.app.ros2 import options as ros2_options
from aroa_bt.core.errors import Interrupted
from aroa_bt.core.outputs import check_output_path

if TYPE_CHECKING:
    from aroa_bt.app.mission import Mission

EXIT_CODES = """exit codes:
  0    arrived: every waypoint reached
  1    failed safely: the rover was stopped (obstacle it could not pass, lost pose, link or
       camera fault, time limit), or a pre-mission check failed or a device could not be
       opened and nothing moved; the service does not start it again: a person looks first
  2    bad input: a mission, tree, world, waypoints file or argument cannot be used; nothing moved
  70   unexpected error: an exception nothing handles (a bug; the traceback is printed); STOP
       was sent to the rover if it had started; the service starts the mission again
  130  interrupted: Ctrl-C, SIGTERM, SIGHUP or the output closed; the rover was stopped"""

#: numpy's seeds are 32-bit unsigned.
SEED_MAX = 2**32 - 1


def seed(text: str) -> int:
    """A simulator seed: a whole number from 0 to 2**32 - 1."""
    try:
        value = int(text)
    except ValueError:
        value = -1
    if not 0 <= value <= SEED_MAX:
        raise argparse.ArgumentTypeError(f"expected a whole number from 0 to {SEED_MAX}, got {text!r}")
    return value


def register(sub: argparse._SubParsersAction) -> None:
    p = sub.add_parser("run", help="run a mission from a YAML file", epilog=EXIT_CODES,
                       formatter_class=argparse.RawDescriptionHelpFormatter)
    p.add_argument("mission", type=Path, metavar="MISSION", help="the mission YAML file")
    p.add_argument("--view", choices=("live", "log", "quiet"), default=None,
                   help="live tree view (default on a terminal), event log (default otherwise) or nothing")
    p.add_argument("--fast", action="store_true", help="simulated time as fast as the machine allows")
    p.add_argument("--seed", type=seed, default=0, metavar="N", help="seed of the simulator (repeatable runs)")
    p.add_argument("--result", type=Path, metavar="JSON", help="write the result as JSON here")
    p.add_argument("--plot", type=Path, metavar="PNG", help="draw the run from above into this PNG")
    p.add_argument("--save-map", type=Path, metavar="YAML",
                   help="write the map the mission built as a ROS map_server map (this YAML and a PGM beside it)")
    p.add_argument("--resume", type=Path, metavar="JSON",
                   help="carry on from the first waypoint not reached in the run that wrote this result "
                        "(--result), from where it ended; after the pre-mission checks")
    p.add_argument("--skip-checks", action="store_true",
                   help="start a hardware mission without the pre-mission checks (aroa check)")
    groot_options.add_options(p)
    recording_options.add_options(p)
    console_options.add_options(p)
    ros2_options.add_options(p)
    p.set_defaults(func=main)


class ClosablePipe:
    """stdout that a closed reader (``aroa run M --view log | head -1``) cannot crash.

    The first write to a closed pipe ends the mission as Ctrl-C does (the runner stops the rover)
    while it is running; after the end it only drops the output. Everything written from then on
    goes nowhere, and so does Python's final flush. A pipe is also watched between writes: a log
    view may print nothing for a long while, and the mission ends when the reader goes, not at
    the next event.
    """

    #: How often the watcher looks at the pipe, s.
    WATCH_PERIOD = 0.2

    def __init__(self, stream: TextIO) -> None:
        self._stream = stream
        self.closed_by_reader = False
        self.mission_running = True
        self._ended = threading.Event()

    def watch(self) -> None:
        """Watch the pipe in a daemon thread (nothing to watch on a terminal or a file)."""
        try:
            fd = self._stream.fileno()
            is_pipe = stat.S_ISFIFO(os.fstat(fd).st_mode)
        except (OSError, ValueError, AttributeError):
            return
        if is_pipe:
            threading.Thread(target=self._watch, args=(fd,), name="aroa-stdout-watch", daemon=True).start()

    def end(self) -> None:
        self._ended.set()

    def _watch(self, fd: int) -> None:
        poll = select.poll()
        poll.register(fd, 0)  # POLLERR, reported always: no reader is left on the pipe
        while not self._ended.is_set():
            if poll.poll(self.WATCH_PERIOD * 1000) and not self._ended.is_set() and not self.closed_by_reader:
                self.closed_by_reader = True
                self._to_devnull()
                if self.mission_running:
                    # The tick's thread ends the mission as on SIGTERM (the rover is stopped).
                    _thread.interrupt_main(signal.SIGTERM)
                return

    def _to_devnull(self) -> None:
        try:
            devnull = os.open(os.devnull, os.O_WRONLY)
            os.dup2(devnull, self._stream.fileno())
            os.close(devnull)
        except (OSError, ValueError):
            pass

    def _closed(self) -> None:
        first = not self.closed_by_reader
        self.closed_by_reader = True
        self._to_devnull()
        if first and self.mission_running:
            raise Interrupted("output closed")

    def write(self, text: str) -> int:
        if self.closed_by_reader:
            return len(text)
        try:
            return self._stream.write(text)
        except BrokenPipeError:
            self._closed()
            return len(text)

    def flush(self) -> None:
        if self.closed_by_reader:
            return
        try:
            self._stream.flush()
        except BrokenPipeError:
            self._closed()

    def __getattr__(self, name: str) -> Any:
        return getattr(self._stream, name)


def main(args: argparse.Namespace) -> int:
    # The tree, OpenCV and the drivers are imported here, not for `aroa --help` (seconds on the board).
    from aroa_bt.app.mission import load_mission

    # Every input and every output is checked before any driver opens.
    mission = load_mission(args.mission)
    if getattr(args, "resume", None) is not None:
        from aroa_bt.app.mission import resumed

        mission = resumed(mission, args.resume)
    result_path = check_output_path(args.result, "result (--result)")
    plot_path = check_output_path(args.plot, "plot (--plot)")
    if getattr(args, "save_map", None) is not None:
        from aroa_bt.perception.map_file import check_map_path

        check_map_path(args.save_map, "map (--save-map)")
    stdout = sys.stdout
    out = ClosablePipe(stdout)

    def interrupt(signum: int, frame: Any) -> None:
        raise Interrupted("output closed" if out.closed_by_reader else signal.Signals(signum).name)

    # SIGTERM and a lost terminal (SIGHUP) end a mission like Ctrl-C: the runner sends STOP on the way out.
    handlers = {sig: signal.signal(sig, interrupt) for sig in (signal.SIGTERM, signal.SIGHUP)}
    # Ctrl-C too, even when whatever started this ignored it (a shell's `&`, nohup in a script):
    # Python then leaves SIGINT ignored, and the rover would drive on through it.
    handlers[signal.SIGINT] = signal.signal(signal.SIGINT, signal.default_int_handler)
    sys.stdout = out
    out.watch()
    try:
        return _run(mission, args, out, result_path, plot_path)
    finally:
        out.end()
        sys.stdout = stdout
        for sig, handler in handlers.items():
            signal.signal(sig, handler)


def _run(mission: Mission, args: argparse.Namespace, out: ClosablePipe, result_path: Path | None,
         plot_path: Path | None) -> int:
    from aroa_bt.app.rig import build_rig
    from aroa_bt.app.runner import Run
    from aroa_bt.app.view import make_view
    from aroa_bt.core.record import MISSION_END

    monitors = groot_options.monitor_views(args)  # a busy port or a bad .btlog name: nothing opened yet
    monitors += recording_options.recorder_views(args, mission)  # an unwritable --record FILE: nothing opened yet
    consoles = console_options.console_views(args, mission.params)
    ros2 = ros2_options.ros2_views(args, mission)  # no Zenoh router: said now, nothing opened yet
    for console in consoles if ros2 else []:
        console.show_fleet(ros2[0].fleet)  # the rovers the bridge sees on its router
    monitors += consoles + ros2
    rig = build_rig(mission, fast=args.fast, seed=args.seed)
    if not (args.skip_checks or mission.uses_sim):  # a real rover: `aroa check` first; nothing has been sent
        from aroa_bt.app.preflight import passes_before_run

        try:
            ready = passes_before_run(mission, rig, getattr(args, "record", None))
        except BaseException:
            rig.close()
            raise
        if not ready:
            rig.close()
            return 1
    try:
        # The waypoints' snapshots go beside the result, when there is one.
        run = Run(mission, rig, snapshot_dir=result_path.with_name(result_path.stem + "_snapshots")
                  if result_path else None)
    except BaseException:
        rig.close()  # the devices are open: release them (nothing has been sent yet)
        raise

    def on_event(ev) -> None:
        if ev.kind == MISSION_END:
            out.mission_running = False  # the rover is stopped: a closed pipe now only loses text

    run.record.subscribe(on_event)
    result = run.execute([make_view(args.view), *monitors])
    if result_path:
        result_path.write_text(json.dumps(result.to_json(), indent=2) + "\n")
    if getattr(args, "save_map", None):
        _save_map(run, args.save_map)
    if plot_path:
        from aroa_bt.app.plot import plot_run

        plot_run(run, result, plot_path)
    if result.error or result.interrupted:
        print(f"aroa: {result.reason}", file=sys.stderr)
    return result.exit_code


def _save_map(run, path: Path) -> None:
    from aroa_bt.perception.map_file import write_map

    lasting = run.lasting_map()
    if lasting is None:
        print(f"aroa: no map to save to {path}: the mission ended before its first frame", file=sys.stderr)
        return
    log_odds, origin, resolution = lasting
    image = write_map(path, log_odds, origin, resolution, run.params)
    print(f"aroa: map saved to {path} ({image.name}, {log_odds.shape[1]} x {log_odds.shape[0]} cells "
          f"of {resolution:g} m)", file=sys.stderr)
