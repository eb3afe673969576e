"""ROS 2 parameter files, read without ROS (``zmp_analysis --params``, the demo, the tests)."""

from __future__ import annotations

from collections.abc import Mapping
from pathlib import Path
from typing import Any

from zmp_balance.config.schema import CONTROLLER, check_known
from zmp_balance.errors import ParameterError

__all__ = ["load_parameter_file", "section_matches"]


def _flatten(prefix: str, tree: Mapping[str, Any], out: dict[str, Any]) -> None:
    for key, value in tree.items():
        name = f"{prefix}.{key}" if prefix else str(key)
        if isinstance(value, Mapping):
            _flatten(name, value, out)
        else:
            out[name] = value


def section_matches(section: str, node: str) -> bool:
    """Whether a YAML top-level key selects ``node`` (rcl's rules, for an un-namespaced node)."""
    key = section.strip()
    return key in ("/**", node, f"/{node}", f"/**/{node}")


def load_parameter_file(path: str | Path, node: str = CONTROLLER) -> dict[str, Any]:
    """Flat ``{name: value}`` that a ROS 2 parameter file gives ``node``.

    Sections ``/**`` and ``node`` (also ``/node``, ``/**/node``) are merged, specific over
    general. Every key of every section must be in the schema. Raises FileNotFoundError,
    ParameterError (unknown key, bad layout) with one-line messages.
    """
    import yaml

    path = Path(path)
    if not path.is_file():
        raise FileNotFoundError(f"parameter file '{path}' does not exist")
    try:
        document = yaml.safe_load(path.read_text())
    except yaml.YAMLError as error:
        mark = getattr(error, "problem_mark", None)
        where = f" at line {mark.line + 1}" if mark is not None else ""
        raise ParameterError(str(path), "...", f"is not valid YAML{where}") from None
    if not isinstance(document, Mapping):
        raise ParameterError(str(path), type(document).__name__,
                             "must map node names to {ros__parameters: ...}")
    merged: dict[str, Any] = {}
    general: dict[str, Any] = {}
    for section, body in document.items():
        if not isinstance(body, Mapping) or "ros__parameters" not in body:
            raise ParameterError(str(section), "...", "section must contain 'ros__parameters'")
        flat: dict[str, Any] = {}
        params = body["ros__parameters"] or {}
        if not isinstance(params, Mapping):
            raise ParameterError(f"{section}.ros__parameters", params, "must be a mapping")
        _flatten("", params, flat)
        check_known(flat)
        if str(section).strip() == "/**":
            general.update(flat)
        elif section_matches(str(section), node):
            merged.update(flat)
    return {**general, **merged}
