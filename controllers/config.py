"""Plain-data configuration helpers shared by every ``from_dict``."""

from __future__ import annotations

from dataclasses import fields
from typing import Any


def reject_unknown_keys(cls: type, data: dict[str, Any], what: str) -> None:
    """Raise ``ValueError`` naming the keys of ``data`` that are not fields of dataclass ``cls``."""
    known = {f.name for f in fields(cls)}
    if unknown := set(data) - known:
        raise ValueError(f"unknown {what} key(s) {sorted(unknown)}; valid keys are {sorted(known)}")
