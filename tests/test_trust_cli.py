"""Issue 8 (trust): the CLI rejects bad input with one line and exit 2; outputs are atomic."""

from __future__ import annotations

import os
from pathlib import Path

import pytest

from etnav._atomic import atomic_path, atomic_write_bytes, atomic_write_text

# --------------------------------------------------------------------------- atomic output


def test_atomic_write_text_and_bytes(tmp_path: Path) -> None:
    target = tmp_path / "r.txt"
    atomic_write_text(target, "héllo\n")
    assert target.read_text(encoding="utf-8") == "héllo\n"
    atomic_write_bytes(target, b"\x00\x01")
    assert target.read_bytes() == b"\x00\x01"
    assert sorted(p.name for p in tmp_path.iterdir()) == ["r.txt"]


def test_atomic_path_temp_name_and_rename(tmp_path: Path) -> None:
    target = tmp_path / "x.csv"
    with atomic_path(target) as temp:
        assert temp.parent == tmp_path
        assert temp.name == f".x.csv.tmp-{os.getpid()}"
        temp.write_text("a")
        assert not target.exists()
    assert target.read_text() == "a"
    assert not temp.exists()


def test_atomic_path_failure_keeps_old_file_and_removes_temp(tmp_path: Path) -> None:
    target = tmp_path / "x.csv"
    target.write_text("old")
    with pytest.raises(KeyboardInterrupt), atomic_path(target) as temp:
        temp.write_text("half")
        raise KeyboardInterrupt
    assert target.read_text() == "old"
    assert sorted(p.name for p in tmp_path.iterdir()) == ["x.csv"]
