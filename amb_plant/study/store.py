"""A study's directory: study.json (its definition), samples.jsonl (every sample, streamed), sweep.json.

samples.jsonl gets one JSON object per sample (study.runs row) appended as each batch finishes and flushed,
so an interrupted or killed study keeps every finished sample; a line cut short by a kill is ignored when
read back. Floats are written as Python's repr, so reading gives back the computed bits. A directory is
reused only to resume the same study (same fingerprint) or, with ``force``, replaced file by file: nothing
but the files named here is ever removed.
"""

from __future__ import annotations

import json
from pathlib import Path
from typing import Any, TextIO

from ..cli.jsonio import dumps
from ..params import Config
from .spec import StudyError, StudySpec

STUDY, SAMPLES, SUMMARY = "study.json", "samples.jsonl", "sweep.json"
FIGURES = ("probability.png", "peak_force.png")


class Store:
    """The files of one study in ``root``; ``done`` holds the (cell, sample) pairs already on disk."""

    def __init__(self, root: Path, spec: StudySpec, base: Config, *, resume: bool = False, force: bool = False):
        self.root = Path(root)
        if self.root.exists() and not self.root.is_dir():
            raise StudyError(f"--out {str(self.root)!r} is not a directory")
        self.root.mkdir(parents=True, exist_ok=True)
        fingerprint = spec.fingerprint(base)
        study = self.root / STUDY
        if resume:
            if not study.is_file():
                raise StudyError(f"--resume: {str(self.root)!r} holds no study ({STUDY} missing)")
            held = json.loads(study.read_text())
            if held.get("fingerprint") != fingerprint:
                raise StudyError(f"--resume: {str(self.root)!r} holds a different study ({held.get('study')}): give "
                                 "the same axes, vary, samples, sampler, seed and configuration, or another --out")
        elif study.exists() or (self.root / SAMPLES).exists():
            if not force:
                raise StudyError(f"--out {str(self.root)!r} holds a study: --resume continues it, --force replaces it")
            for name in (STUDY, SAMPLES, SUMMARY, *FIGURES):
                (self.root / name).unlink(missing_ok=True)
        if not study.exists():
            study.write_text(dumps({"fingerprint": fingerprint, "study": spec.as_dict(),
                                    "base": {k: base[k] for k in base}}, indent=1))
        self.rows = read_samples(self.root)
        self.done = {(r["cell"], r["sample"]) for r in self.rows}
        self._out: TextIO | None = None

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
