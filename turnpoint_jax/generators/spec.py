"""The spec language of the world generators and the registry of kinds.

``KIND:COUNT[:KEY=VALUE[,KEY=VALUE...]]`` (the package docstring): ``parse_spec`` reads and checks one,
``worlds_from_spec`` draws its worlds, ``generate`` draws a suite of a kind by name, and
``describe_generators`` lists every kind's parameters.
"""

from __future__ import annotations

import re
from typing import Any

from turnpoint_jax.generators.common import MAX_COUNT
from turnpoint_jax.generators.family import Generator, SpecError
from turnpoint_jax.generators.gaps import GAPS
from turnpoint_jax.generators.paperlike import PAPERLIKE
from turnpoint_jax.generators.random_obstacles import RANDOM
from turnpoint_jax.generators.rooms import ROOMS
from turnpoint_jax.generators.utrap import UTRAP
from turnpoint_jax.world import WorldSpec

#: Every kind by name, in the order that ``describe_generators`` and the error messages list them.
GENERATORS: dict[str, Generator] = {g.name: g for g in (RANDOM, UTRAP, GAPS, ROOMS, PAPERLIKE)}


def generate(kind: str, count: int, *, seed: int = 0, validate: bool = True, **params) -> list[WorldSpec]:
    """``count`` feasible worlds of generator ``kind``; world i depends only on (kind, seed, i, params).

    Args:
        kind: a key of ``GENERATORS``.
        count: number of worlds, >= 1.
        seed: non-negative int.
        validate: build each world through ``world_from_dict`` (its full format checks). False builds
            the identical ``WorldSpec`` directly, about three times as fast for ``random``
            (``world_from_dict`` spends ~9-12 ms checking a world of ~30 polygons); the tests check
            that both paths give the same worlds.
        **params: the kind's parameters (``describe_generators()``); unknown names are an error.

    Raises:
        SpecError: unknown kind or parameter, bad value, count or seed.
        RuntimeError: no feasible world in ``MAX_ATTEMPTS`` draws for some index.
    """
    if kind not in GENERATORS:
        raise SpecError(f"unknown generator {kind!r} (known: {', '.join(GENERATORS)})")
    return GENERATORS[kind](count, seed=seed, validate=validate, **params)


def describe_generators() -> str:
    """Text listing the spec syntax, every kind and its parameters with their defaults."""
    lines = [
        "World generator specs: KIND:COUNT[:KEY=VALUE[,KEY=VALUE...]] (pairs separated by ',' or ':'),",
        "e.g. random:4096:seed=0 or gaps:100:seed=2,style=thin. seed: non-negative int (default 0).",
    ]
    for g in GENERATORS.values():
        lines.append(f"{g.name}: {g.doc}.")
        lines += [f"    {p.describe()}" for p in g.params]
    return "\n".join(lines)


_SEPARATORS = re.compile(r"[,:]")


def parse_spec(text: str) -> tuple[str, int, dict]:
    """Read ``KIND:COUNT[:KEY=VALUE[,KEY=VALUE...]]`` (pairs separated by ``,`` or ``:``).

    Returns:
        (kind, count, params), params holding ``seed`` (default 0) and the converted, checked
        parameters given, so that ``generate(kind, count, **params)`` draws the suite.

    Raises:
        SpecError: one line, ``bad world spec '<text>': <problem>``.
    """
    if not isinstance(text, str):
        raise SpecError(f"bad world spec {text!r}: expected a string, got {type(text).__name__}")

    def fail(problem: str) -> SpecError:
        return SpecError(f"bad world spec {text!r}: {problem}")

    parts = text.strip().split(":", 2)
    kind = parts[0].strip()
    if kind not in GENERATORS:
        return_hint = f"known: {', '.join(GENERATORS)}"
        raise fail(f"unknown generator {kind!r} ({return_hint}); syntax KIND:COUNT[:KEY=VALUE,...]")
    gen = GENERATORS[kind]
    if len(parts) < 2 or not parts[1].strip():
        raise fail("missing COUNT (syntax KIND:COUNT[:KEY=VALUE,...])")
    count_text = parts[1].strip()
    if not re.fullmatch(r"\+?\d+", count_text) or int(count_text) < 1:
        raise fail(f"count {count_text!r} is not a positive int")
    if int(count_text) > MAX_COUNT:
        raise fail(f"count {count_text} is above {MAX_COUNT:,} (split the suite into several specs)")
    params: dict[str, Any] = {"seed": 0}
    given: set[str] = set()
    by_name = {p.name: p for p in gen.params}
    for item in _SEPARATORS.split(parts[2]) if len(parts) > 2 else []:
        item = item.strip()
        if not item:
            raise fail("empty KEY=VALUE pair")
        key, eq, value = item.partition("=")
        key, value = key.strip(), value.strip()
        if not eq or not key or not value:
            raise fail(f"{item!r} is not KEY=VALUE")
        if key in given:
            raise fail(f"parameter {key!r} given twice")
        given.add(key)
        if key == "seed":
            if not re.fullmatch(r"\+?\d+", value):
                raise fail(f"seed {value!r} is not a non-negative int")
            params["seed"] = int(value)
        elif key not in by_name:
            raise fail(f"unknown parameter {key!r} for {kind} (known: seed, {', '.join(by_name)})")
        else:
            try:
                params[key] = by_name[key].convert(value)
            except ValueError as err:
                raise fail(str(err)) from None
    try:
        gen.resolve({k: v for k, v in params.items() if k != "seed"})
    except SpecError as err:
        raise fail(str(err).split(": ", 1)[1]) from None
    return kind, int(count_text), params


def worlds_from_spec(text: str, *, validate: bool = True) -> list[WorldSpec]:
    """The worlds a spec string names: ``generate(kind, count, **params)`` from ``parse_spec(text)``.

    Raises:
        SpecError: a bad spec.
        RuntimeError: the generator found no feasible world for some index.
    """
    kind, count, params = parse_spec(text)
    return generate(kind, count, validate=validate, **params)
