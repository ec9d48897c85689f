"""ROS 2 parameter files, read without ROS (for the offline tools and tests).

One format serves the nodes and the offline validator::

    speed_estimator:
      ros__parameters:
        motor:     {L: 0.0034, lambda_m: 0.4, n_p: 3}
        estimator: {method: paper, gain: 20.0, filter_T: 0.01, omega0: 0.0}

Nested mappings are what ROS 2 flattens into dotted names (``motor.L``).

Scalars are typed the way ROS 2's own parser (rcl_yaml_param_parser) types
them, not by PyYAML's YAML 1.1 rules: a quoted scalar is a string; a plain one
is a bool if it is one of rcl's spellings (true/false, yes/no, on/off, y/n in
their lower, capitalised and upper forms), else an integer if C's
``strtoll(base 0)`` reads all of it (so ``010`` is 8 and ``0x10`` is 16), else
a float if ``strtod`` or ``.inf``/``.nan`` reads it (so ``6e-05`` and ``1e3``
are floats, where PyYAML makes ``6e-05`` a string), else a string. A list
of one type is an array of that type; a list of mixed types and an empty list
are refused, as a node refuses them. The test suite checks these rules
against a live node reading the same files.
"""

from __future__ import annotations

import math
import re
from pathlib import Path
from typing import Any

import yaml

from .params import ParameterError


def load_params_file(path: str | Path, node: str | None = None) -> dict[str, Any]:
    """The ``ros__parameters`` of ``node`` in a params file (``/**`` merged in first).

    With ``node=None`` the parameters of every node in the file are merged,
    in file order. Raises ParameterError with one line on any problem.
    """
    path = Path(path)
    try:
        text = path.read_text()
    except OSError as exc:
        raise ParameterError(f"cannot read params file {path}: {exc.strerror}") from None
    try:
        data = ros_yaml(text)
    except ParameterError as exc:
        raise ParameterError(f"params file {path}: {exc}") from None
    except yaml.YAMLError as exc:
        mark = getattr(exc, "problem_mark", None)
        where = f" at line {mark.line + 1}" if mark is not None else ""
        raise ParameterError(f"params file {path} is not valid YAML{where}") from None
    if not isinstance(data, dict):
        raise ParameterError(f"params file {path} must be a mapping of node names")
    merged: dict[str, Any] = {}
    names = [k for k in data if node is None or _matches(str(k), node)]
    names.sort(key=lambda k: "*" not in str(k))
    for name in names:
        section = data[name]
        if not isinstance(section, dict) or not isinstance(section.get("ros__parameters"), dict):
            raise ParameterError(
                f"params file {path}: {name} must hold a 'ros__parameters' mapping"
            )
        _deep_merge(merged, section["ros__parameters"])
    if node is not None and not names:
        raise ParameterError(f"params file {path} has no section for node {node!r}")
    return merged


_TRUE = {"y", "Y", "yes", "Yes", "YES", "true", "True", "TRUE", "on", "On", "ON"}
_FALSE = {"n", "N", "no", "No", "NO", "false", "False", "FALSE", "off", "Off", "OFF"}
_INF = {".inf": math.inf, ".Inf": math.inf, ".INF": math.inf}
_INF.update({"-" + k: -v for k, v in _INF.items()})
_NAN = {".nan", ".NaN", ".NAN"}
# what C's strtoll(s, &end, 0) consumes whole: optional space and sign, then
# hexadecimal, octal (leading 0) or decimal digits
_C_INT = re.compile(r"\s*[+-]?(0[xX][0-9a-fA-F]+|0[0-7]*|[1-9][0-9]*)")
# what C's strtod consumes whole: decimal and hexadecimal floats, inf, infinity, nan
_C_FLOAT = re.compile(
    r"\s*[+-]?("
    r"([0-9]+\.?[0-9]*|\.[0-9]+)([eE][+-]?[0-9]+)?"
    r"|0[xX]([0-9a-fA-F]+\.?[0-9a-fA-F]*|\.[0-9a-fA-F]+)([pP][+-]?[0-9]+)?"
    r"|[iI][nN][fF]([iI][nN][iI][tT][yY])?"
    r"|[nN][aA][nN](\([0-9A-Za-z_]*\))?"
    r")"
)


def ros_scalar(text: str, quoted: bool) -> bool | int | float | str:
    """One YAML scalar typed as rcl_yaml_param_parser types it (see the module docstring)."""
    if quoted:
        return text
    if text in _TRUE:
        return True
    if text in _FALSE:
        return False
    if text and _C_INT.fullmatch(text):
        body = text.strip()
        sign = -1 if body.startswith("-") else 1
        digits = body.lstrip("+-")
        if digits[:2] in ("0x", "0X"):
            value = int(digits[2:], 16)
        elif len(digits) > 1 and digits.startswith("0"):
            value = int(digits, 8)
        else:
            value = int(digits)
        value *= sign
        if -(2**63) <= value < 2**63:  # strtoll sets ERANGE beyond int64
            return value
    if text in _INF:
        return _INF[text]
    if text in _NAN:
        return math.nan
    if text and _C_FLOAT.fullmatch(text):
        body = text.strip()
        try:
            if "x" in body.lower() and "n" not in body.lower():  # hexadecimal float
                return float.fromhex(body)
            return float(body)
        except ValueError:
            pass
    return text


#: the tags a params file may carry (implicit ones included); anything else is refused
_TAGS = {
    f"tag:yaml.org,2002:{t}"
    for t in ("str", "int", "float", "bool", "null", "seq", "map", "timestamp", "merge")
}


def _ros_node(node: yaml.Node, where: str) -> Any:
    if node.tag not in _TAGS:
        raise ParameterError(f"not valid YAML for ROS 2: tag {node.tag!r} at {where or 'top'}")
    if isinstance(node, yaml.ScalarNode):
        return ros_scalar(node.value, node.style in ("'", '"'))
    if isinstance(node, yaml.SequenceNode):
        items = [_ros_node(n, where) for n in node.value]
        if not items:
            raise ParameterError(
                f"{where or 'a list'} is empty; ROS 2 cannot give an empty list a type"
            )
        if items:
            kinds = {_kind(v) for v in items}
            if len(kinds) > 1 or "list" in kinds or "dict" in kinds:
                raise ParameterError(
                    f"{where or 'a list'} mixes types ({', '.join(sorted(kinds))}); "
                    "ROS 2 takes lists of one type only"
                )
        return items
    if isinstance(node, yaml.MappingNode):
        out: dict[str, Any] = {}
        for k, v in node.value:
            key = str(k.value)
            out[key] = _ros_node(v, f"{where}.{key}" if where else key)
        return out
    return None


def _kind(v: Any) -> str:
    if isinstance(v, bool):
        return "bool"
    if isinstance(v, int):
        return "integer"
    if isinstance(v, float):
        return "double"
    if isinstance(v, str):
        return "string"
    return "dict" if isinstance(v, dict) else "list"


def ros_yaml(text: str) -> Any:
    """A params file's YAML with ROS 2's scalar rules (raises yaml.YAMLError, ParameterError)."""
    node = yaml.compose(text, Loader=yaml.SafeLoader)
    return None if node is None else _ros_node(node, "")


def _matches(key: str, node: str) -> bool:
    # "/**", wildcards, "node", "/node" and "/ns/node" all address the node.
    return "*" in key or key.rstrip("/").split("/")[-1] == node


def _deep_merge(into: dict[str, Any], new: dict[str, Any]) -> None:
    for key, value in new.items():
        if isinstance(value, dict) and isinstance(into.get(key), dict):
            _deep_merge(into[key], value)
        else:
            into[key] = value


def flatten(tree: dict[str, Any], prefix: str = "") -> dict[str, Any]:
    """{'motor': {'L': 1}} -> {'motor.L': 1}, as ROS 2 names nested parameters."""
    out: dict[str, Any] = {}
    for key, value in tree.items():
        name = f"{prefix}{key}"
        if isinstance(value, dict):
            out.update(flatten(value, name + "."))
        else:
            out[name] = value
    return out


def unflatten(flat: dict[str, Any]) -> dict[str, Any]:
    """Inverse of :func:`flatten`."""
    tree: dict[str, Any] = {}
    for name, value in flat.items():
        node = tree
        *parents, leaf = name.split(".")
        for p in parents:
            node = node.setdefault(p, {})
        node[leaf] = value
    return tree
