"""The compiled kernel path: the scalar twins themselves, compiled with numba.

``Sandbox(kernels="compiled")`` runs the very functions ``kernels="scalar"`` runs --
the plain-loop twins written beside each numpy kernel -- compiled with
``numba.njit(cache=True)`` and no ``fastmath``, so the reference and the fast path
are one code and agree bit for bit (IEEE +, -, *, /, sqrt and floor are exact in
both; nothing is reassociated or fused).

A module marks a batch twin with :func:`twin` (which changes nothing: the function
stays plain Python and numba is not imported).  :func:`compiled` returns its compiled
version: the function and every plain Python function it calls from our package
(found through the names its code reads, recursively) are rebuilt over one shared
table of globals in which those functions are replaced by their compiled versions,
so no twin needs a second, numba-specific copy.

numba caches machine code per source file and does not notice when a function in
*another* file changes, nor when a global array it froze as a constant does.  The
cache therefore lives in a directory named by a fingerprint of everything the
compiled twins read (their code, and the values of the constants they use), so an
edit anywhere in their closure compiles afresh and a stale cache is never loaded.

**Both cores.**  A twin marked with :func:`parallel_twin` is a per-pixel loop that
reads shared state and writes only its own pixel's entries (the integrator, the ray
walk): its loop head is ``for i in prange(n)``.  In plain Python (and so on the scalar
path) :data:`prange` *is* ``range``; the compiled build swaps in ``numba.prange`` and
compiles that twin twice: as is (where ``numba.prange`` is ``range``), and with
``parallel=True``.  :func:`compiled_for` picks the parallel build only for at least
:data:`PARALLEL_MIN_ROWS` rows: waking the thread pool costs more than a small loop
(measured: on a loaded machine it made the 10k-pixel rain 70× slower), and the
two builds give the same result.  Each iteration writes entries no other
iteration reads or writes, and nothing is reduced across iterations, so the result is
the same bit for bit whatever the thread count (``numba.set_num_threads``) or the
way numba splits the range.  The phases that write shared state (respond, deposit,
settle) stay plain loops in a fixed order.

**Leaves.**  numba compiles each of our functions on its own and LLVM rarely inlines
one into its caller; a call that passes arrays then increments and decrements each
array's reference count, an atomic operation, on entry and exit.  A helper called once
per pixel (the ray walk, the in-solid test, the integrator's pixel) paid more for those
counts than for its work: 26 ns of a 27 ns call (measured on the unburial scan: 1.09 ms
for 41,637 pixels, 0.06 ms without the counts).  A helper marked with :func:`leaf` --
one that only reads and writes elements of the arrays it is given, and neither
allocates, keeps nor returns an array -- is compiled without reference counting
(numba's ``_nrt=False``): the same machine arithmetic, none of the counts.  numba
refuses to compile a leaf that allocates; :func:`leaf_signatures` lets a test check
that no leaf returns an array.

numba is optional (the ``fast`` extra): :func:`available` says whether it imports,
and ``kernels="auto"`` (the Sandbox default) picks ``"compiled"`` only then.
"""

from __future__ import annotations

import hashlib
import importlib.util
import marshal
import os
import sys
import tempfile
import types
from pathlib import Path
from typing import Any, TypeGuard, TypeVar
from collections.abc import Callable

F = TypeVar("F", bound=Callable[..., Any])

_PACKAGE = "pixel_terrain."
_TWINS: list[Callable[..., Any]] = []
_PARALLEL: set[Callable[..., Any]] = set()
_LEAVES: set[Callable[..., Any]] = set()
_COMPILED_PARALLEL: dict[Callable[..., Any], Callable[..., Any]] = {}
_CACHE_DIRS: dict[Callable[..., Any], Path] = {}  # where each twin's machine code is cached
PARALLEL_MIN_ROWS = 200_000
"""Rows from which :func:`compiled_for` runs a parallel twin on every core."""
_COMPILED: dict[Callable[..., Any], Callable[..., Any]] = {}
_available: bool | None = None


def twin(fn: F) -> F:
    """Mark ``fn`` as a batch scalar twin the compiled path runs; returns ``fn`` unchanged.

    A twin must be numba-compatible as written: loops over numpy arrays and Python
    ints, floats and bools, tuples of them, and calls to other such functions.
    """
    _TWINS.append(fn)
    return fn


prange = range
"""The loop head of a :func:`parallel_twin`: ``range`` in plain Python, ``numba.prange`` compiled."""


def parallel_twin(fn: F) -> F:
    """Mark ``fn`` as a :func:`twin` whose ``prange`` loop may run on every core when compiled.

    Only for a loop whose iteration ``i`` writes nothing but entries ``i`` of its output
    columns and reads nothing another iteration writes (no reductions): then the thread
    count cannot change the result.  Returns ``fn`` unchanged.
    """
    _PARALLEL.add(fn)
    return twin(fn)


def leaf(fn: F) -> F:
    """Mark ``fn`` as a leaf helper of the twins: compiled without reference counting (see
    "Leaves" in the module docstring).  Only for a function that reads and writes
    elements of the arrays it is passed and neither allocates, keeps nor returns an
    array (it may call other leaves and plain scalar functions).  Returns ``fn`` unchanged."""
    _LEAVES.add(fn)
    return fn


def is_leaf(fn: Callable[..., Any]) -> bool:
    """Whether ``fn`` was marked with :func:`leaf`."""
    return fn in _LEAVES


def leaf_signatures() -> dict[Callable[..., Any], list[Any]]:
    """Each compiled leaf's numba signatures so far (``(argument types, return type)``)."""
    return {fn: [(sig.args, sig.return_type) for sig in _COMPILED[fn].nopython_signatures]  # type: ignore[attr-defined]
            for fn in _LEAVES if fn in _COMPILED}


def is_parallel(fn: Callable[..., Any]) -> bool:
    """Whether ``fn`` was marked with :func:`parallel_twin`."""
    return fn in _PARALLEL


def twins() -> tuple[Callable[..., Any], ...]:
    """Every function marked with :func:`twin` so far (in import order)."""
    return tuple(_TWINS)


def available() -> bool:
    """Whether numba can be imported (the ``fast`` extra is installed)."""
    global _available
    if _available is None:
        try:
            _available = importlib.util.find_spec("numba") is not None
        except (ImportError, ValueError):
            _available = False
    return _available


def compiled(fn: Callable[..., Any]) -> Callable[..., Any]:
    """The numba-compiled version of the twin ``fn`` (built on first use, then cached)."""
    found = _COMPILED.get(fn)
    if found is None:
        _build([fn, *[t for t in _TWINS if t not in _COMPILED]])
        found = _COMPILED[fn]
    return found


def compiled_for(fn: Callable[..., Any], rows: int) -> Callable[..., Any]:
    """:func:`compiled` ``fn``, or its ``parallel=True`` build when ``fn`` is a
    :func:`parallel_twin` and ``rows >= PARALLEL_MIN_ROWS`` (the same result either way)."""
    if rows < PARALLEL_MIN_ROWS or fn not in _PARALLEL:
        return compiled(fn)
    found = _COMPILED_PARALLEL.get(fn)
    if found is None:
        serial = compiled(fn)  # builds the module's shared globals table (and the callees)
        import numba
        from numba.core import config

        if "NUMBA_THREADING_LAYER" not in os.environ:
            # numba's pool of plain threads: on a machine busier than its cores, the
            # OpenMP layer's waiting cost 32 ms per parallel call, this one 0.2 ms.
            config.THREADING_LAYER = "workqueue"  # type: ignore[attr-defined]
        table = serial.py_func.__globals__  # type: ignore[attr-defined]  # a numba dispatcher, typed as a Callable
        copy = types.FunctionType(fn.__code__, table, fn.__name__, fn.__defaults__, None)
        copy.__qualname__ = fn.__qualname__
        copy.__module__ = fn.__module__
        copy.__doc__ = fn.__doc__
        previous = config.CACHE_DIR  # type: ignore[attr-defined]
        # Its own cache directory: numba's cache index does not tell the two builds apart.
        config.CACHE_DIR = str(_CACHE_DIRS[fn] / "parallel")  # type: ignore[attr-defined]
        try:
            found = numba.njit(cache=True, parallel=True)(copy)
        finally:
            config.CACHE_DIR = previous  # type: ignore[attr-defined]
        _COMPILED_PARALLEL[fn] = found
    return found


# ------------------------------------------------------------------ building
def _is_ours(value: object) -> TypeGuard[types.FunctionType]:
    return isinstance(value, types.FunctionType) and value.__module__.startswith(_PACKAGE) \
        and value.__closure__ is None


def _names(code: types.CodeType) -> set[str]:
    names = set(code.co_names)
    for const in code.co_consts:
        if isinstance(const, types.CodeType):
            names |= _names(const)
    return names


def _closure(roots: list[Callable[..., Any]]) -> list[types.FunctionType]:
    """``roots`` and every function of ours they call, transitively (in discovery order)."""
    seen: dict[types.FunctionType, None] = {}
    pending = list(roots)
    while pending:
        fn = pending.pop()
        if fn in seen:
            continue
        seen[fn] = None  # type: ignore[index]
        for name in sorted(_names(fn.__code__)):
            value = fn.__globals__.get(name)
            if _is_ours(value):
                pending.append(value)
    return list(seen)


def _fingerprint(functions: list[types.FunctionType]) -> str:
    """A digest of what the compiled code depends on: code, constants it reads, numba."""
    import numba
    import numpy as np

    digest = hashlib.blake2b(digest_size=12)
    digest.update(f"{numba.__version__} {np.__version__} {sys.version}".encode())
    for fn in sorted(functions, key=lambda f: (f.__module__, f.__qualname__)):
        digest.update(f"{fn.__module__}.{fn.__qualname__}".encode())
        digest.update(marshal.dumps(fn.__code__))
        digest.update(repr(fn.__defaults__).encode())
        # Every build here is serial (parallel builds are cached in a subdirectory):
        # a cache from when a parallel twin was built parallel in place must not load.
        digest.update(b"serial builds; parallel ones under parallel/")
        if fn in _LEAVES:
            digest.update(b"leaf: no reference counting")
        for name in sorted(_names(fn.__code__)):
            value = fn.__globals__.get(name)
            if isinstance(value, np.ndarray):
                digest.update(name.encode() + value.tobytes() + str(value.dtype).encode())
            elif isinstance(value, (int, float, bool, str, tuple, bytes, type(None))):
                digest.update(f"{name}={value!r}".encode())
    return digest.hexdigest()


def cache_root() -> Path:
    """Where compiled machine code is cached: ``$PIXEL_TERRAIN_CACHE`` if set, else
    ``__pycache__/numba`` beside this module when writable, else a per-user cache."""
    explicit = os.environ.get("PIXEL_TERRAIN_CACHE")
    if explicit:
        return Path(explicit)
    beside = Path(__file__).resolve().parent / "__pycache__"
    try:
        beside.mkdir(exist_ok=True)
        if os.access(beside, os.W_OK):
            return beside / "numba"
    except OSError:
        pass
    base = os.environ.get("XDG_CACHE_HOME") or (Path.home() / ".cache")
    try:
        return Path(base) / "pixel-terrain" / "numba"
    except RuntimeError:  # no home directory
        return Path(tempfile.gettempdir()) / "pixel-terrain-numba"


def _leaves_supported() -> bool:
    """Whether this numba takes the ``_nrt`` option leaves are compiled with (a private
    one: without it a leaf is compiled as any other twin, counts and all)."""
    from numba.core import cpu

    return hasattr(cpu.CPUTargetOptions, "_nrt")


def _build(roots: list[Callable[..., Any]]) -> None:
    if not available():
        raise RuntimeError("the compiled kernels need numba: install the 'fast' extra")
    import numba
    from numba.core import config

    closure = _closure(roots)
    # The fingerprint covers functions compiled earlier too: their code is linked in.
    directory = cache_root() / _fingerprint(closure)
    functions = [fn for fn in closure if fn not in _COMPILED]
    rebuilt: dict[Callable[..., Any], Callable[..., Any]] = {}
    tables: dict[int, dict[str, Any]] = {}
    # numba's config module makes its settings at import time (from the environment),
    # so mypy sees no CACHE_DIR attribute.
    previous = config.CACHE_DIR  # type: ignore[attr-defined]
    config.CACHE_DIR = str(directory)  # type: ignore[attr-defined]  # read when each dispatcher sets up its cache
    try:
        for fn in functions:
            # One globals table per module, shared by its rebuilt functions; the
            # function objects in it are swapped for compiled ones below.
            table = tables.setdefault(id(fn.__globals__), dict(fn.__globals__))
            if "prange" in table:
                table["prange"] = numba.prange  # range itself in a function compiled without parallel
            copy = types.FunctionType(fn.__code__, table, fn.__name__, fn.__defaults__, None)
            copy.__qualname__ = fn.__qualname__
            copy.__module__ = fn.__module__
            copy.__doc__ = fn.__doc__
            options: dict[str, Any] = {"cache": True}
            if fn in _LEAVES and _leaves_supported():
                options["_nrt"] = False  # no reference counts (see "Leaves"): numba's private option
            rebuilt[fn] = numba.njit(**options)(copy)
            _CACHE_DIRS[fn] = directory
    finally:
        config.CACHE_DIR = previous  # type: ignore[attr-defined]
    known: dict[Callable[..., Any], Callable[..., Any]] = {**_COMPILED, **rebuilt}
    for table in tables.values():
        for name, value in table.items():
            if isinstance(value, types.FunctionType) and value in known:
                table[name] = known[value]
    _COMPILED.update(rebuilt)
