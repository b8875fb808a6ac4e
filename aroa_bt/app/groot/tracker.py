"""py_trees statuses in BehaviorTree.CPP's codes, and the transitions between two ticks.

BehaviorTree.CPP: IDLE 0, RUNNING 1, SUCCESS 2, FAILURE 3. Its Groot2 status buffer shows a node
that went back to IDLE as 10 + the status it had, so Groot2 can fade the last result; py_trees'
INVALID is that IDLE. Only end-of-tick statuses are seen here, so a node that ran and finished
within one tick appears once, with its result.
"""

from __future__ import annotations

import py_trees

from aroa_bt.app.groot.model import GrootTree

Status = py_trees.common.Status

IDLE, RUNNING, SUCCESS, FAILURE = 0, 1, 2, 3
CODE = {Status.INVALID: IDLE, Status.RUNNING: RUNNING, Status.SUCCESS: SUCCESS, Status.FAILURE: FAILURE}


class StatusTracker:
    def __init__(self, tree: GrootTree) -> None:
        self._nodes = tree.nodes()
        self._uids = [uid for uid, _ in self._nodes]
        self._prefix = [uid.to_bytes(2, "little") for uid in self._uids]
        self._raw = [IDLE] * len(self._nodes)
        self._shown = [IDLE] * len(self._nodes)

    def step(self) -> list[tuple[int, int]]:
        """Read every node; return the (uid, new status) of those that changed since the last step."""
        changes = []
        raw, shown = self._raw, self._shown
        for i, (_, node) in enumerate(self._nodes):
            code = CODE[node.status]
            if code != raw[i]:
                changes.append((self._uids[i], code))
                shown[i] = 10 + raw[i] if code == IDLE else code
                raw[i] = code
        return changes

    def status_buffer(self) -> bytes:
        """Groot2's STATUS payload: uid (uint16 little-endian) and status (uint8) of every node."""
        return b"".join(p + bytes((s,)) for p, s in zip(self._prefix, self._shown))
