"""The manifest of a batch: one row per output, appended to OUT_DIR/manifest.jsonl as each
task ends (flushed, so a kill loses at most the tasks in flight) and written as
OUT_DIR/manifest.csv at the end."""

from __future__ import annotations

import csv
import hashlib
import io
import json
import os
from collections.abc import Iterable, Mapping
from pathlib import Path

from facecast.fileio import write_bytes_atomic, write_text_atomic

__all__ = ["COLUMNS", "CSV_NAME", "JSONL_NAME", "Manifest", "file_sha256", "options_text"]

JSONL_NAME = "manifest.jsonl"
CSV_NAME = "manifest.csv"
#: The columns of a row, in the CSV's order.
COLUMNS = ("task", "step", "profile", "input", "input_sha256", "face", "face_sha256", "options",
           "output", "bytes", "decision", "seconds", "status", "error")
#: A row's status: made by this run, failed, or made by an earlier run and found unchanged.
STATUSES = ("ok", "failed", "skipped")


def file_sha256(path: str | os.PathLike) -> str:
    """The SHA-256 of a file's bytes, in hex."""
    digest = hashlib.sha256()
    with open(path, "rb") as handle:
        for block in iter(lambda: handle.read(1 << 20), b""):
            digest.update(block)
    return digest.hexdigest()


def options_text(params: Iterable[tuple[str, str]]) -> str:
    """A task's options as the manifest shows them: NAME=VALUE joined by ';'."""
    return ";".join(f"{k}={v}" for k, v in params)


class Manifest:
    """The rows of one output folder: read at the start (the last row of each output wins;
    a line a kill cut short is dropped), appended as tasks end, written as CSV at the end."""

    def __init__(self, out_dir: str | os.PathLike) -> None:
        self.out_dir = Path(out_dir)
        self.jsonl = self.out_dir / JSONL_NAME
        self.csv = self.out_dir / CSV_NAME
        self.rows: dict[tuple[str, str], dict] = {}
        if self.jsonl.is_file():
            for line in self.jsonl.read_text("utf-8", errors="replace").splitlines():
                try:
                    row = json.loads(line)
                except ValueError:
                    continue
                if isinstance(row, dict) and {"task", "output"} <= row.keys():
                    self.rows[(row["task"], row["output"])] = row
        self._handle: io.TextIOWrapper | None = None

    def recorded(self, task: str, output: str) -> dict | None:
        """The last row of an output of a task, if any."""
        return self.rows.get((task, output))

    def open(self) -> None:
        """Compact the JSONL to the last row of each output (atomically), then open it to
        append."""
        self.out_dir.mkdir(parents=True, exist_ok=True)
        write_bytes_atomic(self.jsonl, b"".join(_line(r) for r in self.rows.values()))
        self._handle = open(self.jsonl, "a", encoding="utf-8", newline="\n")  # noqa: SIM115

    def append(self, rows: Iterable[Mapping]) -> None:
        """Record a finished task's rows: appended and flushed to the disk."""
        assert self._handle is not None, "open() the manifest first"
        for row in rows:
            row = {c: row.get(c) for c in COLUMNS}
            self.rows[(row["task"], row["output"])] = row
            self._handle.write(_line(row).decode("utf-8"))
        self._handle.flush()
        os.fsync(self._handle.fileno())

    def close(self, order: Iterable[tuple[str, str]] | None = None) -> None:
        """Stop appending and write the CSV (atomically): the rows in ``order`` (task,
        output) first, then any other recorded row."""
        if self._handle is not None:
            self._handle.close()
            self._handle = None
        keys = list(dict.fromkeys([*(order or ()), *self.rows]))
        text = io.StringIO()
        writer = csv.writer(text, lineterminator="\n")
        writer.writerow(COLUMNS)
        for key in keys:
            row = self.rows.get(key)
            if row is None:
                continue
            cells = dict(row)
            if cells.get("decision") is not None:
                cells["decision"] = json.dumps(cells["decision"], sort_keys=True)
            writer.writerow(["" if cells.get(c) is None else cells[c] for c in COLUMNS])
        write_text_atomic(self.csv, text.getvalue())


def _line(row: Mapping) -> bytes:
    return (json.dumps(row, sort_keys=False, allow_nan=False) + "\n").encode("utf-8")
