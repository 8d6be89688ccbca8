"""The dataset manifest, ``OUT/manifest.json``: what the folder holds and from what.

Keys: ``format`` (``gearcm-dataset/2``; ``/1`` before, whose Parquet waveform columns
are list<float32>: read too, :mod:`synth.dataset.waveforms`), ``identity`` (spec hash, package
version, simulator and its calibration-table hash: a folder whose identity
differs holds another dataset), ``spec`` (the normalised spec), ``n_scenarios``,
``records_per_shard``, ``complete`` (false while a run is under way or was
interrupted), and when complete ``shards``: per shard its name, first scenario
index, record count and the SHA-256 and size of its Parquet and MCAP files.
No timestamps, hosts or worker counts: the manifest is byte-identical
whenever the data are.
"""

from __future__ import annotations

import hashlib
import json
from pathlib import Path

from synth.exceptions import InputError
from synth.files import atomic_write_bytes  # noqa: F401  (re-exported)

#: The layout this version writes: /2 holds each Parquet waveform as the bytes of its
#: float32 samples (a binary column), /1 (before) as list<float32>.
FORMAT = "gearcm-dataset/2"
#: The layouts this version reads.
FORMATS = ("gearcm-dataset/1", FORMAT)
MANIFEST = "manifest.json"
#: A shard's name: also its file names, so it may never be a path.
SHARD_NAME_PATTERN = "^part-[0-9]{5,12}$"
#: A manifest larger than this is refused unread [bytes] (10^6 shards take ~300 MB).
MAX_MANIFEST_BYTES = 1 << 30
_SHA = {"type": "string", "pattern": "^[0-9a-f]{64}$"}
_COUNT = {"type": "integer", "minimum": 0}


def shard_schema(count: str) -> dict:
    """JSON schema of a shard entry; ``count`` is ``records`` (datasets) or ``rows`` (features)."""
    return {
        "type": "object",
        "required": ["name", count, "parquet_sha256", "parquet_bytes", "mcap_sha256",
                     "mcap_bytes"],
        "properties": {"name": {"type": "string", "pattern": SHARD_NAME_PATTERN},
                       count: _COUNT, "first_index": _COUNT,
                       "parquet_sha256": _SHA, "parquet_bytes": _COUNT,
                       "mcap_sha256": _SHA, "mcap_bytes": _COUNT},
    }



#: JSON schema of ``manifest.json`` (checked before any of it is used).
MANIFEST_SCHEMA = {
    "type": "object",
    "required": ["format", "identity", "spec", "n_scenarios", "records_per_shard", "complete"],
    "properties": {
        "format": {"enum": list(FORMATS)},
        "identity": {"type": "object", "additionalProperties": {"type": "string"}},
        "spec": {"type": "object"},
        "n_scenarios": _COUNT,
        "records_per_shard": {"type": "integer", "minimum": 1},
        "channels": {"type": "array", "items": {"type": "string"}},
        "complete": {"type": "boolean"},
        "failed": {"type": "string"},
        "shards": {"type": "array", "items": shard_schema("records")},
    },
}


def dumps(manifest: dict) -> bytes:
    return (json.dumps(manifest, sort_keys=True, indent=1, allow_nan=False) + "\n").encode()


def write_manifest(out_dir: Path, manifest: dict) -> None:
    atomic_write_bytes(Path(out_dir) / MANIFEST, dumps(manifest))


def check_against_schema(doc: object, schema: dict, path: Path | str) -> None:
    """InputError naming ``path`` and the first place where ``doc`` breaks ``schema``.

    The schemas are the project's own (no ``$ref``, nothing fetched).
    """
    from jsonschema import Draft202012Validator
    from jsonschema.exceptions import best_match

    err = best_match(Draft202012Validator(schema).iter_errors(doc))
    if err is not None:
        where = "/".join(str(p) for p in err.absolute_path) or "(top level)"
        raise InputError(f"{path}: not a valid manifest: at {where}: {err.message[:200]}")


def load_json_file(path: Path, what: str, limit: int = MAX_MANIFEST_BYTES) -> tuple[object, bytes]:
    """Parse a small JSON file (refusing huge, non-UTF-8, deeply nested or non-JSON ones)."""
    try:
        size = path.stat().st_size
        if size > limit:
            raise InputError(f"{path}: {size} bytes is too large for a {what}")
        raw = path.read_bytes()
    except IsADirectoryError:
        raise InputError(f"{path}: is a folder, not a {what}") from None
    try:
        return json.loads(raw.decode("utf-8")), raw
    except (UnicodeDecodeError, ValueError) as exc:
        raise InputError(f"{path}: not a readable {what} ({type(exc).__name__}: "
                         f"{str(exc)[:120]})") from None
    except RecursionError:
        raise InputError(f"{path}: not a readable {what} (nested too deeply)") from None


def read_manifest(out_dir: str | Path) -> dict | None:
    """The manifest of ``out_dir``, validated against :data:`MANIFEST_SCHEMA`; None if none."""
    path = Path(out_dir) / MANIFEST
    if not path.exists():
        return None
    manifest, _ = load_json_file(path, f"{FORMAT} manifest")
    if not isinstance(manifest, dict) or manifest.get("format") not in FORMATS:
        found = manifest.get("format") if isinstance(manifest, dict) else None
        raise InputError(f"{path}: not a gearcm dataset manifest of a layout this version "
                         f"reads ({', '.join(FORMATS)})"
                         + (f"; it says format {str(found)[:80]!r}" if found else ""))
    check_against_schema(manifest, MANIFEST_SCHEMA, path)
    return manifest


def file_sha256(path: Path) -> str:
    h = hashlib.sha256()
    with open(path, "rb") as f:
        for block in iter(lambda: f.read(1 << 20), b""):
            h.update(block)
    return h.hexdigest()
