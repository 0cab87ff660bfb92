"""Resources: named state that plugins register on a Sandbox.

esper has entities and components but no resources, so the Sandbox keeps them: a
plugin calls ``sandbox.add_resource(name, value, saved=..., hashed=..., codec=...)``
and reads it back with ``sandbox.resource(name)``.  Saving, loading and
``state_hash`` iterate the registered resources (in name order) -- nothing in
``engine/persist.py`` knows any plugin's state.

A resource that is ``saved`` or ``hashed`` needs a :class:`Codec`: ``encode(value)``
gives plain JSON data (dicts with string keys, lists, strings, finite numbers,
booleans, ``None``), ``decode(data)`` rebuilds the value and raises ``ValueError``
on data it cannot accept (a corrupt save is refused, never half loaded).  The
default codec, :data:`PLAIN`, stores JSON-like values as they are (tuples come back
as lists).  The hash digests the encoded form, so a value and its decoded copy hash
the same.
"""

from __future__ import annotations

import json
import math
from dataclasses import dataclass
from typing import Any, Callable, Protocol


class Codec(Protocol):
    """How a resource becomes JSON data and back."""

    def encode(self, value: Any) -> Any: ...

    def decode(self, data: Any) -> Any: ...


def plain_data(value: Any, where: str = "value") -> Any:
    """``value`` as plain JSON data (tuples become lists); ``ValueError`` naming what is not."""
    if value is None or isinstance(value, (bool, str)):
        return value
    if isinstance(value, int):
        return int(value)
    if isinstance(value, float):
        if not math.isfinite(value):
            raise ValueError(f"{where} must be finite, got {value!r}")
        return value
    if isinstance(value, (list, tuple)):
        return [plain_data(v, f"{where}[{i}]") for i, v in enumerate(value)]
    if isinstance(value, dict):
        out = {}
        for key, v in value.items():
            if not isinstance(key, str):
                raise ValueError(f"{where} keys must be strings, got {key!r}")
            out[key] = plain_data(v, f"{where}[{key!r}]")
        return out
    try:  # numpy scalars
        import numpy as np
        if isinstance(value, np.integer):
            return int(value)
        if isinstance(value, np.floating):
            return plain_data(float(value), where)
        if isinstance(value, np.bool_):
            return bool(value)
    except ImportError:  # pragma: no cover
        pass
    raise ValueError(f"{where} is not plain data (JSON): {type(value).__name__}")


@dataclass(frozen=True, slots=True)
class FunctionCodec:
    """A codec from two functions."""

    encode_fn: Callable[[Any], Any]
    decode_fn: Callable[[Any], Any]

    def encode(self, value: Any) -> Any:
        return self.encode_fn(value)

    def decode(self, data: Any) -> Any:
        return self.decode_fn(data)


class _Plain:
    def encode(self, value: Any) -> Any:
        return plain_data(value)

    def decode(self, data: Any) -> Any:
        return plain_data(data)


PLAIN: Codec = _Plain()


@dataclass(slots=True)
class Resource:
    """One registered resource."""

    name: str
    value: Any
    saved: bool
    hashed: bool
    codec: Codec

    def encoded(self) -> Any:
        try:
            return self.codec.encode(self.value)
        except ValueError as error:
            raise ValueError(f"resource {self.name!r}: {error}") from None

    def digest_bytes(self) -> bytes:
        return json.dumps(self.encoded(), sort_keys=True, separators=(",", ":"), allow_nan=False).encode()


def check_resource_name(name: object) -> str:
    if not isinstance(name, str) or not name or not name.replace("_", "").replace(".", "").isalnum():
        raise ValueError(f"name must be a non-empty identifier-like string (letters, digits, _ and .), "
                         f"got {name!r}")
    return name
