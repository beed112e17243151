"""A study's directory: study.json (its definition), samples.jsonl (every sample, streamed), sweep.json.

samples.jsonl gets one JSON object per sample (study.runs row) appended as each batch finishes and flushed,
so an interrupted or killed study keeps every finished sample; a line cut short by a kill is ignored when
read back. Floats are written as Python's repr, so reading gives back the computed bits. A directory is
reused only to resume the same study (same fingerprint) or, with ``force``, replaced file by file: nothing
but the files named here is ever removed. The directory is locked (amb_plant.dirlock) from the first check
until sweep.json and the figures are written: a second study there, ``--force`` or ``--resume``, is refused
while the first runs.
"""

from __future__ import annotations

import json
from contextlib import suppress
from pathlib import Path
from typing import Any, TextIO

from ..dirlock import Busy, DirLock
from ..cli.jsonio import dumps
from ..params import Config
from .spec import StudyError, StudySpec

STUDY, SAMPLES, SUMMARY = "study.json", "samples.jsonl", "sweep.json"
FIGURES = ("probability.png", "peak_force.png")


class Store:
    """The files of one study in ``root``, locked for the life of the study (module doc); ``done`` holds the
    (cell, sample) pairs already on disk.

    Constructing it takes the lock and checks that ``root`` may hold this study, writing nothing but the
    directory itself; ``begin()`` then replaces an old study (``force``) and writes study.json, and
    ``release()`` ends the study's hold on the directory (removing it if it was made here and nothing was
    written). So a study refused or stopped before ``begin()`` leaves no files behind."""

    def __init__(self, root: Path, spec: StudySpec, base: Config, *, resume: bool = False, force: bool = False):
        self.root = Path(root)
        if self.root.exists() and not self.root.is_dir():
            raise StudyError(f"--out {str(self.root)!r} is not a directory")
        self._made = not self.root.exists()
        self._out: TextIO | None = None
        try:
            self.root.mkdir(parents=True, exist_ok=True)
            self._lock: DirLock | None = DirLock(self.root)
        except Busy:
            raise StudyError(f"--out {str(self.root)!r} is in use by another study running now: wait for it to "
                             "end, or give another --out") from None
        except OSError as exc:
            raise StudyError(f"--out {str(self.root)!r}: {exc.strerror or exc}") from None
        try:
            self._check(spec, base, resume, force)
        except BaseException:
            self.release()
            raise

    def _check(self, spec: StudySpec, base: Config, resume: bool, force: bool) -> None:
        self.fingerprint = spec.fingerprint(base)
        self.definition = {"fingerprint": self.fingerprint, "study": spec.as_dict(), "base": {k: base[k] for k in base}}
        study = self.root / STUDY
        self.replace = False
        if resume:
            if not study.is_file():
                raise StudyError(f"--resume: {str(self.root)!r} holds no study ({STUDY} missing)")
            held = json.loads(study.read_text())
            if held.get("fingerprint") != self.fingerprint:
                raise StudyError(f"--resume: {str(self.root)!r} holds a different study ({held.get('study')}): give "
                                 "the same axes, vary, samples, sampler, seed and configuration, or another --out")
        elif study.exists() or (self.root / SAMPLES).exists():
            if not force:
                raise StudyError(f"--out {str(self.root)!r} holds a study: --resume continues it, --force replaces it")
            self.replace = True
        self.rows = [] if self.replace else read_samples(self.root)
        self.done = {(r["cell"], r["sample"]) for r in self.rows}

    def begin(self) -> None:
        """Remove the study being replaced (its files only) and write study.json if it is not there."""
        if self.replace:
            for name in (STUDY, SAMPLES, SUMMARY, *FIGURES):
                (self.root / name).unlink(missing_ok=True)
            self.replace = False
        study = self.root / STUDY
        if not study.exists():
            study.write_text(dumps(self.definition, indent=1))
        self._made = False

    def release(self) -> None:
        """Close samples.jsonl and drop the lock; a directory made by this study and left empty is removed."""
        self.close()
        if self._lock is not None:
            if self._made:
                with suppress(OSError):
                    self.root.rmdir()
            self._lock.release()
            self._lock = None

    def append(self, rows: list[dict[str, Any]]) -> None:
        """Add finished samples to samples.jsonl (flushed: a kill after this loses none of them)."""
        if self._out is None:
            path = self.root / SAMPLES
            cut = path.is_file() and path.stat().st_size > 0 and not path.read_bytes().endswith(b"\n")
            self._out = path.open("a", encoding="utf-8")
            if cut:  # a line cut short by a kill ends here, so that the next row starts a line of its own
                self._out.write("\n")
        self._out.write("".join(dumps(r) + "\n" for r in rows))
        self._out.flush()
        self.rows += rows

    def close(self) -> None:
        """Close samples.jsonl (appending opens it again)."""
        if self._out is not None:
            self._out.close()
            self._out = None


def read_samples(root: str | Path) -> list[dict[str, Any]]:
    """Every complete sample row of a study directory, the first of any repeated (cell, sample)."""
    path = Path(root) / SAMPLES
    if not path.is_file():
        return []
    rows, seen = [], set()
    for line in path.read_text(encoding="utf-8").splitlines():
        try:
            row = json.loads(line)
        except json.JSONDecodeError:  # cut short by a kill
            continue
        if (row["cell"], row["sample"]) not in seen:
            seen.add((row["cell"], row["sample"]))
            rows.append(row)
    return rows
