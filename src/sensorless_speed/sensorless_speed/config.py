"""ROS 2 parameter files, read without ROS (for the offline tools and tests).

One format serves the nodes and the offline validator::

    speed_estimator:
      ros__parameters:
        motor:     {L: 0.0034, lambda_m: 0.4, n_p: 3}
        estimator: {method: paper, gain: 20.0, filter_T: 0.01, omega0: 0.0}

Nested mappings are what ROS 2 flattens into dotted names (``motor.L``).
"""

from __future__ import annotations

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
        data = yaml.safe_load(text)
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
