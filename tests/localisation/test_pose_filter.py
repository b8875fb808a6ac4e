"""The pose filter tick by tick: a rover driven on a manual clock through synthetic rooms, its
odometry flawed, each scan ray-cast from the true pose and matched round the filter's pose."""

from __future__ import annotations

import dataclasses
import math
from dataclasses import dataclass, field
from types import SimpleNamespace

import numpy as np
import pytest
from localisation_synth import RES, Odometry, corridor, living_room

from aroa_bt.core.clock import ManualClock
from aroa_bt.core.frames import rover_to_mission, wrap_deg
from aroa_bt.core.params import Params
from aroa_bt.perception.pose_filter import DEGRADED, LOST, TRACKING, PoseFilter
from aroa_bt.perception.scan_match import MatchField, MatchResult, ScanMatcher

PARAMS = Params()
TICK = 1.0 / 30.0
SCAN_EVERY = 6  # ticks: 5 Hz
SPEED = 0.2  # m/s
TURN_RATE = 45.0  # deg/s


def pose(x, y, h):
    return SimpleNamespace(x=x, y=y, heading=h)


@dataclass
class Run:
    """A drive: the true pose, the odometry, the filter and what happened at every scan."""

    room: object
    field: MatchField
    true: SimpleNamespace
    odo: Odometry
    filt: PoseFilter
    clock: ManualClock = field(default_factory=ManualClock)
    matcher: ScanMatcher = field(default_factory=lambda: ScanMatcher(PARAMS))
    blind: bool = False
    tick_n: int = 0
    log: list = field(default_factory=list)  # (t, state, outcome kind, error xy, error heading)
    odo_errors: list = field(default_factory=list)
    rng: np.random.Generator = field(default_factory=lambda: np.random.default_rng(7))

    def tick(self, forward: float = 0.0, turn: float = 0.0) -> None:
        self.clock.advance(TICK)
        t = self.true
        x, y = rover_to_mission(t.x, t.y, t.heading, 0.0, forward)
        self.true = pose(x, y, t.heading + turn)
        self.odo.step(forward, turn)
        self.filt.predict(self.odo.pose)
        self.tick_n += 1
        if self.tick_n % SCAN_EVERY == 0:
            self.scan()

    def scan(self) -> None:
        m = None
        if not self.blind:
            off, fwd = self.room.cast(self.true.x, self.true.y, self.true.heading, noise=0.01, rng=self.rng)
            m = self.matcher.match(self.field, off, fwd, self.filt.pose, self.filt.search_window())
        out = self.filt.update(m)
        self.log.append((self.clock.now(), self.filt.state, out.kind, self.error(), self.heading_error()))
        self.odo_errors.append(math.hypot(self.odo.x - self.true.x, self.odo.y - self.true.y))

    def error(self) -> float:
        p = self.filt.pose
        return math.hypot(p.x - self.true.x, p.y - self.true.y)

    def heading_error(self) -> float:
        return abs(wrap_deg(self.filt.pose.heading - self.true.heading))

    def straight(self, distance: float) -> None:
        n = int(round(abs(distance) / (SPEED * TICK)))
        for _ in range(n):
            self.tick(math.copysign(SPEED * TICK, distance), 0.0)

    def turn(self, angle: float) -> None:
        n = int(round(abs(angle) / (TURN_RATE * TICK)))
        for _ in range(n):
            self.tick(0.0, angle / n)

    def still(self, seconds: float) -> None:
        for _ in range(int(round(seconds / TICK))):
            self.tick()

    def states(self) -> list[str]:
        return [s for _, s, _, _, _ in self.log]


def room_field(room, origin, shape) -> MatchField:
    return MatchField.from_logodds(np.where(room.grid(origin, shape), 3.0, 0.0), origin, RES, PARAMS)


@pytest.fixture(scope="module")
def living():
    room = living_room()
    origin = (-3.513, -2.527)
    return room, room_field(room, origin, (150, 175))


def start_run(room, fld, start, params=PARAMS, uncertain=False, estimate=None, **odo) -> Run:
    est = estimate or start
    odometry = Odometry(pose(start.x, start.y, start.heading), **odo)
    # The odometry frame starts where the rover is believed to start.
    odometry.x, odometry.y, odometry.heading = est.x, est.y, est.heading
    filt = PoseFilter(est, params, uncertain=uncertain)
    run = Run(room, fld, pose(start.x, start.y, start.heading), odometry, filt)
    filt.predict(odometry.pose)
    return run


def lap(run: Run) -> None:
    """Round the table: a 2.5 x 2.1 m rectangle, turning left at each corner."""
    for _ in range(2):
        run.straight(2.5)
        run.turn(-90.0)
        run.straight(2.1)
        run.turn(-90.0)


def test_laps_round_the_table_stay_within_a_few_centimetres(living):
    room, fld = living
    run = start_run(room, fld, pose(-0.4, -0.5, 90.0), scale=0.03, gain=0.01, drift=1.0)
    for _ in range(2):
        lap(run)
    # The odometry alone was far off on the way (3 % scale, 1 % gyro gain, 1 deg/m drift) ...
    assert max(run.odo_errors) > 0.25
    # ... the filter is not.
    errors = np.array([e for *_, e, _ in run.log])
    headings = np.array([h for *_, h in run.log])
    assert run.error() < 0.04 and run.heading_error() < 1.0
    assert np.median(errors) < 0.03 and errors.max() < 0.08
    assert np.median(headings) < 1.0
    assert LOST not in run.states()
    assert run.states().count(TRACKING) > 0.95 * len(run.log)
    kinds = [k for _, _, k, _, _ in run.log]
    assert kinds.count("accepted") + kinds.count("partial") > 0.8 * len(kinds)
    # The map -> odometry correction takes the odometry's pose to the filter's.
    c = run.filt.corrected(run.odo.pose)
    assert c.x == pytest.approx(run.filt.pose.x, abs=1e-9) and c.y == pytest.approx(run.filt.pose.y, abs=1e-9)
    assert wrap_deg(c.heading - run.filt.pose.heading) == pytest.approx(0.0, abs=1e-9)


def test_long_corridor_is_corrected_across_and_not_snapped_along():
    room = corridor(24.0, 1.6)
    origin = (-1.513, -12.527)
    fld = room_field(room, origin, (626, 76))
    run = start_run(room, fld, pose(0.1, -8.0, 0.0), scale=0.04, gain=0.0, drift=0.5)
    run.straight(8.0)
    true, est, o = run.true, run.filt.pose, run.odo
    # Across the corridor the walls correct the drift; along it nothing can: the estimate keeps
    # the odometry's distance (4 % short), it does not jump to some other place along the walls.
    assert abs(est.x - true.x) < 0.04
    assert abs(o.x - true.x) > 0.1  # the odometry's drift across, which was corrected
    assert abs(est.y - o.y) < 0.03
    assert abs(est.y - true.y) == pytest.approx(0.04 * 8.0, abs=0.04)
    kinds = [k for _, _, k, _, _ in run.log]
    assert kinds.count("partial") > 0.8 * len(kinds)
    # It says so: degraded once the distance along is odometry's alone for long enough.
    assert run.filt.state == DEGRADED and LOST not in run.states()
    assert run.filt.covariance[1, 1] ** 0.5 == pytest.approx(0.04 * 8.0 * 0.75, rel=0.5)


def test_degraded_after_misses_and_back_to_tracking(living):
    room, fld = living
    p = PARAMS
    run = start_run(room, fld, pose(-0.4, -0.5, 90.0))
    run.straight(0.5)
    assert run.filt.state == TRACKING
    run.blind = True
    n_before = len(run.log)
    while len(run.log) < n_before + p.loc_degraded_misses - 1:
        run.tick()
    assert run.filt.state == TRACKING  # one miss short
    while len(run.log) < n_before + p.loc_degraded_misses:
        run.tick()
    assert run.filt.state == DEGRADED
    run.blind = False
    n_back = len(run.log)
    while run.filt.state == DEGRADED:
        run.tick()
        assert len(run.log) <= n_back + p.loc_recover_matches
    assert len(run.log) == n_back + p.loc_recover_matches
    assert run.error() < 0.04


def test_odometry_alone_however_uncertain_is_degraded_not_lost_then_found_again(living):
    """Blind for ~27 m: odometry alone, said so (degraded), never lost: nothing says the rover is
    elsewhere, so it may drive on. Seeing again, the wide search finds it."""
    room, fld = living
    run = start_run(room, fld, pose(-0.4, -0.5, 90.0), scale=0.03, gain=0.01)
    run.blind = True
    for _ in range(3):
        lap(run)  # sigma 0.03 * 27 = 0.8 m
    states = run.states()
    assert DEGRADED in states and LOST not in states
    assert run.filt.state == DEGRADED and run.filt.position_sigma > 0.5
    assert run.filt.search_window().x == PARAMS.loc_reloc_window
    run.blind = False
    err_blind = run.error()
    run.still(3.0)
    assert run.filt.state == TRACKING
    assert run.error() < RES and run.heading_error() < 1.0
    assert err_blind > 0.1 or run.heading_error() < 1.0


def test_kidnap_is_noticed_and_relocalised(living):
    room, fld = living
    run = start_run(room, fld, pose(-0.4, -0.5, 90.0))
    run.straight(1.0)
    run.turn(-135.0)
    run.still(1.0)
    assert run.filt.state == TRACKING and run.error() < 0.03
    # Lifted and put down 0.5 m away, facing the chair and the corner; the wheels report nothing.
    run.true = pose(0.6 - 0.3, -0.7 + 0.4, -45.0 + 5.0)
    n0 = len(run.log)
    run.still(6.0)
    log = run.log[n0:]
    kinds = [k for _, _, k, _, _ in log]
    states = [s for _, s, _, _, _ in log]
    assert "kidnap" in kinds
    first_lost = states.index(LOST)
    assert first_lost <= PARAMS.loc_degraded_misses + PARAMS.loc_kidnap_matches + 2
    # Relocalised: tracking again, where the rover truly is.
    assert run.filt.state == TRACKING
    assert run.error() < RES and run.heading_error() < 1.0


def test_uncertain_start_searches_before_tracking(living):
    room, fld = living
    true = pose(0.6, -0.7, -45.0)  # facing the chair and the corner: a view that fixes x, y and heading
    believed = pose(0.9, -0.5, -30.0)  # 0.36 m and 15 deg off
    run = start_run(room, fld, true, uncertain=True, estimate=believed)
    assert run.filt.state == LOST
    w = run.filt.search_window()
    assert (w.x, w.y, w.heading) == (PARAMS.loc_reloc_window, PARAMS.loc_reloc_window, PARAMS.loc_reloc_heading)
    run.still(1.5)
    states = run.states()
    assert states[: int(PARAMS.loc_reloc_confirm) - 1] == [LOST] * (int(PARAMS.loc_reloc_confirm) - 1)
    assert run.filt.state == TRACKING
    assert run.error() < RES and run.heading_error() < 1.0


def test_a_good_match_far_from_the_prediction_is_gated_not_taken():
    filt = PoseFilter(pose(0.0, 0.0, 0.0))
    filt.predict(pose(0.0, 0.0, 0.0))
    cov = np.diag([0.01 ** 2, 0.01 ** 2, 0.2 ** 2])
    wrong = MatchResult(x=0.25, y=0.0, heading=0.0, covariance=cov, score=0.95, matched=60, points=60,
                        offset=(6, 0, 0), edge=(False, False, False), evaluated=100, candidates=1000)
    out = filt.update(wrong)
    assert out.kind == "rejected" and "gate" in out.reason
    assert filt.pose.x == 0.0 and filt.state == TRACKING
    near = MatchResult(x=0.01, y=-0.01, heading=0.3, covariance=cov, score=0.95, matched=60, points=60,
                       offset=(0, 0, 0), edge=(False, False, False), evaluated=100, candidates=1000)
    assert filt.update(near).kind == "accepted"
    assert 0.0 < filt.pose.x < 0.01 and -0.01 < filt.pose.y < 0.0


def test_a_weak_match_is_rejected_and_a_flat_one_corrects_only_across():
    filt = PoseFilter(pose(0.0, 0.0, 0.0))
    filt.predict(pose(0.0, 0.0, 0.0))
    weak = MatchResult(x=0.01, y=0.0, heading=0.0, covariance=np.diag([1e-4, 1e-4, 0.04]), score=0.3,
                       matched=5, points=60, offset=(0, 0, 0), edge=(False, False, False), evaluated=1, candidates=1)
    assert filt.update(weak).kind == "rejected"
    # Flat along y (a corridor along +y): only x is corrected.
    flat = MatchResult(x=0.02, y=0.05, heading=0.0, covariance=np.diag([1e-4, 0.1 ** 2, 5.0 ** 2]), score=0.9,
                       matched=50, points=60, offset=(0, 0, 0), edge=(False, False, False), evaluated=1, candidates=1)
    out = filt.update(flat)
    assert out.kind == "partial" and out.used == "across"
    assert filt.pose.x > 0.005 and filt.pose.y == pytest.approx(0.0, abs=1e-9)
    assert filt.pose.heading == pytest.approx(0.0, abs=1e-9)


def test_odometry_uncertainty_grows_with_distance_and_turning():
    p = PARAMS.with_overrides(loc_start_sigma=0.0, loc_start_heading_sigma=0.0, loc_odom_heading_drift=0.0)
    filt = PoseFilter(pose(0.0, 0.0, 0.0), p)
    x = 0.0
    filt.predict(pose(0.0, 0.0, 0.0))
    for _ in range(500):  # 5 m in 1 cm steps
        x += 0.01
        filt.predict(pose(0.0, x, 0.0))
    # sigma = k * distance, and the first loc_odom_memory / 2 counts as if that far already:
    # k^2 (D^2 + (m / 2)^2).
    held = p.loc_odom_memory / 2.0
    assert math.sqrt(filt.covariance[0, 0]) == pytest.approx(p.loc_odom_distance_noise * math.hypot(5.0, held), rel=1e-3)
    assert filt.state == DEGRADED  # 0.15 m > loc_degraded_sigma
    for k in range(1, 91):
        filt.predict(pose(0.0, x, float(k)))
    assert filt.heading_sigma == pytest.approx(p.loc_odom_turn_noise * math.hypot(90.0, p.loc_odom_turn_memory / 2.0),
                                               rel=1e-2)
    for _ in range(600):
        x += 0.01
        filt.predict(pose(0.0, x, 90.0))
    assert filt.state == DEGRADED  # 0.03 * 11 m and the heading's share: uncertain, not lost


def test_kidnap_into_a_view_of_one_wall_is_noticed_and_not_trusted(living):
    """Put down where the camera sees one wall and the cupboard's side: the matches fix the distance
    to the wall and the heading, not where along it. The offset along what they fix is enough to
    notice; the rover stays lost (it stops) rather than take a pose the view cannot give."""
    room, fld = living
    run = start_run(room, fld, pose(-0.4, -0.5, 90.0))
    run.straight(1.0)
    run.still(1.0)
    assert run.filt.state == TRACKING
    run.true = pose(1.0, -0.8, 95.0)  # 0.5 m from (0.6, -0.5)
    n0 = len(run.log)
    run.still(6.0)
    kinds = [k for _, _, k, _, _ in run.log[n0:]]
    assert "kidnap" in kinds
    assert kinds.index("kidnap") <= PARAMS.loc_degraded_misses + PARAMS.loc_kidnap_matches + 2
    states = [s for _, s, _, _, _ in run.log[n0 + kinds.index("kidnap"):]]
    assert set(states) == {LOST}


def test_a_small_consistent_offset_is_a_bias_not_a_kidnap():
    """Matches 6 cm off the prediction, again and again, with a certain pose: gated (the map
    may be biased there) but not a kidnap; a 0.3 m one is."""
    def result(dx):
        return MatchResult(x=dx, y=0.0, heading=0.0, covariance=np.diag([1e-4, 1e-4, 0.04]), score=0.95,
                           matched=60, points=60, offset=(0, 0, 0), edge=(False, False, False), evaluated=1,
                           candidates=1)

    for dx, lost in ((0.06, False), (0.3, True)):
        filt = PoseFilter(pose(0.0, 0.0, 0.0))
        filt.predict(pose(0.0, 0.0, 0.0))
        kinds = [filt.update(result(dx)).kind for _ in range(int(PARAMS.loc_kidnap_matches) + 2)]
        assert ("kidnap" in kinds) == lost
        assert (filt.state == LOST) == lost
        if lost:
            assert filt.pose.x == pytest.approx(0.3, abs=1e-6)  # the search goes on round it


def test_an_operators_pose_estimate_is_taken_then_confirmed_or_found_wrong(living):
    """RViz2's 2D Pose Estimate, as AMCL takes it: the filter starts again from the pose given
    (degraded, said why), matches confirm it (tracking); given 0.4 m wrong, the view says
    otherwise: a kidnap, searched for, and the rover found where it truly is."""
    room, fld = living
    true = pose(0.6, -0.7, -45.0)
    run = start_run(room, fld, true)
    run.still(1.0)
    assert run.filt.state == TRACKING
    run.filt.reset_to(pose(0.6, -0.7, -45.0), 0.05, 3.0, "set by the operator")
    assert run.filt.state == DEGRADED and run.filt.last.reason == "set by the operator"
    assert run.filt.position_sigma == pytest.approx(0.05, rel=1e-6)
    run.still(2.0)
    assert run.filt.state == TRACKING and run.error() < RES
    run.filt.reset_to(pose(0.9, -0.4, -45.0), 0.05, 3.0, "set by the operator, wrongly")
    run.still(6.0)
    kinds = [k for _, _, k, _, _ in run.log]
    assert "kidnap" in kinds and run.filt.state == TRACKING
    assert run.error() < RES and run.heading_error() < 1.0


@pytest.mark.parametrize("written, value", [("off", "off"), ('"off"', "off"), ("on", "on"), ("false", "off")])
def test_localisation_off_may_be_written_bare(tmp_path, written, value):
    """YAML 1.1 reads a bare ``off`` as false: ``localisation: off`` in a mission still means off."""
    from aroa_bt.app.mission import load_mission

    m = tmp_path / "m.yaml"
    m.write_text(f"waypoints: [[0, 1]]\nparams: {{localisation: {written}}}\n")
    assert load_mission(m).params.localisation == value


def test_frequent_fixes_do_not_make_the_odometry_surer():
    """The odometry's errors (scale, the gyro's bias) hold over loc_odom_memory whatever the fixes:
    with a perfect fix every 2 cm, each step still adds k^2 (memory * d + d^2), so the filter does
    not grow sure of its heading to a tenth of a degree and ignore the matches that say otherwise.
    Counted from the last fix alone, a 2 cm step added k^2 d^2: 50 times less."""
    p = PARAMS.with_overrides(loc_start_sigma=0.0, loc_start_heading_sigma=0.0)
    filt = PoseFilter(pose(0.0, 0.0, 0.0), p)
    filt.predict(pose(0.0, 0.0, 0.0))
    d = 0.02
    exact = MatchResult(x=0.0, y=0.0, heading=0.0, covariance=np.diag([1e-12, 1e-12, 1e-12]), score=1.0,
                        matched=60, points=60, offset=(0, 0, 0), edge=(False, False, False), evaluated=1, candidates=1)
    y = 0.0
    for _ in range(50):
        y += d
        before = filt.covariance
        filt.predict(pose(0.0, y, 0.0))
        added = filt.covariance - before
        kd, kh = p.loc_odom_distance_noise, p.loc_odom_heading_drift
        assert added[0, 0] >= kd * kd * (p.loc_odom_memory * d + d * d) * 0.999
        assert added[2, 2] >= kh * kh * (p.loc_odom_memory * d + d * d) * 0.999
        exact = dataclasses.replace(exact, y=y)
        assert filt.update(exact).kind == "accepted"


def test_a_view_that_changes_standing_still_is_doubted_not_taken():
    """Kidnapped standing still, the view lost half its points and the few left fitted something
    near the prediction, scoring well: taken, the rover tracked 0.55 m off. A view that fitted and
    changes that much with no motion is searched in the wide window and kept out of the map; the
    same change over a drive is just a new view."""
    def match(points, y=0.0):
        return MatchResult(x=0.0, y=y, heading=0.0, covariance=np.diag([1e-4, 1e-4, 0.04]), score=0.95,
                           matched=points, points=points, offset=(0, 0, 0), edge=(False, False, False),
                           evaluated=1, candidates=1, offered=points)

    filt = PoseFilter(pose(0.0, 0.0, 0.0), PARAMS)
    filt.predict(pose(0.0, 0.0, 0.0))
    assert filt.update(match(70)).kind == "accepted"
    out = filt.update(match(36))
    assert out.kind == "rejected" and "changed standing still" in out.reason
    assert filt.suspect and filt.search_window().x == PARAMS.loc_reloc_window
    # Driven half a metre between the two views: no doubt.
    filt = PoseFilter(pose(0.0, 0.0, 0.0), PARAMS)
    filt.predict(pose(0.0, 0.0, 0.0))
    assert filt.update(match(70)).kind == "accepted"
    filt.predict(pose(0.0, 0.5, 0.0))
    assert filt.update(match(36, y=0.5)).kind == "accepted"


def test_a_few_points_that_fit_poorly_start_no_doubt():
    """Looking down a long room, past the range but for two grazing walls, the view has some 18
    points: one that fits poorly is no sign of a kidnap. It started the doubt, and in doubt three
    gated matches of so few points made a kidnap of a rover that was where it thought (a saved-map
    mission in two long rooms stopped, lost). A poor view of as many points as a kidnap needs
    still starts it."""
    def match(points, score, y=0.0):
        return MatchResult(x=0.0, y=y, heading=0.0, covariance=np.diag([1e-4, 1e-4, 0.04]), score=score,
                           matched=int(points * score), points=points, offset=(0, 0, 0),
                           edge=(False, False, False), evaluated=1, candidates=1, offered=points)

    many = int(PARAMS.loc_kidnap_min_matched) + 20
    for points, doubted in ((18, False), (many, True)):
        filt = PoseFilter(pose(0.0, 0.0, 0.0), PARAMS)
        filt.predict(pose(0.0, 0.0, 0.0))
        for k in range(3):  # driven between the views: no view changed standing still
            filt.predict(pose(0.0, 0.5 * k, 0.0))
            assert filt.update(match(points, 0.95, y=0.5 * k)).kind == "accepted"
        filt.predict(pose(0.0, 1.5, 0.0))
        assert filt.update(match(points, 0.3, y=1.5)).kind == "rejected"
        assert filt.suspect == doubted
        kinds = []
        for k in range(int(PARAMS.loc_kidnap_matches) + 1):  # then good matches 0.3 m off
            filt.predict(pose(0.0, 1.5, 0.0))
            kinds.append(filt.update(match(points, 0.95, y=1.8)).kind)
        assert ("kidnap" in kinds) == doubted, kinds
