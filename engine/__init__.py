"""Destructible pixel terrain: the simulation core (no pygame here).

``from engine import Sandbox`` is the facade; the rest are its parts.
"""

from pixel_terrain.engine.world.ledger import Census, Ledger
from pixel_terrain.engine.world.materials import AIR, DIRT, METAL, ROCK, SAND, Material, MaterialTable
from pixel_terrain.engine.world.pixels import PixelStore
from pixel_terrain.engine.sandbox import Sandbox
from pixel_terrain.engine.ecs.schedule import Phase, ScheduleError, SetSpec, SystemSpec, build_schedule, system
from pixel_terrain.engine.world.terrain import Terrain
from pixel_terrain.engine.ecs.transaction import StepError, TransactionMemoryError
from pixel_terrain.engine.ecs.queries import NO_ENTITY

__all__ = [
    "AIR", "DIRT", "METAL", "NO_ENTITY", "ROCK", "SAND", "Census", "Ledger", "Material", "MaterialTable",
    "Phase", "PixelStore", "Sandbox", "ScheduleError", "SetSpec", "StepError", "SystemSpec", "Terrain",
    "TransactionMemoryError", "build_schedule", "system",
]
