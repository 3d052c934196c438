"""What the model defaults of issue 8 cost: the whole commands, against the old readings.

Issue 8 made ``interference_scope: cluster`` (Algorithm 2 follows the partition, so
Algorithm 3 iterates) and ``data_rate: lora`` the defaults. This times the commands a user
runs, ``hybridnet partition`` and ``hybridnet plan``, in fresh processes, interleaved with
the same command under the previous readings (``neighbours``, ``shannon``) as the peer, and
prints a markdown table of medians and ratios::

    .venv/bin/python benchmarks/defaults.py --repeat 3
"""

from __future__ import annotations

import argparse
import statistics
import subprocess
import sys
import tempfile
import time
from pathlib import Path

import yaml
from machine import machine_line

HYBRIDNET = str(Path(sys.executable).with_name("hybridnet"))
OLD = {"interference_scope": "neighbours", "data_rate": "shannon"}


def scenario(n: int, params: dict) -> dict:
    """The built-in scenario's terrain and EOC, N GDs at its density (200 per 9 km^2)."""
    side = 3000.0 * (n / 200) ** 0.5
    return {
        "seed": 11,
        "area": {"width_m": side, "height_m": side},
        "terrain": {"source": "synthetic", "relief_m": 150, "seed": 3},
        "gds": {"count": n},
        "eoc": {"x_m": 0, "y_m": 0},
        "params": params,
    }


def wall_s(args: list[str]) -> float:
    t0 = time.perf_counter()
    subprocess.run(args, check=True, capture_output=True)
    return time.perf_counter() - t0


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--repeat", type=int, default=3)
    args = ap.parse_args()
    cases = [("partition", 200), ("partition", 2000), ("plan", 200)]
    rows = []
    with tempfile.TemporaryDirectory() as tmp:
        for command, n in cases:
            times: dict[str, list[float]] = {"new": [], "old": []}
            files = {}
            for name, params in (("new", {}), ("old", OLD)):
                f = Path(tmp) / f"{command}-{n}-{name}.yaml"
                f.write_text(yaml.safe_dump(scenario(n, params)))
                files[name] = f
            for _ in range(args.repeat):  # interleaved: both see the same machine state
                for name in ("new", "old"):
                    out = Path(tmp) / "out.json"
                    cmd = [HYBRIDNET, command, "--scenario", str(files[name]), "--json", str(out)]
                    times[name].append(wall_s(cmd))
            new, old = (statistics.median(times[k]) for k in ("new", "old"))
            rows.append((f"hybridnet {command}", n, new, old, new / old))
    print(machine_line(("numpy", "scipy", "networkx", "pymoo", "cvxpy")))
    print()
    print("| command | N | defaults of issue 8 (s) | previous readings (s) | ratio |")
    print("|---|---:|---:|---:|---:|")
    for cmd, n, new, old, ratio in rows:
        print(f"| `{cmd}` | {n} | {new:.2f} | {old:.2f} | {ratio:.2f} |")


if __name__ == "__main__":
    main()
