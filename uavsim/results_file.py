"""The JSONL results file of a sweep: read (a torn last line dropped, anything else refused), appended under
an exclusive lock, and held open as a content-addressed store of finished runs (``ResultStore``).

Split out of ``uavsim.sweep``, which re-exports every name here.
"""

from __future__ import annotations

import json
import os
import warnings
from pathlib import Path
from typing import Any, Sequence

from uavsim.provenance import jsonable, provenance, versions_differ

__all__ = ["ResultsFileError", "ResultsFileLocked", "read_results", "ResultStore", "VersionsChangedWarning",
           "warn_if_versions_changed"]


class ResultsFileError(ValueError):
    """A results file holds something that is not a sweep record (the message names the file and line)."""


class ResultsFileLocked(RuntimeError):
    """Another sweep is writing the same results file."""


def _is_record(rec: Any) -> bool:
    return isinstance(rec, dict) and isinstance(rec.get("key"), str) and isinstance(rec.get("result"), dict)


def read_results(path: str | Path, *, repair: bool = False) -> dict[str, dict[str, Any]]:
    """Records of a results file by key.

    Only a torn *last* line (no newline at its end: a writer killed mid-write) is ignored, and cut
    if ``repair``. Any other line that is not a sweep record (not JSON, or JSON without ``key`` and
    ``result``) raises ``ResultsFileError`` naming the file and the line: such a file is not this
    sweep's to rewrite, and nothing after that line is dropped.
    """
    p = Path(path)
    if not p.exists():
        return {}
    if p.is_dir():
        raise ResultsFileError(f"results file {p}: is a folder; give a file such as {p / 'results.jsonl'}")
    raw = p.read_bytes()
    out: dict[str, dict[str, Any]] = {}
    pos, lineno = 0, 0
    while pos < len(raw):
        nl = raw.find(b"\n", pos)
        lineno += 1
        if nl < 0:   # torn tail: no newline
            if repair:
                with open(p, "r+b") as fh:
                    fh.truncate(pos)
            break
        line = raw[pos:nl]
        pos = nl + 1
        if not line.strip():
            continue
        try:
            rec = json.loads(line)
        except (json.JSONDecodeError, UnicodeDecodeError):
            rec = None
        if not _is_record(rec):
            text = line[:60].decode("utf-8", "replace")
            raise ResultsFileError(
                f"results file {p}, line {lineno}: not a sweep record ({text!r}): a record is one JSON object "
                f"with 'key' and 'result' per line; refusing to read or append to this file (give another --out, "
                f"or remove the line if the file is yours)")
        out[rec["key"]] = rec
    return out


class _Appender:
    """Appends records to a results file, holding an exclusive lock on it (fcntl) while open."""

    def __init__(self, path: Path) -> None:
        path.parent.mkdir(parents=True, exist_ok=True)
        self._fh = open(path, "a", encoding="utf-8")
        try:
            import fcntl

            fcntl.flock(self._fh.fileno(), fcntl.LOCK_EX | fcntl.LOCK_NB)
        except ImportError:   # not POSIX: no lock
            pass
        except OSError:
            self._fh.close()
            raise ResultsFileLocked(f"results file {path}: another sweep is writing it (locked); wait for it to "
                                    f"finish or give another --out") from None

    def write(self, record: dict[str, Any]) -> None:
        self._fh.write(json.dumps(jsonable(record), sort_keys=True, allow_nan=False) + "\n")
        self._fh.flush()
        os.fsync(self._fh.fileno())

    def close(self) -> None:
        self._fh.close()


class ResultStore:
    """A results file opened once for many sweeps: its records by key in memory, its lock held.

    The content-addressed cache of a study: a run's key is the hash of its full config (seed
    included), so a run asked for again (a repeated design, a baseline, a restart) is read from here,
    never flown again. ``run_sweep(runs, fn, store)`` appends to it; ``ordered(runs)`` reads without
    touching the file. Use as a context manager, or ``close()``.
    """

    def __init__(self, path: str | Path) -> None:
        self.path = Path(path)
        read_results(self.path)   # refuse a file that is not a results file before touching it
        self._app = _Appender(self.path)
        try:
            self.records = read_results(self.path, repair=True)
        except BaseException:
            self._app.close()
            raise
        self.versions_changed = warn_if_versions_changed(self.records, self.path)

    def __contains__(self, key: str) -> bool:
        return key in self.records

    def add(self, record: dict[str, Any]) -> None:
        """Append one record to the file (flushed, fsynced) and to the index."""
        self._app.write(record)
        self.records[record["key"]] = json.loads(json.dumps(jsonable(record), sort_keys=True, allow_nan=False))

    def ordered(self, runs: Sequence[Any]) -> list[dict[str, Any]]:
        """The stored records in run order (missing runs skipped), as ``ordered_results``."""
        return [self.records[r.key] for r in runs if r.key in self.records]

    def close(self) -> None:
        self._app.close()

    def __enter__(self) -> ResultStore:
        return self

    def __exit__(self, *exc: Any) -> None:
        self.close()


class VersionsChangedWarning(UserWarning):
    """A sweep resumed under other package versions than the records already in its file."""


def warn_if_versions_changed(done: dict[str, dict[str, Any]], path: str | Path) -> list[str]:
    """Warn (once) if records of ``done`` were made with other versions than this process has;
    returns the differences (each record keeps its own provenance)."""
    here = provenance()
    diffs: set[str] = set()
    for rec in done.values():
        diffs.update(versions_differ(rec.get("provenance"), here))
    if diffs:
        warnings.warn(f"{path}: resuming a sweep whose finished records were made with other versions "
                      f"({'; '.join(sorted(diffs))}); each record keeps the versions that made it "
                      f"(its 'provenance'), so results are not bit-identical across them",
                      VersionsChangedWarning, stacklevel=3)
    return sorted(diffs)
