"""The material table: what each terrain material id means.

A material id is a ``uint8`` stored per terrain cell (0 is air) and per moving
pixel.  The table owns, for every id, its name, its colour palette (packed
``uint32`` in B,G,R,A byte order, the layout of a pygame alpha surface) and the
three numbers the physics reads:

* ``stickiness`` -- a moving pixel of this material slower than this (px/s)
  sticks where it hits; faster ones bounce;
* ``bounciness`` -- the factor (0..1) a bounce scales the reflected velocity by;
* ``strength`` -- the blast intensity (0..1) the material withstands: a blast of
  radius ``r`` carves it within ``r √(1 - strength)`` (``engine.kernels.carve``);
  0 carves the whole blast, 1.0 is indestructible.

``stickiness`` may be ``math.inf`` (a pixel that sticks at any speed, like glue).
Two optional *surface* numbers say how a static pixel of the material treats the
pixels that hit it; when set they replace, for that hit, the moving pixel's own:

* ``surface_stickiness`` -- a pixel that hits this material sticks when slower than
  this (px/s, ``>= 0``, may be ``math.inf``: everything sticks to glue);
* ``surface_bounciness`` -- the factor (0..1) a bounce off this material scales the
  reflected velocity by.

One optional number makes a material *loose* (it settles, see ``engine.kernels.settle``):

* ``repose`` -- its angle of repose in degrees; deposited pixels of it topple until
  no slope is steeper.  The grid holds only some slopes, so it is quantised:
  ``tan(repose) >= 1`` allows ``drop = round(tan)`` cells of step per column (45°,
  63°, 72°...), a shallower one one cell per ``reach = round(1/tan)`` columns (27°,
  18°, 14°... down to 7.1° for a liquid such as ``systems.materials.water``, which
  then spreads up to ``reach`` = 8 cells sideways per settle pass).  Both are at most
  ``MAX_REPOSE_STEPS`` (8) cells, so ``MIN_REPOSE`` (6.71°) < repose < ``MAX_REPOSE``
  (83.29°); any other angle is refused with a ``ValueError``, never clamped.
  ``None`` (metal) never moves.  Crushed rock is gravel: rock's rubble rests at
  40°, which the grid holds as 45°.

One number says how much load the material carries (``engine.kernels.support``):

* ``bearing`` -- the cells of terrain above a section that one cell of it carries
  (the tallest column of itself it holds up, in px): after a blast, a piece of
  terrain whose cells outnumber the summed bearing of the cells under it falls.
  An int in ``1 .. MAX_BEARING``, or ``None``: unlimited -- an anchor that holds
  anything joined to it (metal).  Dirt 400, sand 200, rock 1000: an intact 300-px rock
  tower stands, one shot through at its foot falls; an island cut free always falls.

``None`` (the default) means "no surface rule".  Which of a hit's candidates decides
(a per-cell override, the surface rule, the moving pixel's own number) is a physics
rule, stated once in :mod:`engine.physics`.

The physics reads the numbers as columns (``stickiness_column`` ...) indexed by
material id, so a lookup for many pixels is one fancy index; the surface columns
hold NaN where a material sets no surface rule.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from collections.abc import Iterable, Iterator

import numpy as np

from pixel_terrain.engine.ecs.transaction import interrupts_held
from pixel_terrain.engine.limits import as_real

AIR = 0
DIRT = 1
SAND = 2
ROCK = 3
METAL = 4

MAX_MATERIALS = 256
#: The largest finite ``bearing`` (cells of load per cell).
MAX_BEARING = 1 << 30
#: The ``bearing_column`` entry of a material with unlimited bearing (``bearing=None``).
UNLIMITED_BEARING = -1
#: Drop and reach are at most this many cells: a settling cell looks this far beside
#: and below it, so a change wakes the chunks this far away (``terrain.SETTLE_MARGIN``).
MAX_REPOSE_STEPS = 8
#: The repose angles (degrees, exclusive) whose quantised slope fits MAX_REPOSE_STEPS:
#: ``round(1/tan) <= 8`` below 45°, ``round(tan) <= 8`` above (6.71° .. 83.29°).  The grid
#: cannot hold a slope outside them, so such a repose is refused, never clamped.
MIN_REPOSE = math.degrees(math.atan(1.0 / (MAX_REPOSE_STEPS + 0.5)))
MAX_REPOSE = math.degrees(math.atan(MAX_REPOSE_STEPS + 0.5))


def pack_bgra(r: int, g: int, b: int, a: int = 255) -> int:
    """Pack an RGBA colour into the uint32 whose little-endian bytes are B,G,R,A."""
    for name, value in (("r", r), ("g", g), ("b", b), ("a", a)):
        if not (isinstance(value, (int, np.integer)) and 0 <= int(value) <= 255):
            raise ValueError(f"{name} must be an int in 0..255, got {value!r}")
    return int(b) | (int(g) << 8) | (int(r) << 16) | (int(a) << 24)


def unpack_bgra(colour: int) -> tuple[int, int, int, int]:
    """Inverse of :func:`pack_bgra`: (r, g, b, a)."""
    colour = int(colour)
    return (colour >> 16) & 255, (colour >> 8) & 255, colour & 255, (colour >> 24) & 255


@dataclass(frozen=True, slots=True)
class Material:
    """One row of the material table."""

    id: int
    name: str
    palette: tuple[int, ...]  # packed B,G,R,A colours; a pixel picks one at random
    stickiness: float = 1500.0
    bounciness: float = 0.85
    strength: float = 0.0
    surface_stickiness: float | None = None  # how a static pixel of it treats hits; None = no rule
    surface_bounciness: float | None = None
    repose: float | None = None  # angle of repose in degrees; None = never settles
    bearing: int | None = 1000  # cells of load one cell carries; None = unlimited (an anchor)

    def __post_init__(self) -> None:
        if not (isinstance(self.id, int) and 0 <= self.id < MAX_MATERIALS):
            raise ValueError(f"id must be an int in 0..{MAX_MATERIALS - 1}, got {self.id!r}")
        if not isinstance(self.name, str) or not self.name:
            raise ValueError(f"name must be a non-empty string, got {self.name!r}")
        if not isinstance(self.palette, (tuple, list)):
            raise ValueError(f"palette of material {self.name!r} must be a tuple of packed colours, "
                             f"got {self.palette!r}")
        object.__setattr__(self, "palette", tuple(self.palette))
        if self.id != AIR and not self.palette:
            raise ValueError(f"palette of material {self.name!r} must hold at least one colour")
        for colour in self.palette:
            if not (isinstance(colour, int) and 0 <= colour < 2**32):
                raise ValueError(f"palette colours must be packed uint32 ints, got {colour!r}")
        if not (_is_number(self.stickiness) and self.stickiness >= 0):
            raise ValueError(f"stickiness must be a speed >= 0 px/s (math.inf: sticks at any speed), "
                             f"got {self.stickiness!r}")
        if not (_is_number(self.bounciness) and 0.0 <= self.bounciness <= 1.0):
            raise ValueError(f"bounciness must be in 0..1, got {self.bounciness!r}")
        if not (_is_number(self.strength) and 0.0 <= self.strength <= 1.0):
            raise ValueError(f"strength must be in 0..1, got {self.strength!r}")
        if self.surface_stickiness is not None \
                and not (_is_number(self.surface_stickiness) and self.surface_stickiness >= 0):
            raise ValueError(f"surface_stickiness must be None or a speed >= 0 px/s (math.inf: "
                             f"everything sticks), got {self.surface_stickiness!r}")
        if self.surface_bounciness is not None \
                and not (_is_number(self.surface_bounciness) and 0.0 <= self.surface_bounciness <= 1.0):
            raise ValueError(f"surface_bounciness must be None or in 0..1, got {self.surface_bounciness!r}")
        if self.repose is not None and not (_is_number(self.repose) and MIN_REPOSE < self.repose < MAX_REPOSE):
            raise ValueError(f"repose must be None (never settles) or an angle in degrees the grid can hold, "
                             f"{MIN_REPOSE:.3f} < repose < {MAX_REPOSE:.3f} (one cell of step per at most "
                             f"{MAX_REPOSE_STEPS} columns, or at most {MAX_REPOSE_STEPS} cells per column), "
                             f"got {self.repose!r}")
        if self.bearing is not None and not (isinstance(self.bearing, int)
                                             and not isinstance(self.bearing, bool)
                                             and 1 <= self.bearing <= MAX_BEARING):
            raise ValueError(f"bearing must be None (unlimited: an anchor) or an int load in cells per cell, "
                             f"1 <= bearing <= {MAX_BEARING}, got {self.bearing!r}")

    @property
    def repose_steps(self) -> tuple[int, int]:
        """``(drop, reach)`` of the quantised repose slope (``(0, 0)``: never settles)."""
        if self.repose is None:
            return 0, 0
        slope = math.tan(math.radians(self.repose))
        # The range check in __post_init__ keeps both within 1..MAX_REPOSE_STEPS.
        if slope >= 1.0:
            return max(1, round(slope)), 1
        return 1, max(1, round(1.0 / slope))


def _is_number(value: object) -> bool:
    """A real number that is not NaN (infinities pass; range checks follow)."""
    return not math.isnan(as_real(value))  # (an int beyond float range is no number here)


def _default_materials() -> list[Material]:
    # Stickiness and bounce follow the seed demo (sprayed pixels stick below
    # 1500 px/s, bounces keep 85 %); strengths make rock tougher than dirt and
    # metal indestructible, as Step 8 of the seed suggests.  Deposited sand and dirt
    # settle (sand to 30°, which the grid holds as 27°: a step per two columns; dirt
    # to 45°); crushed rock is gravel (40°, held as 45°); metal stays where it lands.
    # Bearing: an intact 300-px rock tower stands, one whose foot is shot through falls.
    return [
        Material(AIR, "air", (), stickiness=0.0, bounciness=0.0, strength=0.0),
        Material(DIRT, "dirt", (pack_bgra(122, 84, 48), pack_bgra(110, 74, 40), pack_bgra(134, 94, 56),
                                pack_bgra(101, 68, 37)), stickiness=1500.0, bounciness=0.85, strength=0.0,
                 repose=45.0, bearing=1000),
        Material(SAND, "sand", (pack_bgra(222, 196, 128), pack_bgra(210, 182, 112), pack_bgra(232, 208, 144)),
                 stickiness=2000.0, bounciness=0.5, strength=0.0, repose=30.0,
                 bearing=500),
        Material(ROCK, "rock", (pack_bgra(120, 120, 124), pack_bgra(104, 104, 110), pack_bgra(136, 134, 138)),
                 stickiness=1000.0, bounciness=0.85, strength=0.6, repose=40.0, bearing=2000),
        Material(METAL, "metal", (pack_bgra(150, 164, 180), pack_bgra(170, 184, 198)),
                 stickiness=400.0, bounciness=0.9, strength=1.0, bearing=None),
    ]


class MaterialTable:
    """Materials by id and by name, with the physics numbers as numpy columns."""

    def __init__(self, materials: Iterable[Material] | None = None) -> None:
        self._by_id: dict[int, Material] = {}
        self._by_name: dict[str, Material] = {}
        self.stickiness_column = np.zeros(MAX_MATERIALS, dtype=np.float64)
        self.bounciness_column = np.zeros(MAX_MATERIALS, dtype=np.float64)
        self.strength_column = np.zeros(MAX_MATERIALS, dtype=np.float64)
        # NaN = the material sets no surface rule (the moving pixel's own number decides).
        self.surface_stickiness_column = np.full(MAX_MATERIALS, np.nan, dtype=np.float64)
        self.surface_bounciness_column = np.full(MAX_MATERIALS, np.nan, dtype=np.float64)
        # The quantised repose slope (0 = never settles), read by engine.kernels.settle.
        self.repose_drop_column = np.zeros(MAX_MATERIALS, dtype=np.int64)
        self.repose_reach_column = np.zeros(MAX_MATERIALS, dtype=np.int64)
        # The load a cell carries (UNLIMITED_BEARING: an anchor), read by engine.kernels.support.
        self.bearing_column = np.full(MAX_MATERIALS, UNLIMITED_BEARING, dtype=np.int64)
        for material in _default_materials() if materials is None else materials:
            self.register(material)
        if AIR not in self._by_id:
            self.register(_default_materials()[0])

    def register(self, material: Material) -> Material:
        """Add ``material`` under its own id; registering the same material again is fine.

        An id or a name already held by a *different* material is a ``ValueError``:
        never a silent replacement.  Plugins use :meth:`add`, which assigns the id.
        """
        clash = self._by_name.get(material.name)
        if clash is not None and clash != material:
            raise ValueError(f"material name {material.name!r} is already registered (id {clash.id}) "
                             f"with other properties")
        old = self._by_id.get(material.id)
        if old is not None and old != material:
            raise ValueError(f"material id {material.id} is already {old.name!r}; cannot register "
                             f"{material.name!r} there")
        self._store(material)
        return material

    def add(self, name: str, palette: tuple[int, ...], **properties: float | None) -> Material:
        """Register a new material, assigning it the lowest free id; returns it.

        The same material (name and properties) added again returns the existing row;
        a name already used with other properties is a ``ValueError``.
        """
        if not isinstance(name, str) or not name:
            raise ValueError(f"name must be a non-empty string, got {name!r}")
        if not isinstance(palette, (tuple, list)):
            raise ValueError(f"palette of material {name!r} must be a tuple of packed colours, got {palette!r}")
        existing = self._by_name.get(name)
        if existing is not None:
            candidate = Material(existing.id, name, tuple(palette), **properties)  # type: ignore[arg-type]
            if candidate != existing:
                raise ValueError(f"material name {name!r} is already registered (id {existing.id}) "
                                 f"with other properties")
            return existing
        free = next((i for i in range(1, MAX_MATERIALS) if i not in self._by_id), None)
        if free is None:
            raise ValueError(f"the material table is full ({MAX_MATERIALS} ids)")
        return self.register(Material(free, name, tuple(palette), **properties))  # type: ignore[arg-type]

    def snapshot(self) -> tuple[Material, ...]:
        """The rows, for :meth:`restore` (a plugin that fails is rolled back with it)."""
        return tuple(self)

    def restore(self, rows: tuple[Material, ...]) -> None:
        """Go back to exactly ``rows`` (from :meth:`snapshot`)."""
        for material in list(self._by_id.values()):
            if material not in rows:
                del self._by_id[material.id]
                del self._by_name[material.name]
                self._clear_columns(material.id)
        for material in rows:
            self._store(material)

    def _clear_columns(self, material_id: int) -> None:
        for column in (self.stickiness_column, self.bounciness_column, self.strength_column):
            column[material_id] = 0.0
        self.surface_stickiness_column[material_id] = np.nan
        self.surface_bounciness_column[material_id] = np.nan
        self.repose_drop_column[material_id] = self.repose_reach_column[material_id] = 0
        self.bearing_column[material_id] = UNLIMITED_BEARING

    def _store(self, material: Material) -> None:
        """Put ``material`` in the table: wholly or (whatever interrupts it) not at all."""
        values = (material.stickiness, material.bounciness, material.strength,
                  np.nan if material.surface_stickiness is None else material.surface_stickiness,
                  np.nan if material.surface_bounciness is None else material.surface_bounciness,
                  *material.repose_steps,
                  UNLIMITED_BEARING if material.bearing is None else material.bearing)  # (worked out first)
        with interrupts_held():
            replaced = self._by_id.get(material.id), self._by_name.get(material.name)
            try:
                self._by_id[material.id] = material
                self._by_name[material.name] = material
                self._write_columns(material.id, values)
            except BaseException:
                self._by_id.pop(material.id, None)
                self._by_name.pop(material.name, None)
                self._clear_columns(material.id)
                for old in replaced:
                    if old is not None:
                        self._store(old)
                raise

    def _write_columns(self, material_id: int,
                       values: tuple[float, float, float, float, float, int, int, int]) -> None:
        (self.stickiness_column[material_id], self.bounciness_column[material_id],
         self.strength_column[material_id], self.surface_stickiness_column[material_id],
         self.surface_bounciness_column[material_id], self.repose_drop_column[material_id],
         self.repose_reach_column[material_id], self.bearing_column[material_id]) = values

    def resolve(self, material: int | str, argument: str = "material") -> int:
        """The id of ``material`` (an id or a name); ``ValueError`` naming ``argument`` if unknown."""
        if isinstance(material, str):
            found = self._by_name.get(material)
        elif isinstance(material, (int, np.integer)) and not isinstance(material, bool):
            found = self._by_id.get(int(material))
        else:
            found = None
        if found is None:
            raise ValueError(f"{argument} must be one of {sorted(self._by_name)} (or their ids "
                             f"{sorted(self._by_id)}), got {material!r}")
        return found.id

    def __getitem__(self, key: int | str) -> Material:
        return self._by_id[self.resolve(key)]

    def __contains__(self, key: object) -> bool:
        return key in self._by_id or key in self._by_name

    def __iter__(self) -> Iterator[Material]:
        return iter(sorted(self._by_id.values(), key=lambda m: m.id))

    def __len__(self) -> int:
        return len(self._by_id)

    def ids(self) -> np.ndarray:
        """The registered material ids, ascending."""
        return np.array(sorted(self._by_id), dtype=np.uint8)

    def pick_colours(self, material_id: int, count: int, rng: np.random.Generator) -> np.ndarray:
        """``count`` colours drawn from the palette of ``material_id`` (uint32)."""
        palette = np.asarray(self._by_id[material_id].palette or (0,), dtype=np.uint32)
        return palette[rng.integers(0, len(palette), size=count)]

    def colour_by_position(self, material_ids: np.ndarray, flat_index: np.ndarray) -> np.ndarray:
        """Deterministic textured colours: palette entry chosen by a hash of the cell index."""
        out = np.zeros(material_ids.shape, dtype=np.uint32)
        # A splitmix-style integer mix: neighbouring cells land on unrelated palette
        # entries, with no stripes (a plain multiplicative hash shows diagonals).
        mixed = flat_index.astype(np.uint64) * np.uint64(0x9E3779B97F4A7C15)
        mixed ^= mixed >> np.uint64(31)
        mixed *= np.uint64(0xBF58476D1CE4E5B9)
        mixed ^= mixed >> np.uint64(29)
        for material in self._by_id.values():
            if material.id == AIR:
                continue
            where = material_ids == material.id
            if not where.any():
                continue
            palette = np.asarray(material.palette, dtype=np.uint32)
            out[where] = palette[(mixed[where] % np.uint64(len(palette))).astype(np.intp)]
        return out
