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
import weakref
from dataclasses import dataclass
from typing import Any, Protocol, Self, SupportsIndex
from collections.abc import Callable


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
    """A codec from two functions, and optionally a third: ``check_fn(value)`` raises
    ``ValueError`` for a value the systems cannot run with (``Sandbox.set_resource`` asks)."""

    encode_fn: Callable[[Any], Any]
    decode_fn: Callable[[Any], Any]
    check_fn: Callable[[Any], None] | None = None

    def encode(self, value: Any) -> Any:
        return self.encode_fn(value)

    def decode(self, data: Any) -> Any:
        return self.decode_fn(data)

    def check(self, value: Any) -> None:
        if self.check_fn is not None:
            self.check_fn(value)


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
    transient: bool = False  # a cache: neither saved nor hashed, and not copied by the undo

    def encoded(self) -> Any:
        try:
            return self.codec.encode(self.value)
        except ValueError as error:
            raise ValueError(f"resource {self.name!r}: {error}") from None

    def digest_bytes(self) -> bytes:
        return json.dumps(self.encoded(), sort_keys=True, separators=(",", ":"), allow_nan=False).encode()


def check_resource_name(name: object, argument: str = "name") -> str:
    """``name`` if it is a non-empty identifier-like string, else ``ValueError`` naming ``argument``."""
    if not isinstance(name, str) or not name or not name.replace("_", "").replace(".", "").isalnum():
        raise ValueError(f"{argument} must be a non-empty identifier-like string (letters, digits, _ and .), "
                         f"got {name!r}")
    return name


class _LogSnapshot:
    """What an :class:`AppendLog` must go back to: its length, and its items if something
    other than an append changed it since."""

    __slots__ = ("length", "items", "__weakref__")

    def __init__(self, length: int) -> None:
        self.length = length
        self.items: list[Any] | None = None


_SHORT_LOG = 32  # items up to which a snapshot is a copy


class AppendLog(list[Any]):
    """A list resource that systems append to (a history: hits, bounces...), whose undo
    snapshot costs the same however long it grows.

    A step's undo (and an atomic ``use``) remembers only the length: undoing drops what
    was appended since.  Anything else that changes the list (assigning or deleting
    items, inserting, popping, sorting, clearing) first copies what a live snapshot
    needs, so the undo stays exact whatever a system does to it.  Otherwise a list.
    """

    def __init__(self, *args: Any) -> None:
        super().__init__(*args)
        self._snapshots: list[weakref.ref[_LogSnapshot]] = []

    def snapshot(self) -> _LogSnapshot | list[Any]:
        if len(self) <= _SHORT_LOG:
            return list(self)  # a short log is copied: cheaper than keeping track
        snapshots = self._snapshots
        if len(snapshots) > 8:  # drop the snapshots nobody holds any more
            self._snapshots = snapshots = [ref for ref in snapshots if ref() is not None]
        taken = _LogSnapshot(len(self))
        snapshots.append(weakref.ref(taken))
        return taken

    def restore_snapshot(self, taken: _LogSnapshot | list[Any]) -> None:
        if isinstance(taken, list):
            list.__setitem__(self, slice(None), taken)
        elif taken.items is not None:
            list.__setitem__(self, slice(None), taken.items)
        else:
            list.__delitem__(self, slice(taken.length, None))

    def _before_change(self) -> None:
        for ref in self._snapshots:
            taken = ref()
            if taken is not None and taken.items is None:
                # Only appends happened since it was taken: its items are the first ones.
                taken.items = list.__getitem__(self, slice(0, taken.length))

    # Every list method that changes items other than by appending copies first.
    def __setitem__(self, index: Any, value: Any) -> None:
        self._before_change()
        list.__setitem__(self, index, value)

    def __delitem__(self, index: Any) -> None:
        self._before_change()
        list.__delitem__(self, index)

    def __imul__(self, times: SupportsIndex) -> Self:
        self._before_change()
        return list.__imul__(self, times)

    def insert(self, index: Any, value: Any) -> None:
        self._before_change()
        list.insert(self, index, value)

    def pop(self, index: Any = -1) -> Any:
        self._before_change()
        return list.pop(self, index)

    def remove(self, value: Any) -> None:
        self._before_change()
        list.remove(self, value)

    def clear(self) -> None:
        self._before_change()
        list.clear(self)

    def sort(self, *args: Any, **kwargs: Any) -> None:
        self._before_change()
        list.sort(self, *args, **kwargs)

    def reverse(self) -> None:
        self._before_change()
        list.reverse(self)

    def __reduce__(self) -> Any:  # copies and pickles are plain lists of the items
        return (AppendLog, (list(self),))
