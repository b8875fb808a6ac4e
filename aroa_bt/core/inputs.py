"""Reading and checking the YAML files people write (missions, worlds, calibrations): each failure
names the file, the key path and what was expected (``InputError``).

The YAML loader differs from PyYAML's ``safe_load`` in two ways people trip over: a key given twice
in one mapping is an error (PyYAML keeps the last one silently), and ``2e0``, ``1e-3`` and ``1e308``
are numbers as in YAML 1.2 (PyYAML's YAML 1.1 resolver reads them as text). It is libyaml's C parser
where PyYAML was built with it (several times faster on long waypoint lists: bench/bench_inputs.py),
else the pure-Python one, with the same behaviour.
"""

from __future__ import annotations

import math
import re
from pathlib import Path
from typing import Any, Mapping

import yaml

from aroa_bt.core.errors import InputError

#: The largest coordinate or size a mission, a route or a world may give, m. The simulator's
#: geometry and the rover's odometry are meaningless far beyond an indoor floor, and an absurd
#: value such as 1e308 would overflow mid-run instead of being refused at load.
COORDINATE_LIMIT_M = 1e4


def _no_duplicate_keys(loader: yaml.constructor.SafeConstructor, node: yaml.MappingNode, deep: bool = False) -> dict:
    seen: dict[Any, yaml.Node] = {}
    for key_node, _ in node.value:
        if key_node.tag == "tag:yaml.org,2002:merge":
            continue  # `<<: *base` merges on purpose: its keys may be overridden
        key = loader.construct_object(key_node, deep=True)
        try:
            first = seen.get(key)
        except TypeError:  # an unhashable key: SafeConstructor reports it below
            break
        if first is not None:
            raise yaml.constructor.ConstructorError(
                None, None, f"key {key!r} given twice in one mapping (first on line {first.start_mark.line + 1})",
                key_node.start_mark)
        seen[key] = key_node
    return yaml.constructor.SafeConstructor.construct_mapping(loader, node, deep=deep)


# YAML 1.2 floats that YAML 1.1 requires a dot and a signed exponent for: 2e0, 1e-3, 1E+5, .5e3.
_FLOAT_12 = re.compile(r"^[-+]?(?:[0-9][0-9_]*(?:\.[0-9_]*)?|\.[0-9_]+)[eE][-+]?[0-9]+$")


def _loader_class(base: type) -> type:
    cls = type(f"Aroa{base.__name__}", (base,), {"construct_mapping": _no_duplicate_keys})
    cls.add_implicit_resolver("tag:yaml.org,2002:float", _FLOAT_12, list("-+.0123456789"))
    return cls


#: The loader ``parse_yaml`` uses, and the pure-Python one it falls back to without libyaml.
PurePythonLoader = _loader_class(yaml.SafeLoader)
Loader = _loader_class(yaml.CSafeLoader) if hasattr(yaml, "CSafeLoader") else PurePythonLoader


def read_text(path: str | Path, what: str) -> str:
    try:
        return Path(path).read_text(errors="replace")
    except OSError as e:
        raise InputError(path, None, f"cannot read the {what} ({e.strerror or e})") from None


def parse_yaml(text: str, file: str | Path, loader: type = Loader) -> Any:
    """The data of YAML ``text`` read from ``file``; an error names the file and the line."""
    try:
        return yaml.load(text, Loader=loader)
    except yaml.MarkedYAMLError as e:
        mark = e.problem_mark or e.context_mark
        where = f"line {mark.line + 1}, column {mark.column + 1}" if mark is not None else None
        what = "; ".join(x for x in (e.context, e.problem) if x)
        raise InputError(file, where, f"not valid YAML: {what}") from None
    except yaml.YAMLError as e:
        raise InputError(file, None, f"not valid YAML: {e}") from None


def read_yaml(path: str | Path, what: str) -> Any:
    """The parsed YAML of ``path``; an unreadable or malformed file is an InputError."""
    return parse_yaml(read_text(path, what), path)


def open_filestorage(path: str | Path) -> Any:
    """``path`` opened for reading as an OpenCV FileStorage (``%YAML:1.0``); the caller releases it.
    A file OpenCV cannot parse is an InputError."""
    import cv2  # only the FileStorage readers need OpenCV

    try:
        fs = cv2.FileStorage(str(path), cv2.FILE_STORAGE_READ)
    except (cv2.error, SystemError) as e:
        # A parse error surfaces as cv2.error or, from some builds' bindings, as SystemError.
        cause = e.__cause__ or e.__context__ or e
        # cv2.error's ``func`` holds "file(line): what is wrong" for parse errors.
        detail = getattr(cause, "func", None) or getattr(cause, "err", None) or str(cause)
        raise InputError(path, None, f"not a readable OpenCV FileStorage YAML ({detail})") from None
    if not fs.isOpened():
        fs.release()
        raise InputError(path, None, "not a readable OpenCV FileStorage YAML")
    return fs


def read_calibration(path: str | Path, what: str, expected: str) -> dict | None:
    """A calibration file in either form people have: None for an OpenCV FileStorage file
    (``%YAML:1.0``, read it with ``open_filestorage``), else the mapping of the project's YAML."""
    if not Path(path).is_file():
        raise InputError(path, None, f"{what} not found")
    text = read_text(path, what)
    if text.lstrip().startswith("%YAML"):
        return None
    data = parse_yaml(text, path)
    if not isinstance(data, dict):
        raise InputError(path, None, f"expected a mapping with {expected}")
    return data


def is_number(value: Any) -> bool:
    return not isinstance(value, bool) and isinstance(value, (int, float)) and math.isfinite(value)


def _outside(limit: float | None, *values: float) -> bool:
    return limit is not None and any(abs(v) > limit for v in values)


def number(value: Any, file: str | None, key: str, unit: str, low: float | None = None,
           low_open: bool = False, high: float | None = None, limit: float | None = None) -> float:
    """A finite number, optionally bounded below (``low``, open if ``low_open``), above, and in
    magnitude (``limit``, e.g. ``COORDINATE_LIMIT_M``)."""
    if not is_number(value):
        raise InputError(file, key, f"expected a number in {unit}, got {value!r}")
    v = float(value)
    if _outside(limit, v):
        raise InputError(file, key, f"expected a number within +-{limit:g} {unit}, got {value!r}")
    if low is not None and (v < low or (low_open and v == low)):
        what = "positive" if (low == 0 and low_open) else f"{'>' if low_open else '>='} {low:g}"
        raise InputError(file, key, f"expected a {what} number in {unit}, got {value!r}")
    if high is not None and v > high:
        raise InputError(file, key, f"expected a number <= {high:g} in {unit}, got {value!r}")
    return v


def pair(value: Any, file: str | None, key: str, unit: str, positive: bool = False,
         limit: float | None = COORDINATE_LIMIT_M) -> tuple[float, float]:
    """Two numbers, e.g. a point [x, y] or a size [sx, sy], each within +-``limit`` (None: any
    finite number)."""
    ok = (isinstance(value, (list, tuple)) and len(value) == 2 and all(is_number(v) for v in value))
    if ok and positive:
        ok = all(v > 0 for v in value)
    what = "two positive numbers" if positive else "two numbers [x, y]"
    if not ok:
        raise InputError(file, key, f"expected {what} in {unit}, got {value!r}")
    if _outside(limit, *value):
        raise InputError(file, key, f"expected {what} within +-{limit:g} {unit}, got {value!r}")
    return float(value[0]), float(value[1])


def mapping(value: Any, file: str | None, key: str, what: str) -> Mapping[str, Any]:
    if not isinstance(value, Mapping):
        raise InputError(file, key, f"expected a mapping ({what}), got {value!r}")
    return value


def known_keys(data: Mapping[str, Any], allowed: tuple[str, ...], file: str | None, key: str) -> None:
    """Every key of ``data`` is one of ``allowed`` (a misspelt key is an error, not a default)."""
    for name in data:
        if name not in allowed:
            where = f"{key}.{name}" if key else str(name)
            raise InputError(file, where, f"unknown key; expected one of: {', '.join(allowed)}")


def required(data: Mapping[str, Any], name: str, file: str | None, key: str, what: str) -> Any:
    if name not in data:
        where = f"{key}.{name}" if key else name
        raise InputError(file, where, f"missing; expected {what}")
    return data[name]


def join(prefix: str, name: str) -> str:
    return f"{prefix}.{name}" if prefix else name
