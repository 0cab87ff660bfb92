"""Destructible pixel terrain: the simulation core (no pygame here).

``from engine import Sandbox`` is the facade; the rest are its parts.
"""

from engine.ledger import Census, Ledger
from engine.materials import AIR, DIRT, METAL, ROCK, SAND, Material, MaterialTable
from engine.pixels import PixelStore
from engine.sandbox import Sandbox
from engine.schedule import Phase, ScheduleError, SystemSpec, build_schedule, system
from engine.terrain import Terrain

__all__ = [
    "AIR", "DIRT", "METAL", "ROCK", "SAND", "Census", "Ledger", "Material", "MaterialTable",
    "Phase", "PixelStore", "Sandbox", "ScheduleError", "SystemSpec", "Terrain", "build_schedule",
    "system",
]
