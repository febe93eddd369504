"""Torch devices: which device a name means, bf16 autocast on it, and whether the CPU has native bf16.

Used by inference (:mod:`upathfinder.nn.infer`, :mod:`upathfinder.nn.backends`) and training alike.

Example:
    >>> resolve_device("cpu").type
    'cpu'
"""

from __future__ import annotations

import contextlib

import torch

from upathfinder.errors import InputError

__all__ = ["cpu_has_native_bf16", "resolve_device", "autocast_context"]


def cpu_has_native_bf16() -> bool | None:
    """Whether the CPU has bf16 arithmetic (AVX512-BF16 or AMX); None if unknown (no /proc/cpuinfo).

    Without it, bf16 autocast on CPU is emulated and much slower than fp32 (measured ~12x for training this
    network on an AVX2 machine), so ``fast=True`` / ``--bf16`` only pay off on GPUs and recent Xeons.

    Example:
        >>> cpu_has_native_bf16() in (True, False, None)
        True
    """
    try:
        with open("/proc/cpuinfo") as f:
            for line in f:
                if line.startswith("flags"):
                    flags = set(line.split(":", 1)[1].split())
                    return bool(flags & {"avx512_bf16", "amx_bf16"})
    except OSError:
        return None
    return None


def resolve_device(device: str | torch.device = "cpu") -> torch.device:
    """``"auto"`` -> cuda if available else cpu; otherwise ``torch.device(device)`` (checked to exist).

    Example:
        >>> resolve_device("cpu").type
        'cpu'
    """
    if isinstance(device, torch.device):
        d = device
    elif device in (None, "auto"):
        d = torch.device("cuda" if torch.cuda.is_available() else "cpu")
    else:
        try:
            d = torch.device(device)
        except (RuntimeError, TypeError) as e:
            raise InputError(f"bad device {device!r} ({e})") from None
    if d.type == "cuda" and not torch.cuda.is_available():
        raise InputError(f"device {device!r} requested but CUDA is not available")
    return d


def autocast_context(device: torch.device, enabled: bool):
    """bf16 autocast on CPU and on CUDA GPUs that support it (fp16 otherwise); a no-op when disabled.

    Example:
        >>> with autocast_context(torch.device("cpu"), False):
        ...     pass
    """
    if not enabled:
        return contextlib.nullcontext()
    if device.type == "cuda":
        dt = torch.bfloat16 if torch.cuda.is_bf16_supported() else torch.float16
        return torch.autocast("cuda", dtype=dt)
    return torch.autocast(device.type, dtype=torch.bfloat16)
