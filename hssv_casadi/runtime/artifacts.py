"""Verify the build artifacts in ``generated/`` before anything is loaded from them.

:mod:`hssv_casadi.runtime.library` calls these before it opens a library:

* :func:`read_manifest`: ``manifest.json`` is a JSON object with every key the loader reads,
  of the right type; anything else is a :class:`~hssv_casadi.base.errors.LibraryError` naming the
  file and ``make build`` (never an AttributeError or KeyError);
* :func:`check_inputs`: the hashes of every input of the libraries recorded by
  ``codegen/generate.py`` (the generated C and headers, the hand-written sources under
  ``codegen/``) against the files on disk, so a changed ``codegen/sim_driver.c`` or
  ``batch_driver.c`` is detected, naming the file;
* :func:`check_library_file`: the library's own SHA-256 and size, recorded by ``make`` after
  linking (``<lib>.build.json``, :file:`codegen/record_build.py`), against the file, BEFORE
  ``dlopen``: a truncated library (which would kill the process with SIGBUS inside dlopen)
  or one with a flipped byte is refused, and so is a library linked with other compiler
  flags than the code was generated for.
"""

from __future__ import annotations

import json
from pathlib import Path

from ..base.errors import LibraryError
from ..codegen import identity

REBUILD = "make build"

#: The keys of manifest.json the loader reads, with their types.
_MANIFEST_KEYS: dict[str, type | tuple[type, ...]] = {
    "manifest_version": int, "casadi_version": str, "options": dict, "graph_sha256": str,
    "c_sha256": str, "driver_sha256": str, "build_id": str, "param_names": list,
    "cl_states": list, "signals": list, "functions": dict, "generated": dict, "sources": dict,
    "cflags": dict,
}
_RECORD_KEYS: dict[str, type] = {"library": str, "sha256": str, "size": int, "build_id": str,
                                 "cflags": dict}


def refuse(path: Path, why: str) -> LibraryError:
    """The LibraryError for an artifact at ``path``: ``why``, and the command that rebuilds it."""
    return LibraryError(f"{path}: {why}. Rebuild it with `{REBUILD}` (in the repository root).")


def _read_json_object(path: Path, what: str) -> dict:
    try:
        text = path.read_text()
    except FileNotFoundError:
        raise refuse(path, f"no {what}") from None
    except (OSError, UnicodeDecodeError) as exc:
        raise refuse(path, f"unreadable {what} ({exc})") from None
    try:
        data = json.loads(text)
    except json.JSONDecodeError as exc:
        raise refuse(path, f"malformed {what} (not JSON: {exc})") from None
    if not isinstance(data, dict):
        raise refuse(path, f"malformed {what} (a JSON {type(data).__name__}, not an object)")
    return data


def _check_keys(path: Path, data: dict, keys: dict, what: str) -> None:
    for key, typ in keys.items():
        if key not in data:
            raise refuse(path, f"malformed {what}: no {key!r}")
        if not isinstance(data[key], typ) or isinstance(data[key], bool):
            raise refuse(path, f"malformed {what}: {key!r} is a {type(data[key]).__name__}")


def read_manifest(directory: Path) -> dict:
    """``manifest.json`` of ``directory`` as a dict, every key the loader reads present and of
    its type; a LibraryError naming the file otherwise."""
    mpath = directory / "manifest.json"
    data = _read_json_object(mpath, "generated code (manifest.json)")
    version = data.get("manifest_version")
    if version != identity.MANIFEST_VERSION:
        raise refuse(mpath, f"manifest version {version!r}, expected "
                            f"{identity.MANIFEST_VERSION}")
    _check_keys(mpath, data, _MANIFEST_KEYS, "manifest")
    opts = data["options"]
    if set(opts) != {"ladrc_order", "sim_chunk"} or not all(
            isinstance(v, int) and not isinstance(v, bool) for v in opts.values()):
        raise refuse(mpath, f"malformed manifest: options {opts!r}")
    return data


def _sha_file(path: Path) -> str | None:
    try:
        return identity.sha256_bytes(path.read_bytes())
    except OSError:
        return None


def check_inputs(directory: Path, manifest: dict, source_root: Path | None) -> None:
    """Every generated file of ``directory`` and every source under ``source_root/codegen``
    (when that folder exists: a source checkout) has the hash the manifest recorded."""
    mpath = directory / "manifest.json"
    for name, expected in manifest["generated"].items():
        if not isinstance(name, str) or "/" in name or name.startswith("."):
            raise refuse(mpath, f"malformed manifest: generated file {name!r}")
        if _sha_text(directory / name) != expected:
            what = _DESCRIBE.get(name, "a generated file")
            raise refuse(directory / name, f"{what} does not match its manifest "
                                           f"(missing or edited)")
    if source_root is None or not (source_root / "codegen").is_dir():
        return
    for rel, expected in manifest["sources"].items():
        if not isinstance(rel, str) or not rel.startswith("codegen/") or ".." in rel:
            raise refuse(mpath, f"malformed manifest: source {rel!r}")
        path = source_root / rel
        if _sha_text(path) != expected:
            raise LibraryError(f"{path}: changed since the libraries in {directory} were "
                               f"built from it (its hash differs from the manifest's). "
                               f"Rebuild them with `{REBUILD}` (in the repository root).")


_DESCRIBE = {"hssv_step_simd.h": "the translated vector step",
             "hssv_gen.h": "the generated header"}


def _sha_text(path: Path) -> str | None:
    # The manifest hashes text as written (identity.sha256 of the str).
    try:
        return identity.sha256(path.read_text())
    except (OSError, UnicodeDecodeError):
        return None


def check_library_file(lib_path: Path, manifest: dict, id_key: str,
                       kind: str = "library") -> None:
    """The library file is the one ``make`` linked for this manifest: its build record
    (``<lib>.build.json``) names this manifest's build id and flags, and the file has the
    recorded size and SHA-256. Call before ``dlopen``."""
    rpath = lib_path.with_name(lib_path.name + identity.BUILD_RECORD_SUFFIX)
    record = _read_json_object(rpath, f"build record of the {kind} (written by `make build` "
                                      f"after linking)")
    _check_keys(rpath, record, _RECORD_KEYS, "build record")
    if record["build_id"] != manifest[id_key]:
        raise refuse(lib_path, f"stale {kind}: built from {record['build_id'][:16]}, the "
                               f"generated code is {manifest[id_key][:16]}")
    flags = manifest.get("cflags") or {}
    if flags and record["cflags"] != flags:  # {}: generate.py was run by hand, without flags
        raise refuse(lib_path, f"compiled with other flags than the code was generated for "
                               f"({record['cflags']!r}, manifest {flags!r})")
    try:
        size = lib_path.stat().st_size
    except OSError as exc:
        raise refuse(lib_path, f"unreadable library ({exc})") from None
    if size != record["size"]:
        raise refuse(lib_path, f"corrupted or truncated library: {size} bytes, {rpath.name} "
                               f"records {record['size']}")
    if _sha_file(lib_path) != record["sha256"]:
        raise refuse(lib_path, f"corrupted library: its SHA-256 differs from the one "
                               f"{rpath.name} recorded when it was linked")
