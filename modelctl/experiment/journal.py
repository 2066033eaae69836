"""The journal of a simulated study: each trial kept as it finishes, so that an interrupted
study (Ctrl-C, a killed process, a crashed worker) resumes where it stopped.

The file is ``<out>.journal.jsonl`` beside the study file (:func:`journal_path`; with
``--grid``, beside the study files of the points), JSON Lines in UTF-8:

- line 1, the header: ``{"journal": "modelctl experiment", "version": 1, "study": {...}}``,
  the study's identity (:mod:`modelctl.experiment.identity`);
- then one line per finished trial, in the order they finished:
  ``{"key": [point, participant index, order], "name": "P01 ppc (trial 1)",
  "spec": SHA-256 of the trial's spec, "result": {...}}``, the result holding the trial's
  study-file row (``trial``, or ``null`` and the ``halt`` that kept it out), ``runs``,
  ``end``, ``wall_s``, ``run_folder`` and the session's summary fingerprint (``extra``).

Writing: the journal is opened once, with ``O_APPEND``, and locked (``flock``, exclusive)
for the whole study, so a second ``modelctl experiment`` on the same study is refused.
Each record is one complete line written with ``os.write`` and then fsynced before the next
trial is reported, so a kill at any moment leaves every earlier record whole and the one
being written either whole or a torn last line. A new header is written the same way on
an empty (truncated) file: a journal without a complete header line holds no trial.

Reading (:meth:`Journal.open`): a torn last line (no newline, or not JSON) is dropped and
cut off the file, and its trial runs again; any other bad line is damage and refused with
one line. Floats go through JSON as ``repr`` (exact), so a trial read back is the trial
that was written, and the study file of a resumed study is the one an uninterrupted run
writes, byte for byte.
"""

from __future__ import annotations

import contextlib
import dataclasses
import errno
import fcntl
import json
import os
from collections.abc import Sequence
from pathlib import Path
from types import TracebackType
from typing import Any

from modelctl.errors import InputError, ModelctlError
from modelctl.experiment.identity import differences, spec_digest
from modelctl.experiment.simulate import TrialResult, TrialSpec
from modelctl.experiment.study import Trial

FORMAT = "modelctl experiment"
VERSION = 1
SUFFIX = ".journal.jsonl"

Key = tuple[int, int, int]


class JournalError(InputError):
    """A journal belongs to another study, is damaged, or is in use."""


def journal_path(out: Path) -> Path:
    """The journal of the study written to ``out`` (``--out``): ``<out>.journal.jsonl``."""
    return out.with_name(out.name + SUFFIX)


def _plain(value: Any) -> Any:
    if hasattr(value, "tolist"):                    # numpy scalars and arrays
        return value.tolist()
    raise TypeError(f"{type(value).__name__} is not JSON")


def _line(obj: dict[str, Any]) -> bytes:
    return (json.dumps(obj, separators=(",", ":"), default=_plain) + "\n").encode("utf-8")


def encode_result(result: TrialResult) -> dict[str, Any]:
    """A trial result as JSON (the spec is not stored: the plan gives it back)."""
    trial = None if result.trial is None else dataclasses.asdict(result.trial)
    return {"trial": trial, "halt": result.halt, "runs": result.runs, "end": result.end,
            "wall_s": result.wall_s, "run_folder": result.run_folder, "extra": result.extra}


def decode_result(spec: TrialSpec, obj: dict[str, Any]) -> TrialResult:
    """The result of ``spec`` read back (ValueError, TypeError, KeyError when malformed)."""
    trial = obj["trial"]
    halt = obj["halt"]
    if (trial is None) == (halt is None):
        raise ValueError("a result has either a trial or a halt")
    if trial is not None:
        if not isinstance(trial, dict):
            raise ValueError("trial is not an object")
        trial = Trial(**trial)
        if (trial.participant, trial.strategy, trial.order) != (
                spec.participant, spec.strategy, spec.order):
            raise ValueError(f"the trial is not {spec.name}")
    if halt is not None and not (isinstance(halt, dict)
                                 and all(isinstance(v, str) for v in halt.values())):
        raise ValueError("halt is not an object of text")
    extra = obj.get("extra") or {}
    if not isinstance(extra, dict):
        raise ValueError("extra is not an object")
    return TrialResult(spec, trial, halt, float(obj["wall_s"]), int(obj["runs"]),
                       obj["end"], obj["run_folder"], extra)


def _write_all(fd: int, data: bytes) -> None:
    view = memoryview(data)
    while view:
        view = view[os.write(fd, view):]


def _fsync_folder(folder: Path) -> None:
    with contextlib.suppress(OSError):
        fd = os.open(folder, os.O_RDONLY)
        try:
            os.fsync(fd)
        finally:
            os.close(fd)


def _read_all(fd: int) -> bytes:
    chunks = []
    offset = 0
    while chunk := os.pread(fd, 1 << 20, offset):
        chunks.append(chunk)
        offset += len(chunk)
    return b"".join(chunks)


def _json(line: bytes) -> Any:
    try:
        return json.loads(line.decode("utf-8"))
    except (UnicodeDecodeError, ValueError):
        return None


class Journal:
    """An open, locked journal: the results it holds (:attr:`results`, by key) and
    :meth:`record` for each trial that finishes. Use :meth:`open`."""

    def __init__(self, path: Path, fd: int, results: dict[Key, TrialResult], torn: bool,
                 discarded: int = 0) -> None:
        self.path = path
        self._fd: int | None = fd
        self.results = results
        #: trials the journal held when it was opened (0: a new study)
        self.kept_at_start = len(results)
        #: the last line was torn (a kill while it was written) and was dropped
        self.torn = torn
        #: trials of an old journal discarded by ``fresh``
        self.discarded = discarded

    # -- opening ------------------------------------------------------------------------
    @classmethod
    def open(cls, path: Path, identity: dict[str, Any], specs: Sequence[TrialSpec],
             fresh: bool = False) -> Journal:
        """The journal at ``path`` for the study ``identity`` planning ``specs``: the one
        there if it is this study's (else a JournalError naming the difference), a new
        one if there is none or ``fresh`` (the old one's trials discarded)."""
        existed = path.exists()
        try:
            fd = os.open(path, os.O_RDWR | os.O_CREAT | os.O_APPEND | os.O_CLOEXEC, 0o644)
        except OSError as exc:
            raise JournalError(f"cannot open the journal {path}: {exc.strerror}") from None
        try:
            try:
                fcntl.flock(fd, fcntl.LOCK_EX | fcntl.LOCK_NB)
            except OSError as exc:
                if exc.errno not in (errno.EAGAIN, errno.EACCES, errno.EWOULDBLOCK):
                    raise
                raise JournalError(f"{path} is in use: another modelctl experiment is "
                                   "running this study; wait for it or give another "
                                   "--out") from None
            data = _read_all(fd)
            lines = data.split(b"\n")
            if fresh or len(lines) < 2:           # --fresh, or no complete header line
                os.ftruncate(fd, 0)
                _write_all(fd, _line({"journal": FORMAT, "version": VERSION,
                                      "study": identity}))
                os.fsync(fd)
                _fsync_folder(path.parent)
                return cls(path, fd, {}, False, max(len(lines) - 2, 0))
            results, good, torn = _parse(path, lines, identity, specs)
            if good < len(data):                  # cut the torn line off
                os.ftruncate(fd, good)
                os.fsync(fd)
            return cls(path, fd, results, torn)
        except BaseException:
            os.close(fd)
            if not existed:
                with contextlib.suppress(OSError):
                    path.unlink()
            raise

    # -- writing ------------------------------------------------------------------------
    def record(self, result: TrialResult) -> None:
        """Keep a finished trial: one line appended and fsynced before this returns."""
        if self._fd is None:
            raise RuntimeError("the journal is closed")
        key = result.spec.key
        line = _line({"key": list(key), "name": result.spec.name,
                      "spec": spec_digest(result.spec), "result": encode_result(result)})
        size = os.fstat(self._fd).st_size
        try:
            _write_all(self._fd, line)
        except BaseException:     # e.g. Ctrl-C between two parts of a long write: no torn
            with contextlib.suppress(OSError):     # line for a later record to follow
                os.ftruncate(self._fd, size)
            raise
        os.fsync(self._fd)
        self.results[key] = result

    def kept(self) -> int:
        """The trials the file holds now (its complete record lines): what survives if this
        process ends here, even when it was interrupted before :meth:`record` returned."""
        if self._fd is None:
            return len(self.results)
        return max(_read_all(self._fd).count(b"\n") - 1, 0)

    def remove(self) -> None:
        """The study is written: delete the journal (and release it)."""
        with contextlib.suppress(FileNotFoundError):
            self.path.unlink()
        _fsync_folder(self.path.parent)
        self.close()

    def close(self) -> None:
        """Release the journal, keeping it (an interrupted study)."""
        if self._fd is not None:
            os.close(self._fd)
            self._fd = None

    def __enter__(self) -> Journal:
        return self

    def __exit__(self, kind: type[BaseException] | None, exc: BaseException | None,
                 tb: TracebackType | None) -> None:
        self.close()


def _parse(path: Path, lines: list[bytes], identity: dict[str, Any],
           specs: Sequence[TrialSpec]) -> tuple[dict[Key, TrialResult], int, bool]:
    """The results of a journal's lines (split at newlines; the last item is what follows
    the last newline), the length of its good part in bytes, whether a torn line was cut."""
    fix = "remove it or add --fresh to start the study again"
    header = _json(lines[0])
    if not (isinstance(header, dict) and header.get("journal") == FORMAT
            and isinstance(header.get("study"), dict)):
        raise JournalError(f"{path} is not a journal of modelctl experiment: {fix}")
    if header.get("version") != VERSION:
        raise JournalError(f"{path} is a journal of version {header.get('version')!r}, "
                           f"this modelctl reads version {VERSION}: {fix}")
    body = lines[1:-1]                            # complete record lines
    tail = lines[-1]                              # b"" unless the last line is torn
    diffs = differences(header["study"], identity)
    if diffs:
        n = len(body)
        raise JournalError(f"{path} is the journal of another study ({'; '.join(diffs)}): "
                           "give the same arguments to resume it, or add --fresh to discard "
                           f"its {n} finished trial{'s' if n != 1 else ''}")
    planned = {spec.key: spec for spec in specs}
    results: dict[Key, TrialResult] = {}
    good = len(lines[0]) + 1
    for number, line in enumerate(body, start=2):
        try:
            results_key, result = _record(_json(line), planned)
            if results_key in results:
                raise ValueError(f"trial {result.spec.name} is recorded twice")
        except (ValueError, TypeError, KeyError, ModelctlError) as exc:
            if number == len(body) + 1 and not tail:
                return results, good, True        # a garbled last line: torn
            raise JournalError(f"{path} line {number} is damaged ({exc}): {fix}") from None
        results[results_key] = result
        good += len(line) + 1
    return results, good, bool(tail)


def _record(obj: Any, planned: dict[Key, TrialSpec]) -> tuple[Key, TrialResult]:
    if not isinstance(obj, dict):
        raise ValueError("not a JSON object")
    raw = obj["key"]
    if not (isinstance(raw, list) and len(raw) == 3 and all(type(v) is int for v in raw)):
        raise ValueError("key is not [point, participant, order]")
    key: Key = (raw[0], raw[1], raw[2])
    spec = planned.get(key)
    if spec is None:
        raise ValueError(f"the study plans no trial {key}")
    if obj["spec"] != spec_digest(spec):
        raise ValueError(f"trial {spec.name} was run from another spec")
    return key, decode_result(spec, obj["result"])
