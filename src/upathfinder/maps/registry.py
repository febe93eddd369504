"""Generator names -> functions; each is ``fn(size: int, rng: np.random.Generator) -> bool (size, size)``.

Generators are resolved lazily (module path strings), so importing the registry is cheap and a name that is
only listed costs nothing until it is used.
"""

from __future__ import annotations

import importlib
from collections.abc import Callable

import numpy as np

from upathfinder.arglist import split_list
from upathfinder.errors import InputError

__all__ = ["TRAINING", "STRUCTURED", "UPF", "GROUPS", "NAMES", "GENERATOR_VERSION", "get_generator", "generate",
           "as_rng", "parse_names"]

#: Bumped whenever any generator's output for a given seed changes (recorded in suite files).
GENERATOR_VERSION = "1"

_SPECS: dict[str, str] = {
    # training sets
    "uniform": "upathfinder.maps.training:uniform",
    "beta": "upathfinder.maps.training:beta",
    "figures": "upathfinder.maps.training:figures",
    "beta-figures": "upathfinder.maps.training:beta_figures",
    "beta-figures-salt": "upathfinder.maps.training:beta_figures_salt",
    # training families with long walls, rooms, corridors and caves (not UPF's generators; docs/maps.md)
    "walls": "upathfinder.maps.structured:walls",
    "rooms": "upathfinder.maps.structured:rooms",
    "corridors": "upathfinder.maps.structured:corridors",
    "caves": "upathfinder.maps.structured:caves",
    "multiscale": "upathfinder.maps.structured:multiscale",
    # the ten UPF topologies
    "baldurs_gate": "upathfinder.maps.external:baldurs_gate",
    "dcaffo": "upathfinder.maps.procedural:dcaffo",
    "houseexpo": "upathfinder.maps.external:houseexpo",
    "masked_pyramid": "upathfinder.maps.procedural:masked_pyramid",
    "prim_maze": "upathfinder.maps.procedural:prim_maze",
    "street": "upathfinder.maps.external:street",
    "perlin": "upathfinder.maps.procedural:perlin",
    "recursive_division": "upathfinder.maps.procedural:recursive_division",
    "rotational_symmetry": "upathfinder.maps.procedural:rotational_symmetry",
    "tmp": "upathfinder.maps.external:tmp",
}

#: The training generators (the paper's four; ``beta-figures-salt`` is registered too, see docs/maps.md).
TRAINING: tuple[str, ...] = ("uniform", "beta", "figures", "beta-figures")
#: The structured training families (``upathfinder.maps.structured``; the group name ``structured``).
STRUCTURED: tuple[str, ...] = ("walls", "rooms", "corridors", "caves", "multiscale")
#: The ten UPF topologies, in the paper's order.
UPF: tuple[str, ...] = ("baldurs_gate", "dcaffo", "houseexpo", "masked_pyramid", "prim_maze", "street",
                        "perlin", "recursive_division", "rotational_symmetry", "tmp")
#: Group names a data or topology spec may use for several generators at once.
GROUPS: dict[str, tuple[str, ...]] = {"upf": UPF, "training": TRAINING, "structured": STRUCTURED}
#: Every registered name.
NAMES: tuple[str, ...] = tuple(_SPECS)

Generator = Callable[[int, np.random.Generator], np.ndarray]
_CACHE: dict[str, Generator] = {}


def get_generator(name: str) -> Generator:
    """Return the generator function registered under ``name``.

    Raises:
        InputError: for an unknown name; the message lists the valid ones.

    Example:
        >>> fn = get_generator("uniform")
        >>> fn(16, np.random.default_rng(0)).shape
        (16, 16)
    """
    fn = _CACHE.get(name)
    if fn is not None:
        return fn
    spec = _SPECS.get(name) if isinstance(name, str) else None
    if spec is None:
        raise InputError(f"unknown map generator {name!r}; valid: {', '.join(NAMES)}")
    module, attr = spec.split(":")
    fn = getattr(importlib.import_module(module), attr)
    _CACHE[name] = fn
    return fn


def as_rng(seed_or_rng: int | np.random.Generator | np.random.SeedSequence) -> np.random.Generator:
    """An int seed or SeedSequence becomes ``np.random.default_rng(seed)``; a Generator passes through.

    Example:
        >>> as_rng(3).random() == np.random.default_rng(3).random()
        True
    """
    if isinstance(seed_or_rng, np.random.Generator):
        return seed_or_rng
    seedlike = int | np.integer | np.random.SeedSequence
    if isinstance(seed_or_rng, bool) or not isinstance(seed_or_rng, seedlike):
        raise InputError(f"seed must be an int, SeedSequence or numpy Generator, got {seed_or_rng!r}")
    return np.random.default_rng(seed_or_rng)


def generate(name: str, size: int,
             seed_or_rng: int | np.random.Generator | np.random.SeedSequence) -> np.ndarray:
    """Draw one map: ``get_generator(name)(size, rng)``, with an int seed turned into a fresh Generator.

    Example:
        >>> a = generate("beta-figures", 64, 7); b = generate("beta-figures", 64, 7)
        >>> a.shape, a.dtype.name, bool((a == b).all())
        ((64, 64), 'bool', True)
    """
    return get_generator(name)(size, as_rng(seed_or_rng))


def parse_names(spec: str | list[str] | tuple[str, ...]) -> tuple[str, ...]:
    """Parse ``"upf"``, ``"training"``, ``"structured"`` or a comma list of names (validated, order kept,
    duplicates dropped).

    Example:
        >>> parse_names("upf")[:2]
        ('baldurs_gate', 'dcaffo')
        >>> parse_names("perlin,tmp")
        ('perlin', 'tmp')
    """
    items = split_list(spec, "map generator names") if isinstance(spec, str) else [str(x).strip() for x in spec]
    out: list[str] = []
    for item in items:
        if not item:
            raise InputError(f"empty map generator name in {list(spec)!r}")
        group = GROUPS.get(item.lower())
        names = group if group is not None else (item,)
        for name in names:
            if name not in _SPECS:
                raise InputError(f"unknown map generator {name!r}; valid: {', '.join(GROUPS)}, "
                                 f"{', '.join(NAMES)}")
            if name not in out:
                out.append(name)
    if not out:
        raise InputError(f"no generator names in {spec!r}")
    return tuple(out)
