"""The shard journal: each shard's digests, recorded the moment it is written.

While a run is under way (``manifest.json`` has ``complete: false``) the
main process appends one JSON line per finished shard to ``OUT/shards.jsonl``
(name, record count, SHA-256 and size of both files, as the worker computed
them right after writing), flushed and fsynced.  The complete manifest holds
the same entries; the journal is deleted then.

A rerun keeps a shard only when both files hash to the digests recorded when
they were written (:func:`kept_shard_problem`).  A shard with no record (its
process died between the rename and the journal line) or with other digests
(damaged, edited) is written again, and a mismatch is reported by name; a
digest is never recomputed from the files and taken as good.  Used by the
dataset and the feature stage alike, as is :func:`write_shard_pair` (a shard's
two files written atomically), kept here, apart from the dataset's executor,
so that a feature worker does not import the simulator.
"""

from __future__ import annotations

import json
import os
from collections.abc import Callable, Iterable
from pathlib import Path
from typing import Any

from synth.dataset.manifest import file_sha256

JOURNAL = "shards.jsonl"
DIGEST_KEYS = ("parquet_sha256", "parquet_bytes", "mcap_sha256", "mcap_bytes")


def read_journal(out: Path) -> dict[str, dict]:
    """Shard name -> entry, from ``out/shards.jsonl`` (a cut-off last line is ignored)."""
    path = Path(out) / JOURNAL
    entries: dict[str, dict] = {}
    try:
        text = path.read_text(encoding="utf-8", errors="replace")
    except FileNotFoundError:
        return entries
    for line in text.splitlines():
        try:
            entry = json.loads(line)
        except ValueError:
            continue
        if isinstance(entry, dict) and isinstance(entry.get("name"), str) and all(
                k in entry for k in DIGEST_KEYS):
            entries[entry["name"]] = entry
    return entries


def journal_recorded(out: Path, recorded: dict[str, dict]) -> None:
    """Journal a complete manifest's digests before the manifest is rewritten as incomplete:
    a rerun interrupted from then on resumes from them instead of redoing every shard."""
    remove_journal(out)
    with ShardJournal(out) as journal:
        journal.record_all(recorded.values())


def remove_journal(out: Path) -> None:
    """Delete a finished run's journal (the complete manifest now holds its entries)."""
    (Path(out) / JOURNAL).unlink(missing_ok=True)


class ShardJournal:
    """Append-only record of finished shards (see the module doc)."""

    def __init__(self, out: Path):
        self.path = Path(out) / JOURNAL
        self._f = open(self.path, "a", encoding="utf-8")

    def record(self, entry: dict) -> None:
        self.record_all([entry])

    def record_all(self, entries: Iterable[dict]) -> None:
        """Several entries with one fsync (a rerun's digests of a complete manifest)."""
        self._f.write("".join(json.dumps(e, sort_keys=True, separators=(",", ":")) + "\n"
                              for e in entries))
        self._f.flush()
        os.fsync(self._f.fileno())

    def close(self) -> None:
        self._f.close()

    def remove(self) -> None:
        self.close()
        remove_journal(self.path.parent)

    def __enter__(self) -> ShardJournal:
        return self

    def __exit__(self, *exc) -> None:
        self.close()


def kept_shard_problem(files: dict[str, Path], expected: dict | None) -> str | None:
    """Why a shard on disk cannot be kept (None: keep it).

    ``files`` maps ``parquet``/``mcap`` to the paths; ``expected`` is the
    recorded entry (journal or complete manifest), None when nothing was recorded.
    """
    if not all(p.is_file() for p in files.values()):
        return "missing"
    if expected is None:
        return "unrecorded"
    for key, path in files.items():
        size = path.stat().st_size
        if size != expected.get(f"{key}_bytes"):
            return f"{path.name} has {size} bytes, {expected.get(f'{key}_bytes')} when written"
        if file_sha256(path) != expected.get(f"{key}_sha256"):
            return f"{path.name}'s SHA-256 differs from the one recorded when it was written"
    return None


def write_shard_pair(pq_path: Path, mc_path: Path, write_parquet: Callable[[Path], Any],
                     write_mcap: Callable[[Path], Any]) -> dict:
    """Write one shard's Parquet and MCAP files atomically; return their digests.

    Each writer gets a temporary name beside its target; both files are
    fsynced, then renamed, Parquet first: a shard counts as done only once its
    MCAP file is in place too (:func:`shard_is_whole`).  On any error the
    temporary files are removed.  Used by the dataset and the feature stage.
    The same as :func:`write_shard_temporaries` then :func:`commit_shard_pair`.
    """
    return commit_shard_pair(write_shard_temporaries(pq_path, mc_path, write_parquet,
                                                     write_mcap))


def write_shard_temporaries(pq_path: Path, mc_path: Path, write_parquet: Callable[[Path], Any],
                            write_mcap: Callable[[Path], Any]) -> dict:
    """The first half of :func:`write_shard_pair`: both files written under temporary names
    beside their targets (removed on any error), not yet fsynced; returns their digests
    (:func:`shard_digests`, the same bytes the targets will hold) and the paths under
    ``"pending"``, for :func:`commit_shard_pair`.

    The halves may run in two processes: a dataset worker writes and hashes, and the
    command's process, which waits on the workers anyway, fsyncs and renames, so that
    the disk's flush (5-30 ms a shard here) does not hold a core idle.  Temporaries that a
    killed run leaves are removed by the rerun, as before."""
    tag = f"{os.getpid()}.tmp"
    pq_tmp = pq_path.with_name(f".{pq_path.name}.{tag}")
    mc_tmp = mc_path.with_name(f".{mc_path.name}.{tag}")
    try:
        write_parquet(pq_tmp)
        write_mcap(mc_tmp)
        digests = shard_digests(pq_tmp, mc_tmp)
    except BaseException:
        pq_tmp.unlink(missing_ok=True)
        mc_tmp.unlink(missing_ok=True)
        raise
    return {**digests, "pending": (str(pq_tmp), str(mc_tmp), str(pq_path), str(mc_path))}


def commit_shard_pair(written: dict) -> dict:
    """The second half of :func:`write_shard_pair`: fsync the two temporaries of
    ``written`` (from :func:`write_shard_temporaries`), rename them onto their targets,
    Parquet first, and return ``written`` without its ``"pending"`` paths.  On an error
    the temporaries are removed."""
    pq_tmp, mc_tmp, pq_path, mc_path = written["pending"]
    try:
        for tmp in (pq_tmp, mc_tmp):
            fd = os.open(tmp, os.O_RDONLY)
            try:
                os.fsync(fd)
            finally:
                os.close(fd)
    except BaseException:
        Path(pq_tmp).unlink(missing_ok=True)
        Path(mc_tmp).unlink(missing_ok=True)
        raise
    os.replace(pq_tmp, pq_path)
    os.replace(mc_tmp, mc_path)
    return {k: v for k, v in written.items() if k != "pending"}


def shard_digests(pq_path: Path, mc_path: Path) -> dict:
    """SHA-256 and size of a shard's two files (the manifest's entry)."""
    return {"parquet_sha256": file_sha256(pq_path), "parquet_bytes": pq_path.stat().st_size,
            "mcap_sha256": file_sha256(mc_path), "mcap_bytes": mc_path.stat().st_size}
