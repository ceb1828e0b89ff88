"""Helpers shared by the subcommands: tables, sizes, a progress bar on stderr."""

from __future__ import annotations

import argparse
import sys
import time


def write_text(path, text: str) -> None:
    """Write ``text`` and a newline to ``path``, creating its folder (as the image outputs do)."""
    from ..dataset.files import output_path

    output_path(path).write_text(text + "\n")


def table(rows: list[list[str]]) -> str:
    widths = [max(len(r[i]) for r in rows) for i in range(len(rows[0]))]
    return "\n".join("  ".join(c.ljust(w) for c, w in zip(r, widths)).rstrip() for r in rows)


def int_pair(text: str, form: str) -> tuple[int, int]:
    """``"AxB"`` -> ``(A, B)``; an argparse error naming ``form`` otherwise."""
    try:
        a, b = (int(v) for v in text.lower().split("x"))
    except ValueError:
        raise argparse.ArgumentTypeError(f"{form}, got {text!r}") from None
    return a, b


def size_arg(text: str) -> tuple[int, int]:
    w, h = int_pair(text, "size must be WIDTHxHEIGHT")
    if w < 8 or h < 8:
        raise argparse.ArgumentTypeError(f"size must be at least 8x8, got {text!r}")
    return w, h


class Progress:
    """A progress bar on stderr (the library itself never prints)."""

    def __init__(self, label: str):
        self.label = label
        self.t0 = time.perf_counter()

    def __call__(self, i: int, n: int) -> None:
        dt = time.perf_counter() - self.t0
        eta = dt / i * (n - i) if i else 0.0
        bar = "#" * int(30 * i / n)
        sys.stderr.write(f"\r{self.label} [{bar:<30}] {i}/{n} {dt:6.0f}s eta {eta:5.0f}s")
        if i == n:
            sys.stderr.write("\n")
        sys.stderr.flush()


