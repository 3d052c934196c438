"""``hybridnet-mavlink-keys``: make the MAVLink 2 signing key file of a fleet.

::

    hybridnet-mavlink-keys --out keys.json --sysids 1-8
    hybridnet-mavlink-keys --out keys.json --sysids 1,2,5 --force

The file gets one fresh random 32-byte key per system id and mode 0600
(hybridnet_nodes.mavlink.signing, docs/mavlink.md "Signing"). The path and the system ids
are printed, never the keys. Exit codes: 0 done, 2 bad input (a bad id list, an existing
file without ``--force``, a file that cannot be created).
"""

from __future__ import annotations

import argparse
import sys
from collections.abc import Sequence
from pathlib import Path

from hybridnet_nodes.mavlink.signing import KeyFileError, generate_key_file

PROG = "hybridnet-mavlink-keys"


def parse_sysids(text: str) -> list[int]:
    """``"1-8"``, ``"1,2,5"`` or a mix (``"1-3,7"``) as a sorted list of distinct ids.

    Raises
    ------
    ValueError
        An empty item, a non-number, a range going down or an id outside 1..255.
    """
    out: set[int] = set()
    for item in text.split(","):
        item = item.strip()
        lo_text, sep, hi_text = item.partition("-")
        try:
            lo = int(lo_text)
            hi = int(hi_text) if sep else lo
        except ValueError:
            raise ValueError(f"{item!r} is not an id or a range like 1-8") from None
        if lo > hi:
            raise ValueError(f"range {item!r} goes down")
        if not (1 <= lo and hi <= 255):
            raise ValueError(f"{item!r}: system ids are in 1..255")
        # Bounded by the 1..255 check above: at most 255 ids.
        out.update(range(lo, hi + 1))
    return sorted(out)


def build_parser() -> argparse.ArgumentParser:
    p = argparse.ArgumentParser(
        prog=PROG, description="Write a MAVLink 2 signing key file (mode 0600), one key per sysid."
    )
    p.add_argument("--out", type=Path, required=True, help="the key file to write")
    p.add_argument("--sysids", required=True, help="system ids: 1-8, 1,2,5 or 1-3,7")
    p.add_argument("--force", action="store_true", help="overwrite an existing file")
    return p


def main(argv: Sequence[str] | None = None) -> int:
    """Entry point of ``hybridnet-mavlink-keys``."""
    parser = build_parser()
    a = parser.parse_args(argv)
    try:
        sysids = parse_sysids(a.sysids)
    except ValueError as exc:
        parser.error(f"--sysids={a.sysids!r}: {exc}")
    try:
        generate_key_file(a.out, sysids, overwrite=a.force)
    except KeyFileError as exc:
        hint = " (pass --force to replace it)" if a.out.exists() and not a.force else ""
        parser.error(f"--out={str(a.out)!r}: {exc}{hint}")
    print(f"{a.out}: keys for system ids {a.sysids.strip()} ({len(sysids)} keys, mode 0600)")
    return 0


if __name__ == "__main__":
    sys.exit(main())
