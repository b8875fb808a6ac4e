"""Localising: the odometry's pose corrected against the map that lasts the mission.

``Localise`` is a sense node between the rover's snapshot and the map's update: it follows the
odometry (``PoseFilter.predict``), matches the newest scan against the map as the last tick left
it (``ScanMatcher``: correlative, multi-resolution), takes the match into the pose where it
passes the filter's gates, and writes the mission-frame pose every other node uses. Then
``UpdateMap`` folds the scan in at that pose, so the map the rover navigates on and the map it
localises against are one and the same.

A scan is matched at the pose of its frame's time: the odometry's last report carried on to
the frame's stamp at the rate between the last two reports (the frame is up to a report's
period newer; turning at 36 deg/s a degree and more, which matched or folded at the report's
pose went into the map as a turn of it at every turn); the result is carried back to the
odometry's now by the odometry's own move. ``scan_pose`` is that pose at the frame's time, for
``UpdateMap``; not a number while the pose is suspect (``PoseFilter.suspect``: lost, or a kidnap
may be under way), so the map takes nothing from where the rover may not be.

Matches run at most ``loc_rate`` times a second, on a scan not yet matched. The field they are
scored on is made from a block of the map that lasts round the rover, again once the rover has
moved ``loc_field_refresh`` or a second has passed: the field is the costliest part of a match,
but one that lags the view pulls the match back to where it ends.
"""

from __future__ import annotations

import dataclasses
import math
import time

from aroa_bt.behaviours.base import AroaBehaviour, Status, port
from aroa_bt.drivers.rover import Pose, Telemetry

from aroa_bt.core.frames import rover_to_mission, wrap_deg
from aroa_bt.core.localisation import LOST, OFF, TRACKING, Localisation, PoseEstimate
from aroa_bt.perception.local_map import LocalMap
from aroa_bt.perception.pose_filter import PoseFilter
from aroa_bt.perception.scan import ObstacleScan
from aroa_bt.perception.scan_match import MatchField, ScanMatcher, scan_points
from aroa_bt.perception.structure_heading import StructureHeading, scan_lines

#: The field is made again after this long at most, s.
FIELD_MAX_AGE = 1.0
#: The odometry is carried forward to a scan's time by at most this, s (a telemetry older than
#: that is a stale link, not a lag to make up).
MAX_EXTRAPOLATION = 0.1


class Localise(AroaBehaviour):
    """Sense: writes the mission-frame pose (the odometry's, corrected) and the localisation's
    state. With ``localisation: off`` the pose is the odometry's. Always SUCCESS: the safety
    judge holds the rover when it is lost."""

    INPUT_PORTS = {
        "odom": port(Pose, "the odometry's pose, as the rover reports it", required=False),
        "scan": port(ObstacleScan, "latest obstacle scan", required=False),
        "local_map": port(LocalMap, "the map as the last tick left it", required=False),
        "telemetry": port(Telemetry, "latest telemetry (the odometry's time)", required=False),
        "pose_estimate": port(PoseEstimate, "an operator's word on where the rover is (taken once each)",
                              required=False),
    }
    OUTPUT_PORTS = {
        "pose": port(Pose, "estimated pose, mission frame"),
        "scan_pose": port(Pose, "estimated pose at the newest scan's time, mission frame (where the map folds it in)"),
        "loc_state": port(Localisation, "how well the rover knows where it is"),
    }

    def __init__(self, name: str, context, **kwargs) -> None:
        super().__init__(name, context, **kwargs)
        p = context.params
        self.enabled = p.localisation != OFF
        self._filter: PoseFilter | None = None
        self._matcher = ScanMatcher(p)
        self._lines = StructureHeading(p)
        self._field: MatchField | None = None
        self._field_at: tuple[float, float, float] | None = None  # x, y, clock time
        self._scan_seq: int | None = None
        self._estimate_seq = 0  # the last operator's estimate taken
        #: The last two telemetry reports' (stamp, pose), distinct stamps, newest last.
        self._odom_track: list[tuple[float, Pose]] = []
        self._matched_at = -math.inf
        self._accepted = self._rejected = 0
        self._match_ms: float | None = None
        self._field_ms: float | None = None
        self._score: float | None = None
        #: Every match's time, ms, and every field build's (for the result and the bench): the
        #: field is made once per ``loc_field_refresh`` and timed apart from the matches on it.
        self.match_times: list[float] = []
        self.field_times: list[float] = []

    def update(self) -> Status:
        odom: Pose | None = self.read("odom")
        if odom is None:
            self.feedback_message = "no odometry yet"
            return Status.SUCCESS
        self._track(odom)
        scan: ObstacleScan | None = self.read("scan")
        if not self.enabled:
            self._set_output("pose", odom)
            self._set_output("scan_pose", self._odom_at(scan.stamp, odom) if scan is not None else odom)
            self._set_output("loc_state", Localisation(OFF, reason="switched off: odometry alone"))
            self.feedback_message = "off: odometry alone"
            return Status.SUCCESS
        if not all(math.isfinite(v) for v in (odom.x, odom.y, odom.heading)):
            # Not a number: passed on as it is (the safety judge stops on it), never into the filter.
            self._set_output("pose", odom)
            self.feedback_message = "odometry pose is not a number"
            return Status.SUCCESS
        if self._filter is None:
            # The odometry starts at the mission's start pose: the filter starts where it does.
            self._filter = PoseFilter(odom, self.ctx.params, uncertain=self.ctx.start_uncertain)
        f = self._filter
        f.predict(odom)
        self._lines.moved(odom.x, odom.y, odom.heading)
        given: PoseEstimate | None = self.read("pose_estimate")
        if given is not None and given.seq > self._estimate_seq:
            self._estimate_seq = given.seq
            f.reset_to(Pose(given.x, given.y, given.heading), given.sigma[0], given.sigma[1],
                       f"set by the operator at ({given.x:.2f}, {given.y:.2f}) {given.heading:.0f} deg: "
                       "not yet confirmed by a match")
            self._field = None  # made again round the pose given
            self._lines.restart()
        self._match(f, odom)
        est = f.corrected(odom)
        pose = Pose(est.x, est.y, est.heading)
        self._set_output("pose", pose)
        if f.suspect:  # the map takes nothing seen from a pose that may be wrong
            self._set_output("scan_pose", Pose(math.nan, math.nan, math.nan))
        else:
            at_scan = f.corrected(self._odom_at(scan.stamp, odom)) if scan is not None else est
            self._set_output("scan_pose", Pose(at_scan.x, at_scan.y, at_scan.heading))
        c = f.correction()
        loc = Localisation(f.state, (c.x, c.y, c.heading),
                           (math.sqrt(max(0.0, f.covariance[0, 0])), math.sqrt(max(0.0, f.covariance[1, 1])),
                            f.heading_sigma),
                           f.last.reason if f.state != TRACKING else "", self._score, self._accepted,
                           self._rejected, self._match_ms, self._field_ms)
        self._set_output("loc_state", loc)
        self.feedback_message = loc.summary
        return Status.SUCCESS

    def _track(self, odom: Pose) -> None:
        """Keeps the odometry's last two reports with their telemetry's stamps."""
        tel: Telemetry | None = self.read("telemetry")
        if tel is None or tel.pose != odom:
            return
        if not self._odom_track or tel.stamp > self._odom_track[-1][0]:
            self._odom_track = [*self._odom_track[-1:], (float(tel.stamp), odom)]

    def _odom_at(self, t: float, odom: Pose) -> Pose:
        """The odometry at time ``t`` (a scan's): the last report carried on at the rate between
        the last two. The camera's frame is newer than the telemetry by up to a report's period
        (50 ms); turning at 36 deg/s that is a degree and more, which a scan matched or folded
        into the map at the report's pose would carry into the map."""
        track = self._odom_track
        if len(track) < 2 or track[-1][1] != odom:
            return odom
        (t0, a), (t1, b) = track
        ahead = min(max(t - t1, -(t1 - t0)), MAX_EXTRAPOLATION)
        if ahead == 0.0 or t1 <= t0:
            return odom
        k = ahead / (t1 - t0)
        return Pose(b.x + k * (b.x - a.x), b.y + k * (b.y - a.y), wrap_deg(b.heading + k * wrap_deg(b.heading - a.heading)))

    def _match(self, f: PoseFilter, odom: Pose) -> None:
        p = self.ctx.params
        now = self.ctx.clock.now()
        scan: ObstacleScan | None = self.read("scan")
        local_map: LocalMap | None = self.read("local_map")
        if scan is None or scan.seq == self._scan_seq or now - self._matched_at < 1.0 / p.loc_rate:
            return
        self._scan_seq, self._matched_at = scan.seq, now
        if scan.blind or scan.wide is None or local_map is None or local_map.stamp is None:
            f.update(None)
            return
        off, fwd = scan_points(scan.wide, p.max_range)
        if off.size < p.loc_min_matched:
            f.update(None)
            return
        # Matched where the rover was when the frame was taken, the result carried to the
        # odometry's now by the odometry's own move since (the filter's pose is the odometry's now).
        at_scan = self._odom_at(scan.stamp, odom)
        pose = f.corrected(at_scan)
        field = self._field_round(local_map, pose.x, pose.y, now, f.suspect)
        started = time.perf_counter()
        match = self._matcher.match(field, off, fwd, pose, f.search_window(), eye=scan.wide.origin)
        self._match_ms = (time.perf_counter() - started) * 1e3
        self.match_times.append(self._match_ms)
        if match is not None and at_scan != odom:
            turn = wrap_deg(match.heading - at_scan.heading)
            x, y = rover_to_mission(match.x, match.y, turn, odom.x - at_scan.x, odom.y - at_scan.y)
            match = dataclasses.replace(match, x=float(x), y=float(y), heading=wrap_deg(odom.heading + turn))
        out = f.update(match)
        if match is not None:
            self._score = match.score
        if out.kind in ("accepted", "partial", "relocalised"):
            self._accepted += 1
        elif out.kind in ("rejected", "kidnap"):
            self._rejected += 1
        if out.kind == "relocalised":  # found again: the heading is known anew
            self._lines.restart()
        if f.state != LOST:
            # The lines' heading at the scan's time, carried to now by the odometry's turn since.
            at = f.corrected(at_scan).heading
            said = self._lines.observe(scan_lines(off, fwd), at)
            if said is not None:
                f.update_heading(wrap_deg(said[0] + wrap_deg(odom.heading - at_scan.heading)), said[1])

    def _field_round(self, m: LocalMap, x: float, y: float, now: float, keep: bool = False) -> MatchField:
        """The likelihood field of the map that lasts within the camera's reach of (x, y), made
        again once the rover has moved ``loc_field_refresh`` or it is ``FIELD_MAX_AGE`` old; with
        ``keep`` (the pose is suspect) the one there is, while it reaches round (x, y)."""
        p = self.ctx.params
        at = self._field_at
        if keep and self._field is not None and self._field.inside(x, y, p.max_range):
            return self._field
        if (self._field is not None and at is not None and now - at[2] < FIELD_MAX_AGE
                and math.hypot(x - at[0], y - at[1]) < p.loc_field_refresh):
            return self._field
        res = m.resolution
        reach = p.max_range + max(p.loc_reloc_window, p.loc_window_max) + p.loc_field_refresh
        n = int(math.ceil(2 * reach / res))
        cell0 = (int(math.floor(x / res)) - n // 2, int(math.floor(y / res)) - n // 2)
        started = time.perf_counter()
        self._field = MatchField.from_map(m, cell0, (n, n), p)
        self._field_at = (x, y, now)
        self._field_ms = (time.perf_counter() - started) * 1e3
        self.field_times.append(self._field_ms)
        return self._field
