"""Replays: record the intents of a run, play them back in lockstep, verify every frame.

A replay file is a zip holding ``start.save`` (the sandbox as the recording began, see
:mod:`engine.persist`) and ``replay.json``: the steps each frame ran, the state hash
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
from pixel_terrain.engine.ecs import query_one
from pixel_terrain.engine.files import atomic_write
from pixel_terrain.engine.persist import SaveError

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
            sb.save(path)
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


class ReplayMismatch(AssertionError):
    """A replayed frame's state hash differs from the recorded one."""


@dataclass
class Replay:
    """A replay read from a file: :meth:`sandbox` rebuilds the start, :meth:`play` runs it."""

    start: bytes
    controlled: list[int]
    frames: list[int]
    elapsed: list[float | None]
    hashes: list[str]
    intents: dict[tuple[int, int], Intent]

    @classmethod
    def read(cls, path: str | os.PathLike[str]) -> "Replay":
        path = Path(path)
        try:
            with zipfile.ZipFile(path) as archive:
                start = archive.read("start.save")
                data = json.loads(archive.read("replay.json").decode("utf-8"))
        except Exception as error:  # zipfile, zlib, JSON, MemoryError: every decoder failure is "corrupt"
            raise SaveError(f"{path}: not a replay file (or truncated): {type(error).__name__}: {error}") from None
        if not isinstance(data, dict) or data.get("format") != FORMAT or data.get("version") != VERSION:
            raise SaveError(f"{path}: not a {FORMAT} version {VERSION} file")
        try:
            intents = {(int(step), int(entity)): Intent(**fields) for step, entity, fields in data["intents"]}
            replay = cls(start, [int(e) for e in data["controlled"]], [int(n) for n in data["frames"]],
                         [None if t is None else float(t) for t in data["elapsed"]],
                         [str(h) for h in data["hashes"]], intents)
        except Exception as error:
            raise SaveError(f"{path}: corrupt replay: {error!r}") from None
        if not len(replay.frames) == len(replay.hashes) == len(replay.elapsed):
            raise SaveError(f"{path}: corrupt replay: {len(replay.frames)} frames but {len(replay.hashes)} hashes")
        return replay

    def sandbox(self, plugins: Any = ()) -> "Sandbox":
        """The sandbox as the recording began, its controlled entities driven by the recording.

        ``plugins``: the caller's own plugins the recording may name (see ``Sandbox.load``);
        a replay, like a save, names plugins only by registry name.
        """
        from pixel_terrain.engine.sandbox import Sandbox
        with tempfile.TemporaryDirectory() as folder:
            path = Path(folder) / "start.save"
            path.write_bytes(self.start)
            sb = Sandbox.load(path, plugins=plugins)
        with sb.world():
            missing = [entity for entity in self.controlled if not esper.entity_exists(entity)]
            if missing:
                sb.close()
                raise SaveError(f"corrupt replay: controlled entities {missing} are not in its start")
            for entity in self.controlled:
                esper.add_component(entity, Controlled(ReplaySource(self.intents)))
        return sb

    def play_frame(self, sb: "Sandbox", index: int) -> None:
        """Run recorded frame ``index`` on ``sb``; raise :class:`ReplayMismatch` if it differs."""
        steps, elapsed, expected = self.frames[index], self.elapsed[index], self.hashes[index]
        ran = sb.advance(elapsed) if elapsed is not None else (sb.step(steps) or steps)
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
