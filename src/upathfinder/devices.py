"""Device names: the one check of a ``--device`` / ``device=`` value that every command and API entry shares.

:func:`check_device` is the syntax (torch-free, so a command refuses ``--device bogus`` before torch loads);
:func:`upathfinder.nn.device.resolve_device` adds availability (CUDA present, the index exists) and is the
only place a device string becomes a ``torch.device``.

Example:
    >>> check_device("cuda:1")
    'cuda:1'
"""

from __future__ import annotations

import re

from upathfinder.errors import InputError

__all__ = ["DEVICE_HELP", "check_device"]

DEVICE_HELP = "cpu | cuda | cuda:N | mps | auto"
_DEVICE_RE = re.compile(r"cpu|auto|mps|cuda(:[0-9]{1,3})?", re.ASCII)


def check_device(device: object) -> str:
    """Refuse a device that is not ``cpu``, ``cuda``, ``cuda:N``, ``mps`` or ``auto``; returns it.

    Example:
        >>> check_device("bogus")
        Traceback (most recent call last):
        ...
        upathfinder.errors.InputError: device 'bogus' is not one of cpu | cuda | cuda:N | mps | auto
    """
    if not isinstance(device, str) or not _DEVICE_RE.fullmatch(device):
        raise InputError(f"device {device!r} is not one of {DEVICE_HELP}")
    return device
