"""Example counts for the Hypothesis properties that set their own.

An explicit ``max_examples`` wins over a settings profile, so ``HYPOTHESIS_PROFILE=long`` (run by hand)
would not reach those properties; :func:`examples` multiplies their count under that profile instead.
"""

from __future__ import annotations

import os

LONG_FACTOR = 20


def examples(n: int) -> int:
    """``n`` examples, or ``LONG_FACTOR`` × ``n`` under ``HYPOTHESIS_PROFILE=long``."""
    return n * LONG_FACTOR if os.environ.get("HYPOTHESIS_PROFILE", "default") == "long" else n
