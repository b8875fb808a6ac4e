"""Every parameter of the executive, its default, its unit and what it means: the one schema.

A mission overrides any of them under ``params:``; ``aroa params`` prints this table. Values are
checked against their type and range when a mission is loaded, before anything moves.
"""

from __future__ import annotations

import dataclasses
import math
from dataclasses import dataclass, field
from typing import Any, Mapping

from .errors import InputError


def _p(default: Any, unit: str, doc: str, low: float | None = None, high: float | None = None,
       low_open: bool = False, choices: tuple[str, ...] = ()) -> Any:
    return field(default=default, metadata={"unit": unit, "doc": doc, "low": low, "high": high,
                                            "low_open": low_open, "choices": choices})


@dataclass(frozen=True)
class Params:
    # --- path following (SPEC 4) ---
    waypoint_radius: float = _p(0.04, "m", "a waypoint is reached within this distance of the estimate (the thesis's 0.10 m let the rover say it arrived while 0.1 m off, whatever the localisation)", 0.0, 5.0, True)
    corner_reach: float = _p(0.25, "m", "a detour's corner this near that the rover may not drive on to counts as reached", 0.0, 5.0)
    heading_tolerance: float = _p(2.0, "deg", "drive forward when |bearing - heading| is within this", 0.0, 45.0, True)
    resend_period: float = _p(0.5, "s", "a moving command is sent again this often", 0.01, 10.0)
    unwind_turn: float = _p(160.0, "deg", "a turn to a waypoint of at least this goes the way that brings the net rotation back towards zero (the gyro's scale error then cancels); 180: never", 90.0, 180.0)
    turn_rest: float = _p(1.0, "s", "a turn starts once the rover has stood still this long, so the firmware learns the gyro's bias again (it counts readings still only 300 ms after the motors stop and weighs a rest of k readings k / (25 + k): 1 s moves the bias some 40 % of the way to the rest's, 0.4 s only 7 %)", 0.0, 10.0)
    turn_timeout: float = _p(30.0, "s", "a turn the rover has not reported done by then fails", 0.5, 600.0)
    forward_speed: float = _p(0.10, "m/s", "speed of FORWARD (the thesis's 0.1 m/s)", 0.01, 0.30)
    # --- the rover (SPEC 1) ---
    robot_length: float = _p(0.305, "m", "footprint length, front to back", 0.05, 2.0)
    robot_width: float = _p(0.343, "m", "footprint width with the wheels", 0.05, 2.0)
    robot_height: float = _p(0.30, "m", "overall height with the Kinect on its mount (platform about 0.20 m)", 0.05, 2.0)
    envelope_margin: float = _p(0.05, "m", "added to the width on each side and to the height", 0.0, 1.0)
    floor_clearance: float = _p(0.05, "m", "points lower than this above the floor are floor, not obstacle", 0.0, 0.5)
    # --- camera mount (SPEC 2) ---
    camera_offset_x: float = _p(-0.03, "m", "camera position right of the reference point", -1.0, 1.0)
    camera_offset_y: float = _p(-0.10, "m", "camera position ahead of the reference point", -1.0, 1.0)
    camera_height: float = _p(0.25, "m", "height of the camera's optical centre above the floor", 0.02, 3.0)
    camera_pitch: float = _p(0.0, "deg", "camera tilt, positive looking down", -45.0, 60.0)
    camera_roll: float = _p(0.0, "deg", "camera roll, positive clockwise seen from behind", -45.0, 45.0)
    # --- detection (SPEC 6) ---
    min_range: float = _p(0.5, "m", "nearest depth the camera measures (Kinect v2)", 0.0, 10.0)
    max_range: float = _p(4.5, "m", "farthest depth used", 0.1, 20.0)
    column_width: float = _p(0.01, "m", "lateral width of one column of the obstacle vector", 0.001, 0.2)
    min_valid_fraction: float = _p(0.30, "1", "below this fraction of valid pixels in the envelope the camera is blind", 0.0, 1.0)
    camera_timeout: float = _p(0.5, "s", "no new frame for this long: the camera is silent", 0.01, 10.0)
    wide_scan_bin: float = _p(1.0, "deg", "bearing width of one bin of the wide scan (the whole view as a 2D scan)", 0.1, 10.0)
    wide_scan_surface: float = _p(0.02, "m", "a wide-scan bin's hit is the mean range of its points no farther than this (plus wide_scan_surface_growth x range^2) beyond its nearest: the nearest alone of a bin's hundred noisy pixels lies 2-3 sigma short (4 cm at 3 m), which drew the map and pulled the matches towards the rover", 0.0, 1.0)
    wide_scan_surface_growth: float = _p(0.006, "m/m^2", "the wide-scan surface window grows with the square of the range, as the depth noise does (Kinect v2: some 4 sigma)", 0.0, 1.0)
    # --- local map ---
    map_size: float = _p(5.0, "m", "side of the rolling obstacle map centred on the rover", 1.0, 50.0)
    map_resolution: float = _p(0.04, "m", "side of one cell of the obstacle map", 0.01, 0.5)
    map_hit: float = _p(0.6, "1", "log-odds added to a cell where the camera or an IR ranger sees an obstacle", 0.0, 10.0, True)
    map_miss: float = _p(0.4, "1", "log-odds taken from a cell a ray sees free", 0.0, 10.0, True)
    map_ir_miss: float = _p(0.2, "1", "log-odds an IR ranger's free beam takes from a cell (it sees only at its own height)", 0.0, 10.0)
    map_occupied: float = _p(1.0, "1", "a cell with at least this log-odds is occupied (above one hit: one frame never suffices)", 0.0, 20.0, True)
    map_free: float = _p(-0.8, "1", "a cell with at most this log-odds is free; between the two it is unknown", -20.0, 0.0)
    map_logodds_max: float = _p(3.0, "1", "evidence of a cell is clamped to this at most", 0.0, 50.0, True)
    map_logodds_min: float = _p(-2.0, "1", "evidence of a cell is clamped to this at least", -50.0, -0.01)
    map_decay: float = _p(0.02, "1/s", "evidence fades towards unknown at this rate (log-odds per second): what was seen stays about 100 s out of view", 0.0, 100.0)
    map_recentre: float = _p(0.2, "m", "the map moves (by whole cells) when the rover is this far off its centre", 0.0, 10.0)
    ir_inset: float = _p(0.03, "m", "the front IR rangers sit at the front corners, this far inside the footprint's sides", 0.0, 0.5)
    ir_min_range: float = _p(0.10, "m", "nearest distance the front IR rangers measure", 0.0, 5.0)
    ir_max_range: float = _p(0.80, "m", "farthest distance the front IR rangers measure; no reading = free up to it", 0.01, 5.0)
    # --- localisation ---
    localisation: str = _p("on", "choice", "correct the odometry by matching each wide scan against the mission's map (scan_match, pose_filter); off: odometry and gyro alone", choices=("on", "off"))
    loc_match_sigma: float = _p(0.05, "m", "spread of the likelihood field round each occupied cell: a scan point this far from the nearest one scores exp(-1/2)", 0.005, 1.0)
    loc_match_levels: float = _p(3, "levels", "levels of the multi-resolution search (blocks of 2^(levels-1) cells down to 1)", 1, 6)
    loc_match_angle_step: float = _p(0.5, "deg", "heading step of the search (Olson: the farthest point moves about one cell, 0.04 m at 4.5 m)", 0.05, 5.0)
    loc_match_temperature: float = _p(0.02, "1", "a pose scoring this much less (mean field value per point) than the best weighs 1/e of it in the match's covariance", 0.001, 1.0, True)
    loc_match_prune_weight: float = _p(1e-3, "1", "poses whose weight in the covariance is surely below this fraction of the best's are not scored at full resolution", 1e-9, 0.5, True)
    loc_window_sigmas: float = _p(3.0, "sigma", "the search window's half-width is this many standard deviations of the pose's uncertainty", 1.0, 10.0)
    loc_window_min: float = _p(0.12, "m", "half-width of the search window in x and y at least (its uniform spread, half / sqrt 3, must exceed loc_constrained_sigma, or a flat direction would look constrained)", 0.0, 2.0)
    loc_window_max: float = _p(0.30, "m", "half-width of the search window in x and y at most (while tracking or degraded)", 0.04, 2.0)
    loc_window_heading_min: float = _p(3.5, "deg", "half-width of the search window in heading at least (half / sqrt 3 must exceed loc_constrained_heading)", 0.0, 90.0)
    loc_window_heading_max: float = _p(8.0, "deg", "half-width of the search window in heading at most (while tracking or degraded)", 0.1, 90.0)
    loc_reloc_window: float = _p(0.6, "m", "half-width in x and y of the relocalisation search (an uncertain start, lost, or many scans without a match): a kidnap of 0.5 m lies inside it", 0.04, 2.0)
    loc_reloc_heading: float = _p(30.0, "deg", "half-width in heading of the relocalisation search", 0.1, 180.0)
    loc_min_score: float = _p(0.45, "1", "a match whose mean field value per point is below this is rejected", 0.0, 1.0)
    loc_min_matched: float = _p(15, "points", "a match with fewer points within loc_match_sigma of an occupied cell is rejected", 1, 10000)
    loc_gate: float = _p(11.3, "chi2", "a match farther than this (squared Mahalanobis distance, over the constrained directions) from the odometry's prediction is rejected (11.3: 99 % for 3 dof)", 0.1, 1000.0)
    loc_constrained_sigma: float = _p(0.05, "m", "a direction of x, y along which the match's standard deviation exceeds this is not constrained by the scan (a corridor along its axis) and is left to odometry", 0.001, 1.0)
    loc_constrained_heading: float = _p(1.5, "deg", "a match whose heading standard deviation exceeds this does not correct the heading", 0.01, 30.0)
    loc_odom_distance_noise: float = _p(0.03, "1", "odometry position error, standard deviation per metre driven since the last full fix (2-3 %: slip, encoder scale)", 0.0, 1.0)
    loc_odom_turn_noise: float = _p(0.01, "1", "heading error, standard deviation per degree turned since the last heading fix (the gyro's gain, skid)", 0.0, 1.0)
    loc_odom_heading_drift: float = _p(0.5, "deg/m", "heading error, standard deviation per metre driven since the last heading fix (the gyro's bias)", 0.0, 90.0)
    loc_odom_memory: float = _p(1.0, "m", "the odometry's errors (encoder scale, slip, the gyro's bias) hold over this distance driven, fixes or not: a match taken sooner does not shrink the next step's noise (with fixes every few mm, sigma grows as k * sqrt(memory * distance))", 0.0, 100.0)
    loc_odom_turn_memory: float = _p(90.0, "deg", "the heading's error from turning (the gyro's gain, skid) holds over this much turning, fixes or not", 0.0, 3600.0)
    loc_structure: str = _p("on", "choice", "take the heading also from the directions of the straight runs in each scan, walls meeting at right angles (structure_heading): it owes nothing to the map, which the camera fills in at the heading it has; off: from the matches alone", choices=("on", "off"))
    loc_structure_min_length: float = _p(0.5, "m", "a scan's straight runs in its strongest direction must cover this much surface to give a heading", 0.0, 100.0)
    loc_structure_sigma: float = _p(0.3, "deg", "standard deviation of the heading from the lines at least (walls are not built exactly square)", 0.01, 10.0)
    loc_structure_gate: float = _p(3.0, "deg", "a heading from the lines farther than this from the estimate is not taken (a table at an angle, a room that is not square)", 0.1, 45.0)
    loc_structure_learn_turn: float = _p(20.0, "deg", "the lines' direction is learnt while the rover has turned at most this much since the start pose (its heading is the one given)", 0.0, 360.0)
    loc_structure_learn_distance: float = _p(2.0, "m", "and driven at most this far", 0.0, 100.0)
    loc_start_sigma: float = _p(0.01, "m", "standard deviation of the start pose in x and y (a start given, not uncertain)", 0.0, 10.0)
    loc_start_heading_sigma: float = _p(0.5, "deg", "standard deviation of the start heading", 0.0, 180.0)
    loc_degraded_misses: float = _p(10, "matches", "this many scans in a row without an accepted match: degraded (odometry alone)", 1, 10000)
    loc_degraded_sigma: float = _p(0.10, "m", "position standard deviation (largest axis) above which the localisation is degraded", 0.001, 10.0)
    loc_recover_matches: float = _p(3, "matches", "accepted matches in a row that bring degraded back to tracking", 1, 1000)
    loc_kidnap_matches: float = _p(3, "matches", "good matches in a row rejected by the gate at one consistent offset: the rover was moved (kidnap), lost", 1, 1000)
    loc_kidnap_min_matched: float = _p(40, "points", "a match rejected by the gate counts towards a kidnap only with this many points matched (a person walking past is some 20: too few to say the rover was moved)", 1, 10000)
    loc_kidnap_spread: float = _p(0.06, "m", "those matches agree within this (and within 3 deg)", 0.001, 2.0)
    loc_kidnap_offset: float = _p(0.15, "m", "a kidnap moved the rover at least this far, or turned it loc_kidnap_turn (a smaller consistent offset is the map's bias: rejected, not lost)", 0.0, 10.0)
    loc_kidnap_turn: float = _p(5.0, "deg", "a kidnap turned the rover at least this much, or moved it loc_kidnap_offset", 0.0, 180.0)
    loc_reloc_confirm: float = _p(3, "matches", "confident relocalisation matches in a row, agreeing within loc_kidnap_spread, that end lost", 1, 1000)
    loc_rate: float = _p(6.0, "Hz", "scans are matched at most this often (a scan is matched once)", 0.1, 60.0)
    loc_field_refresh: float = _p(0.25, "m", "the likelihood field is made again from the map once the rover has moved this far (or after 1 s); 0.03 m keeps the newest stretch of a wall in it (a field lagging the view pulls the matches back to where its map ends, 5-14 cm along a row of desks), but measured worse in corridors and between desks (bench_localisation seeds 1-3: median 0.15 m against 0.06-0.10 m)", 0.01, 5.0)
    # --- avoidance (SPEC 7) ---
    near_threshold: float = _p(0.75, "m", "an obstacle nearer than this is avoided away from its side", 0.0, 5.0)
    side_split_offset: float = _p(0.0, "m", "lateral line between left and right (rover frame; the thesis's -0.025 m camera x)", -0.5, 0.5)
    confirm_wait: float = _p(2.0, "s", "watch a stopped-for obstacle this long before calling it static", 0.0, 30.0)
    scan_step: float = _p(10.0, "deg", "one step of the scan turn", 1.0, 90.0)
    scan_max_total: float = _p(120.0, "deg", "the scan gives up (mission fails safely) past this total angle", 1.0, 360.0)
    insert_distance_factor: float = _p(2.0, "1", "new waypoint at this many times the confirmed distance ahead", 0.5, 10.0)
    # --- navigation on the local map ---
    plan_margin: float = _p(0.02, "m", "the planned path keeps the footprint this far from obstacle cells sideways", 0.0, 1.0)
    plan_leg_clearance: float = _p(0.06, "m", "a planned leg keeps up to this much more than the inflation from obstacles, where the way it replaces did", 0.0, 1.0)
    plan_turn_repairs: float = _p(4, "1", "a way with no room for the turns at its corners is planned again this many times, the stretch without room shut", 0, 20)
    plan_keep_off: float = _p(0.45, "m", "the plan keeps this far from obstacles where the way that does is not much longer than the tightest", 0.0, 5.0)
    detect_range: float = _p(1.0, "m", "an obstacle on the way within this distance stops the rover (farther ones are planned around)", 0.3, 10.0)
    stop_distance: float = _p(0.45, "m", "never drive forward with an obstacle nearer than this ahead (the camera sees from 0.40 m)", 0.1, 5.0)
    static_tolerance: float = _p(0.10, "m", "a tracked obstacle that moves more than this while watched is dynamic", 0.01, 2.0)
    confirm_frames: float = _p(5, "frames", "an obstacle is static when tracked in at least this many frames of the wait", 1, 100)
    replan_period: float = _p(1.0, "s", "a leg is planned round what blocks it once that has stayed solid this long (a person crossing is waited for), and again at most this often", 0.0, 60.0)
    plan_switch_margin: float = _p(0.25, "m", "a new detour replaces the clear one being driven only when it is this much shorter", 0.0, 10.0)
    obstacle_thickness: float = _p(0.12, "m", "unknown cells this far behind a surface seen (along the ray that saw it) count as solid", 0.0, 1.0)
    obstacle_depth: float = _p(0.35, "m", "a route waypoint this near behind a surface the camera sees is inside that obstacle", 0.0, 5.0)
    unreachable_confirm: float = _p(3.0, "s", "a route waypoint must look unreachable this long before it is given up", 0.0, 60.0)
    unreachable: str = _p("skip", "choice", "a route waypoint inside an obstacle: skip it (reported) or fail the mission", choices=("skip", "fail"))
    # --- the route over the whole map (aroa_bt.perception.map_route) ---
    map_route: str = _p("map", "choice", "plan the way to the next waypoint over the whole map that lasts when the straight leg there is blocked on it: with a loaded map (map), also without one (always), or never (off)", choices=("map", "always", "off"))
    map_route_resolution: float = _p(0.16, "m", "side of a cell of the whole-map route's grid (a whole number of map_resolution cells; a door narrower than the rover's width plus two of them may not be found)", 0.01, 1.0)
    map_route_solid_cells: float = _p(2, "cells", "a cell of the whole-map route's grid is solid when at least this many of the map's cells in it are (one alone is as likely a far hit's range error at a door's jamb)", 1, 100)
    map_route_near: float = _p(1.5, "m", "the local window's own evidence counts for the whole-map route this near the rover; farther, a glimpse does not close a way the map that lasts has (the rover goes to look)", 0.0, 10.0)
    map_route_period: float = _p(2.0, "s", "the route ahead is checked against what lasts of the whole map this often, and planned again at most this often", 0.1, 600.0)
    cruise_speed: float = _p(0.15, "m/s", "FORWARD speed while the map ahead is clear for cruise_clear_distance", 0.01, 0.30)
    cruise_clear_distance: float = _p(1.5, "m", "clear corridor ahead needed to drive at cruise_speed", 0.1, 10.0)
    cruise_known_fraction: float = _p(0.8, "1", "at least this much of that corridor must have been seen free", 0.0, 1.0)
    cruise_slow_down: float = _p(0.4, "m", "back to forward_speed this near the waypoint", 0.0, 5.0)
    see_margin: float = _p(0.10, "m", "an obstacle confirmed nearer than the camera's reach plus this is backed away from before planning", 0.0, 2.0)
    pull_ahead_max: float = _p(0.5, "m", "with no room to turn, drive on straight at most this far to find some", 0.0, 5.0)
    recovery_wait: float = _p(1.0, "s", "a rover that cannot go on waits this long before backing up", 0.0, 60.0)
    backup_distance: float = _p(0.30, "m", "distance backed up in a recovery (Nav2's BackUp)", 0.05, 2.0)
    backup_speed: float = _p(0.05, "m/s", "speed of the back-up (Nav2's BackUp)", 0.01, 0.30)
    backup_min: float = _p(0.05, "m", "a back-up with less room than this behind the rover (on the map) does not move", 0.0, 2.0)
    max_recoveries: float = _p(3, "1", "recoveries in a row without progress before the mission ends safely", 0, 100)
    # --- safety ---
    pose_timeout: float = _p(0.5, "s", "no new telemetry for this long: the pose is stale", 0.01, 10.0)
    pose_freeze_timeout: float = _p(1.5, "s", "driving forward and the pose has not moved for this long: stale", 0.1, 30.0)
    pose_jump_limit: float = _p(0.5, "m", "a pose that jumps farther than this between reports is implausible", 0.01, 10.0)
    heading_jump_limit: float = _p(5.0, "deg", "driving forward, a heading that changes more than this between reports is implausible", 0.1, 180.0)
    hold_timeout: float = _p(10.0, "s", "held stopped this long (stale pose, link, camera) without it clearing: the mission ends safely; 0 never", 0.0, 86400.0)
    hold_clear_time: float = _p(1.0, "s", "the time held (hold_timeout) adds up over holds with clears shorter than this between them: a reason that flickers is one hold", 0.0, 600.0)
    blind_clear_time: float = _p(0.5, "s", "a blind camera must see again for this long before the rover moves", 0.0, 10.0)
    # --- the main battery (a 4S LiPo: 16.8 V full, 14.8 V nominal) ---
    battery_low: float = _p(14.0, "V", "the filtered voltage below this for battery_hold: the rover goes home (3.5 V a cell)", 0.0, 34.0)
    battery_critical: float = _p(13.2, "V", "the filtered voltage below this for battery_hold: STOP and the mission ends (3.3 V a cell, before the pack is harmed)", 0.0, 34.0)
    battery_filter: float = _p(5.0, "s", "time constant of the low-pass filter on the RoboClaw's readings (0.1 V steps, sag under load)", 0.0, 600.0)
    battery_hold: float = _p(5.0, "s", "the filtered voltage must stay below a threshold this long before it counts (a dip shorter does not)", 0.0, 600.0)
    # --- zones (the mission's zones:) ---
    zone_margin: float = _p(0.10, "m", "plans keep the footprint this much further from a keepout zone than from an obstacle", 0.0, 2.0)
    slow_zone_lookahead: float = _p(0.20, "m", "the rover slows for a slow zone once its front is this near it", 0.0, 5.0)
    # --- the way home ---
    home_track_step: float = _p(0.20, "m", "the track a retrace follows home keeps a point this often (and drops a loop closed within it)", 0.01, 10.0)
    home_retrace_tolerance: float = _p(0.05, "m", "the track is straightened into legs that stay within this of it", 0.0, 1.0)
    # --- the serial link ---
    connect_timeout: float = _p(3.0, "s", "the rover's serial port must open within this at start, or the run fails naming it", 0.1, 600.0)
    command_resend_period: float = _p(0.08, "s", "an unacknowledged command is written again this often, while younger than the rover's command age limit (0.3 s)", 0.01, 1.0)
    missing_ack_limit: float = _p(3, "commands", "this many commands in a row unacknowledged (after their resends): the link is not ok", 1, 100)
    # --- pre-mission checks (aroa check) ---
    check_duration: float = _p(2.0, "s", "the pre-mission checks watch the standing rover this long", 0.5, 60.0)
    check_settle: float = _p(0.5, "s", "after the handshake the checks wait up to this for a report with a pose (a rover just reset by the port opening has not read its encoders yet)", 0.0, 10.0)
    check_link_timeout: float = _p(5.0, "s", "the handshake and the first telemetry must come within this before the checks", 0.5, 60.0)
    check_telemetry_rate: float = _p(20.0, "Hz", "telemetry slower than this fails the checks", 1.0, 1000.0)
    check_heading_drift: float = _p(0.5, "deg", "the heading of the standing rover may move at most this during the checks", 0.0, 45.0, True)
    check_gyro_bias_change: float = _p(0.05, "deg/s", "the learnt gyro bias may change at most this during the checks", 0.0, 10.0, True)
    check_gyro_bias_max: float = _p(5.0, "deg/s", "a learnt gyro bias beyond this is a faulty gyro", 0.0, 100.0, True)
    check_ir_floor: float = _p(0.12, "m", "what a down IR ranger reads of the floor under the standing rover", 0.0, 0.8)
    check_ir_floor_tolerance: float = _p(0.05, "m", "a down IR ranger must read the floor within this of check_ir_floor", 0.0, 0.5, True)
    check_camera_rate_fraction: float = _p(0.9, "1", "the camera must deliver at least this fraction of its frame rate", 0.0, 1.0, True)
    check_battery_margin: float = _p(0.4, "V", "the pre-mission checks warn when the battery is less than this above battery_low", 0.0, 10.0)
    check_free_disk: float = _p(500.0, "MB", "free space needed beside a --record file", 0.0, 1.0e7)
    # --- the runner ---
    tick_rate: float = _p(30.0, "Hz", "behaviour tree ticks per second", 1.0, 1000.0)
    time_limit: float = _p(600.0, "s", "a mission that has not arrived by then ends as a safe failure", 1.0, 86400.0)
    # --- recording (aroa run --record) ---
    record_depth_rate: float = _p(10.0, "Hz", "depth frames are recorded this often at most (0: every frame the camera gives); "
                                  "--record-depth-rate overrides it", 0.0, 1000.0)
    # --- the browser console ---
    console_update_rate: float = _p(15.0, "Hz", "the console sends each browser the state this often at most", 1.0, 60.0)
    console_depth_rate: float = _p(6.0, "Hz", "the console sends the depth image this often at most", 0.5, 30.0)
    console_map_rate: float = _p(3.0, "Hz", "the console sends the local map this often at most", 0.2, 30.0)
    console_max_rate: float = _p(200.0, "kB/s", "the console sends a browser no more than this on average (images wait)", 10.0, 10000.0)

    @classmethod
    def schema(cls) -> list[dataclasses.Field]:
        return list(dataclasses.fields(cls))

    @classmethod
    def from_mapping(cls, values: Mapping[str, Any] | None, file: str | None = None,
                     key_prefix: str = "params") -> "Params":
        """Defaults overridden by ``values``; every key, type and range is checked."""
        if values is None:
            return cls()
        if not isinstance(values, Mapping):
            raise InputError(file, key_prefix, f"expected a mapping of parameter names to values, got {type(values).__name__}")
        known = {f.name: f for f in cls.schema()}
        out: dict[str, Any] = {}
        for name, value in values.items():
            key = f"{key_prefix}.{name}"
            if name not in known:
                close = [k for k in known if k.split("_")[0] == str(name).split("_")[0]]
                hint = f" (did you mean {', '.join(close)}?)" if close else ""
                raise InputError(file, key, f"unknown parameter{hint}; `aroa params` lists them")
            out[name] = check_value(known[name], value, file, key)
        params = cls(**out)
        _consistent(params, file)
        return params

    def with_overrides(self, **values: Any) -> "Params":
        for name, value in values.items():
            check_value({f.name: f for f in self.schema()}[name], value, None, name)
        return dataclasses.replace(self, **values)

    @property
    def envelope_half_width(self) -> float:
        """Half the width of the region ahead where a point is an obstacle, m."""
        return self.robot_width / 2.0 + self.envelope_margin

    @property
    def envelope_top(self) -> float:
        """Height above the floor up to which a point is an obstacle, m."""
        return self.robot_height + self.envelope_margin

    @property
    def tick_period(self) -> float:
        return 1.0 / self.tick_rate


def check_value(f: dataclasses.Field, value: Any, file: str | None, key: str) -> Any:
    meta = f.metadata
    unit = meta["unit"]
    if meta["choices"]:
        if isinstance(value, bool) and meta["choices"] == ("on", "off"):
            value = "on" if value else "off"  # YAML 1.1 reads a bare on / off as true / false
        if value not in meta["choices"]:
            raise InputError(file, key, f"expected one of {', '.join(meta['choices'])}, got {value!r}")
        return value
    if isinstance(value, bool) or not isinstance(value, (int, float)):
        raise InputError(file, key, f"expected a number in {unit}, got {value!r}")
    value = float(value)
    if not math.isfinite(value):
        raise InputError(file, key, f"expected a finite number in {unit}, got {value!r}")
    low, high = meta["low"], meta["high"]
    if low is not None and (value < low or (meta["low_open"] and value == low)):
        op = ">" if meta["low_open"] else ">="
        raise InputError(file, key, f"expected {op} {low:g} {unit}, got {value:g}")
    if high is not None and value > high:
        raise InputError(file, key, f"expected <= {high:g} {unit}, got {value:g}")
    return value


def describe() -> list[tuple[str, str, str, str]]:
    """(name, default, unit, meaning) for every parameter."""
    return [(f.name, f.default if isinstance(f.default, str) else f"{f.default:g}", f.metadata["unit"],
             f.metadata["doc"] + (f" ({' or '.join(f.metadata['choices'])})" if f.metadata["choices"] else ""))
            for f in Params.schema()]


def _consistent(p: Params, file: str | None) -> None:
    if p.min_range >= p.max_range:
        raise InputError(file, "params.min_range", f"expected < max_range ({p.max_range:g} m), got {p.min_range:g}")
    if p.floor_clearance >= p.envelope_top:
        raise InputError(file, "params.floor_clearance",
                         f"expected below the envelope top (robot_height + envelope_margin = {p.envelope_top:g} m)")
    if p.ir_min_range >= p.ir_max_range:
        raise InputError(file, "params.ir_min_range", f"expected < ir_max_range ({p.ir_max_range:g} m), got {p.ir_min_range:g}")
    if p.map_occupied > p.map_logodds_max:
        raise InputError(file, "params.map_occupied", f"expected <= map_logodds_max ({p.map_logodds_max:g}), got {p.map_occupied:g}")
    if p.map_free < p.map_logodds_min:
        raise InputError(file, "params.map_free", f"expected >= map_logodds_min ({p.map_logodds_min:g}), got {p.map_free:g}")
    if p.battery_critical >= p.battery_low:
        raise InputError(file, "params.battery_critical", f"expected below battery_low ({p.battery_low:g} V), "
                         f"got {p.battery_critical:g}")
    if p.map_resolution * 4 > p.map_size:
        raise InputError(file, "params.map_resolution", f"expected at most a quarter of map_size ({p.map_size:g} m), got {p.map_resolution:g}")
