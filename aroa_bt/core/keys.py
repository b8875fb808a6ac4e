"""The names the runner and the views share with the trees: blackboard keys and subtree names.

The tree's nodes write these keys (at the root of the blackboard); the runner writes
``RUNNER_KEYS`` before the first tick and the snapshot reads the rest after every tick. Imports
nothing of the application, so the tree loader, the runner and the views all import it.
"""

from __future__ import annotations

#: Blackboard keys the runner writes (the tree reads them): the route, the operator's pause, the
#: operator's "go home" and the operator's pose estimate.
RUNNER_KEYS = ("route", "paused", "go_home", "pose_estimate")

ROUTE = "/route"
PAUSED = "/paused"
GO_HOME = "/go_home"
POSE_ESTIMATE = "/pose_estimate"
POSE = "/pose"
TELEMETRY = "/telemetry"
LINK = "/link"
CAMERA = "/camera"
SCAN = "/scan"
DEPTH = "/depth"
SENT = "/sent"
GOAL = "/goal"
UNSAFE_REASON = "/unsafe_reason"
ABORT_REASON = "/abort_reason"
LOCAL_MAP = "/local_map"
LOCALISATION = "/localisation"
BATTERY = "/battery"
HOMING = "/homing"

#: The subtree that avoids an obstacle: while it runs, the operator's route edits wait.
AVOIDANCE = "Avoidance"
