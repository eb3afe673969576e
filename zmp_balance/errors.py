"""The package's error for a bad value, and the checks that raise it (a leaf: imports nothing
of the package).

:class:`ParameterError` is what every layer raises for an input that breaks its rule: the
configuration package for a parameter, the core for an argument that names one (a robot
parameter out of scale, say). Its ``str()`` is one line naming the parameter, the value and
the rule; the nodes print it and exit with status 2, ``zmp_analysis`` likewise.
"""

from __future__ import annotations

import math
from typing import Any

import numpy as np

__all__ = ["ParameterError", "finite", "finite_vector", "non_negative", "positive", "show"]


class ParameterError(ValueError):
    """A parameter value broke its rule. ``str()`` is one line: name, value and rule."""

    def __init__(self, name: str, value: Any, rule: str) -> None:
        self.name = name
        self.value = value
        self.rule = rule
        super().__init__(f"parameter '{name}' = {show(value)}: {rule}")


def show(value: Any) -> str:
    """``value`` as the one-line messages show it (arrays as lists, at most 120 characters)."""
    if isinstance(value, np.ndarray):
        value = value.tolist()
    text = repr(value)
    return text if len(text) <= 120 else text[:117] + "..."


def finite(name: str, value: Any) -> float:
    """``value`` as a float; ParameterError unless it is a finite number (bools are not)."""
    try:
        number = float(value)
    except (TypeError, ValueError):
        raise ParameterError(name, value, "must be a number") from None
    if isinstance(value, bool) or not math.isfinite(number):
        raise ParameterError(name, value, "must be a finite number")
    return number


def positive(name: str, value: Any, what: str = "") -> float:
    """A finite number > 0 (``what``: the unit, shown in the rule)."""
    number = finite(name, value)
    if number <= 0.0:
        raise ParameterError(name, value, f"must be > 0{what}")
    return number


def non_negative(name: str, value: Any, what: str = "") -> float:
    """A finite number >= 0 (``what``: the unit, shown in the rule)."""
    number = finite(name, value)
    if number < 0.0:
        raise ParameterError(name, value, f"must be >= 0{what}")
    return number


def finite_vector(name: str, value: Any, length: int | None = None) -> np.ndarray:
    """A flat float array of finite numbers (of ``length`` elements if given)."""
    try:
        array = np.asarray(value, dtype=float)
    except (TypeError, ValueError):
        raise ParameterError(name, value, "must be a list of numbers") from None
    if array.ndim != 1:
        raise ParameterError(name, value, "must be a flat list of numbers")
    if length is not None and array.size != length:
        raise ParameterError(name, value, f"must have {length} elements, got {array.size}")
    if not np.all(np.isfinite(array)):
        raise ParameterError(name, value, "every element must be finite")
    return array
