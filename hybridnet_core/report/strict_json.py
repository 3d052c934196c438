"""Strict JSON for every document we write: no NaN or Infinity (RFC 8259).

A number that does not exist is written as ``null`` next to a ``<key>_reason`` string
(:func:`optional_number`); anything non-finite left in a document is a bug, and
:func:`dumps` names where it is instead of writing a file that strict parsers reject.
"""

from __future__ import annotations

import json
import math
from collections.abc import Mapping
from pathlib import Path
from typing import Any

from hybridnet_core.configuration.efficiency import UNBOUNDED_REASON


def optional_number(key: str, value: float | None, reason: str) -> dict[str, Any]:
    """``{key: value}``, or ``{key: None, key_reason: reason}`` when it is not finite."""
    if value is not None and math.isfinite(value):
        return {key: float(value)}
    return {key: None, f"{key}_reason": reason}


def ee_fields(ee: float, reason_if_nan: str = "no EE: nothing to score") -> dict[str, Any]:
    """EE (49) for a document: ``inf`` is unbounded (:data:`UNBOUNDED_REASON`), NaN absent."""
    if math.isinf(ee):
        return optional_number("ee", None, UNBOUNDED_REASON)
    return optional_number("ee", ee, reason_if_nan)


def non_finite_paths(doc: Any, path: str = "$") -> list[str]:
    """JSONPath-like locations of every NaN or infinite float in ``doc``."""
    if isinstance(doc, float):
        return [] if math.isfinite(doc) else [path]
    if isinstance(doc, Mapping):
        return [p for k, v in doc.items() for p in non_finite_paths(v, f"{path}.{k}")]
    if isinstance(doc, (list, tuple)):
        return [p for i, v in enumerate(doc) for p in non_finite_paths(v, f"{path}[{i}]")]
    return []


def dumps(doc: Any, *, indent: int | None = None) -> str:
    """``json.dumps`` that refuses NaN and Infinity, naming where they are."""
    try:
        return json.dumps(doc, indent=indent, allow_nan=False)
    except ValueError as exc:
        where = non_finite_paths(doc)
        if not where:
            raise
        raise ValueError(f"non-finite number at {', '.join(where[:5])}") from exc


def write_json(path: str | Path, doc: Any, *, indent: int | None = 1) -> Path:
    """Write ``doc`` as strict JSON (and a final newline) to ``path``; the path."""
    p = Path(path)
    p.parent.mkdir(parents=True, exist_ok=True)
    p.write_text(dumps(doc, indent=indent) + "\n")
    return p


def loads_strict(text: str) -> Any:
    """Parse like a strict parser (JavaScript's JSON.parse, jq): NaN/Infinity are errors."""

    def refuse(constant: str) -> Any:
        raise ValueError(f"non-standard JSON constant {constant}")

    return json.loads(text, parse_constant=refuse)
