"""Plain-data configuration helpers shared by every ``from_dict``."""

from __future__ import annotations

import math
from dataclasses import fields
from typing import Any


def reject_unknown_keys(cls: type, data: dict[str, Any], what: str) -> None:
    """Raise ``ValueError`` naming the keys of ``data`` that are not fields of dataclass ``cls``."""
    known = {f.name for f in fields(cls)}
    if unknown := set(data) - known:
        raise ValueError(f"unknown {what} key(s) {sorted(unknown)}; valid keys are {sorted(known)}")


def check_number(name: str, value: float, minimum: float | None = None) -> None:
    """Raise ``ValueError`` naming ``name`` unless ``value`` is a finite number >= ``minimum``."""
    if not isinstance(value, int | float) or not math.isfinite(value):
        raise ValueError(f"{name} must be a finite number, got {value!r}")
    if minimum is not None and value < minimum:
        raise ValueError(f"{name} must be >= {minimum}, got {value!r}")
