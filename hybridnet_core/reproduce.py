"""Section IV's experiment grid: N in {50, 100, 150, 200}, R seeds each, every reported number.

Each run (:func:`run_one`) builds a scenario of N GDs on the default scenario's terrain
settings with its own seed, establishes the D2D network (Algorithm 3, TOPSIS) and the D2V
network (Algorithm 4), evaluates the four benchmark schemes (:mod:`hybridnet_core.baselines`)
and records what Figs. 6-8 plot. :func:`aggregate` summarises the runs per N (mean and
sample standard deviation over the seeds, and a 95 % Student-t interval of the mean) and
:func:`write_report` writes
``reproduction.md`` (one table of every number the section reports beside ours),
``reproduction.json`` (the raw runs) and ``img/reproduction_*.png``. Runs go in parallel
over processes (:func:`reproduce`); the worker is a top-level function with picklable
arguments, so the spawn start method works.
"""

from __future__ import annotations

import math
import multiprocessing
import os
import time
from collections.abc import Callable, Iterable, Mapping, Sequence
from concurrent.futures import ProcessPoolExecutor, as_completed
from dataclasses import asdict, dataclass, replace
from pathlib import Path
from typing import Any

import numpy as np

from hybridnet_core.configuration.efficiency import GAMMAS

DEFAULT_SIZES: tuple[int, ...] = (50, 100, 150, 200)
DEFAULT_RUNS = 10
DEFAULT_OUT = "out/reproduce"
#: Real-terrain windows of ``../shared/data`` (3 km x 3 km, as the paper's ASTER window),
#: run at N = 200 with the same seeds: (file, x0_m, y0_m) of the window's south-west corner.
DEM_WINDOWS: dict[str, tuple[str, float, float]] = {
    "SRTM Big Tujunga (steep)": ("srtm_bigtujunga30m_utm11.tif", 12000.0, 6000.0),
    "HydroSHEDS Fort Worth (gentle)": ("hydrosheds_fortworth_3s_wgs84.tif", 12000.0, 12000.0),
}
DEM_WINDOW_N = 200
DEFAULT_DEM_DIR = Path(__file__).resolve().parents[2] / "shared" / "data"
SCHEMES: tuple[str, ...] = ("only_d2d", "static_d2v", "dynamic_d2v", "hybrid_relay")
SCHEMES_WITH_OURS: tuple[str, ...] = ("ours", *SCHEMES)
CP_SCHEMES: tuple[str, ...] = (
    "cp_undirected_unweighted",
    "cp_directed_unweighted",
    "cp_undirected_weighted",
)
SCHEMA = "hybridnet.reproduction/1"
FIGURES: tuple[str, ...] = (
    "reproduction_fig6_modularity.png",
    "reproduction_fig7_paths.png",
    "reproduction_fig8_configuration.png",
)


@dataclass(frozen=True)
class RunSpec:
    """One run of the grid: N GDs, a scenario seed and the area; a real-DEM window if named.

    ``window`` is a key of :data:`DEM_WINDOWS` and ``dem_dir`` the folder of its file; without
    one the run is on the default scenario's synthetic terrain.
    """

    n: int
    seed: int
    width_m: float = 3000.0
    height_m: float = 3000.0
    window: str | None = None
    dem_dir: str | None = None

    @property
    def group(self) -> int | str:
        """What the run is summarised under: its N, or its DEM window."""
        return self.window if self.window is not None else self.n


@dataclass(frozen=True)
class Summary:
    """Mean, sample standard deviation (ddof = 1) and 95 % interval of one metric, one group.

    ``count`` runs gave a finite value out of ``total``; ``std`` and ``ci95`` (the half-width
    t_{0.975, count - 1} std / sqrt(count) of the Student-t interval of the mean) are NaN
    below two values and ``mean`` NaN with none.
    """

    mean: float
    std: float
    count: int
    total: int
    ci95: float = math.nan


def run_scenario(spec: RunSpec) -> Any:
    """The default scenario's terrain settings, EOC and params with N GDs and this seed.

    The terrain seed is left to the scenario seed (``randomness`` stage ``terrain``), so
    the runs are independent in terrain, GD placement and shadowing alike.
    """
    from hybridnet_core.scenario import load_scenario, parse_scenario

    base = load_scenario()
    t = base.terrain
    terrain: dict[str, Any] = {
        "source": "synthetic",
        "relief_m": t.relief_m,
        "cell_m": t.cell_m,
        "base_m": t.base_m,
        "roughness": t.roughness,
    }
    if spec.window is not None:
        name, x0, y0 = DEM_WINDOWS[spec.window]
        path = Path(spec.dem_dir or DEFAULT_DEM_DIR) / name
        terrain = {"source": "geotiff", "path": str(path), "x0_m": x0, "y0_m": y0}
    doc = {
        "seed": spec.seed,
        "area": {"width_m": spec.width_m, "height_m": spec.height_m},
        "terrain": terrain,
        "gds": {"count": spec.n},
        "eoc": {"x_m": base.eoc_xy_m[0], "y_m": base.eoc_xy_m[1]},
    }
    where = spec.window or "synthetic"
    source = f"reproduce {where} N={spec.n} seed={spec.seed}"
    scenario = parse_scenario(doc, base_dir=None, source=source)
    return replace(scenario, params=base.params)


def _f(value: Any) -> float | None:
    """A JSON-safe float: None for NaN/inf (JSON has neither)."""
    v = float(value)
    return v if math.isfinite(v) else None


def _front_ee_by_gamma(ert: np.ndarray, ec: np.ndarray) -> dict[str, float]:
    from hybridnet_core.configuration.efficiency import energy_efficiency

    return {f"{g:.2f}": float(np.max(energy_efficiency(ert, ec, gamma=g))) for g in GAMMAS}


def flight_times_s(net: Any) -> tuple[float, float]:
    """Total flight time of the chosen plan: optimal control (bang-bang) and UV (Fig. 7(c)).

    Both are rest-to-rest over the same waypoints without holds; UV cruises at
    ``params.uv_cruise_m_s`` with the same ramps (``planning/motion.py``).
    """
    from hybridnet_core.planning.motion import path_time_s

    limits = net.models.limits
    cruise = net.models.params.uv_cruise_m_s
    oc = uv = 0.0
    for route in net.plan.routes:
        if route.waypoints.shape[0] < 2:
            continue
        oc += float(path_time_s(route.waypoints, limits))
        uv += float(path_time_s(route.waypoints, limits, cruise_m_s=cruise))
    return oc, uv


def run_one(spec: RunSpec) -> dict[str, Any]:
    """Every Section IV quantity of one scenario, as a JSON-ready record.

    Returns
    -------
    dict
        ``n``, ``seed``, ``elapsed_s``, ``error`` (None, or why Algorithm 4 failed),
        ``metrics`` (name -> float or None, what :func:`aggregate` summarises) and
        ``series`` (the curves of Figs. 6-8).
    """
    from hybridnet_core.baselines import (
        LABELS,
        common_reference_ee,
        ee_gain_percent,
        evaluate_baselines,
        ours_result,
    )
    from hybridnet_core.clustering.comparison import compare_schemes
    from hybridnet_core.d2d_network import establish_d2d_network
    from hybridnet_core.d2v_network import establish_d2v_network
    from hybridnet_core.errors import ScenarioError
    from hybridnet_core.randomness import stage_seed
    from hybridnet_core.world import build_world

    t0 = time.perf_counter()
    scenario = run_scenario(spec)
    p = scenario.params
    d2d = establish_d2d_network(build_world(scenario))
    part = d2d.partition
    cp = compare_schemes(
        part.graph.adjacency(), c_max=p.c_max, seed=stage_seed(scenario.seed, "optimiser")
    )
    cp_q = {k: float(v.modularity) for k, v in cp.items() if k.startswith("cp_")}
    g = part.graph
    links = set(zip(g.src.tolist(), g.dst.tolist(), strict=True))
    one_way = sum((k, i) not in links for i, k in links)
    metrics: dict[str, float | None] = {
        "modularity": part.modularity,
        "modularity_first": part.modularity_history[0],
        "modularity_rise": part.modularity - part.modularity_history[0],
        "algorithm3_iterations": float(len(part.modularity_history)),
        "algorithm3_converged": 1.0 if part.converged else 0.0,
        "algorithm3_cycled": 1.0 if part.cycle else 0.0,
        "modularity_gap_cp": part.modularity - max(cp_q.values()),
        "clusters": float(part.num_clusters),
        # A link whose reverse is missing makes the directed CP differ from the undirected.
        "one_way_links_pct": 100.0 * one_way / len(links) if links else 0.0,
        **{f"q_{k}": v for k, v in cp_q.items()},
    }
    series: dict[str, Any] = {
        "modularity_history": [float(q) for q in part.modularity_history],
        "cp_modularity": cp_q,
    }
    record: dict[str, Any] = {
        "n": spec.n,
        "group": spec.group,
        "window": spec.window,
        "seed": spec.seed,
        "width_m": spec.width_m,
        "height_m": spec.height_m,
        "error": None,
    }
    try:
        net = establish_d2v_network(d2d)
    except ScenarioError as exc:
        record.update(
            elapsed_s=time.perf_counter() - t0, metrics=metrics, series=series, error=str(exc)
        )
        return record

    hist = net.history
    oc, uv = flight_times_s(net)
    moving = net.plan.movement_energy_j[net.plan.movement_time_s > 0]
    front = net.configuration.front
    f_ert = np.array([q.ert_s for q in front])
    f_ec = np.array([q.ec_j for q in front])
    ee_gamma = _front_ee_by_gamma(f_ert, f_ec)
    results = {"ours": ours_result(net), **evaluate_baselines(net)}
    ee = common_reference_ee(results, p.ee_gamma, [(q.ert_s, q.ec_j) for q in front])
    metrics.update(
        {
            "tdccs": float(net.tdcc_gd.size),
            "num_uavs": float(net.plan.num_uavs),
            "iterations": float(len(hist)),
            "path_loss_db_first": hist[0].mean_path_loss_db,
            "path_loss_db_last": hist[-1].mean_path_loss_db,
            "latency_s_first": hist[0].mean_latency_s,
            "latency_s_last": hist[-1].mean_latency_s,
            "flight_time_oc_s": oc,
            "flight_time_uv_s": uv,
            "oc_saving_pct": 100.0 * (1.0 - oc / uv) if uv > 0 else float("nan"),
            "motion_ec_per_uav_kj": float(moving.mean()) / 1e3 if moving.size else float("nan"),
            "ee_chosen": net.configuration.chosen.ee,
            "front_points": float(len(front)),
        }
    )
    for gamma, v in ee_gamma.items():
        metrics[f"ee_gamma_{gamma}"] = v
    for name, r in results.items():
        metrics[f"ert_s_{name}"] = r.ert_s
        metrics[f"ec_kj_{name}"] = r.ec_j / 1e3
        metrics[f"served_pct_{name}"] = 100.0 * r.served_fraction
        metrics[f"uavs_{name}"] = float(r.num_uavs)
        metrics[f"within_emax_{name}"] = 1.0 if r.within_e_max else 0.0
        metrics[f"complete_pct_{name}"] = 100.0 if r.complete else 0.0
        metrics[f"bits_per_j_{name}"] = r.bits_per_joule
        metrics[f"ee_{name}"] = ee[name]  # NaN (not counted) unless complete
        if name != "ours":
            metrics[f"ee_gain_pct_{name}"] = ee_gain_percent(ee["ours"], ee[name])[0]
    series.update(
        {
            "path_loss_db": [h.mean_path_loss_db for h in hist],
            "latency_s": [h.mean_latency_s for h in hist],
            "front": [
                {
                    "num_uavs": q.num_uavs,
                    "ert_s": q.ert_s,
                    "ec_j": q.ec_j,
                    "ee": q.ee,
                    "mean_power_w": float(np.mean(q.power_w)),
                }
                for q in front
            ],
            "chosen_num_uavs": net.configuration.chosen.num_uavs,
            "motion_energy_j": [float(e) for e in net.plan.movement_energy_j],
            "schemes": {
                name: {
                    "label": LABELS[name],
                    **{k: v for k, v in asdict(r).items() if k not in ("name", "details")},
                    "complete": r.complete,
                    "incomplete_reason": r.incomplete_reason,
                    "ee": None if math.isnan(ee[name]) else ee[name],
                    "ee_unbounded": math.isinf(ee[name]),
                    "details": {k: float(v) for k, v in r.details.items()},
                }
                for name, r in results.items()
            },
        }
    )
    record.update(
        elapsed_s=time.perf_counter() - t0,
        metrics={k: (None if v is None else _f(v)) for k, v in metrics.items()},
        series=_jsonable(series),
    )
    return record


def _jsonable(obj: Any) -> Any:
    if isinstance(obj, dict):
        return {str(k): _jsonable(v) for k, v in obj.items()}
    if isinstance(obj, list | tuple):
        return [_jsonable(v) for v in obj]
    if isinstance(obj, bool | str) or obj is None:
        return obj
    if isinstance(obj, int | np.integer):
        return int(obj)
    if isinstance(obj, float | np.floating):
        return _f(obj)
    raise TypeError(f"not JSON-ready: {type(obj).__name__}")


def aggregate(records: Iterable[Mapping[str, Any]]) -> dict[str, dict[Any, Summary]]:
    """Per metric and group (N, or a DEM window): mean, sample std (ddof = 1), 95 % interval.

    A metric missing from a run, or None/NaN there (e.g. the EE of an incomplete scheme),
    does not count; ``Summary.total`` is the number of runs of that group.
    """
    from scipy.stats import t as student_t

    recs = list(records)
    totals: dict[Any, int] = {}
    values: dict[str, dict[Any, list[float]]] = {}
    for r in recs:
        grp = r.get("group", r["n"])
        totals[grp] = totals.get(grp, 0) + 1
        for key, v in (r.get("metrics") or {}).items():
            bucket = values.setdefault(key, {})
            bucket.setdefault(grp, [])
            if v is not None and math.isfinite(float(v)):
                bucket[grp].append(float(v))
    out: dict[str, dict[Any, Summary]] = {}
    for key, by_g in values.items():
        out[key] = {}
        for grp in totals:
            vals = by_g.get(grp, [])
            mean = float(np.mean(vals)) if vals else math.nan
            std = float(np.std(vals, ddof=1)) if len(vals) >= 2 else math.nan
            ci = (
                float(student_t.ppf(0.975, len(vals) - 1) * std / math.sqrt(len(vals)))
                if len(vals) >= 2
                else math.nan
            )
            out[key][grp] = Summary(mean, std, len(vals), totals[grp], ci)
    return out


# --- the report --------------------------------------------------------------------------
@dataclass(frozen=True)
class Row:
    """One line of the reproduction table."""

    quantity: str
    paper: str
    metric: str
    digits: int
    why: str


_WHY_Q = (
    "Modularity (17) is at most 1 by definition, so the paper's values are not on this "
    "scale; ours is networkx's directed weighted modularity (docs/model.md, (8), (17))."
)
_WHY_GAIN = (
    "Like for like: the same task (every GD's data at the EOC within E_max) and one min-max "
    "N(.) over our front and the complete schemes (docs/model.md, EE with one common "
    "reference); a run counts only where both are complete, the count says in how many. "
    "Benchmarks are our definitions (docs/model.md); an incomplete scheme gets no EE."
)

ROWS: tuple[Row, ...] = (
    Row("Q at convergence (Fig. 6)", "1.1 / 1.3 / 1.4 / 2.6", "modularity", 3, _WHY_Q),
    Row(
        "Q rise from Algorithm 3's first iteration (Fig. 6 convergence)",
        "rises, then converges",
        "modularity_rise",
        3,
        "interference_scope: cluster (default; docs/model.md, Algorithm 3): power control "
        "(Algorithm 2) sees only the receiver's cluster, so each partition changes the powers "
        "and weights and the next partition; Algorithm 3 keeps its best C_i and stops on a "
        "cycle. See the Algorithm 3 table below for how many runs converged.",
    ),
    Row(
        "Q(Algorithm 3) minus the best CP scheme (Fig. 6)",
        '> 0 ("higher Q than benchmark schemes")',
        "modularity_gap_cp",
        3,
        "CP baselines as defined in docs/model.md (The Fig. 6 comparison schemes), same "
        "measure (17).",
    ),
    Row(
        "D2D links without their reverse, % (CP directed vs undirected, Fig. 6)",
        "not stated",
        "one_way_links_pct",
        2,
        "One shadowing draw per GD pair, the same P_max and terrain both ways: a pair closes "
        "in both directions or in neither, and Algorithm 2's SINR check never removed one "
        "direction here, so CP with directed edges (both directions needed) equals CP with "
        "undirected edges (docs/model.md, The Fig. 6 comparison schemes).",
    ),
    Row(
        "Average D2V path loss at convergence, dB (Fig. 7(a))",
        "58.93",
        "path_loss_db_last",
        2,
        "One hover point serves a whole group of TDCCs up to the UAV receiver's budget "
        "P_max/P_0 = 102 dB (docs/model.md, Problem 2 wiring; docs/model.md, (32) "
        "h_max and (33) splitting), so most links are far from overhead; 58.93 dB is free "
        "space + eta_LoS about 35 m straight above a TDCC.",
    ),
    Row(
        "Average latency, first Algorithm 4 iteration, s (Fig. 7(b))",
        "11.04",
        "latency_s_first",
        3,
        "T_i (13) at the LoRa rate of Sec. II.A, R_b = SF BW / 2^SF CR = 156.25 kbit/s "
        "(52.4 ms per 1024-byte packet, a cluster's cache is |c| packets; docs/model.md, "
        "(13)). The paper's 11.04 s would need about 7 times our mean cluster size or a "
        "slower rate than the one it states.",
    ),
    Row(
        "Average latency, last Algorithm 4 iteration, s (Fig. 7(b))",
        "4.20",
        "latency_s_last",
        3,
        "At the LoRa rate t_d depends neither on the hover point nor on the power, so the "
        "hover-point updates of Algorithm 4 cannot shorten it (the paper's fall from 11.04 "
        "to 4.20 s needs a rate that follows the SINR); Algorithm 4 stops when the chosen x "
        "and assignment repeat, usually after 2 iterations (docs/model.md, Algorithm 4).",
    ),
    Row(
        "OC flight-time saving over UV, % (Fig. 7(c))",
        "21.60",
        "oc_saving_pct",
        2,
        "UV is our reading (cruise at uv_cruise_m_s = 10 m/s with the same ramps) and OC is "
        "capped at uav_speed_max_m_s = 20 m/s (docs/model.md, UV baseline and speed "
        "cap): the saving is set by the two speeds, which the paper does not state.",
    ),
    Row(
        "Average motion EC per UAV, kJ (Fig. 7(d))",
        "103.83",
        "motion_ec_per_uav_kj",
        2,
        "P_m (14)-(16) with omega calibrated to the hover shaft power: about 760 W at the "
        "20 m/s speed cap the OC profile cruises at (docs/model.md, rotor speed "
        "omega); tours of the whole area from a corner EOC.",
    ),
    Row(
        "EE of the chosen configuration (Fig. 8(c))",
        "4.85 / 4.75 / 4.51 / 4.18",
        "ee_chosen",
        3,
        "(49) with min-max N(.) over the front, as Sec. IV says (docs/model.md, (49)). With "
        "Gamma = 0.5 the end points of a front score 2 and a knee point 2 / (N_ERT + N_EC); "
        "our fronts hold one point per UAV count (at the LoRa rate the powers sit at their "
        "lower bound), 3-5 points, so the knee is less pronounced than the paper's.",
    ),
    *(
        Row(
            f"EE at Gamma = {g:g}, best on the same front (Fig. 8(d))",
            "rises with Gamma",
            f"ee_gamma_{g:.2f}",
            3,
            (
                "Same min-max N(.) as above on the same front. Gamma = 0 and 1 are left out: "
                "there the best point of the single weighted objective has N = 0 and (49) is "
                "unbounded (docs/model.md, (49))."
            )
            if k == 0
            else "As for the first Gamma.",
        )
        for k, g in enumerate(GAMMAS)
    ),
    Row("Our EE gain over Only D2D, % (Fig. 8(e))", "7", "ee_gain_pct_only_d2d", 1, _WHY_GAIN),
    Row(
        "Our EE gain over Static D2V, % (Fig. 8(e))",
        "12",
        "ee_gain_pct_static_d2v",
        1,
        "As for Only D2D.",
    ),
    Row(
        "Our EE gain over Dynamic D2V, % (Fig. 8(e))",
        "20",
        "ee_gain_pct_dynamic_d2v",
        1,
        "As for Only D2D.",
    ),
    Row(
        "Our EE gain over the Hybrid scheme, % (Fig. 8(e))",
        "23",
        "ee_gain_pct_hybrid_relay",
        1,
        "As for Only D2D.",
    ),
)


def format_summary(s: Summary | None, digits: int) -> str:
    """``mean ± std [95 % interval]`` (``mean`` alone for one value; ``n/a`` for none), and
    the runs counted when not all did."""
    if s is None or s.count == 0:
        return "n/a"
    text = _num(s.mean, digits)
    if s.count >= 2:
        # The spread in the mean's format: a fixed-point mean gets a fixed-point std.
        def fmt(v: float) -> str:
            return _num(v, digits) if "e" in text else f"{v:.{digits}f}"

        text += f" ± {fmt(s.std)} [{fmt(s.mean - s.ci95)}, {fmt(s.mean + s.ci95)}]"
    if s.count < s.total:
        text += f" ({s.count}/{s.total} runs)"
    return text


def _num(v: float, digits: int) -> str:
    # Fixed point unless the value would print as 0 or run very long (Only D2D's EE).
    if v != 0.0 and (abs(v) >= 1e5 or abs(v) < 10.0 ** (-digits)):
        return f"{v:.3e}"
    return f"{v:.{digits}f}"


def group_label(group: int | str) -> str:
    """``N = 200`` for a synthetic size, the window's name for a DEM window."""
    return f"N = {group}" if isinstance(group, int) else str(group)


def table_markdown(
    summary: Mapping[str, Mapping[Any, Summary]],
    sizes: Sequence[int | str],
    rows: Sequence[Row] = ROWS,
) -> str:
    """The one table of Section IV's numbers: paper, ours per group, why they differ."""
    head = "| quantity | paper (N = 50 / 100 / 150 / 200 where per N) | "
    head += " | ".join(f"ours, {group_label(n)}" for n in sizes) + " | why they differ |"
    lines = [head, "|" + " --- |" * (len(sizes) + 3)]
    for row in rows:
        cells = [format_summary(summary.get(row.metric, {}).get(n), row.digits) for n in sizes]
        lines.append(f"| {row.quantity} | {row.paper} | " + " | ".join(cells) + f" | {row.why} |")
    return "\n".join(lines)


_SCHEME_ROWS: tuple[tuple[str, str, int], ...] = (
    ("runs complete (every GD's data, within E_max), %", "complete_pct", 0),
    ("GDs served, %", "served_pct", 1),
    ("ERT (42), s (over what it delivered)", "ert_s", 1),
    ("EC (43), kJ (over what it delivered)", "ec_kj", 1),
    ("delivered bits per joule", "bits_per_j", 3),
    ("UAVs", "uavs", 2),
    ("EE (49), common reference (complete runs only)", "ee", 3),
)


def scheme_table_markdown(
    summary: Mapping[str, Mapping[Any, Summary]], sizes: Sequence[int | str]
) -> str:
    """Supporting numbers (not in the paper): each scheme's task, coverage, ERT, EC and EE."""
    from hybridnet_core.baselines import LABELS

    lines = [
        "| scheme | quantity | " + " | ".join(group_label(n) for n in sizes) + " |",
        "|" + " --- |" * (len(sizes) + 2),
    ]
    for name in SCHEMES_WITH_OURS:
        for label, prefix, digits in _SCHEME_ROWS:
            cells = [
                format_summary(summary.get(f"{prefix}_{name}", {}).get(n), digits) for n in sizes
            ]
            lines.append(f"| {LABELS[name]} | {label} | " + " | ".join(cells) + " |")
    return "\n".join(lines)


_ALGORITHM3_ROWS: tuple[tuple[str, str, int], ...] = (
    ("Q of iteration 1 (C_0 is one cluster)", "modularity_first", 3),
    ("Q kept", "modularity", 3),
    ("iterations", "algorithm3_iterations", 2),
    ("runs converged (line 7), %", "algorithm3_converged", 2),
    ("runs that entered a cycle, %", "algorithm3_cycled", 2),
)


def algorithm3_table_markdown(
    summary: Mapping[str, Mapping[Any, Summary]], sizes: Sequence[int | str]
) -> str:
    """How Algorithm 3 ran: first and kept Q, iterations, converged and cycling runs."""
    lines = [
        "| quantity | " + " | ".join(group_label(n) for n in sizes) + " |",
        "|" + " --- |" * (len(sizes) + 1),
    ]
    for label, key, digits in _ALGORITHM3_ROWS:
        scale = 100.0 if label.endswith("%") else 1.0
        cells = []
        for n in sizes:
            sm = summary.get(key, {}).get(n)
            if sm is not None and scale != 1.0:
                sm = replace(sm, mean=sm.mean * scale, std=sm.std * scale, ci95=sm.ci95 * scale)
            cells.append(format_summary(sm, digits))
        lines.append(f"| {label} | " + " | ".join(cells) + " |")
    return "\n".join(lines)


def _window_text(window: str) -> str:
    name, x0, y0 = DEM_WINDOWS[window]
    return f"`{name}` from x0 = {x0:g} m, y0 = {y0:g} m"


def write_report(
    records: Sequence[Mapping[str, Any]],
    out_dir: str | Path,
    *,
    sizes: Sequence[int],
    runs: int,
    jobs: int,
    elapsed_s: float,
    windows: Sequence[str] = (),
    note: str = "",
) -> dict[str, Path]:
    """Write ``reproduction.md``, ``reproduction.json`` and the figures into ``out_dir``.

    ``windows`` are the DEM windows run (their records have ``group`` = the window name);
    ``note`` is a line for the report (e.g. why the DEM windows were skipped).
    """
    from hybridnet_core.report.strict_json import write_json

    out = Path(out_dir)
    (out / "img").mkdir(parents=True, exist_ok=True)
    summary = aggregate(records)
    paths = {"markdown": out / "reproduction.md", "json": out / "reproduction.json"}
    failed = [r for r in records if r.get("error")]
    doc = {
        "schema": SCHEMA,
        "sizes": list(sizes),
        "windows": list(windows),
        "runs": runs,
        "jobs": jobs,
        "elapsed_s": elapsed_s,
        "records": list(records),
        "summary": {k: {str(n): asdict(s) for n, s in by_n.items()} for k, by_n in summary.items()},
    }
    write_json(paths["json"], _jsonable(doc), indent=1)
    synthetic = [r for r in records if r.get("window") is None]
    figs = plot_reproduction(synthetic, out / "img", sizes=sizes, summary=summary)
    paths.update({f.stem: f for f in figs})
    run_time = [float(r["elapsed_s"]) for r in records]
    seeds = sorted({int(r["seed"]) for r in records})
    areas = sorted({(float(r["width_m"]), float(r["height_m"])) for r in records})
    area = ", ".join(f"{w / 1e3:g} km x {h / 1e3:g} km" for w, h in areas)
    groups: list[int | str] = [*sizes, *windows]
    text = [
        "# Reproduction of Section IV",
        "",
        "Generated by `hybridnet reproduce --runs "
        f"{runs} --jobs {jobs} --out {out}` (`hybridnet_core/reproduce.py`); do not edit by "
        "hand. Raw per-run results: `reproduction.json`.",
        "",
        f"Grid: N = {', '.join(str(n) for n in sizes)} GDs, {runs} seed(s) each "
        f"({', '.join(str(s) for s in seeds)}), on a {area} area with the default "
        "scenario's synthetic-terrain settings (relief 150 m) and params; terrain, GD "
        "placement and shadowing all follow the run's seed. "
        + (
            f"Plus {len(windows)} real-DEM window(s) of `../shared/data` at N = {DEM_WINDOW_N} "
            f"with the same seeds: {', '.join(windows)} "
            f"({', '.join(_window_text(w) for w in windows)}). "
            if windows
            else ""
        )
        + f"{len(records)} runs in {elapsed_s:.1f} s wall time on {jobs} worker(s) "
        f"(per run {min(run_time):.1f}-{max(run_time):.1f} s).",
        "",
        "Ours is mean ± sample standard deviation over the seeds, then the 95 % Student-t "
        'interval of the mean in brackets; "(k/R runs)" says a value exists in only k of '
        "the R runs (an EE gain exists only where both schemes did the whole task). Nothing "
        "below is tuned to the paper; the last column says which modelling choice makes the "
        "difference. The four benchmark schemes are defined in `docs/model.md`.",
        "",
    ]
    if note:
        text += [note, ""]
    if failed:
        text += [
            f"{len(failed)} run(s) had no feasible D2V configuration and count only in the D2D "
            "rows: "
            + "; ".join(
                f"{group_label(r.get('group', r['n']))} seed={r['seed']}: {r['error']}"
                for r in failed
            ),
            "",
        ]
    text += [
        "## Section IV, number by number",
        "",
        table_markdown(summary, sizes),
        "",
    ]
    if windows:
        text += [
            f"## The same numbers on real terrain (N = {DEM_WINDOW_N})",
            "",
            table_markdown(summary, windows),
            "",
        ]
    text += [
        "## Algorithm 3: how the iterations ran",
        "",
        algorithm3_table_markdown(summary, groups),
        "",
        "## Supporting numbers: every scheme on the same task",
        "",
        "Not in the paper; needed to read the EE gains. Every scheme has one task: every GD's "
        "data at the EOC, every UAV within E_max. A scheme that did not do it in a run is "
        "incomplete there: its ERT and EC are over what it delivered, it gets no EE and no "
        "gain is taken against it; delivered bits per joule is given for all. EE (49) is "
        "min-max over our front and the complete schemes of the run (Gamma = 0.5).",
        "",
        scheme_table_markdown(summary, groups),
        "",
        "## Figures",
        "",
    ]
    for f in figs:
        text += [f"![{f.stem}](img/{f.name})", ""]
    paths["markdown"].write_text("\n".join(text))
    return paths


def plot_reproduction(
    records: Sequence[Mapping[str, Any]],
    img_dir: Path,
    *,
    sizes: Sequence[int],
    summary: Mapping[str, Mapping[int, Summary]],
) -> list[Path]:
    """Figs. 6, 7 and 8 of the grid, one PNG each."""
    import matplotlib

    matplotlib.use("Agg")  # files only; never needs a display
    import matplotlib.pyplot as plt
    from matplotlib.ticker import MaxNLocator

    from hybridnet_core.baselines import LABELS

    colour = {n: f"C{k}" for k, n in enumerate(sizes)}
    ok = [r for r in records if not r.get("error")]
    paths = [img_dir / name for name in FIGURES]
    x = np.arange(len(sizes))

    # Fig. 6: Q per Algorithm 3 iteration, and Algorithm 3 against the CP schemes.
    fig, (ax, axb) = plt.subplots(1, 2, figsize=(12, 4.4))
    for r in records:
        q = r["series"]["modularity_history"]
        ax.plot(range(1, len(q) + 1), q, "o-", color=colour[r["n"]], alpha=0.7, lw=1)
    for n in sizes:
        ax.plot([], [], "o-", color=colour[n], label=f"N = {n}")
    ax.set(
        xlabel="Algorithm 3 iteration i",
        ylabel="modularity Q (17)",
        title="(a) convergence of modularity (one line per run)",
    )
    ax.xaxis.set_major_locator(MaxNLocator(integer=True))
    keys = ["modularity", *(f"q_{k}" for k in CP_SCHEMES)]
    names = ["Algorithm 3 (ONP)", *(k.replace("_", " ") for k in CP_SCHEMES)]
    width = 0.8 / len(keys)
    for k, (key, name) in enumerate(zip(keys, names, strict=True)):
        pos = x - 0.4 + (k + 0.5) * width
        _bars(axb, pos, summary, key, sizes, width, name)
    axb.set(
        xticks=x,
        xticklabels=[f"N = {n}" for n in sizes],
        ylabel="modularity Q (17)",
        title="(b) Algorithm 3 vs clique partitioning (mean ± std)",
    )
    for a in (ax, axb):
        a.grid(alpha=0.3)
        a.legend(fontsize=8)
    fig.suptitle("Fig. 6: network partitioning")
    fig.tight_layout()
    fig.savefig(paths[0], dpi=110)
    plt.close(fig)

    # Fig. 7: path loss and latency per Algorithm 4 iteration, OC vs UV, motion EC.
    fig, axes = plt.subplots(2, 2, figsize=(11, 7.5))
    for r in ok:
        s = r["series"]
        it = range(1, len(s["path_loss_db"]) + 1)
        axes[0, 0].plot(it, s["path_loss_db"], "o-", color=colour[r["n"]], alpha=0.7)
        axes[0, 1].plot(it, np.array(s["latency_s"]) * 1e3, "o-", color=colour[r["n"]], alpha=0.7)
    for n in sizes:
        axes[0, 0].plot([], [], "o-", color=colour[n], label=f"N = {n}")
    axes[0, 0].set(
        xlabel="Algorithm 4 iteration t", ylabel="mean D2V path loss (3), dB", title="(a) path loss"
    )
    axes[0, 1].set(
        xlabel="Algorithm 4 iteration t", ylabel="mean T_i (13), ms", title="(b) latency"
    )
    for a in axes[0]:
        a.xaxis.set_major_locator(MaxNLocator(integer=True))
    _bars(axes[1, 0], x - 0.2, summary, "flight_time_oc_s", sizes, 0.4, "OC (bang-bang)")
    _bars(axes[1, 1], x, summary, "motion_ec_per_uav_kj", sizes, 0.6, None)
    _bars(axes[1, 0], x + 0.2, summary, "flight_time_uv_s", sizes, 0.4, "UV")
    axes[1, 0].set(
        xticks=x,
        xticklabels=[f"N = {n}" for n in sizes],
        ylabel="total flight time of the plan, s",
        title="(c) flight time",
    )
    axes[1, 1].set(
        xticks=x,
        xticklabels=[f"N = {n}" for n in sizes],
        ylabel="motion EC per UAV, kJ",
        title="(d) motion EC",
    )
    for a in axes.flat:
        a.grid(alpha=0.3)
        if a.get_legend_handles_labels()[0]:
            a.legend(fontsize=8)
    fig.suptitle("Fig. 7: optimal path planning (mean ± std over the seeds)")
    fig.tight_layout()
    fig.savefig(paths[1], dpi=110)
    plt.close(fig)

    # Fig. 8: fronts, power vs UAVs, EE, EE vs Gamma, schemes.
    fig, axes = plt.subplots(2, 3, figsize=(15, 8))
    for r in ok:
        front = r["series"]["front"]
        c = colour[r["n"]]
        axes[0, 0].plot(
            [q["ert_s"] for q in front],
            [q["ec_j"] / 1e3 for q in front],
            "o",
            color=c,
            alpha=0.6,
            ms=4,
        )
        axes[0, 1].plot(
            [q["num_uavs"] for q in front],
            [q["mean_power_w"] * 1e3 for q in front],
            "o",
            color=c,
            alpha=0.6,
            ms=4,
        )
    for n in sizes:
        axes[0, 0].plot([], [], "o", color=colour[n], label=f"N = {n}")
    axes[0, 0].set(xlabel="ERT (42), s", ylabel="EC (43), kJ", title="(a) Pareto fronts")
    axes[0, 1].set(
        xlabel="UAVs x", ylabel="mean TDCC power y, mW", title="(b) transmit power vs UAVs"
    )
    _bars(axes[0, 2], x, summary, "ee_chosen", sizes, 0.6, None)
    axes[0, 2].set(
        xticks=x,
        xticklabels=[f"N = {n}" for n in sizes],
        ylabel="EE (49)",
        title="(c) EE of the chosen configuration",
    )
    for n in sizes:
        means = [summary.get(f"ee_gamma_{g:.2f}", {}).get(n) for g in GAMMAS]
        axes[1, 0].plot(
            GAMMAS,
            [m.mean if m else np.nan for m in means],
            "o-",
            color=colour[n],
            label=f"N = {n}",
        )
    axes[1, 0].set(
        xlabel="priority weight Gamma", ylabel="best EE on the front", title="(d) EE vs Gamma"
    )
    width = 0.8 / len(SCHEMES_WITH_OURS)
    for k, name in enumerate(SCHEMES_WITH_OURS):
        pos = x - 0.4 + (k + 0.5) * width
        # Bimodal per run (a scheme serves nobody or many): show the runs, not a std bar.
        for a, key in ((axes[1, 1], f"ee_{name}"), (axes[1, 2], f"served_pct_{name}")):
            _bars(a, pos, summary, key, sizes, width, LABELS[name], spread=False)
            _dots(a, pos, ok, key, sizes)
        # How many runs each EE bar is over: an incomplete run has no EE (no bar at all).
        for p_k, n in zip(pos, sizes, strict=True):
            sm = summary.get(f"ee_{name}", {}).get(n)
            done = sm.count if sm else 0
            axes[1, 1].text(
                p_k,
                0.02,
                f"{done}/{sm.total if sm else 0}",
                rotation=90,
                ha="center",
                va="bottom",
                fontsize=6,
                transform=axes[1, 1].get_xaxis_transform(),
            )
    axes[1, 1].set(
        xticks=x,
        xticklabels=[f"N = {n}" for n in sizes],
        ylabel="EE (49), common min-max reference",
        title="(e) schemes: EE over the runs each completed (k/R at the foot)",
    )
    axes[1, 2].set(
        xticks=x,
        xticklabels=[f"N = {n}" for n in sizes],
        ylabel="GDs served, %",
        title="(f) coverage of each scheme",
    )
    for a in axes.flat:
        a.grid(alpha=0.3)
        if a.get_legend_handles_labels()[0]:
            a.legend(fontsize=7)
    fig.suptitle("Fig. 8: multiobjective optimisation and the benchmark schemes")
    fig.tight_layout()
    fig.savefig(paths[2], dpi=110)
    plt.close(fig)
    return paths


def _bars(
    ax: Any,
    x: np.ndarray,
    summary: Mapping[str, Mapping[int, Summary]],
    key: str,
    sizes: Sequence[int],
    width: float,
    label: str | None,
    *,
    spread: bool = True,
) -> None:
    """Mean per N as bars, with the sample std as error bars when ``spread``."""
    by_n = summary.get(key, {})
    mean = np.array([by_n[n].mean if n in by_n else np.nan for n in sizes])
    std = np.array([by_n[n].std if n in by_n else np.nan for n in sizes])
    err = np.nan_to_num(std) if spread else None
    ax.bar(x, mean, width, yerr=err, capsize=3, label=label)


def _dots(
    ax: Any, x: np.ndarray, records: Sequence[Mapping[str, Any]], key: str, sizes: Sequence[int]
) -> None:
    """Every run's value of ``key`` as a small black dot over its N's bar."""
    for pos, n in zip(x, sizes, strict=True):
        vals = [r["metrics"].get(key) for r in records if r["n"] == n]
        vals = [v for v in vals if v is not None]
        ax.plot([pos] * len(vals), vals, ".", color="k", ms=4)


# --- running the grid ----------------------------------------------------------------------
def _limit_threads() -> None:
    """One BLAS/OpenMP thread per worker: the runs, not the threads, use the cores."""
    from threadpoolctl import threadpool_limits

    threadpool_limits(1)


def reproduce(
    sizes: Sequence[int] = DEFAULT_SIZES,
    runs: int = DEFAULT_RUNS,
    *,
    jobs: int | None = None,
    out_dir: str | Path = DEFAULT_OUT,
    first_seed: int = 1,
    area_m: tuple[float, float] = (3000.0, 3000.0),
    progress: Callable[[str], None] | None = None,
    windows: Sequence[str] = (),
    dem_dir: str | Path | None = None,
) -> tuple[list[dict[str, Any]], dict[str, Path]]:
    """Run the grid ``sizes`` x ``runs`` seeds and write the report.

    Parameters
    ----------
    sizes : sequence of int
        Values of N (the paper: 50, 100, 150, 200).
    runs : int
        Seeds per N: ``first_seed``, ``first_seed + 1``, ...
    jobs : int, optional
        Worker processes (default: the CPU count); 1 runs in this process.
    out_dir : path
        Where ``reproduction.md``, ``reproduction.json`` and ``img/`` go.
    first_seed : int
        Seed of the first run of every N (the same seeds for every N).
    area_m : (float, float)
        Width and height of the area.
    progress : callable(str), optional
        One line per finished run, e.g. ``[7/12] N=150 seed=2 done in 3.1 s``.
    windows : sequence of str
        Keys of :data:`DEM_WINDOWS` to run too, at N = :data:`DEM_WINDOW_N`, ``runs`` seeds
        each; their files are read from ``dem_dir`` (default :data:`DEFAULT_DEM_DIR`).

    Returns
    -------
    records, paths
        The per-run records (sorted by N, then seed) and the files written.
    """
    if runs < 1:
        raise ValueError(f"runs must be >= 1 (got {runs})")
    note = ""
    if not sizes or any(n < 1 for n in sizes):
        raise ValueError(f"sizes must be positive GD counts (got {list(sizes)})")
    workers = jobs if jobs is not None else (os.cpu_count() or 1)
    if workers < 1:
        raise ValueError(f"jobs must be >= 1 (got {jobs})")
    say = progress or (lambda _msg: None)
    unknown = [w for w in windows if w not in DEM_WINDOWS]
    if unknown:
        raise ValueError(f"unknown DEM window {unknown[0]!r} (known: {', '.join(DEM_WINDOWS)})")
    folder = str(dem_dir or DEFAULT_DEM_DIR)
    missing = [w for w in windows if not (Path(folder) / DEM_WINDOWS[w][0]).is_file()]
    if missing:
        note = f"Real-DEM windows skipped (no file in {folder}): {', '.join(missing)}."
        say(note)
        windows = [w for w in windows if w not in missing]
    specs = [RunSpec(n, first_seed + k, *area_m) for n in sizes for k in range(runs)]
    specs += [
        RunSpec(DEM_WINDOW_N, first_seed + k, *area_m, window=w, dem_dir=folder)
        for w in windows
        for k in range(runs)
    ]
    t0 = time.perf_counter()
    records: list[dict[str, Any]] = []

    def done(rec: dict[str, Any]) -> None:
        records.append(rec)
        extra = f" (no D2V configuration: {rec['error']})" if rec.get("error") else ""
        where = f"{rec['window']} " if rec.get("window") else ""
        say(
            f"[{len(records)}/{len(specs)}] {where}N={rec['n']} seed={rec['seed']} done in "
            f"{rec['elapsed_s']:.1f} s{extra}"
        )

    if workers == 1:
        for spec in specs:
            done(run_one(spec))
    else:
        # spawn: a fresh interpreter per worker, safe whatever threads the parent runs.
        ctx = multiprocessing.get_context("spawn")
        with ProcessPoolExecutor(
            max_workers=min(workers, len(specs)), mp_context=ctx, initializer=_limit_threads
        ) as pool:
            futures = [pool.submit(run_one, spec) for spec in specs]
            for fut in as_completed(futures):
                done(fut.result())
    records.sort(key=lambda r: (r.get("window") or "", r["n"], r["seed"]))
    elapsed = time.perf_counter() - t0
    paths = write_report(
        records,
        out_dir,
        sizes=list(sizes),
        runs=runs,
        jobs=workers,
        elapsed_s=elapsed,
        windows=list(windows),
        note=note,
    )
    return records, paths
