"""Map generators, each a pure function of (size, rng) -> bool (size, size), True = obstacle.

Example:
    >>> from upathfinder.maps import generate, UPF
    >>> generate("beta-figures", 64, 0).shape, len(UPF)
    ((64, 64), 10)
"""

from upathfinder.maps.registry import (
    GENERATOR_VERSION,
    NAMES,
    STRUCTURED,
    TRAINING,
    UPF,
    generate,
    get_generator,
    parse_names,
)

__all__ = ["GENERATOR_VERSION", "NAMES", "STRUCTURED", "TRAINING", "UPF", "generate", "get_generator", "parse_names"]
