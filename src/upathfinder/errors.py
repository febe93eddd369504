"""Exception types. Every message is one line that names the offending file, key, line or value."""

__all__ = ["UPathError", "InputError", "FormatError", "WeightsError", "WorkerError"]


class UPathError(ValueError):
    """Base class of every error upathfinder raises on bad input."""


class InputError(UPathError):
    """A bad argument: a grid, cell, heuristic, weight or option that does not fit."""


class FormatError(UPathError):
    """A malformed file (map, scenario, suite): the message names the file and the line or key."""


class WeightsError(UPathError):
    """A weights file that is missing, truncated or does not match its sidecar."""


class WorkerError(UPathError):
    """A worker process died (killed, out of memory) before its job was done."""
