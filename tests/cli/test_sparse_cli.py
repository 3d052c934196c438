"""``hybridnet partition`` and ``plan`` on sparse scenarios (issue 8): no crash, strict JSON.

N = 1, GDs far apart, isolated, on one point or on the EOC, an EOC some TDCCs cannot be
flown to, a one-UAV fleet, D2V interference: each gives a valid partition and plan, and an
isolated GD is a cluster of one served by a UAV.
"""

from __future__ import annotations

import json
import math
from pathlib import Path
from typing import Any

import pytest
import yaml

from hybridnet_core.cli.main import main

FAST = {"fleet_size": 3, "moead_pop_size": 12, "moead_generations": 10}


def scenario(side_m: float, gds: list, eoc: tuple[float, float], **params: Any) -> dict:
    return {
        "seed": 2,
        "area": {"width_m": side_m, "height_m": side_m},
        "terrain": {"source": "synthetic", "relief_m": 60.0, "seed": 1},
        "gds": {"positions": gds},
        "eoc": {"x_m": eoc[0], "y_m": eoc[1]},
        "params": {**FAST, **params},
    }


ISOLATED = [[500, 500], [3000, 500], [5500, 500], [1500, 3500], [4500, 5500]]
SPARSE = {
    "one GD": scenario(1000, [[500, 500]], (100, 100)),
    "two far apart": scenario(2000, [[100, 100], [1800, 1800]], (0, 0)),
    "three 1.4 km apart": scenario(3000, [[100, 100], [1500, 100], [100, 1500]], (0, 0)),
    "corners": scenario(2000, [[0, 0], [2000, 0], [0, 2000], [2000, 2000]], (1000, 1000)),
    "all isolated": scenario(6000, ISOLATED, (3000, 3000)),
    "one point": scenario(1000, [[400, 400]] * 5, (0, 0)),
    "one point, clusters of one": scenario(1000, [[400, 400]] * 4, (0, 0), c_max=1),
    "on the EOC": scenario(1000, [[200, 200], [200, 200], [210, 190]], (200, 200)),
    "one GD on the EOC": scenario(1000, [[200, 200]], (200, 200)),
    # The EOC in a corner: two TDCCs beyond E_max's round trip, one within it.
    "EOC far from some": scenario(12000, [[11500, 11500], [11800, 11800], [500, 1000]], (0, 0)),
    "a one-UAV fleet": scenario(3000, [[100, 100], [1500, 100], [100, 1500]], (0, 0), fleet_size=1),
    "D2V interference": scenario(6000, ISOLATED, (3000, 3000), d2v_interference=True),
}


def _reject(constant: str) -> None:
    raise ValueError(f"{constant} is not JSON")


def strict_json(text: str) -> dict:
    """json.loads that refuses NaN and Infinity, which json.dumps writes by default."""
    return json.loads(text, parse_constant=_reject)


def non_finite_paths(doc: object, path: str = "") -> list[str]:
    if isinstance(doc, dict):
        return [p for k, v in doc.items() for p in non_finite_paths(v, f"{path}/{k}")]
    if isinstance(doc, list):
        return [p for i, v in enumerate(doc) for p in non_finite_paths(v, f"{path}/{i}")]
    return [path] if isinstance(doc, float) and not math.isfinite(doc) else []


@pytest.fixture(scope="module")
def outputs(tmp_path_factory: pytest.TempPathFactory) -> dict[str, tuple[str, str]]:
    """Every sparse scenario through ``partition`` and ``plan``: their JSON texts."""
    tmp = tmp_path_factory.mktemp("sparse")
    texts = {}
    for k, (name, doc) in enumerate(SPARSE.items()):
        f = tmp / f"s{k}.yaml"
        f.write_text(yaml.safe_dump(doc))
        part, plan = tmp / f"s{k}.partition.json", tmp / f"s{k}.plan.json"
        assert main(["partition", "--scenario", str(f), "--json", str(part)]) == 0, name
        args = ["plan", "--scenario", str(f), "--json", str(plan), "--jobs", "1"]
        assert main(args) == 0, name
        texts[name] = (part.read_text(), plan.read_text())
    return texts


@pytest.mark.parametrize("name", list(SPARSE))
def test_partition_is_strict_json_and_isolated_gds_are_their_own_tdcc(
    name: str, outputs: dict[str, tuple[str, str]]
) -> None:
    doc = strict_json(outputs[name][0])
    ids = sorted(g["id"] for g in doc["gds"])
    assert ids == list(range(len(SPARSE[name]["gds"]["positions"])))
    assert sorted(m for c in doc["clusters"] for m in c["members"]) == ids
    linked = {e["src"] for e in doc["links"]} | {e["dst"] for e in doc["links"]}
    for c in doc["clusters"]:
        assert c["tdcc"] in c["members"]
        if not linked & set(c["members"]):
            assert c["members"] == [c["tdcc"]]  # an isolated GD: a cluster of one
    for scheme in doc["comparison"].values():
        assert -0.5 <= scheme["modularity"] <= 1.0


@pytest.mark.parametrize("name", list(SPARSE))
def test_plan_serves_or_reports_every_tdcc(name: str, outputs: dict[str, tuple[str, str]]) -> None:
    doc = json.loads(outputs[name][1])
    assert not non_finite_paths(doc), name
    tdccs = {c["tdcc"] for c in doc["clusters"]}
    unreachable = {u["id"] for u in doc["unreachable_tdccs"]}
    served = [t for u in doc["uavs"] for t in u["tdccs"]]
    assert sorted(served) == sorted(tdccs - unreachable)  # each TDCC on exactly one UAV
    assert served and unreachable <= tdccs
    assert doc["config"]["num_uavs"] == len(doc["uavs"]) >= 1
    assert math.isfinite(doc["ert_s"]) and doc["ert_s"] >= 0.0
    assert math.isfinite(doc["ec_j"]) and doc["ec_j"] >= 0.0
    for u in doc["uavs"]:
        assert u["min_clearance_m"] >= u["clearance_d0_m"]
        assert u["energy_j"] <= doc["config"]["e_max_j"]


def test_an_eoc_far_from_some_tdccs_reports_them(outputs: dict[str, tuple[str, str]]) -> None:
    doc = json.loads(outputs["EOC far from some"][1])
    assert sorted(u["id"] for u in doc["unreachable_tdccs"]) == [0, 1]
    assert [t for u in doc["uavs"] for t in u["tdccs"]] == [2]


@pytest.mark.parametrize("name", list(SPARSE))
def test_plan_is_strict_json(name: str, outputs: dict[str, tuple[str, str]]) -> None:
    strict_json(outputs[name][1])


def test_no_reachable_tdcc_exits_2(tmp_path: Path, capsys: pytest.CaptureFixture[str]) -> None:
    f = tmp_path / "far.yaml"
    f.write_text(yaml.safe_dump(scenario(12000, [[11500, 11500], [11800, 11800]], (0, 0))))
    assert main(["plan", "--scenario", str(f), "--json", str(tmp_path / "plan.json")]) == 2
    last = capsys.readouterr().err.strip().splitlines()[-1]  # a message, not a traceback
    assert last.startswith("hybridnet: error: params.e_max_j: none of the 2 TDCCs"), last
    assert not (tmp_path / "plan.json").exists()
