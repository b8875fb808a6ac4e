"""aroa map show MAP.yaml: a ROS map_server map (the YAML and its image) described and drawn in the
terminal, and with --plot as a PNG on axes in metres."""

from __future__ import annotations

import argparse
import math
from pathlib import Path

from aroa_bt.core.outputs import check_output_path

#: The terminal drawing's largest size, characters (a character is about twice as tall as wide).
MAX_COLS, MAX_ROWS = 76, 32
#: The plot's colours (BGR) beyond the map and of its edge.
_BEYOND, _EDGE = (236, 222, 206), (150, 110, 60)


def register(sub: argparse._SubParsersAction) -> None:
    p = sub.add_parser("map", help="show a map file (ROS map_server format: YAML and PGM)")
    msub = p.add_subparsers(dest="map_command", required=True, metavar="ACTION")
    show = msub.add_parser("show", help="print a map's size, resolution, origin and what is known, and draw it")
    show.add_argument("map", metavar="YAML", type=Path, help="the map's YAML file, e.g. office.yaml")
    show.add_argument("--plot", metavar="PNG", type=Path, help="also draw the map on axes in metres into this PNG")
    show.set_defaults(func=show_main)


def summary_lines(contents, params) -> list[str]:
    """What the map holds: its files, size, resolution, where it lies and how much of it is known."""
    import numpy as np

    rows, cols = contents.shape
    res = contents.resolution
    ox, oy = contents.origin
    l = contents.log_odds(params)
    n = l.size
    occupied = int(np.count_nonzero(l >= params.map_occupied))
    free = int(np.count_nonzero(l <= params.map_free))
    unknown = int(np.count_nonzero(contents.occupancy < 0))
    between = n - occupied - free - unknown
    pct = lambda k: f"{100.0 * k / n:.1f} %"  # noqa: E731
    known = f"known {pct(n - unknown)}: free {pct(free)}, occupied {pct(occupied)}"
    if between:
        known += f", between the thresholds {pct(between)}"
    return [f"{contents.path}: image {contents.image.name}, mode {contents.mode}",
            f"{cols} x {rows} cells of {res:g} m: {cols * res:.2f} m along x, {rows * res:.2f} m along y",
            f"origin (lower-left corner): x {ox:.3f} m, y {oy:.3f} m",
            f"spans x {ox:.2f} .. {ox + cols * res:.2f} m, y {oy:.2f} .. {oy + rows * res:.2f} m",
            known, f"unknown {pct(unknown)}"]


def terminal_lines(contents, params, max_cols: int = MAX_COLS, max_rows: int = MAX_ROWS) -> list:
    """The map in at most ``max_cols`` x ``max_rows`` characters, +y up: ``#`` where a block of
    cells holds an occupied one, ``.`` where it holds free floor and nothing occupied, blank where
    nothing is known, ``+`` at the mission frame's origin (0, 0)."""
    import numpy as np
    from rich.text import Text

    l = contents.log_odds(params)
    rows, cols = l.shape
    # Cells per character: the same distance per column as per half row.
    k = max(1, math.ceil(cols / max_cols), math.ceil(rows / (2 * max_rows)))
    kx, ky = k, 2 * k
    nc, nr = math.ceil(cols / kx), math.ceil(rows / ky)

    def blocks(mask: np.ndarray) -> np.ndarray:
        padded = np.zeros((nr * ky, nc * kx), bool)
        padded[:rows, :cols] = mask
        return padded.reshape(nr, ky, nc, kx).any(axis=(1, 3))[::-1]  # top row first

    occupied, free = blocks(l >= params.map_occupied), blocks(l <= params.map_free)
    chars = np.where(occupied, "#", np.where(free, ".", " "))
    ox, oy = contents.origin
    c = math.floor(-ox / (contents.resolution * kx))
    r = nr - 1 - math.floor(-oy / (contents.resolution * ky))
    origin = (r, c) if 0 <= c < nc and 0 <= r < nr else None
    if origin is not None:
        chars[origin] = "+"
    style = {"#": "bold red", ".": "dim", "+": "bold green", " ": None}
    out = []
    for row in chars:
        t = Text()
        for ch in row:
            t.append(str(ch), style=style[str(ch)])
        out.append(t)
    out.append(Text(f"a character: {kx * contents.resolution:g} m across, {ky * contents.resolution:g} m up", style="dim"))
    out.append(Text("# occupied, . free, blank unknown" + (", + the origin (0, 0)" if origin else ""), style="dim"))
    return out


def plot_map(contents, path: Path, size: int = 800) -> Path:
    """The map as a PNG, on the run plot's axes in metres: map_saver's shades (free white, unknown
    grey, occupied black) and the mission frame's origin as a green cross."""
    import cv2
    import numpy as np

    # The run plot's frame, margins and axes (numbers in metres at its grid's steps).
    from aroa_bt.app.plot import PlotFrame, draw_axes

    rows, cols = contents.shape
    res = contents.resolution
    ox, oy = contents.origin
    w, h = cols * res, rows * res
    span = max(w, h) * 1.04
    cx, cy = ox + w / 2, oy + h / 2
    frame = PlotFrame.square((cx - span / 2, cy - span / 2), span, size)
    lo, hi = frame.lo, frame.hi
    img = np.full((size, size, 3), 255, np.uint8)
    (ax0, ay1), (ax1, ay0) = frame.px(*lo), frame.px(*hi)
    img[ay0:ay1, ax0:ax1] = _BEYOND  # round the map: tinted, so that free floor (white) shows
    q = contents.occupancy
    shade = np.where(q < 0, 205, np.rint(254 - np.clip(q, 0, 100) * 2.54)).astype(np.uint8)[::-1]
    (x0, y1), (x1, y0) = frame.px(ox, oy), frame.px(ox + w, oy + h)
    drawn = cv2.resize(shade, (max(1, x1 - x0), max(1, y1 - y0)), interpolation=cv2.INTER_NEAREST)
    img[y0:y0 + drawn.shape[0], x0:x0 + drawn.shape[1]] = drawn[:, :, None]
    xs, ys = frame.grid()
    cv2.rectangle(img, (x0 - 1, y0 - 1), (x0 + drawn.shape[1], y0 + drawn.shape[0]), _EDGE, 1)
    draw_axes(img, frame, xs, ys)
    cv2.drawMarker(img, frame.px(0.0, 0.0), (0, 160, 0), cv2.MARKER_CROSS, 16, 2)
    title = f"{contents.path.name}: {cols} x {rows} cells of {res:g} m"
    cv2.putText(img, title, frame.title_at, cv2.FONT_HERSHEY_SIMPLEX, 0.65, (0, 0, 0), 1, cv2.LINE_AA)
    if not cv2.imwrite(str(path), img):
        raise OSError(f"cannot write the plot to {path}")
    return path


def show_main(args: argparse.Namespace) -> int:
    from rich.console import Console  # rich, numpy, OpenCV: not for `aroa --help`

    from aroa_bt.core.params import Params
    from aroa_bt.perception.map_file import read_map

    plot = check_output_path(args.plot, "plot (--plot)")
    contents = read_map(args.map)
    params = Params()
    console = Console()
    for line in summary_lines(contents, params):
        console.print(line, highlight=False, markup=False, soft_wrap=True)
    for line in terminal_lines(contents, params, min(MAX_COLS, max(8, console.width - 2))):
        console.print(line, highlight=False)
    if plot:
        plot_map(contents, plot)
        console.print(f"wrote {plot}", highlight=False, markup=False, soft_wrap=True)
    return 0
