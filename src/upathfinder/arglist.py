"""Comma lists in arguments (``--data uniform,beta``, ``--batch-sizes 1,32``, ``--planners astar,upath``).

One rule for all of them: items are stripped, and an empty item (``a,,b``, a trailing comma) is refused, since
it is a typo more often than not and dropping it silently runs something other than what was typed.

Example:
    >>> split_list(" uniform, beta ", "--data")
    ['uniform', 'beta']
"""

from __future__ import annotations

from upathfinder.errors import InputError

__all__ = ["split_list"]


def split_list(text: str, what: str) -> list[str]:
    """The stripped items of a comma list; an empty item or an empty list is an :class:`InputError`.

    Example:
        >>> split_list("1,,2", "--batch-sizes")
        Traceback (most recent call last):
        ...
        upathfinder.errors.InputError: --batch-sizes '1,,2': item 2 is empty
    """
    items = [p.strip() for p in str(text).split(",")]
    for k, item in enumerate(items, 1):
        if not item:
            raise InputError(f"{what} {text!r}: " + ("is empty" if len(items) == 1 else f"item {k} is empty"))
    return items
