"""argparse types that refuse a bad value in one line (argparse prints ``error: argument --x: ...`` and exits 2).

``type=int`` or ``type=float`` alone lets through a negative seed, zero trials or an infinite rate, which then fail
deep inside a run with a traceback (or, worse, after every trial has run).
"""
from __future__ import annotations

import argparse
import math

from msgs_json.seeding import master_seed


def integer(lo: int | None = None, hi: int | None = None):
    """An integer in [lo, hi] (either bound may be None: open)."""
    def parse(text: str) -> int:
        try:
            v = int(text)
        except ValueError:
            raise argparse.ArgumentTypeError(f"expected an integer, got {text!r}") from None
        if lo is not None and v < lo or hi is not None and v > hi:
            raise argparse.ArgumentTypeError(f"must be {_range(lo, hi)}, got {v}")
        return v
    parse.__name__ = "integer"  # argparse names the type in its messages
    return parse


def number(lo: float | None = None, hi: float | None = None, lo_open: bool = False):
    """A finite float in [lo, hi] (``lo_open``: (lo, hi]); NaN and infinities are refused."""
    def parse(text: str) -> float:
        try:
            v = float(text)
        except ValueError:
            raise argparse.ArgumentTypeError(f"expected a number, got {text!r}") from None
        if not math.isfinite(v):
            raise argparse.ArgumentTypeError(f"must be a finite number, got {text!r}")
        if lo is not None and (v <= lo if lo_open else v < lo) or hi is not None and v > hi:
            raise argparse.ArgumentTypeError(f"must be {_range(lo, hi, lo_open)}, got {text}")
        return v
    parse.__name__ = "number"
    return parse


def _range(lo, hi, lo_open: bool = False) -> str:
    if lo is not None and hi is not None:
        return f"in {'(' if lo_open else '['}{lo:g}, {hi:g}]"
    if lo is not None:
        return f"{'>' if lo_open else '>='} {lo:g}"
    return f"<= {hi:g}"


#: a master seed: numpy's SeedSequence takes non-negative integers only (the type every process's --seed has)
SEED = master_seed
#: how many trials, seeds or runs
COUNT = integer(1)
#: a duration or a rate that must be positive
POSITIVE = number(0.0, lo_open=True)


def number_list(lo: float | None = None, hi: float | None = None, lo_open: bool = False):
    """A comma-separated list of distinct numbers, each as :func:`number` takes it; an empty list is refused."""
    one = number(lo, hi, lo_open)

    def parse(text: str) -> tuple[float, ...]:
        parts = [p.strip() for p in text.split(",")]
        if not text.strip() or any(not p for p in parts):
            raise argparse.ArgumentTypeError(f"expected comma-separated numbers, got {text!r}")
        vals = tuple(one(p) for p in parts)
        if len(set(vals)) != len(vals):
            raise argparse.ArgumentTypeError(f"a value is listed twice in {text!r}")
        return vals
    parse.__name__ = "number list"
    return parse
