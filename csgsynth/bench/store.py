"""Append-only, crash-safe result files (JSON lines with a checksum per line).

Each line is ``<json>\\t<sha256 of json>``; a record is appended with one ``write``
followed by ``fsync``, so a ``kill -9`` can at worst leave one torn last line. Reading
skips lines whose checksum does not match (they are reported, never trusted), and the
next append first terminates a torn line, so later records stay intact.
"""

from __future__ import annotations

import hashlib
import json
import os
import warnings
from pathlib import Path


def _digest(payload: str) -> str:
    return hashlib.sha256(payload.encode("utf-8")).hexdigest()


def encode_record(record: dict) -> str:
    """One checksummed line (with its newline) for ``record``."""
    payload = json.dumps(record, sort_keys=True, separators=(",", ":"), allow_nan=True)
    return f"{payload}\t{_digest(payload)}\n"


def decode_line(line: str) -> dict | None:
    """The record of a line, or None if the line is torn or corrupt."""
    payload, sep, digest = line.rstrip("\n").rpartition("\t")
    if not sep or _digest(payload) != digest:
        return None
    try:
        return json.loads(payload)
    except json.JSONDecodeError:
        return None


class ResultStore:
    """Records keyed by ``record[key_field]``; the last valid record of a key wins."""

    def __init__(self, path: str | Path, key_field: str = "model"):
        self.path = Path(path)
        self.key_field = key_field

    def records(self) -> dict[str, dict]:
        """Valid records by key, in file order of their last occurrence."""
        found: dict[str, dict] = {}
        if not self.path.exists():
            return found
        bad = 0
        with open(self.path, encoding="utf-8", errors="replace") as handle:
            for line in handle:
                if not line.strip():
                    continue
                record = decode_line(line)
                if record is None or self.key_field not in record:
                    bad += 1
                    continue
                key = str(record[self.key_field])
                found.pop(key, None)
                found[key] = record
        if bad:
            warnings.warn(f"{self.path}: skipped {bad} torn or corrupt line(s)", stacklevel=2)
        return found

    def finished(self, statuses: tuple[str, ...] = ("ok",)) -> set[str]:
        """Keys whose last record has one of ``statuses``."""
        return {k for k, r in self.records().items() if r.get("status", "ok") in statuses}

    def append(self, record: dict) -> None:
        """Durably append ``record`` (one write + fsync)."""
        if self.key_field not in record:
            raise ValueError(f"record has no {self.key_field!r} field: {sorted(record)}")
        self.path.parent.mkdir(parents=True, exist_ok=True)
        line = encode_record(record)
        fd = os.open(self.path, os.O_WRONLY | os.O_CREAT | os.O_APPEND, 0o644)
        try:
            size = os.fstat(fd).st_size
            if size:
                with open(self.path, "rb") as check:
                    check.seek(size - 1)
                    if check.read(1) != b"\n":  # a torn line from a killed run: close it off
                        line = "\n" + line
            os.write(fd, line.encode("utf-8"))
            os.fsync(fd)
        finally:
            os.close(fd)


__all__ = ["ResultStore", "encode_record", "decode_line"]
