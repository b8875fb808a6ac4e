"""Localising: the odometry's pose corrected against the map that lasts the mission.

``Localise`` is a sense node between the rover's snapshot and the map's update: it follows the
odometry (``PoseFilter.predict``), matches the newest scan against the map as the last tick left
it (``ScanMatcher``: correlative, multi-resolution), takes the match into the pose where it
passes the filter's gates, and writes the mission-frame pose every other node uses. Then
``UpdateMap`` folds the scan in at that pose, so the map the rover navigates on and the map it
localises against are one and the same.

Matches run at most ``loc_rate`` times a second, on a scan not yet matched. The field they are
scored on is made from a block of the map that lasts round the rover, again only once the rover
has moved ``loc_field_refresh`` or a second has passed (the map changes slowly; the field is the
costliest part of a match).
"""

from __future__ import annotations

import math
import time

from aroa_bt.behaviours.base import AroaBehaviour, Status, port
from aroa_bt.drivers.rover import Pose

from aroa_bt.core.localisation import OFF, TRACKING, Localisation
from aroa_bt.perception.local_map import LocalMap
from aroa_bt.perception.pose_filter import PoseFilter
from aroa_bt.perception.scan import ObstacleScan
from aroa_bt.perception.scan_match import MatchField, ScanMatcher, scan_points

#: The field is made again after this long at most, s.
FIELD_MAX_AGE = 1.0


class Localise(AroaBehaviour):
    """Sense: writes the mission-frame pose (the odometry's, corrected) and the localisation's
    state. With ``localisation: off`` the pose is the odometry's. Always SUCCESS: the safety
    judge holds the rover when it is lost."""

    INPUT_PORTS = {
        "odom": port(Pose, "the odometry's pose, as the rover reports it", required=False),
        "scan": port(ObstacleScan, "latest obstacle scan", required=False),
        "local_map": port(LocalMap, "the map as the last tick left it", required=False),
    }
    OUTPUT_PORTS = {
        "pose": port(Pose, "estimated pose, mission frame"),
        "loc_state": port(Localisation, "how well the rover knows where it is"),
    }

    def __init__(self, name: str, context, **kwargs) -> None:
        super().__init__(name, context, **kwargs)
        p = context.params
        self.enabled = p.localisation != OFF
        self._filter: PoseFilter | None = None
        self._matcher = ScanMatcher(p)
        self._field: MatchField | None = None
        self._field_at: tuple[float, float, float] | None = None  # x, y, clock time
        self._scan_seq: int | None = None
        self._matched_at = -math.inf
        self._accepted = self._rejected = 0
        self._match_ms: float | None = None
        self._score: float | None = None
        #: Every match's time, ms (for the result and the bench).
        self.match_times: list[float] = []

    def update(self) -> Status:
        odom: Pose | None = self.read("odom")
        if odom is None:
            self.feedback_message = "no odometry yet"
            return Status.SUCCESS
        if not self.enabled:
            self._set_output("pose", odom)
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
        self._match(f)
        est = f.corrected(odom)
        pose = Pose(est.x, est.y, est.heading)
        self._set_output("pose", pose)
        c = f.correction()
        loc = Localisation(f.state, (c.x, c.y, c.heading),
                           (math.sqrt(max(0.0, f.covariance[0, 0])), math.sqrt(max(0.0, f.covariance[1, 1])),
                            f.heading_sigma),
                           f.last.reason if f.state != TRACKING else "", self._score, self._accepted,
                           self._rejected, self._match_ms)
        self._set_output("loc_state", loc)
        self.feedback_message = loc.summary
        return Status.SUCCESS

    def _match(self, f: PoseFilter) -> None:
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
        pose = f.pose
        started = time.perf_counter()
        field = self._field_round(local_map, pose.x, pose.y, now)
        match = self._matcher.match(field, off, fwd, pose, f.search_window())
        self._match_ms = (time.perf_counter() - started) * 1e3
        self.match_times.append(self._match_ms)
        out = f.update(match)
        if match is not None:
            self._score = match.score
        if out.kind in ("accepted", "partial", "relocalised"):
            self._accepted += 1
        elif out.kind in ("rejected", "kidnap"):
            self._rejected += 1

    def _field_round(self, m: LocalMap, x: float, y: float, now: float) -> MatchField:
        """The likelihood field of the map that lasts within the camera's reach of (x, y), made
        again once the rover has moved ``loc_field_refresh`` or it is ``FIELD_MAX_AGE`` old."""
        p = self.ctx.params
        at = self._field_at
        if (self._field is not None and at is not None and now - at[2] < FIELD_MAX_AGE
                and math.hypot(x - at[0], y - at[1]) < p.loc_field_refresh):
            return self._field
        res = m.resolution
        reach = p.max_range + max(p.loc_reloc_window, p.loc_window_max) + p.loc_field_refresh
        n = int(math.ceil(2 * reach / res))
        cell0 = (int(math.floor(x / res)) - n // 2, int(math.floor(y / res)) - n // 2)
        block = m.lasting(cell0, (n, n))
        self._field = MatchField.from_logodds(block, (cell0[0] * res, cell0[1] * res), res, p)
        self._field_at = (x, y, now)
        return self._field
