"""The one finite-number rule for what we write: JSON has no NaN or infinity, they become null.

Every JSON writer (the plan and flight dicts, the service's answers and job files, OMPL's log
fields) reads numbers through `finite`, so "no value" is spelled one way everywhere.
"""

from __future__ import annotations

import math
import numbers
from typing import Any

__all__ = ["finite"]


def finite(value: Any) -> Any:
    """`value` with every NaN or infinity (also in nested dicts, lists, tuples) made None; other
    real numbers (NumPy's too) become float, integers and everything else stay as they are."""
    if isinstance(value, bool | numbers.Integral):
        return value
    if isinstance(value, numbers.Real):
        value = float(value)
        return value if math.isfinite(value) else None
    if isinstance(value, dict):
        return {k: finite(v) for k, v in value.items()}
    if isinstance(value, list | tuple):
        return [finite(v) for v in value]
    return value
