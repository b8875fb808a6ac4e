"""The rover's pose on the map: wheel odometry and the gyro, corrected by scan matches.

A small EKF over the map pose (x, y in m, heading in deg; mission frame, ``aroa_bt.core.frames``).
Between scans the pose follows the odometry's increments (``predict``, at every telemetry); its
uncertainty grows with them, so that with no fix its standard deviation is
``loc_odom_distance_noise`` times the distance driven since the last full fix in x and y, and
``loc_odom_turn_noise`` times the angle turned plus ``loc_odom_heading_drift`` per metre since
the last heading fix in heading (an error that grows with distance, as the encoders' scale and
the gyro's gain do, not with its square root). A heading error moves the position as the rover
drives on: the EKF's Jacobian carries it.

Each scan's match (``update``) corrects the pose, in the directions the match constrains only:

* a match is rejected when it scores below ``loc_min_score`` or matches fewer than
  ``loc_min_matched`` points; a direction along which its best pose lies on the window's border
  (the best may be beyond) is not used;
* along a direction of x, y whose standard deviation in the match exceeds
  ``loc_constrained_sigma`` (a corridor along its axis, a single wall) the match says nothing and
  the odometry keeps it; the heading likewise with ``loc_constrained_heading``. A match that
  constrains nothing is no match;
* what remains is gated by its squared Mahalanobis distance from the prediction (``loc_gate``, the
  99 % chi-square for 3 dof, scaled to the directions used).

The state, with hysteresis:

* ``tracking``: matches are accepted;
* ``degraded``: ``loc_degraded_misses`` scans in a row without an accepted match, or the position's
  standard deviation above ``loc_degraded_sigma``: odometry alone, said so. Back to tracking after
  ``loc_recover_matches`` accepted matches in a row with the deviation below it again. While
  degraded by misses the search widens to the relocalisation window;
* ``lost``: a kidnap: ``loc_kidnap_matches`` good
  matches in a row (each with ``loc_kidnap_min_matched`` points) rejected by the gate at one
  consistent offset, along the directions each constrains, of at least ``loc_kidnap_offset`` or ``loc_kidnap_turn`` (the rover was moved
  without the wheels knowing). The rover should stop. Lost searches the relocalisation window
  (``loc_reloc_window``, ``loc_reloc_heading``) round the last estimate; ``loc_reloc_confirm``
  confident matches in a row that agree put the pose there and it is tracking again. An uncertain
  start begins lost. A view that fitted and suddenly does not (a poor match right after accepted
  ones) is searched in the relocalisation window for up to ``loc_kidnap_matches`` scans: a kidnap
  beyond the tracking window is found there, as good matches the gate rejects. So is a view
  that fitted and, the rover hardly moving, lost most of its points or most of its share on the
  map (kidnapped standing still, the few points left may fit something near); its gated
  matches count towards a kidnap however few their points.

``suspect`` (lost, good matches being gated out, or that doubt) says the pose may be wrong: the
scan is not folded into the map at it, nor the map read again for the matches; else the map would
take the view from the wrong place and the next match would find it there.

The map -> odometry correction (``correction``) is what the views and the lead's tree apply to
an odometry pose (``corrected``).
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from aroa_bt.core.frames import mission_to_rover, rover_to_mission, wrap_deg
from aroa_bt.core.localisation import DEGRADED, LOST, TRACKING
from aroa_bt.core.params import Params
from aroa_bt.perception.local_map import PoseLike
from aroa_bt.perception.scan_match import MatchResult, MatchWindow

#: 99 % chi-square quantiles for 1, 2 and 3 degrees of freedom; ``loc_gate`` scales them.
_CHI2_99 = {1: 6.63, 2: 9.21, 3: 11.34}
_RAD = math.pi / 180.0
#: Directions of the gated matches' rows with a singular value below this fraction of the
#: largest are left undetermined in a kidnap's offset.
_KIDNAP_RCOND = 0.2
#: Matches of a kidnap or a relocalisation agree in heading within this, deg.
_AGREE_HEADING = 3.0


#: A view "fitted" when at least this share of its points fell where the map knows something; it
#: "changed" when its points, or that share, fell below this fraction of the last match's, the
#: rover having moved less than VANISHED_MOVE (m) and turned less than VANISHED_TURN (deg) since:
#: no view changes so much from so little motion.
FITTED_SHARE = 0.8
VANISHED_SHARE = 0.6
VANISHED_MOVE = 0.1
VANISHED_TURN = 10.0


@dataclass(frozen=True)
class Estimate:
    """A pose on the map (m, m, deg clockwise from +y)."""

    x: float
    y: float
    heading: float


@dataclass(frozen=True)
class Outcome:
    """What one scan did: ``kind`` is accepted | partial | rejected | absent | kidnap |
    relocalised | searching; ``reason`` says why in words; ``used`` the directions applied
    ("x,y,heading", "across", "heading" ...); ``mahalanobis`` the squared distance gated."""

    kind: str
    reason: str
    used: str = ""
    mahalanobis: float = math.nan


class PoseFilter:
    """EKF of the map pose from odometry poses and scan matches (see the module's docstring)."""

    def __init__(self, start: PoseLike, params: Params = Params(), uncertain: bool = False) -> None:
        self.params = params
        p = params
        self._x = np.array([float(start.x), float(start.y), float(start.heading)])
        s, sh = p.loc_start_sigma, p.loc_start_heading_sigma
        if uncertain:  # the relocalisation window as a uniform: half^2 / 3
            s, sh = p.loc_reloc_window / math.sqrt(3.0), p.loc_reloc_heading / math.sqrt(3.0)
        self._P = np.diag([s * s, s * s, sh * sh])
        self._odom: tuple[float, float, float] | None = None
        self._since_fix = 0.0  # m driven since the last fix of x and y
        self._since_heading = 0.0  # m driven since the last heading fix
        self._turned = 0.0  # deg turned since the last heading fix
        self.state = LOST if uncertain else TRACKING
        self._misses = 0
        self._doubt = 0  # poor matches in a row right after accepted ones (the view no longer fits)
        self._run = 0  # accepted matches in a row
        self._rejected: list[tuple[np.ndarray, np.ndarray]] = []  # (H, innovation) gated in a row
        self._reloc: list[np.ndarray] = []  # confident relocalisation matches in a row
        self._view: tuple[int, float] | None = None  # the last match's scan points and share on the map
        self._moved = self._swung = 0.0  # odometry's travel and turn since the last match (m, deg)
        self.last: Outcome = Outcome("absent", "no scan yet")

    # ------------------------------------------------------------------ reading
    @property
    def pose(self) -> Estimate:
        return Estimate(float(self._x[0]), float(self._x[1]), wrap_deg(float(self._x[2])))

    @property
    def covariance(self) -> np.ndarray:
        """3 x 3 over (x m, y m, heading deg), a copy."""
        return self._P.copy()

    @property
    def position_sigma(self) -> float:
        """Standard deviation of the position along its worst direction, m."""
        return float(math.sqrt(max(0.0, np.linalg.eigvalsh(self._P[:2, :2])[-1])))

    @property
    def heading_sigma(self) -> float:
        return float(math.sqrt(max(0.0, self._P[2, 2])))

    @property
    def suspect(self) -> bool:
        """Lost, or good matches are being gated out at an offset (a kidnap may be under way):
        what the camera sees now must not go into the map at this pose, nor the map be read
        again for the matches (it would hold the view from the wrong place, and the next match
        would find it there)."""
        return self.state == LOST or bool(self._rejected) or self._doubt > 0

    def correction(self) -> Estimate:
        """The map -> odometry correction: the odometry frame's origin and rotation on the map,
        so that ``corrected(odom)`` is the map pose (identity before any odometry)."""
        if self._odom is None:
            return Estimate(0.0, 0.0, 0.0)
        ox, oy, oh = self._odom
        dh = wrap_deg(self._x[2] - oh)
        # The odometry origin seen from the map: the rover's map pose minus its odometry position
        # turned by dh.
        px, py = rover_to_mission(0.0, 0.0, dh, ox, oy)
        return Estimate(float(self._x[0] - px), float(self._x[1] - py), dh)

    def corrected(self, odom: PoseLike) -> Estimate:
        """An odometry pose on the map, with the current correction."""
        c = self.correction()
        x, y = rover_to_mission(c.x, c.y, c.heading, odom.x, odom.y)
        return Estimate(float(x), float(y), wrap_deg(odom.heading + c.heading))

    def search_window(self) -> MatchWindow:
        """Where the next scan should be matched, round ``pose``: the uncertainty's
        ``loc_window_sigmas`` within the window bounds, or the relocalisation window while lost
        or after ``loc_degraded_misses`` scans in a row without a match."""
        p = self.params
        if self.state == LOST or self._misses >= p.loc_degraded_misses or self._doubt > 0:
            return MatchWindow(p.loc_reloc_window, p.loc_reloc_window, p.loc_reloc_heading)
        k = p.loc_window_sigmas
        sx, sy = math.sqrt(self._P[0, 0]), math.sqrt(self._P[1, 1])
        return MatchWindow(_clip(k * sx, p.loc_window_min, p.loc_window_max),
                           _clip(k * sy, p.loc_window_min, p.loc_window_max),
                           _clip(k * self.heading_sigma, p.loc_window_heading_min, p.loc_window_heading_max))

    def reset_to(self, pose: PoseLike, sigma: float, heading_sigma: float, reason: str) -> None:
        """Start again from ``pose`` (map), within ``sigma`` m and ``heading_sigma`` deg (an
        operator's estimate, as AMCL takes RViz2's): degraded until matches confirm it; a view that
        says otherwise is a kidnap, searched for as one."""
        p = self.params
        s = max(sigma, p.loc_start_sigma)
        sh = max(heading_sigma, p.loc_start_heading_sigma)
        self._x = np.array([float(pose.x), float(pose.y), float(pose.heading)])
        self._P = np.diag([s * s, s * s, sh * sh])
        self._since_fix = self._since_heading = self._turned = 0.0
        self._misses = self._run = 0
        self._rejected.clear()
        self._reloc.clear()
        self.state = DEGRADED
        self.last = Outcome("absent", reason)

    # ------------------------------------------------------------------ odometry
    def predict(self, odom: PoseLike) -> None:
        """Follow the odometry from its last pose to ``odom`` (mission/odometry frame)."""
        now = (float(odom.x), float(odom.y), float(odom.heading))
        if self._odom is None:
            self._odom = now
            return
        px, py, ph = self._odom
        self._odom = now
        fwd, off = mission_to_rover(now[0], now[1], px, py, ph)
        dh = wrap_deg(now[2] - ph)
        d = math.hypot(fwd, off)
        if d == 0.0 and dh == 0.0:
            return
        p = self.params
        x, y, h = self._x
        nx, ny = rover_to_mission(x, y, h, off, fwd)
        dx, dy = nx - x, ny - y
        F = np.eye(3)
        F[0, 2], F[1, 2] = dy * _RAD, -dx * _RAD
        # Noise of this step, so that without fixes sigma = k * (distance since the fix). The
        # odometry's errors (the encoders' scale, slip, the gyro's bias and gain) hold over
        # ``loc_odom_memory`` m and ``loc_odom_turn_memory`` deg at least, fixes or not: counted
        # from the last fix alone, matches at 6 Hz left each step a few mm of travel's worth of
        # noise, the filter grew sure of its heading to 0.1 deg while 1.7 deg off, and weighed
        # the matches that said so at 2 %.
        kd, kt, kh = p.loc_odom_distance_noise, p.loc_odom_turn_noise, p.loc_odom_heading_drift
        held, held_turn = p.loc_odom_memory / 2.0, p.loc_odom_turn_memory / 2.0
        var_pos = kd * kd * (2.0 * max(self._since_fix, held) * d + d * d)
        var_h = (kt * kt * (2.0 * max(self._turned, held_turn) * abs(dh) + dh * dh)
                 + kh * kh * (2.0 * max(self._since_heading, held) * d + d * d))
        self._since_fix += d
        self._since_heading += d
        self._turned += abs(dh)
        self._moved += d
        self._swung += abs(dh)
        Q = np.diag([var_pos, var_pos, var_h])  # isotropic in x, y: no frame rotation needed
        self._P = F @ self._P @ F.T + Q
        self._x = np.array([nx, ny, wrap_deg(h + dh)])
        self._update_state()

    # ------------------------------------------------------------------ matches
    def update(self, match: MatchResult | None) -> Outcome:
        """One scan's match (None: no scan points, a blind camera, no map): corrects the pose or
        not, and moves the state. The match must have been searched round ``pose`` as it was
        just before (``search_window``)."""
        out = self._update(match)
        self.last = out
        self._update_state()
        return out

    def _update(self, m: MatchResult | None) -> Outcome:
        p = self.params
        moved, swung = self._moved, self._swung
        self._moved = self._swung = 0.0
        if m is None:
            return self._miss(Outcome("absent", "no scan points"))
        last = self._view
        self._view = (m.offered, m.points / m.offered) if m.offered else None
        if (self._view is not None and last is not None and self.state == TRACKING and self._run > 0
                and last[1] >= FITTED_SHARE and moved < VANISHED_MOVE and swung < VANISHED_TURN
                and (self._view[1] < last[1] * VANISHED_SHARE or self._view[0] < last[0] * VANISHED_SHARE)):
            # A view that fell on the map and, the rover hardly moving, has lost most of its points
            # or falls mostly where the map knows nothing: the rover was moved (kidnapped standing
            # still, the few points left fitted something near and the match scored well).
            # Searched in the wide window, and nothing goes into the map meanwhile.
            self._doubt = 1
            return self._miss(Outcome("rejected", f"the view changed standing still: {m.points} of {m.offered} "
                                      f"points on the map, {last[0]} before"), keep_doubt=True)
        if m.score < p.loc_min_score or m.matched < p.loc_min_matched:
            # A view that fitted the map and suddenly does not: the rover may have been moved
            # beyond the window. The next scans are searched in the wide window (where a kidnap
            # of 0.5 m is found, and gated) and go into the map only once a match fits again.
            # Only a view of as many points as a kidnap needs starts the doubt: a few points
            # (down a long room, past the range but for two grazing walls) fit poorly on their own.
            if self.state == TRACKING and (self._doubt > 0 or (self._run > 0 and m.points >= p.loc_kidnap_min_matched)):
                self._doubt = self._doubt + 1 if self._doubt < p.loc_kidnap_matches else 0
            return self._miss(Outcome("rejected", f"score {m.score:.2f}, {m.matched} of {m.points} points matched"),
                              keep_doubt=True)
        rows, used = self._constrained(m.covariance, m.edge)
        z = np.array([m.x, m.y, m.heading])
        nu_full = z - self._x
        nu_full[2] = wrap_deg(nu_full[2])
        full = len(rows) == 3
        if self.state == LOST:
            return self._relocalise(m, z, nu_full, len(self._constrained(m.covariance)[0]) == 3)
        if not rows:
            why = "best pose on the window's border" if m.at_edge else "the scan constrains no direction (featureless)"
            return self._miss(Outcome("rejected", why))
        H = np.array(rows)
        nu = H @ nu_full
        S = H @ self._P @ H.T + H @ m.covariance @ H.T
        d2 = float(nu @ np.linalg.solve(S, nu))
        gate = _CHI2_99[len(rows)] * p.loc_gate / _CHI2_99[3]
        if d2 > gate:
            if m.matched < p.loc_kidnap_min_matched and self._doubt == 0:
                # Too little seen to say the rover was moved (a person walking past), unless the
                # view has just changed with the rover standing still.
                return self._miss(Outcome("rejected", f"outside the gate ({d2:.1f}), {m.matched} points matched",
                                          mahalanobis=d2))
            return self._gated(H, nu, d2)
        self._rejected.clear()
        self._correct(H, nu, S, H @ m.covariance @ H.T)
        if used.startswith("x,y"):
            self._since_fix = 0.0
        if "heading" in used:
            self._since_heading = 0.0
            self._turned = 0.0
        self._misses = 0
        self._doubt = 0
        self._run += 1
        return Outcome("accepted" if full else "partial", "", used, d2)

    def _correct(self, H: np.ndarray, nu: np.ndarray, S: np.ndarray, R: np.ndarray) -> None:
        """The EKF's correction by innovation ``nu`` along the rows of ``H``, its covariance
        ``S`` and the measurement's ``R`` (Joseph form: P stays symmetric and positive)."""
        K = self._P @ H.T @ np.linalg.inv(S)
        self._x = self._x + K @ nu
        self._x[2] = wrap_deg(self._x[2])
        A = np.eye(3) - K @ H
        self._P = A @ self._P @ A.T + K @ R @ K.T

    def update_heading(self, heading: float, sigma: float) -> bool:
        """A measure of the heading alone (deg, its standard deviation ``sigma``): the lines of
        the building (``structure_heading``). Taken while tracking or degraded and not suspect,
        within ``loc_structure_gate`` of the estimate; True when taken."""
        if self.state == LOST or self.suspect:
            return False
        nu = wrap_deg(heading - self._x[2])
        if abs(nu) > self.params.loc_structure_gate:
            return False
        H = np.array([[0.0, 0.0, 1.0]])
        R = np.array([[sigma * sigma]])
        self._correct(H, np.array([nu]), H @ self._P @ H.T + R, R)
        self._since_heading = 0.0
        self._turned = 0.0
        return True

    def _constrained(self, cov: np.ndarray, edge=(False, False, False)) -> tuple[list[list[float]], str]:
        """Rows of the directions the match constrains: the eigenvectors of its x, y covariance
        with a standard deviation within ``loc_constrained_sigma``, and the heading within
        ``loc_constrained_heading``; none that leans on an axis where the best pose lies on the
        window's border."""
        p = self.params
        vals, vecs = np.linalg.eigh(cov[:2, :2])
        ok = vals <= p.loc_constrained_sigma ** 2
        for i in range(2):
            if (edge[0] and abs(vecs[0, i]) > 0.3) or (edge[1] and abs(vecs[1, i]) > 0.3):
                ok[i] = False
        rows: list[list[float]] = [[float(vecs[0, i]), float(vecs[1, i]), 0.0] for i in range(2) if ok[i]]
        if ok.all():
            used = ["x,y"]
        elif ok.any():
            used = ["across"]  # one direction: across the corridor
        else:
            used = []
        if cov[2, 2] <= p.loc_constrained_heading ** 2 and not edge[2]:
            rows.append([0.0, 0.0, 1.0])
            used.append("heading")
        return rows, "+".join(used)

    def _gated(self, H: np.ndarray, nu: np.ndarray, d2: float) -> Outcome:
        """A good match the gate rejects: a kidnap when ``loc_kidnap_matches`` in a row agree on
        one offset from the odometry's pose, along the directions each constrains (a view of one
        wall says how far the rover is from it, not where along it)."""
        p = self.params
        self._rejected.append((H, nu.copy()))
        n = int(p.loc_kidnap_matches)
        if len(self._rejected) >= n:
            A = np.vstack([h for h, _ in self._rejected[-n:]])
            b = np.concatenate([v for _, v in self._rejected[-n:]])
            # The one offset that fits them all (least squares; nothing along what none constrains:
            # rows that are nearly parallel, views of one wall from a little apart, leave the
            # direction along it undetermined, not to be made up from their small differences).
            delta = np.linalg.lstsq(A, b, rcond=_KIDNAP_RCOND)[0]
            err = np.abs(A @ delta - b)
            heading_row = A[:, 2] > 0.5
            agree = np.all(err[~heading_row] <= p.loc_kidnap_spread) and np.all(err[heading_row] <= _AGREE_HEADING)
            far = math.hypot(delta[0], delta[1]) >= p.loc_kidnap_offset or abs(delta[2]) >= p.loc_kidnap_turn
            # Each match was searched within the window round the prediction: an offset beyond
            # the widest window is no match's finding.
            inside = (math.hypot(delta[0], delta[1]) <= math.sqrt(2.0) * max(p.loc_reloc_window, p.loc_window_max)
                      and abs(delta[2]) <= max(p.loc_reloc_heading, p.loc_window_heading_max))
            agree = agree and inside
            if agree and far:
                # Where the matches say the rover is: the relocalisation searches round it.
                self._x = self._x + delta
                self._x[2] = wrap_deg(self._x[2])
                self._rejected.clear()
                self._lose()
                return Outcome("kidnap", "good matches in a row at one offset the odometry cannot explain",
                               mahalanobis=d2)
        return self._miss(Outcome("rejected", f"outside the gate ({d2:.1f})", mahalanobis=d2), keep_rejected=True)

    def _relocalise(self, m: MatchResult, z: np.ndarray, nu: np.ndarray, full: bool) -> Outcome:
        """Lost: confident matches of the wide search, ``loc_reloc_confirm`` in a row at one
        offset from the odometry's pose (the rover may move between them), end it."""
        p = self.params
        if full and m.at_edge:
            # The best may lie beyond the window: the next search is centred on it.
            self._x = z.copy()
            self._reloc.clear()
            return Outcome("searching", "best pose on the window's border: searching round it")
        if not full:
            self._reloc.clear()
            return Outcome("searching", "the match does not constrain every direction")
        self._reloc.append(nu.copy())
        n = int(p.loc_reloc_confirm)
        if len(self._reloc) < n:
            return Outcome("searching", f"{len(self._reloc)} of {n} matches agree")
        if not _agree(self._reloc[-n:], p.loc_kidnap_spread):
            self._reloc = self._reloc[-1:]
            return Outcome("searching", "the matches do not agree")
        self._x = z.copy()
        self._P = np.array(m.covariance, dtype=float)
        self._reloc.clear()
        self._since_fix = self._since_heading = self._turned = 0.0
        self._misses = 0
        self._run = int(p.loc_recover_matches)
        self.state = TRACKING
        return Outcome("relocalised", "", "x,y+heading")

    def _miss(self, out: Outcome, keep_rejected: bool = False, keep_doubt: bool = False) -> Outcome:
        if not keep_rejected:
            self._rejected.clear()
        if not keep_doubt and not keep_rejected:
            self._doubt = 0
        self._misses += 1
        self._run = 0
        return out

    def _lose(self) -> None:
        self.state = LOST
        self._doubt = 0
        self._reloc.clear()
        self._run = 0

    def _update_state(self) -> None:
        p = self.params
        sigma = self.position_sigma
        if self.state == LOST:
            return  # only a relocalisation ends it
        # However uncertain odometry alone grows, the rover is not lost: nothing says it is
        # elsewhere, it drives on odometry and says so (degraded); the search widens.
        if self.state == TRACKING:
            if self._misses >= p.loc_degraded_misses or sigma > p.loc_degraded_sigma:
                self.state = DEGRADED
        elif self._run >= p.loc_recover_matches and sigma <= p.loc_degraded_sigma:
            self.state = TRACKING


def _agree(offsets: list[np.ndarray], spread: float) -> bool:
    """The offsets (x, y m, heading deg) lie within ``spread`` m and ``_AGREE_HEADING`` deg of
    their mean."""
    a = np.array(offsets)
    mean = a.mean(axis=0)
    return bool(np.all(np.hypot(a[:, 0] - mean[0], a[:, 1] - mean[1]) <= spread)
                and np.all(np.abs(a[:, 2] - mean[2]) <= _AGREE_HEADING))


def _clip(v: float, lo: float, hi: float) -> float:
    return min(max(v, lo), hi)
