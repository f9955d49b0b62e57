"""Output paths checked before any work starts: a bad ``-o`` is a one-line error, not a traceback after minutes
of mapping, and no command writes over one of its inputs.

A folder output (a run directory, a results folder, a report) must be a folder or not exist yet, must lie
where this process can write, and must neither be, hold, nor lie inside an input. A file output (a bag, a
graph) must not be a folder, must lie in a writable folder, and must not be an input or lie inside one (a ROS 2
bag is a folder). Writability is probed by creating and removing a file: permission bits say nothing for root
or on a read-only mount.
"""

from __future__ import annotations

import os
import shutil
import tempfile
from collections.abc import Iterable
from pathlib import Path

from .errors import UsageError


def _nearest_existing(path: Path) -> Path:
    p = path
    while not p.exists() and p != p.parent:
        p = p.parent
    return p


def _probe_writable(folder: Path, what: Path) -> None:
    try:
        fd, probe = tempfile.mkstemp(prefix=".smokenav-probe-", dir=folder)
    except OSError as exc:
        raise UsageError(f"{what}: cannot write in {folder} ({exc.strerror or exc})") from None
    os.close(fd)
    os.unlink(probe)


def _inside(a: Path, b: Path) -> bool:
    """a is b or lies inside b."""
    return a == b or b in a.parents


def _check_against_inputs(out: Path, inputs: Iterable[str | os.PathLike[str] | None], folder: bool) -> None:
    o = out.resolve()
    for raw in inputs:
        if raw is None:
            continue
        src = Path(raw)
        if not src.exists():
            continue
        s = src.resolve()
        if _inside(o, s):
            raise UsageError(f"{out}: is or lies inside the input {src}; choose another output")
        if folder and _inside(s, o):
            raise UsageError(f"{out}: holds the input {src}; choose another output folder")


def _check_location(out: Path) -> None:
    base = out if out.is_dir() else _nearest_existing(out.parent)
    if not base.is_dir():
        raise UsageError(f"{out}: lies under {base}, which is a file, not a folder")
    _probe_writable(base, out)


def check_output_dir(out: str | os.PathLike[str], inputs: Iterable[str | os.PathLike[str] | None] = (), *,
                     overwrite: bool = False, resumable: bool = False, marker: str = "") -> Path:
    """Check a folder output before any work. Non-empty is refused unless ``resumable`` (the command continues
    what is there) or ``overwrite`` (then it must hold ``marker``, the file that shows it is this command's own
    output, when one is given: ``--overwrite`` never clears a folder that holds something else)."""
    out = Path(out)
    if out.exists() and not out.is_dir():
        raise UsageError(f"{out}: exists and is not a folder")
    _check_location(out)
    _check_against_inputs(out, inputs, folder=True)
    if out.is_dir() and any(out.iterdir()) and not resumable:
        if not overwrite:
            raise UsageError(f"{out}: exists and is not empty (give --overwrite to clear it first)")
        if marker and not (out / marker).exists():
            raise UsageError(f"{out}: --overwrite clears only a folder this command wrote (one holding {marker}); "
                             "this one does not")
    return out


def clear_dir(out: Path) -> None:
    """Empty ``out`` (checked with :func:`check_output_dir` and ``overwrite``) so it holds one run's files only."""
    if not out.is_dir():
        return
    for p in out.iterdir():
        if p.is_dir() and not p.is_symlink():
            shutil.rmtree(p)
        else:
            p.unlink()


def check_output_file(out: str | os.PathLike[str], inputs: Iterable[str | os.PathLike[str] | None] = (), *,
                      folder_ok: bool = False) -> Path:
    """Check a file output (``folder_ok``: or a ROS 2 bag folder) before any work."""
    out = Path(out)
    if out.is_dir() and not folder_ok:
        raise UsageError(f"{out}: is a folder; give a file name")
    _check_location(out)
    _check_against_inputs(out, inputs, folder=folder_ok)
    return out
