"""What a user expects of the `aroa` command line: outputs checked before anything moves, clean
argument errors, --version, exit codes and plain help, consistent metavars, a readable tree."""

from __future__ import annotations

import argparse
import shutil
from pathlib import Path

import pytest

from aroa_bt import __version__
from aroa_bt.cli import build_parser, main
from aroa_bt.core.errors import InputError
from aroa_bt.core.outputs import check_output_path

ROOT = Path(__file__).resolve().parents[2]
MISSION = str(ROOT / "missions" / "nothing_in_front.yaml")
SIMPLE_TREE = """<root BTCPP_format="4" main_tree_to_execute="T">
  <BehaviorTree ID="T">
    <Sequence name="Top" memory="false">
      <StopRover name="Stop"/>
      <Selector name="Pick" memory="true">
        <Inverter name="Not"><HoldStop name="Hold"/></Inverter>
        <HoldStop/>
      </Selector>
    </Sequence>
  </BehaviorTree>
</root>
"""


def no_drive(monkeypatch):
    """Fail the test if a rig is built: a bad output must be found before any driver opens."""
    def refuse(*args, **kwargs):
        raise AssertionError("a rig was built although an output path is bad")

    monkeypatch.setattr("aroa_bt.app.rig.build_rig", refuse)  # `aroa run` imports it when it runs


# -- output paths, checked first ------------------------------------------------------------------

def test_check_output_path(tmp_path):
    assert check_output_path(None, "result") is None
    assert check_output_path(tmp_path / "r.json", "result") == tmp_path / "r.json"
    with pytest.raises(InputError, match=r"r.json: cannot write the result here: the folder .*nope does not exist"):
        check_output_path(tmp_path / "nope" / "r.json", "result")
    with pytest.raises(InputError, match=r"cannot write the result here: it is a folder"):
        check_output_path(tmp_path, "result")
    (tmp_path / "file").write_text("")
    with pytest.raises(InputError, match=r"is not a folder"):
        check_output_path(tmp_path / "file" / "r.json", "result")


@pytest.mark.parametrize("option, name", [("--result", "r.json"), ("--plot", "p.png")])
@pytest.mark.parametrize("where", ["missing folder", "a folder"])
def test_run_checks_its_outputs_before_the_mission_starts(tmp_path, monkeypatch, capsys, option, name, where):
    no_drive(monkeypatch)
    target = tmp_path / "nope" / name if where == "missing folder" else tmp_path
    assert main(["run", MISSION, "--fast", "--view", "quiet", option, str(target)]) == 2
    err = capsys.readouterr().err
    assert str(target) in err and option in err and "Traceback" not in err


def test_tree_and_models_check_their_outputs(tmp_path, capsys):
    assert main(["tree", "show", "aroa", "--dot", str(tmp_path / "nope" / "t.dot")]) == 2
    assert "nope" in capsys.readouterr().err
    assert main(["tree", "models", "--out", str(tmp_path)]) == 2
    assert "it is a folder" in capsys.readouterr().err


def test_detect_checks_its_plot_path_first(tmp_path, capsys):
    # The frame does not exist either: the plot path is checked before the frame is read.
    assert main(["detect", str(tmp_path / "frame.npy"), "--plot", str(tmp_path / "nope" / "p.png")]) == 2
    assert "p.png: cannot write the plot (--plot) here" in capsys.readouterr().err


# -- arguments, version, help ------------------------------------------------------------------

@pytest.mark.parametrize("value", ["-1", "4294967296", "1.5", "x"])
def test_a_bad_seed_is_an_argument_error(capsys, value):
    with pytest.raises(SystemExit) as e:
        main(["run", MISSION, "--seed", value])
    assert e.value.code == 2
    err = capsys.readouterr().err
    assert "argument --seed: expected a whole number from 0 to 4294967295" in err and "Traceback" not in err


def test_version(capsys):
    with pytest.raises(SystemExit) as e:
        main(["--version"])
    assert e.value.code == 0 and capsys.readouterr().out.strip() == f"aroa {__version__}"


def _parsers(parser: argparse.ArgumentParser):
    yield parser
    for action in parser._actions:
        if isinstance(action, argparse._SubParsersAction):
            for sub in action.choices.values():
                yield from _parsers(sub)


def test_run_help_lists_the_exit_codes(capsys):
    with pytest.raises(SystemExit):
        main(["run", "--help"])
    out = capsys.readouterr().out
    for code, meaning in (("0", "arrived"), ("1", "failed safely"), ("2", "bad input"), ("70", "unexpected error"),
                          ("130", "interrupted")):
        assert f"  {code}" in out and meaning in out, out


def test_no_rst_markup_in_any_help():
    for parser in _parsers(build_parser()):
        text = parser.format_help()
        assert "``" not in text and ":py:" not in text, parser.prog


#: The metavar an option's argument must have: what kind of file it is.
METAVARS = {"--result": "JSON", "--plot": "PNG", "--out": "FILE", "--dot": "FILE", "--mission": "FILE",
            "--camera": "FILE", "--correction": "FILE", "--left-camera": "FILE", "--right-camera": "FILE"}


def test_consistent_metavars():
    seen = set()
    for parser in _parsers(build_parser()):
        for action in parser._actions:
            for opt in action.option_strings:
                if opt in METAVARS:
                    seen.add(opt)
                    assert action.metavar == METAVARS[opt], f"{parser.prog} {opt}: {action.metavar}"
    assert {"--result", "--plot", "--out", "--dot", "--mission", "--camera"} <= seen


# -- aroa tree -----------------------------------------------------------------------------------

def test_tree_show_has_short_names_and_a_legend(tmp_path, capsys):
    (tmp_path / "t.xml").write_text(SIMPLE_TREE)
    assert main(["tree", "show", str(tmp_path / "t.xml")]) == 0
    out = capsys.readouterr().out
    lines = out.splitlines()
    assert lines[:6] == ["[-] Top", "    --> Stop [StopRover]", "    {o} Pick",
                         "        -^- Not [Inverter]", "            --> Hold [HoldStop]", "        --> HoldStop"]
    assert "Top.Pick" not in out  # no parent path in front of the names
    legend = out[out.index("marks:"):]
    for mark in ("[-]", "{o}", "-^-", "-->"):
        assert f"  {mark}  " in legend
    assert "[o]" not in legend  # only the marks this tree uses


def test_tree_show_on_a_packaged_tree(capsys):
    assert main(["tree", "show", "aroa"]) == 0
    out = capsys.readouterr().out
    assert "marks:" in out and "AROA." not in out


def test_dot_text_for_a_dot_file(tmp_path, capsys):
    (tmp_path / "t.xml").write_text(SIMPLE_TREE)
    assert main(["tree", "show", str(tmp_path / "t.xml"), "--dot", str(tmp_path / "t.dot")]) == 0
    text = (tmp_path / "t.dot").read_text()
    assert text.startswith("digraph") and 'label="Hold"' in text
    assert f"wrote {tmp_path / 't.dot'}" in capsys.readouterr().out


@pytest.mark.parametrize("suffix, magic", [(".svg", b"<?xml"), (".png", b"\x89PNG")])
def test_a_drawing_is_rendered_by_graphviz(tmp_path, capsys, suffix, magic):
    if shutil.which("dot") is None:
        pytest.skip("Graphviz's dot is not installed (Debian/Ubuntu: sudo apt install graphviz)")
    (tmp_path / "t.xml").write_text(SIMPLE_TREE)
    target = tmp_path / f"t{suffix}"
    assert main(["tree", "show", str(tmp_path / "t.xml"), "--dot", str(target)]) == 0
    data = target.read_bytes()
    assert data.startswith(magic) and not data.startswith(b"digraph")
    if suffix == ".svg":
        assert b"<svg" in data and b"Hold" in data
    assert f"wrote {target}" in capsys.readouterr().out


def test_without_graphviz_a_drawing_says_how_to_get_it(tmp_path, capsys, monkeypatch):
    import aroa_bt.app.commands.tree as tree_cmd

    monkeypatch.setattr(tree_cmd.shutil, "which", lambda name: None)
    (tmp_path / "t.xml").write_text(SIMPLE_TREE)
    target = tmp_path / "t.svg"
    assert main(["tree", "show", str(tmp_path / "t.xml"), "--dot", str(target)]) == 2
    err = capsys.readouterr().err
    assert "apt install graphviz" in err and "t.dot" in err
    assert not target.exists()


def test_models_out_says_what_it_wrote(tmp_path, capsys):
    target = tmp_path / "models.xml"
    assert main(["tree", "models", "--out", str(target)]) == 0
    assert capsys.readouterr().out.strip() == f"wrote {target}"
    assert "<TreeNodesModel>" in target.read_text()
