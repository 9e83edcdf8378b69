"""The one schema layer for every file the project reads back.

Run folders (``summary.json``, ``trajectory.npz``), gain files, scenario and sweep TOML, the
manifests and build records of the libraries are read with these functions, and every
refusal is a :class:`~hssv_casadi.errors.FileFormatError` (a ``ParameterError``, an
``HssvError``) naming the file, the field, the value found and what is allowed
(docs/reliability.md, "Files read back"). What is checked:

* **size before reading**: a text file is at most :data:`MAX_TEXT_BYTES`; an ``.npz`` is read
  member by member (:func:`read_npz`), only the members it is expected to have, each member's
  header (dtype, shape, order) checked before its data is read, and the data read up to the
  size the header announces, so the decompressed size is bounded before it is allocated;
* **text** decoded as UTF-8 (strict), with the byte offset of a bad byte;
* **nesting depth** of a JSON or TOML document at most :data:`MAX_DEPTH`, and JSON without
  NaN/Infinity constants or duplicate keys;
* **types exactly**: a boolean is not a number, a string is not a list, a float is not an
  integer count, a TOML date is not a number (:class:`Real`, :class:`Integer`, :class:`Text`,
  :class:`Flag`, :class:`Array`, :class:`ListOf`, :class:`Table`);
* **ranges and finiteness** of numbers (the window of :mod:`hssv_casadi.validation`), the
  shapes of arrays, the choices of strings;
* **keys**: a :class:`Table` refuses an unknown key by name, a missing required one, and two
  keys that conflict (``values`` beside ``low``/``high``).

A spec is a tree of the classes below; :func:`check` walks a parsed document with it and
returns the checked values (numbers as ``float``/``int``). :func:`in_file` turns a
``ParameterError`` a constructor raises while a file is being built into one naming the file.
"""

from __future__ import annotations

import hashlib
import json
import math
import tomllib
import zipfile
import zlib
from contextlib import contextmanager
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from .errors import FileFormatError, ParameterError
from .files import jsonable
from .validation import MAX_MAGNITUDE, memory_budget

#: Largest JSON or TOML file read [bytes] (the largest the project writes, a design with
#: its robustness study, is about 100 KB).
MAX_TEXT_BYTES = 16 * 2**20
#: Deepest nesting of lists and tables in a JSON or TOML document.
MAX_DEPTH = 32
#: Longest string value [characters].
MAX_TEXT_CHARS = 100_000

_MISSING = object()


def refuse(file, field: str, value: object, allowed: str) -> FileFormatError:
    """The error of a file: ``file: field = value is not allowed: expected allowed``."""
    return FileFormatError(str(file), field, value, allowed)


def _join(field: str, key: str) -> str:
    """``field.key``; a key that is not a bare TOML key (``"x0.z"``) in quotes."""
    key = str(key)
    if not key or any(not (c.isalnum() or c in "_-") for c in key):
        key = json.dumps(key)
    return f"{field}.{key}" if field else key


def _type_name(value: object) -> str:
    if isinstance(value, bool):
        return "boolean"
    if isinstance(value, str):
        return "string"
    if isinstance(value, dict):
        return "table"
    if isinstance(value, list):
        return "list"
    if value is None:
        return "null"
    return type(value).__name__


# --------------------------------------------------------------------------------------------
# Specs


class Spec:
    """A node of a schema: ``check(value, file, field)`` returns the checked value."""

    def check(self, value, file, field):  # pragma: no cover - abstract
        raise NotImplementedError


@dataclass(frozen=True)
class Real(Spec):
    """A real number (int or float, never a bool), finite, ``|v| <= MAX_MAGNITUDE``, within
    [lo, hi] (``lo_open``/``hi_open``: the end excluded). Returns a float."""

    lo: float | None = None
    hi: float | None = None
    lo_open: bool = False
    hi_open: bool = False

    def allowed(self) -> str:
        parts = []
        if self.lo is not None:
            parts.append(f"{'>' if self.lo_open else '>='} {self.lo:g}")
        if self.hi is not None:
            parts.append(f"{'<' if self.hi_open else '<='} {self.hi:g}")
        return "a number" + (" " + " and ".join(parts) if parts else "")

    def check(self, value, file, field):
        if isinstance(value, bool) or not isinstance(value, (int, float)):
            raise refuse(file, field, value, f"{self.allowed()} (found a {_type_name(value)})")
        try:
            v = float(value)
        except OverflowError:
            v = math.inf
        if not math.isfinite(v) or abs(v) > MAX_MAGNITUDE:
            raise refuse(file, field, value, f"{self.allowed()}, finite, |value| <= "
                                             f"{MAX_MAGNITUDE:g}")
        if self.lo is not None and (v < self.lo or (self.lo_open and v == self.lo)):
            raise refuse(file, field, value, self.allowed())
        if self.hi is not None and (v > self.hi or (self.hi_open and v == self.hi)):
            raise refuse(file, field, value, self.allowed())
        return v


POSITIVE = Real(0.0, lo_open=True)


@dataclass(frozen=True)
class Integer(Spec):
    """An ``int`` (never a bool or a float) in [lo, hi]."""

    lo: int = 0
    hi: int = 2**63 - 1

    def check(self, value, file, field):
        what = f"an integer in [{self.lo}, {self.hi}]" if self.hi < 2**63 - 1 else \
            f"an integer >= {self.lo}"
        if isinstance(value, bool) or not isinstance(value, int):
            raise refuse(file, field, value, f"{what} (found a {_type_name(value)})")
        if not self.lo <= value <= self.hi:
            raise refuse(file, field, value, what)
        return value


@dataclass(frozen=True)
class Text(Spec):
    """A string (of at most ``max_chars``), one of ``choices`` when given."""

    choices: tuple | None = None
    max_chars: int = MAX_TEXT_CHARS

    def check(self, value, file, field):
        if not isinstance(value, str):
            what = f"one of {self.choices}" if self.choices else "a string"
            raise refuse(file, field, value, f"{what} (found a {_type_name(value)})")
        if self.choices is not None and value not in self.choices:
            raise refuse(file, field, value, f"one of {self.choices}")
        if len(value) > self.max_chars:
            raise refuse(file, field, value, f"a string of at most {self.max_chars} characters")
        return value


@dataclass(frozen=True)
class Flag(Spec):
    """``true`` or ``false``; nothing else (not 0/1, not "yes")."""

    def check(self, value, file, field):
        if not isinstance(value, bool):
            raise refuse(file, field, value, f"true or false (found a {_type_name(value)})")
        return value


@dataclass(frozen=True)
class Null(Spec):
    """JSON ``null`` (None)."""

    def check(self, value, file, field):
        if value is not None:
            raise refuse(file, field, value, "null")


@dataclass(frozen=True)
class Const(Spec):
    """Exactly ``value`` (same type: ``1`` is not ``True``)."""

    value: object
    why: str = ""

    def check(self, value, file, field):
        if type(value) is not type(self.value) or value != self.value:
            raise refuse(file, field, value, f"{self.value!r}{self.why}")
        return value


@dataclass(frozen=True)
class Array(Spec):
    """Nested lists of real numbers of one of ``shapes`` (each leaf a :class:`Real` of
    ``entry``; a string, a bool, a ragged row are refused). Returns a float ndarray."""

    shapes: tuple
    entry: Real = Real()

    def check(self, value, file, field):
        want = " or ".join("x".join(map(str, s)) if len(s) > 1 else f"{s[0]} numbers"
                           for s in self.shapes)
        shape = _shape(value)
        if shape is None or shape not in self.shapes:
            found = "found a " + _type_name(value) if shape is None else \
                f"found shape {'x'.join(map(str, shape)) or 'scalar'}"
            raise refuse(file, field, value, f"a list of {want} ({found})")
        flat: list = []
        _flatten(value, flat)
        for i, v in enumerate(flat):
            self.entry.check(v, file, f"{field}[{_index(i, shape)}]")
        return np.array(flat, dtype=float).reshape(shape)


def _shape(value) -> tuple | None:
    """The shape of a rectangular nest of lists of non-lists, or None (ragged, not a list)."""
    if not isinstance(value, list):
        return None
    if not value or not isinstance(value[0], list):
        return None if any(isinstance(v, list) for v in value) else (len(value),)
    inner = [_shape(v) for v in value]
    if inner[0] is None or any(s != inner[0] for s in inner):
        return None
    return (len(value), *inner[0])


def _flatten(value, out: list) -> None:
    for v in value:
        if isinstance(v, list):
            _flatten(v, out)
        else:
            out.append(v)


def _index(i: int, shape: tuple) -> str:
    return ", ".join(str(k) for k in np.unravel_index(i, shape))


@dataclass(frozen=True)
class ListOf(Spec):
    """A list of ``min_len`` to ``max_len`` items, each checked with ``item``."""

    item: Spec
    min_len: int = 0
    max_len: int = 1_000_000

    def check(self, value, file, field):
        if not isinstance(value, list):
            raise refuse(file, field, value, f"a list (found a {_type_name(value)})")
        if not self.min_len <= len(value) <= self.max_len:
            raise refuse(file, field, value, f"a list of {self.min_len} to {self.max_len} "
                                             f"items (found {len(value)})")
        return [self.item.check(v, file, f"{field}[{i}]") for i, v in enumerate(value)]


@dataclass(frozen=True)
class OneOf(Spec):
    """The first of ``options`` that accepts the value; else refused with ``allowed``."""

    options: tuple
    allowed: str

    def check(self, value, file, field):
        for opt in self.options:
            try:
                return opt.check(value, file, field)
            except FileFormatError:
                continue
        raise refuse(file, field, value, self.allowed)


@dataclass(frozen=True)
class Unread(Spec):
    """A value the reader does not use (a report the writer adds, e.g. a design's robustness
    study): any JSON/TOML value, its depth and size already bounded by the parser."""

    def check(self, value, file, field):
        return value


@dataclass(frozen=True)
class Table(Spec):
    """A table (JSON object, TOML table) with the keys of ``fields`` (each checked with its
    spec); ``required`` keys must be present; of each group in ``exclusive`` at most one key
    may be given (``(("values",), ("low", "high", "n"))``: ``values`` or a range, not both);
    ``other``: the spec of any key not in ``fields`` (None: an unknown key is refused by
    name). Returns a dict of the checked values of the keys present."""

    fields: dict
    required: tuple = ()
    exclusive: tuple = ()
    other: Spec | None = None
    what: str = "a table"
    #: how the allowed keys are named in a refusal (default: the sorted keys of ``fields``)
    keys: str | None = None

    def check(self, value, file, field):
        if not isinstance(value, dict):
            raise refuse(file, field, value, f"{self.what} (found a {_type_name(value)})")
        out = {}
        for key, v in value.items():
            spec = self.fields.get(key, self.other)
            if spec is None:
                keys = self.keys or f"one of the keys {sorted(self.fields)}"
                raise refuse(file, _join(field, key), v,
                             f"{keys} in {field or 'the file'} (unknown key {key!r})")
            out[key] = spec.check(v, file, _join(field, key))
        for key in self.required:
            if key not in value:
                raise refuse(file, _join(field, key), None, f"a value: {key!r} is required "
                                                            f"in {field or 'the file'}")
        for groups in self.exclusive:
            given = [[k for k in g if k in value] for g in groups]
            hit = [g for g in given if g]
            if len(hit) > 1:
                a, b = hit[0][0], hit[1][0]
                raise refuse(file, _join(field, b), value[b],
                             f"not given beside {a!r} ({' or '.join('/'.join(g) for g in groups)}"
                             f", not both)")
        return out


#: A profile table's knots (docs/envelope.md), in scenario and sweep files alike:
#: "T:V,T:V,..." or [[t, v], ...].
KNOTS = OneOf((Text(max_chars=10_000), ListOf(Array(((2,),)), 1, 10_000)),
              "a string \"T:V,T:V,...\" or a list of [t, v] pairs of numbers")


def check(spec: Spec, value, file, field: str = ""):
    """``value`` (a parsed document or part of one) checked with ``spec``."""
    return spec.check(value, str(file), field)


# --------------------------------------------------------------------------------------------
# Reading files


def read_bytes(path, what: str, max_bytes: int = MAX_TEXT_BYTES) -> bytes:
    """The bytes of the file ``path`` (``what`` it should be, for the refusal), refused
    before reading when it is missing, not a regular file or larger than ``max_bytes``."""
    path = Path(path)
    try:
        if not path.is_file():
            raise refuse(path, "", str(path), f"an existing file ({what})")
        size = path.stat().st_size
        if size > max_bytes:
            raise refuse(path, "size", size, f"a {what} of at most {max_bytes} bytes")
        with open(path, "rb") as fh:        # (read(n) allocates n bytes: ask for the size)
            data = fh.read(size + 1)
            if len(data) > size:            # grew since stat: read on, to the bound
                data += fh.read(max_bytes + 1 - len(data))
    except OSError as exc:
        raise refuse(path, "", str(path), f"a readable {what} ({exc.strerror or exc})") from None
    if len(data) > max_bytes:
        raise refuse(path, "size", len(data), f"a {what} of at most {max_bytes} bytes")
    return data


def decode(data: bytes, file, what: str) -> str:
    """``data`` decoded as UTF-8 (strict), refused with the offset of the first bad byte."""
    try:
        return data.decode("utf-8")
    except UnicodeDecodeError as exc:
        raise refuse(file, "", f"byte {data[exc.start:exc.start + 1]!r} at offset {exc.start}",
                     f"a {what} in UTF-8 text ({exc.reason})") from None


def read_text(path, what: str, max_bytes: int = MAX_TEXT_BYTES) -> str:
    """A text file: :func:`read_bytes` then :func:`decode`."""
    return decode(read_bytes(path, what, max_bytes), path, what)


def depth(obj, limit: int = MAX_DEPTH) -> int:
    """Nesting depth of lists/dicts in ``obj`` (a scalar: 0), counted up to ``limit + 1``
    (iteratively: a deep document cannot exhaust the stack)."""
    deepest, stack = 0, [(obj, 0)]
    while stack:
        o, d = stack.pop()
        if isinstance(o, dict):
            o = list(o.values())
        elif not isinstance(o, list):
            continue
        d += 1
        deepest = max(deepest, d)
        if deepest > limit:
            return deepest
        stack.extend((v, d) for v in o)
    return deepest


def _check_depth(data, file, what: str) -> None:
    if depth(data) > MAX_DEPTH:
        raise refuse(file, "", "a document nested deeper than that",
                     f"a {what} nested at most {MAX_DEPTH} levels deep")


def _no_constant(name: str):
    raise ValueError(f"{name} is not a JSON number")


def _pairs(pairs):
    out = {}
    for k, v in pairs:
        if k in out:
            raise ValueError(f"duplicate key {k!r}")
        out[k] = v
    return out


def parse_json(text: str, file, what: str = "JSON file"):
    """``text`` as JSON: no NaN/Infinity, no duplicate key, at most :data:`MAX_DEPTH` deep."""
    try:
        data = json.loads(text, parse_constant=_no_constant, object_pairs_hook=_pairs)
    except RecursionError:
        raise refuse(file, "", "a document nested deeper than that",
                     f"a {what} nested at most {MAX_DEPTH} levels deep") from None
    except ValueError as exc:  # JSONDecodeError, NaN, duplicate key, an int of 4300+ digits
        raise refuse(file, "", _short(exc), f"a {what}: valid JSON") from None
    _check_depth(data, file, what)
    return data


def parse_toml(text: str, file, what: str = "TOML file") -> dict:
    """``text`` as TOML, at most :data:`MAX_DEPTH` deep."""
    try:
        data = tomllib.loads(text)
    except RecursionError:
        raise refuse(file, "", "a document nested deeper than that",
                     f"a {what} nested at most {MAX_DEPTH} levels deep") from None
    except (tomllib.TOMLDecodeError, ValueError) as exc:
        raise refuse(file, "", _short(exc), f"a {what}: valid TOML") from None
    _check_depth(data, file, what)
    return data


def _short(exc: Exception) -> str:
    s = " ".join(str(exc).split())
    return s if len(s) <= 160 else s[:150] + "..."


def load_json(path, what: str = "JSON file", max_bytes: int = MAX_TEXT_BYTES):
    """A JSON file read, decoded and parsed with the checks above."""
    return parse_json(read_text(path, what, max_bytes), path, what)


def load_toml(path, what: str = "TOML file", max_bytes: int = MAX_TEXT_BYTES) -> dict:
    """A TOML file read, decoded and parsed with the checks above."""
    return parse_toml(read_text(path, what, max_bytes), path, what)


@contextmanager
def in_file(file, field: str = ""):
    """Within the block, a ParameterError (a constructor's refusal of a value of the file)
    becomes a FileFormatError naming ``file`` (and ``field`` before the parameter's name)."""
    try:
        yield
    except FileFormatError:
        raise
    except ParameterError as exc:
        name = f"{field}.{exc.name}" if field else exc.name   # the constructor's own name
        raise refuse(file, name, exc.value, exc.allowed) from None


# --------------------------------------------------------------------------------------------
# npz archives


@dataclass(frozen=True)
class Member:
    """An array an ``.npz`` may hold: its dtype kind (``"f"`` float, ``"U"`` text), the
    largest item size [bytes], its number of dimensions."""

    kind: str
    ndim: int
    max_itemsize: int = 8

    def describe(self) -> str:
        kind = {"f": "float64", "U": "unicode text"}.get(self.kind, self.kind)
        return f"a {self.ndim}-d array of {kind} (items of at most {self.max_itemsize} bytes)"


def read_npz(path, members: dict[str, Member], required: tuple[str, ...] = (),
             max_bytes: int | None = None) -> dict[str, np.ndarray]:
    """The arrays of an ``.npz`` (``np.savez``/``savez_compressed``), read safely: only the
    members of ``members`` (another member is refused by name, unread), each member's npy
    header checked (dtype, number of dimensions, C or Fortran order) before its data, and the
    data read up to the size the header announces, the sum held to ``max_bytes``
    (default: the memory budget) before anything is allocated. A corrupted archive
    (not a zip, a bad CRC, a truncated member) is refused with what went wrong."""
    path = Path(path)
    budget = memory_budget() if max_bytes is None else max_bytes
    out: dict[str, np.ndarray] = {}
    try:
        if not path.is_file():
            raise refuse(path, "", str(path), "an existing .npz file")
        with zipfile.ZipFile(path) as zf:
            infos = zf.infolist()
            names = [i.filename for i in infos]
            for info in infos:
                name = info.filename[:-4] if info.filename.endswith(".npy") else None
                if name not in members:
                    raise refuse(path, info.filename, f"{info.file_size} bytes",
                                 f"only the members {sorted(m + '.npy' for m in members)}")
                if names.count(info.filename) > 1:
                    raise refuse(path, info.filename, "twice", "each member once")
            for name in required:
                if name + ".npy" not in names:
                    raise refuse(path, name, None, f"a member {name}.npy "
                                                   f"({members[name].describe()})")
            used = 0
            for info in infos:
                name = info.filename[:-4]
                arr = _read_member(zf, info, members[name], path, name, budget - used)
                used += arr.nbytes
                out[name] = arr
    except FileFormatError:
        raise
    except (zipfile.BadZipFile, zipfile.LargeZipFile, zlib.error, EOFError, OSError,
            NotImplementedError, RuntimeError, ValueError) as exc:
        raise refuse(path, "", f"{type(exc).__name__}: {_short(exc)}",
                     "an uncorrupted .npz archive (as save_run writes it)") from None
    return out


def _read_member(zf, info, spec: Member, path, name, budget: int) -> np.ndarray:
    fmt = np.lib.format
    with zf.open(info) as fh:
        version = fmt.read_magic(fh)
        if version not in ((1, 0), (2, 0), (3, 0)):
            raise refuse(path, name, f"npy format {version}", "npy format 1.0, 2.0 or 3.0")
        try:    # numpy parses the header with tokenize and ast: any of their errors
            shape, fortran, dtype = (fmt.read_array_header_1_0(fh) if version == (1, 0)
                                     else fmt.read_array_header_2_0(fh))
        except Exception as exc:  # noqa: BLE001 - a corrupted header, however it fails
            raise refuse(path, f"{name} header", f"{type(exc).__name__}: {_short(exc)}",
                         "a valid npy header (dtype, order, shape)") from None
        if (dtype.kind != spec.kind or dtype.hasobject or dtype.fields is not None
                or dtype.subdtype is not None or dtype.itemsize > spec.max_itemsize
                or (dtype.kind == "f" and dtype != np.dtype("<f8"))
                or dtype.byteorder == ">"):
            raise refuse(path, f"{name} dtype", str(dtype), spec.describe())
        if len(shape) != spec.ndim or any(n < 0 for n in shape):
            raise refuse(path, f"{name} shape", shape, spec.describe())
        n_bytes = math.prod(shape) * dtype.itemsize
        if n_bytes > budget:
            raise refuse(path, f"{name} shape", shape,
                         f"arrays within the memory budget of {budget} bytes "
                         f"($HSSV_MEMORY_BUDGET): this member alone needs {n_bytes}")
        data = fh.read(n_bytes + 1)
        if len(data) != n_bytes:
            raise refuse(path, name, f"{len(data)} bytes of data",
                         f"{n_bytes} bytes, as its header announces ({shape}, {dtype})")
        fh.read()   # to the end: the zip checks the member's CRC
    arr = np.frombuffer(data, dtype=dtype).reshape(shape, order="F" if fortran else "C")
    return np.array(arr, order="C")              # a writable copy, as np.load gives


def arrays_sha256(arrays: dict[str, np.ndarray]) -> str:
    """SHA-256 of named arrays: for each name in sorted order, the name, dtype, shape and
    C-order bytes (so a change of any of them changes the hash)."""
    h = hashlib.sha256()
    for name in sorted(arrays):
        a = np.ascontiguousarray(arrays[name])
        h.update(f"{name}\0{a.dtype.str}\0{a.shape}\0".encode())
        h.update(a.tobytes())
    return h.hexdigest()


def json_sha256(obj) -> str:
    """SHA-256 of ``obj`` as canonical JSON (sorted keys, :func:`files.jsonable`)."""
    text = json.dumps(jsonable(obj), sort_keys=True, separators=(",", ":"))
    return hashlib.sha256(text.encode()).hexdigest()


__all__ = ["Array", "Const", "Flag", "Integer", "KNOTS", "ListOf", "MAX_DEPTH",
           "MAX_TEXT_BYTES", "Member", "Null", "OneOf", "POSITIVE", "Real", "Spec", "Table",
           "Text", "Unread", "arrays_sha256", "check", "decode", "depth", "in_file",
           "json_sha256", "load_json", "load_toml", "parse_json", "parse_toml", "read_bytes",
           "read_npz", "read_text", "refuse"]
