"""Argument types shared by subcommands."""

from __future__ import annotations

import argparse

from upathfinder.core.grid import Diagonal

__all__ = ["cell", "add_diagonal", "add_backend", "BACKEND_CHOICES"]

# Same names as upathfinder.nn.backends.BACKENDS (a test checks): spelled out here because importing nn loads
# torch, and `upathfinder --help` must stay instant.
BACKEND_CHOICES = ("auto", "torch", "torch-bf16", "onnxruntime")


def cell(text: str) -> tuple[int, int]:
    """Parse ``R,C`` into (row, col)."""
    parts = text.replace(" ", "").split(",")
    if len(parts) != 2 or not all(p.lstrip("-").isdigit() for p in parts):
        raise argparse.ArgumentTypeError(f"expected ROW,COL (two integers), got {text!r}")
    return int(parts[0]), int(parts[1])


def add_diagonal(p: argparse.ArgumentParser, default: str = "squeeze") -> None:
    p.add_argument("--diagonal", choices=[d.value for d in Diagonal], default=default,
                   help=f"diagonal move rule (default {default}): squeeze = target free; cut = one side free; "
                        "nocut = both sides free (Moving AI)")


def add_backend(p: argparse.ArgumentParser) -> None:
    p.add_argument("--backend", choices=BACKEND_CHOICES, default="auto",
                   help="network inference backend (default auto: the fastest one measured accurate on this CPU "
                        "kind; torch = fp32 eager; torch-bf16 = bf16 autocast; onnxruntime = the exported graph)")
