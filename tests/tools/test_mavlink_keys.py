"""``hybridnet-mavlink-keys``: id lists, mode 0600, --force, exit 2 on bad input, no keys shown."""

from __future__ import annotations

import stat
import subprocess
import sys
from pathlib import Path

import pytest

from hybridnet_nodes.mavlink.signing import load_key_file
from hybridnet_nodes.tools.mavlink_keys import main, parse_sysids

CLI = [sys.executable, "-m", "hybridnet_nodes.tools.mavlink_keys"]


@pytest.mark.parametrize(
    ("text", "ids"),
    [("1-8", list(range(1, 9))), ("1,2,5", [1, 2, 5]), ("1-3, 7,2", [1, 2, 3, 7]), ("255", [255])],
)
def test_parse_sysids(text: str, ids: list[int]) -> None:
    assert parse_sysids(text) == ids


@pytest.mark.parametrize("text", ["", "0-3", "8-1", "1-256", "a", "1,,2", "1-", "-3", "1-2-3"])
def test_parse_sysids_refuses(text: str) -> None:
    with pytest.raises(ValueError):
        parse_sysids(text)


def test_writes_0600_file_and_never_prints_keys(tmp_path: Path) -> None:
    out = tmp_path / "keys.json"
    done = subprocess.run(
        [*CLI, "--out", str(out), "--sysids", "1-3"], capture_output=True, text=True, timeout=30
    )
    assert done.returncode == 0, done.stderr
    assert stat.S_IMODE(out.stat().st_mode) == 0o600
    keys = load_key_file(out)
    assert sorted(keys) == [1, 2, 3]
    assert str(out) in done.stdout and "1-3" in done.stdout
    for key in keys.values():
        assert key.hex() not in done.stdout + done.stderr


def test_existing_file_needs_force(tmp_path: Path, capsys: pytest.CaptureFixture[str]) -> None:
    out = tmp_path / "keys.json"
    assert main(["--out", str(out), "--sysids", "1"]) == 0
    first = load_key_file(out)
    with pytest.raises(SystemExit) as info:
        main(["--out", str(out), "--sysids", "1"])
    assert info.value.code == 2
    err = capsys.readouterr().err
    assert "--out" in err and "--force" in err and str(out) in err
    assert load_key_file(out) == first
    assert main(["--out", str(out), "--sysids", "1,2", "--force"]) == 0
    assert sorted(load_key_file(out)) == [1, 2]


@pytest.mark.parametrize("bad", ["0-3", "5-2", "x", "1-300"])
def test_bad_sysids_exit_2_naming_option(
    tmp_path: Path, capsys: pytest.CaptureFixture[str], bad: str
) -> None:
    with pytest.raises(SystemExit) as info:
        main(["--out", str(tmp_path / "k.json"), "--sysids", bad])
    assert info.value.code == 2
    assert f"--sysids={bad!r}" in capsys.readouterr().err
    assert not (tmp_path / "k.json").exists()


def test_uncreatable_path_exit_2(tmp_path: Path, capsys: pytest.CaptureFixture[str]) -> None:
    with pytest.raises(SystemExit) as info:
        main(["--out", str(tmp_path / "no" / "dir" / "k.json"), "--sysids", "1"])
    assert info.value.code == 2
    assert "--out=" in capsys.readouterr().err
