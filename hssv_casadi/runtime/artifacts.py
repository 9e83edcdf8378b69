"""Verify the build artifacts in ``generated/`` before anything is loaded from them.

:mod:`hssv_casadi.runtime.library` calls these before it opens a library:

* :func:`read_manifest`: ``manifest.json`` is a JSON object with every key the loader reads,
  of the right type, and no other (:data:`MANIFEST`, read with hssv_casadi/schema.py); anything else is a :class:`~hssv_casadi.errors.LibraryError` naming the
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

from pathlib import Path

from .. import schema
from ..errors import FileFormatError, LibraryError
from . import identity

REBUILD = "make build"

_SHA = schema.Text(max_chars=64)
_NAMES = schema.ListOf(schema.Text(max_chars=64), 1, 4096)
_TEXTS = schema.Table({}, other=schema.Text(max_chars=4096), what="a table of strings")
_IO = schema.ListOf(schema.Table({"name": schema.Text(max_chars=64),
                                  "shape": schema.ListOf(schema.Integer(0, 2**31), 2, 2)},
                                 required=("name", "shape")), 0, 64)
#: manifest.json as codegen/generate.py writes it (identity.make_manifest plus the hashes of
#: the generated files, the sources and the flags): every key, its type; unknown refused.
MANIFEST = schema.Table({
    "manifest_version": schema.Const(identity.MANIFEST_VERSION),
    "casadi_version": schema.Text(max_chars=64),
    "options": schema.Table({"ladrc_order": schema.Integer(1, 6),
                             "sim_chunk": schema.Integer(1, 2**31)},
                            required=("ladrc_order", "sim_chunk")),
    "graph_sha256": _SHA, "c_sha256": _SHA, "driver_sha256": _SHA, "build_id": _SHA,
    "batch_build_id": _SHA, "batch_step_simd_sha256": _SHA,
    "param_names": _NAMES, "cl_states": _NAMES, "signals": _NAMES,
    "functions": schema.Table({}, other=schema.Table({"inputs": _IO, "outputs": _IO},
                                                     required=("inputs", "outputs"))),
    "generated": _TEXTS, "sources": _TEXTS, "cflags": _TEXTS,
}, required=("manifest_version", "casadi_version", "options", "graph_sha256", "c_sha256",
             "driver_sha256", "build_id", "param_names", "cl_states", "signals", "functions",
             "generated", "sources", "cflags"), what="a JSON object")
# (the batch keys are optional here: without them the batch loader refuses the build as
# "no batch library in this build", the simulator's loader does not need them)
#: <lib>.build.json as codegen/record_build.py writes it.
BUILD_RECORD = schema.Table({"library": schema.Text(max_chars=256), "sha256": _SHA,
                             "size": schema.Integer(0), "build_id": _SHA, "cflags": _TEXTS},
                            required=("library", "sha256", "size", "build_id", "cflags"),
                            what="a JSON object")


def refuse(path: Path, why: str) -> LibraryError:
    return LibraryError(f"{path}: {why}. Rebuild it with `{REBUILD}` (in the repository root).")


def read_json_object(path: Path, what: str) -> dict:
    """A JSON object read with the schema layer (size, UTF-8, depth, no NaN or duplicate
    key); a LibraryError naming the file and ``make build`` otherwise."""
    if not path.exists():
        raise refuse(path, f"no {what}")
    try:
        text = schema.read_text(path, what)
    except FileFormatError as exc:
        raise refuse(path, f"unreadable {what} ({exc.allowed}: {exc.value})") from None
    try:
        data = schema.parse_json(text, path, what)
    except FileFormatError as exc:
        raise refuse(path, f"malformed {what} (not JSON: {exc.value})") from None
    if not isinstance(data, dict):
        raise refuse(path, f"malformed {what} (a JSON {type(data).__name__}, not an object)")
    return data


def check_schema(path: Path, data: dict, spec: schema.Table, what: str) -> dict:
    """``data`` checked with ``spec``; a LibraryError naming the file, the key and
    ``make build`` otherwise."""
    try:
        return schema.check(spec, data, path)
    except FileFormatError as exc:
        shown = repr(exc.value)
        shown = shown if len(shown) <= 80 else shown[:70] + "..."
        raise refuse(path, f"malformed {what}: {exc.field} = {shown}, expected "
                           f"{exc.allowed}") from None


def read_manifest(directory: Path) -> dict:
    """``manifest.json`` of ``directory`` as a dict, checked against :data:`MANIFEST`; a
    LibraryError naming the file otherwise."""
    mpath = directory / "manifest.json"
    data = read_json_object(mpath, "generated code (manifest.json)")
    version = data.get("manifest_version")
    if version != identity.MANIFEST_VERSION or isinstance(version, bool):
        raise refuse(mpath, f"manifest version {version!r}, expected "
                            f"{identity.MANIFEST_VERSION}")
    check_schema(mpath, data, MANIFEST, "manifest")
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
        if sha_text(directory / name) != expected:
            what = _DESCRIBE.get(name, "a generated file")
            raise refuse(directory / name, f"{what} does not match its manifest "
                                           f"(missing or edited)")
    if source_root is None or not (source_root / "codegen").is_dir():
        return
    for rel, expected in manifest["sources"].items():
        if not isinstance(rel, str) or not rel.startswith("codegen/") or ".." in rel:
            raise refuse(mpath, f"malformed manifest: source {rel!r}")
        path = source_root / rel
        if sha_text(path) != expected:
            raise LibraryError(f"{path}: changed since the libraries in {directory} were "
                               f"built from it (its hash differs from the manifest's). "
                               f"Rebuild them with `{REBUILD}` (in the repository root).")


_DESCRIBE = {"hssv_step_simd.h": "the translated vector step",
             "hssv_gen.h": "the generated header"}


def sha_text(path: Path) -> str | None:
    """identity.sha256 of the file's text (the manifest hashes text as written), None when
    it is missing, unreadable or not UTF-8 (then it matches no recorded hash)."""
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
    record = read_json_object(rpath, f"build record of the {kind} (written by `make build` "
                                     f"after linking)")
    check_schema(rpath, record, BUILD_RECORD, "build record")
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
