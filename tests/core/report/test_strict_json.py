"""Strict JSON: no NaN / Infinity ever written; a missing value is null with its reason."""

import math

import pytest

from hybridnet_core.configuration.efficiency import UNBOUNDED_REASON
from hybridnet_core.report.strict_json import (
    dumps,
    ee_fields,
    loads_strict,
    non_finite_paths,
    optional_number,
)


def test_dumps_refuses_non_finite_numbers_and_names_where() -> None:
    doc = {"a": [1.0, {"b": math.nan}], "c": math.inf, "d": "NaN"}
    assert non_finite_paths(doc) == ["$.a[1].b", "$.c"]
    with pytest.raises(ValueError, match=r"\$\.a\[1\]\.b, \$\.c"):
        dumps(doc)
    assert loads_strict(dumps({"x": 1.5, "y": None})) == {"x": 1.5, "y": None}


def test_loads_strict_rejects_what_json_parse_rejects() -> None:
    for text in ('{"a": NaN}', '{"a": Infinity}', "[-Infinity]"):
        with pytest.raises(ValueError, match="non-standard"):
            loads_strict(text)


def test_missing_numbers_carry_a_reason() -> None:
    assert optional_number("ert_s", 3.0, "why") == {"ert_s": 3.0}
    assert optional_number("ert_s", math.nan, "serves no GD") == {
        "ert_s": None,
        "ert_s_reason": "serves no GD",
    }
    assert ee_fields(math.inf) == {"ee": None, "ee_reason": UNBOUNDED_REASON}
    assert ee_fields(math.nan, "incomplete") == {"ee": None, "ee_reason": "incomplete"}
    assert ee_fields(2.5) == {"ee": 2.5}
