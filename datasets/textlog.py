"""Helpers shared by the text-log importers: opening plain or gzipped files."""

from __future__ import annotations

import gzip
import io
import zlib
from collections.abc import Iterator
from pathlib import Path

from smokenav.core.errors import DataNotFoundError, LogError


BAG_STAMP_MAX_NS = 2**31 * 10**9  # ROS 2's Time has int32 seconds (ROS 1's uint32): both hold [0, 2^31) s


def check_bag_stamp(ns: int) -> int:
    """``ns``, or ValueError if a bag cannot hold it (negative, or past 2038)."""
    if not 0 <= ns < BAG_STAMP_MAX_NS:
        raise ValueError(f"time stamp {ns / 1e9:.9g} s is outside what a bag holds (0 to 2^31 s)")
    return ns


def iter_lines(path: Path) -> Iterator[tuple[int, str]]:
    """(line number, text) of a plain or .gz text file, with one-line errors."""
    if not path.exists():
        raise DataNotFoundError(f"{path}: no such file")
    try:
        with path.open("rb") as fh:
            gz = fh.read(2) == b"\x1f\x8b"
        raw = gzip.open(path, "rb") if gz else path.open("rb")
        with io.TextIOWrapper(raw, encoding="ascii", errors="strict") as fh:
            for n, line in enumerate(fh, 1):
                yield n, line
    except (OSError, EOFError, zlib.error) as exc:
        raise LogError(f"cannot read ({exc})", file=path) from None
    except UnicodeDecodeError as exc:
        raise LogError(f"not a text log (byte {exc.start} of a line is not ASCII)", file=path) from None
