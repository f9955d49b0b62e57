"""Atomic writes keep the permissions a plain write would give (issue: maps and run.json came out 0600)."""

from __future__ import annotations

import os
import stat

import numpy as np
import pytest
from smokenav.core.grid import OccupancyGrid
from smokenav.core.io import atomic_write_text, new_file_mode


@pytest.mark.parametrize("mask", [0o022, 0o077, 0o002])
def test_atomic_writes_get_the_mode_of_a_plain_write(tmp_path, mask: int) -> None:
    old = os.umask(mask)
    try:
        assert new_file_mode() == 0o666 & ~mask
        plain = tmp_path / "plain.txt"
        plain.write_text("x")
        atomic = atomic_write_text(tmp_path / "run.json", "{}")
        assert stat.S_IMODE(atomic.stat().st_mode) == stat.S_IMODE(plain.stat().st_mode) == 0o666 & ~mask
        grid = OccupancyGrid(np.full((4, 5), np.nan, dtype=np.float32), 0.05)
        yaml = grid.save(tmp_path / "map.yaml")
        for f in (yaml, tmp_path / "map.pgm"):
            assert stat.S_IMODE(f.stat().st_mode) == 0o666 & ~mask, f
        assert not [p for p in tmp_path.iterdir() if p.name.startswith(".")]  # no temporary left
    finally:
        os.umask(old)
