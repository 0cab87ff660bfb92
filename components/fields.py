"""Field checks for the components' ``__post_init__``: each names ``Component.field`` in its
error and stores the converted value (the rules are the shared validators of engine.limits)."""

from __future__ import annotations

from pixel_terrain.engine.ecs.queries import check_entity_ref
from pixel_terrain.engine.limits import MAX_ENTITY_ID, flag, integer, is_int, number_in


def field_label(owner: object, name: str) -> str:
    """``Component.field``, as every field check names the value it refuses."""
    return f"{type(owner).__name__}.{name}"


def real_field(owner: object, name: str, low: float, high: float, *, low_open: bool = False) -> None:
    """Check ``owner.name`` is a finite real number in ``low..high`` (stored as float)."""
    number = number_in(field_label(owner, name), getattr(owner, name), low, high, low_open=low_open)
    object.__setattr__(owner, name, number)


def int_field(owner: object, name: str, low: int, high: int) -> None:
    """Check ``owner.name`` is an int in ``low..high`` (stored as int)."""
    object.__setattr__(owner, name, integer(field_label(owner, name), getattr(owner, name), low, high))


def entity_field(owner: object, name: str) -> None:
    """Check ``owner.name`` is an entity id or ``NO_ENTITY`` (stored as int)."""
    object.__setattr__(owner, name, check_entity_ref(field_label(owner, name), getattr(owner, name), MAX_ENTITY_ID))


def flag_field(owner: object, name: str) -> None:
    """Check ``owner.name`` is a bool (stored as bool)."""
    object.__setattr__(owner, name, flag(field_label(owner, name), getattr(owner, name)))


def name_field(owner: object, name: str) -> None:
    """Check ``owner.name`` is a material name or id (resolved later, by the material table)."""
    value = getattr(owner, name)
    if not isinstance(value, str) and not is_int(value):
        raise ValueError(f"{field_label(owner, name)} must be a material name or id, got {value!r}")
