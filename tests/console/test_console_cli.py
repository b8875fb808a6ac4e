"""``aroa run --console``: the line it prints, its options checked before anything moves."""

from __future__ import annotations

import json
import re
import subprocess
import sys

import pytest

from aroa_bt.cli import main
from console_kit import mission_file

pytestmark = pytest.mark.slow
LINE = re.compile(r"^console: http://127\.0\.0\.1:(\d+)/\?token=([A-Za-z0-9_\-]{22,})$", re.M)


def test_console_prints_its_address_and_the_mission_runs(tmp_path):
    m = mission_file(tmp_path, [[0, 0.5]])
    out = subprocess.run([sys.executable, "-m", "aroa_bt.cli", "run", str(m), "--fast", "--view", "log",
                          "--console", "0", "--result", str(tmp_path / "r.json")],
                         capture_output=True, text=True, timeout=120)
    assert out.returncode == 0, out.stderr
    found = LINE.findall(out.stdout)
    assert len(found) == 1 and int(found[0][0]) > 0
    assert json.loads((tmp_path / "r.json").read_text())["arrived"]


def test_token_file_gives_the_token(tmp_path):
    token = "T" * 10 + "_-" + "abcdefghijk0123"
    (tmp_path / "tok").write_text(token + "\n")
    m = mission_file(tmp_path, [[0, 0.3]])
    out = subprocess.run([sys.executable, "-m", "aroa_bt.cli", "run", str(m), "--fast", "--view", "quiet",
                          "--console", "127.0.0.1:0", "--console-token-file", str(tmp_path / "tok")],
                         capture_output=True, text=True, timeout=120)
    assert out.returncode == 0, out.stderr
    assert LINE.search(out.stdout).group(2) == token


@pytest.mark.parametrize("args, message", [
    (["--console", "99999"], "[HOST:]PORT"),
    (["--console-read-only"], "needs --console"),
    (["--console", "0", "--console-token-file", "/nonexistent/dir/t"], "does not exist"),
])
def test_bad_console_options_exit_2_before_anything_moves(tmp_path, capsys, args, message):
    m = mission_file(tmp_path, [[0, 0.3]])
    with pytest.raises(SystemExit) as e:
        sys.exit(main(["run", str(m), "--fast", "--view", "quiet", *args]))
    assert e.value.code == 2
    assert message in capsys.readouterr().err


def test_a_busy_port_is_refused_with_exit_2(tmp_path, capsys):
    import socket

    with socket.socket() as s:
        s.bind(("127.0.0.1", 0))
        s.listen()
        port = s.getsockname()[1]
        m = mission_file(tmp_path, [[0, 0.3]])
        with pytest.raises(SystemExit) as e:
            sys.exit(main(["run", str(m), "--fast", "--view", "quiet", "--console", str(port)]))
    assert e.value.code == 2
    assert f"cannot listen on 127.0.0.1:{port}" in capsys.readouterr().err
