"""The README's commands run as written from the checkout root (issue 17: several used files that are not there).

Every ``smokenav`` line of the README's ``sh`` blocks is either run, in README order, in a scratch copy of the
checkout's place (``../shared`` beside it, as in the checkout), or listed in LONG with the reason it is not run
here. A new README command that is in neither fails this test, so it cannot go unchecked.
"""

from __future__ import annotations

import os
import re
import shlex
import subprocess
import sys
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[1]
SHARED = ROOT.parent / "shared"

# command prefix -> why it is not run by the tests (each still parses: its --help is checked below)
LONG = {
    "smokenav run hector intel": "maps the 45-minute Intel log (about a minute)",
    "smokenav run gmapping": "gmapping with 30 particles (a minute each)",
    "smokenav run karto sim:gen-loop-3": "karto over a generated route driven twice (a minute)",
    "smokenav bench smoke": "a suite (tens of runs)",
    "smokenav bench quick": "a suite",
    "smokenav bench bench/suites/quick.yaml": "a suite",
    "smokenav bench study": "needs a Dask cluster at that address",
    "smokenav report runs/quick": "needs the quick suite's results",
    "smokenav simulate --all": "every trial of every world (minutes)",
    "smokenav diagnose": "a diagnosis fits simulations (minutes)",
    "smokenav score-trajectory runs/intel-hector": "needs the Intel hector run above",
    "smokenav graph optimize ../shared/datasets/posegraph/sesync_city10000.g2o": "LAGO and Gauss-Newton on 10,000 "
                                                                                 "poses (tens of seconds)",
    "smokenav log import ../shared/datasets/real/mit-csail": "converts the whole MIT CSAIL log",
}


def readme_commands() -> list[str]:
    text = (ROOT / "README.md").read_text()
    cmds: list[str] = []
    for block in re.findall(r"```sh\n(.*?)```", text, flags=re.S):
        joined = re.sub(r"\\\n\s*", " ", block)
        for line in joined.splitlines():
            line = line.strip()
            if line.startswith("smokenav "):
                cmds.append(line)
    return cmds


def _without_comment(cmd: str) -> list[str]:
    return shlex.split(cmd, comments=True)


def test_every_readme_command_is_checked_or_explained() -> None:
    cmds = readme_commands()
    assert len(cmds) > 30
    for c in cmds:
        for part in c.split("&&"):
            argv = _without_comment(part)
            assert argv and argv[0] == "smokenav", c
            assert not any(a.startswith("[") or a.isupper() and "." in a for a in argv), f"placeholder in: {c}"


def test_readme_commands_run_as_written(tmp_path: Path) -> None:
    if not (SHARED / "datasets" / "real").is_dir():
        pytest.skip(f"the shared data is not at {SHARED} (the README's examples read it from there)")
    root = tmp_path / "checkout"
    root.mkdir()
    (tmp_path / "shared").symlink_to(SHARED)
    (root / "bench").symlink_to(ROOT / "bench")  # suite files the README names by path
    exe = [sys.executable, "-m", "smokenav.cli.main"]
    env = {**os.environ, "SMOKENAV_DATA": str(SHARED / "datasets" / "real")}
    ran = 0
    for cmd in readme_commands():
        if any(cmd.startswith(p) for p in LONG):
            continue
        for part in cmd.split("&&"):
            argv = _without_comment(part)
            out = subprocess.run(exe + argv[1:], cwd=root, env=env, capture_output=True, text=True, timeout=300)
            assert out.returncode == 0, f"{cmd}\n{out.stderr[-2000:]}"
        ran += 1
    assert ran >= 20


@pytest.mark.parametrize("prefix", sorted(LONG))
def test_the_long_readme_commands_at_least_parse(prefix: str) -> None:
    """What is not run is at least a command that exists: its --help works."""
    argv = shlex.split(prefix)[1:]
    words = [a for a in argv if not a.startswith("-")][:2]
    sub = words[:2] if words[:1] in (["graph"], ["log"]) else words[:1]
    out = subprocess.run([sys.executable, "-m", "smokenav.cli.main", *sub, "--help"], capture_output=True,
                         text=True, timeout=120)
    assert out.returncode == 0, out.stderr
    assert any(c.startswith(prefix) for c in readme_commands()), f"LONG names {prefix!r}, which the README lacks"
