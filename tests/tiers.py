"""The test tiers: the fast loop (`scripts/test -m "not graph"`) and the whole suite (see conftest.py)."""
from __future__ import annotations

#: the fast loop (`-m "not graph"`) runs the payload fuzz at this fraction of its examples; the whole suite (CI)
#: runs all of them
FAST_LOOP_FUZZ_FRACTION = 0.25


def fuzz_examples(config, n: int) -> int:
    """``n`` hypothesis examples, or a fraction of them in the fast loop."""
    fast = "not graph" in (config.getoption("markexpr", "") or "")
    return max(20, int(n * FAST_LOOP_FUZZ_FRACTION)) if fast else n
