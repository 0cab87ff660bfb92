"""Replays: record the intents of a run, play them back in lockstep, verify every frame.

A replay file is a zip holding ``start.save`` (the sandbox as the recording began, see
:mod:`engine.io.persist`) and ``replay.json``: the steps each frame ran, the state hash
after each frame, and every intent each controlled entity received, by step.  Playing
it back runs the same steps per frame with the recorded intents and compares the
state hash after every frame, as OpenLiero verifies its replays.  No pygame here.
"""

from __future__ import annotations

import dataclasses
import io
import json
import os
import tempfile
import zipfile
from dataclasses import dataclass, field
from pathlib import Path
from typing import TYPE_CHECKING, Any

import esper

from pixel_terrain.components import Controlled, Intent
from pixel_terrain.engine.ecs.queries import query_one
from pixel_terrain.engine.io.files import atomic_write
from pixel_terrain.engine.io.persist import SaveError
from pixel_terrain.engine.limits import integer
from pixel_terrain.engine.ecs.transaction import StepError

if TYPE_CHECKING:
    from pixel_terrain.engine.sandbox import Sandbox

FORMAT = "pixel-terrain-replay"
VERSION = 1


@dataclass
class RecordingSource:
    """Passes intents through from ``inner`` and writes each one down."""

    inner: Any
    log: list[list[Any]]

    def intent(self, sandbox: "Sandbox", entity: int) -> Intent:
        intent = self.inner.intent(sandbox, entity)
        self.log.append([sandbox.clock.steps, entity, dataclasses.asdict(intent)])
        return intent


@dataclass
class ReplaySource:
    """Gives back the recorded intent for each (step, entity)."""

    intents: dict[tuple[int, int], Intent]

    def intent(self, sandbox: "Sandbox", entity: int) -> Intent:
        return self.intents.get((sandbox.clock.steps, entity), Intent())


@dataclass
class ReplayRecorder:
    """Start it on a sandbox; call :meth:`frame` after each frame; :meth:`write` at the end."""

    sandbox: "Sandbox"
    start: bytes = b""
    controlled: list[int] = field(default_factory=list)
    frames: list[int] = field(default_factory=list)
    elapsed: list[float | None] = field(default_factory=list)
    hashes: list[str] = field(default_factory=list)
    intents: list[list[Any]] = field(default_factory=list)
    _steps_at_last_frame: int = 0

    def __post_init__(self) -> None:
        sb = self.sandbox
        with tempfile.TemporaryDirectory() as folder:
            path = Path(folder) / "start.save"
            sb.save(str(path))
            self.start = path.read_bytes()
        with sb.world():
            for entity, controlled in query_one(Controlled):
                controlled.source = RecordingSource(controlled.source, self.intents)
                self.controlled.append(entity)
        self._steps_at_last_frame = sb.clock.steps

    def frame(self, elapsed: float | None = None) -> None:
        """Note the frame just run and the state hash after it.

        Pass the ``elapsed`` seconds the frame fed to ``advance`` (the clock's leftover is
        state, so playback feeds the same time); leave it out for frames run with ``step``.
        """
        steps = self.sandbox.clock.steps
        self.elapsed.append(elapsed)
        self.frames.append(steps - self._steps_at_last_frame)
        self._steps_at_last_frame = steps
        self.hashes.append(self.sandbox.state_hash())

    def write(self, path: str | os.PathLike[str]) -> None:
        """Write the replay atomically (temporary file, then rename)."""
        body = json.dumps({"format": FORMAT, "version": VERSION, "controlled": self.controlled,
                           "frames": self.frames, "elapsed": self.elapsed, "hashes": self.hashes,
                           "intents": self.intents})
        archive_bytes = io.BytesIO()
        with zipfile.ZipFile(archive_bytes, "w", compression=zipfile.ZIP_DEFLATED) as archive:
            archive.writestr("start.save", self.start)
            archive.writestr("replay.json", body)
        atomic_write(path, archive_bytes.getvalue())


class ReplayError(SaveError):
    """A replay file that cannot be read or played (a ``ValueError``, via ``SaveError``).

    Every failure of decoding -- zip, compression, JSON, a field of the wrong type or
    out of range, the embedded start save -- and of playing the recorded intents
    comes out as this, naming the file.
    """


class ReplayMismatch(ReplayError, AssertionError):
    """A replayed frame's state hash differs from the recorded one."""


MAX_FRAME_STEPS = 10_000      # steps one recorded frame may run
MAX_FRAME_SECONDS = 1e6       # seconds one recorded frame may feed to advance
MAX_ENTRY_BYTES = 1 << 28     # an archive member larger than this is not ours


def _list(value: object, what: str) -> list[Any]:
    if not isinstance(value, list):
        raise ValueError(f"{what} must be a list, got {type(value).__name__}")
    return value


def _read_member(archive: zipfile.ZipFile, name: str) -> bytes:
    info = archive.getinfo(name)
    if info.file_size > MAX_ENTRY_BYTES:
        raise ValueError(f"{name} claims {info.file_size} bytes")
    return archive.read(info)


@dataclass
class Replay:
    """A replay read from a file: :meth:`sandbox` rebuilds the start, :meth:`play` runs it."""

    start: bytes
    controlled: list[int]
    frames: list[int]
    elapsed: list[float | None]
    hashes: list[str]
    intents: dict[tuple[int, int], Intent]
    path: str = "replay"

    @classmethod
    def read(cls, path: str | os.PathLike[str]) -> "Replay":
        """Read and check a replay file; anything wrong is :class:`ReplayError` naming it."""
        path = Path(path)
        try:
            with zipfile.ZipFile(path) as archive:
                start = _read_member(archive, "start.save")
                data = json.loads(_read_member(archive, "replay.json").decode("utf-8"))
        except OSError as error:
            raise ReplayError(f"{path}: cannot be read: {error}") from None
        except Exception as error:  # zip, zlib, JSON and UTF-8 decoders each have their own errors
            raise ReplayError(f"{path}: not a replay file (or truncated): "
                              f"{type(error).__name__}: {error}") from None
        if not isinstance(data, dict) or data.get("format") != FORMAT or data.get("version") != VERSION:
            raise ReplayError(f"{path}: not a {FORMAT} version {VERSION} file")
        try:
            replay = cls._decode(start, data)
        except (KeyError, TypeError, ValueError, RecursionError) as error:
            raise ReplayError(f"{path}: corrupt replay: {type(error).__name__}: {error}") from None
        replay.path = str(path)
        return replay

    @classmethod
    def _decode(cls, start: bytes, data: dict[str, Any]) -> "Replay":
        controlled = [integer("controlled entity", e, 1, 1 << 62) for e in _list(data["controlled"], "controlled")]
        frames = [integer("frame steps", n, 0, MAX_FRAME_STEPS) for n in _list(data["frames"], "frames")]
        elapsed: list[float | None] = []
        for t in _list(data["elapsed"], "elapsed"):
            if t is not None and (isinstance(t, bool) or not isinstance(t, (int, float))
                                  or not 0 <= t <= MAX_FRAME_SECONDS):
                raise ValueError(f"elapsed must be null or seconds in 0..{MAX_FRAME_SECONDS:g}, got {t!r}")
            elapsed.append(None if t is None else float(t))
        hashes = []
        for h in _list(data["hashes"], "hashes"):
            if not isinstance(h, str) or len(h) != 32 or h.strip("0123456789abcdef"):
                raise ValueError(f"hashes must be 32 hex digits, got {h!r}")
            hashes.append(h)
        if not len(frames) == len(hashes) == len(elapsed):
            raise ValueError(f"{len(frames)} frames but {len(hashes)} hashes and {len(elapsed)} times")
        intents: dict[tuple[int, int], Intent] = {}
        for entry in _list(data["intents"], "intents"):
            step, entity, fields = _list(entry, "an intent entry")
            if not isinstance(fields, dict):
                raise ValueError(f"intent fields must be an object, got {fields!r}")
            key = (integer("intent step", step, 0, 1 << 62), integer("intent entity", entity, 1, 1 << 62))
            intents[key] = Intent(**fields)  # the Intent checks every field
        return cls(start, controlled, frames, elapsed, hashes, intents)

    def sandbox(self, plugins: Any = ()) -> "Sandbox":
        """The sandbox as the recording began, its controlled entities driven by the recording.

        ``plugins``: the caller's own plugins the recording may name (see ``Sandbox.load``);
        a replay, like a save, names plugins only by registry name.
        """
        from pixel_terrain.engine.sandbox import Sandbox
        try:
            with tempfile.TemporaryDirectory() as folder:
                path = Path(folder) / "start.save"
                path.write_bytes(self.start)
                sb = Sandbox.load(str(path), plugins=plugins)
        except Exception as error:  # the embedded save is decoded like the rest of the file
            raise ReplayError(f"{self.path}: its start save does not load: {type(error).__name__}: {error}") \
                from error
        try:
            for material in sorted({i.spray_material for i in self.intents.values()}, key=repr):
                try:
                    sb.materials.resolve(material, "intent.spray_material")
                except ValueError as error:
                    raise ReplayError(f"{self.path}: a recorded intent sprays what the world lacks: {error}") \
                        from None
            with sb.world():
                for entity in self.controlled:
                    if not esper.entity_exists(entity):
                        raise ReplayError(f"{self.path}: controlled entity {entity} is not in the start save")
                    esper.add_component(entity, Controlled(ReplaySource(self.intents)))
        except BaseException:
            sb.close()
            raise
        return sb

    def play_frame(self, sb: "Sandbox", index: int) -> None:
        """Run recorded frame ``index`` on ``sb``; raise :class:`ReplayMismatch` if it differs."""
        steps, elapsed, expected = self.frames[index], self.elapsed[index], self.hashes[index]
        try:
            if elapsed is not None:
                ran = sb.advance(elapsed)
            else:
                sb.step(steps)
                ran = steps
        except StepError as error:  # the recorded intents broke a system (the step was undone)
            raise ReplayError(f"{self.path}: frame {index} does not replay: {error}") from error
        if ran != steps:
            raise ReplayMismatch(f"frame {index}: ran {ran} steps where the recording ran {steps}")
        actual = sb.state_hash()
        if actual != expected:
            raise ReplayMismatch(f"frame {index}: state hash {actual} differs from the recorded {expected}")

    def play(self, sb: "Sandbox", frames: int | None = None) -> int:
        """Run the recorded frames on ``sb`` (from :meth:`sandbox`), checking every hash.

        Returns the frames verified; raises :class:`ReplayMismatch` at the first that differs.
        """
        count = len(self.frames) if frames is None else min(frames, len(self.frames))
        for index in range(count):
            self.play_frame(sb, index)
        return count
