"""The one validation layer at the public boundary: numbers, arrays, counts, memory.

Every public constructor and entry point (Params and its parts, simulate, the batch, sweeps,
the CLI) checks what the user gave with these functions before any work, and a bad value
raises :class:`~hssv_casadi.base.errors.ParameterError` naming the field, the value and what is
allowed. What is checked (docs/reliability.md says why):

* **real numbers only**: ``int``, ``float`` and the numpy integer and float scalars. A string
  (``"80"``), bytes, ``None``, a complex number and a boolean (``True`` is not a speed) are
  refused, never coerced;
* **finite and of a sane magnitude**: every parameter lies within ``|v| <= MAX_MAGNITUDE``
  and every strictly positive one is ``>= MIN_POSITIVE``, so that no product or quotient of
  the model (polynomials of modest degree in the parameters) can overflow to Inf or NaN;
* **arrays of the right shape** with real, finite entries (no ragged rows, no strings, no
  complex entries silently made real);
* **integer counts** (steps, rows, record interval) are integers, never booleans or floats,
  within the C ``long`` the compiled loops take, and the memory a run will allocate is
  checked against :func:`memory_budget` before it is allocated.
"""

from __future__ import annotations

import ctypes
import dataclasses
import math
import numbers
import os

import numpy as np

from .errors import ParameterError

#: Largest magnitude of any real parameter (see the module docstring).
MAX_MAGNITUDE = 1.0e12
#: Smallest value of a strictly positive parameter.
MIN_POSITIVE = 1.0e-12
#: Largest value of the C ``long`` the compiled loops count steps and rows with.
C_LONG_MAX = 2 ** (8 * ctypes.sizeof(ctypes.c_long) - 1) - 1
#: Default budget for one allocation of results [bytes]; ``$HSSV_MEMORY_BUDGET`` overrides.
DEFAULT_MEMORY_BUDGET = 4 * 2**30


def memory_budget() -> int:
    """Bytes one run may allocate for its results: ``$HSSV_MEMORY_BUDGET`` (an integer number
    of bytes) if set, else :data:`DEFAULT_MEMORY_BUDGET` (4 GiB)."""
    env = os.environ.get("HSSV_MEMORY_BUDGET")
    if env is None:
        return DEFAULT_MEMORY_BUDGET
    try:
        v = int(env)
    except ValueError:
        raise ParameterError("$HSSV_MEMORY_BUDGET", env, "an integer number of bytes") from None
    if v < 1:
        raise ParameterError("$HSSV_MEMORY_BUDGET", env, "an integer number of bytes >= 1")
    return v


def _is_real_scalar(value: object) -> bool:
    if isinstance(value, (bool, np.bool_)):
        return False
    return isinstance(value, (numbers.Real, np.integer, np.floating))


def real(name: str, value: object, allowed: str = "a number") -> float:
    """``value`` as a float if it is a finite real number of sane magnitude (not a string,
    bytes, bool, None or complex), else a ParameterError naming ``name``.

    >>> real("Vehicle.V", 80)
    80.0
    """
    if not _is_real_scalar(value):
        raise ParameterError(name, value, f"{allowed} (a real number: an int or float, "
                                          f"not {type(value).__name__})")
    try:
        v = float(value)  # type: ignore[arg-type]
    except (OverflowError, ValueError, TypeError):
        raise ParameterError(name, value, f"a finite {allowed}") from None
    if not math.isfinite(v):
        raise ParameterError(name, value, f"a finite {allowed}")
    if abs(v) > MAX_MAGNITUDE:
        raise ParameterError(name, value, f"{allowed} with |value| <= {MAX_MAGNITUDE:g}")
    return v


def positive(name: str, value: object) -> float:
    """A real number in [MIN_POSITIVE, MAX_MAGNITUDE].

    >>> positive("dt", 1e-4)
    0.0001
    """
    v = real(name, value, "a number > 0")
    if v <= 0.0:
        raise ParameterError(name, value, "a number > 0")
    if v < MIN_POSITIVE:
        raise ParameterError(name, value, f"a number > 0 and >= {MIN_POSITIVE:g}")
    return v


def nonnegative(name: str, value: object) -> float:
    """A real number in [0, MAX_MAGNITUDE]."""
    v = real(name, value, "a number >= 0")
    if v < 0.0:
        raise ParameterError(name, value, "a number >= 0")
    return v


def nonzero(name: str, value: object) -> float:
    """A real number with MIN_POSITIVE <= |value| <= MAX_MAGNITUDE."""
    v = real(name, value, "a number != 0")
    if v == 0.0:
        raise ParameterError(name, value, "a number != 0")
    if abs(v) < MIN_POSITIVE:
        raise ParameterError(name, value, f"a number != 0 with |value| >= {MIN_POSITIVE:g}")
    return v


def flag(name: str, value: object) -> bool:
    """``True`` or ``False`` (numpy booleans too); nothing else is a flag."""
    if not isinstance(value, (bool, np.bool_)):
        raise ParameterError(name, value, "True or False")
    return bool(value)


def integer(name: str, value: object, *, lo: int = 0, hi: int = C_LONG_MAX,
            allowed: str | None = None) -> int:
    """An ``int`` (or numpy integer, never a bool or a float) in [lo, hi]; ``hi`` defaults to
    the C ``long`` of the compiled loops.

    >>> integer("record_every", 10, lo=1)
    10
    """
    what = allowed or (f"an integer in [{lo}, {hi}]" if hi != C_LONG_MAX
                       else f"an integer >= {lo}")
    if isinstance(value, (bool, np.bool_)) or not isinstance(value, (int, np.integer)):
        raise ParameterError(name, value, what)
    v = int(value)
    if not lo <= v <= hi:
        raise ParameterError(name, value, what if v <= C_LONG_MAX
                             else f"{what} and <= {C_LONG_MAX} (the C long)")
    return v


def real_array(name: str, value: object, shapes: tuple[tuple[int, ...], ...],
               describe: str | None = None) -> np.ndarray:
    """``value`` as a float array of one of ``shapes``, with real, finite entries of sane
    magnitude; refuses strings, booleans, complex entries, ragged rows, None.

    >>> real_array("x0", [0.05, 0, 0, 0], ((4,),)).shape
    (4,)
    """
    want = describe or " or ".join(f"an array of shape {s}" for s in shapes)
    if isinstance(value, (str, bytes, dict, set)) or value is None:
        raise ParameterError(name, value, f"{want} of real numbers")
    try:
        a = np.asarray(value)
    except (ValueError, TypeError, OverflowError):  # ragged, or not array-like
        raise ParameterError(name, value, f"{want} of real numbers") from None
    if a.dtype.kind not in "iuf":
        raise ParameterError(name, value, f"{want} of real numbers (found "
                                          f"{_kind_name(a)} entries)")
    if a.shape not in shapes:
        small = not isinstance(value, np.ndarray) and a.size <= 64
        shown = value if small else f"array of shape {a.shape}"
        raise ParameterError(name, shown, f"{want} (found shape {a.shape})")
    with np.errstate(over="ignore", invalid="ignore"):
        a = a.astype(float)
    if not np.all(np.isfinite(a)):
        raise ParameterError(name, value, f"{want} of finite numbers")
    if a.size and float(np.max(np.abs(a))) > MAX_MAGNITUDE:
        raise ParameterError(name, value, f"{want} with entries of |value| <= "
                                          f"{MAX_MAGNITUDE:g}")
    return a


def _kind_name(a: np.ndarray) -> str:
    return {"b": "boolean", "c": "complex", "U": "string", "S": "bytes",
            "O": "mixed or non-numeric", "M": "datetime", "m": "timedelta"}.get(
        a.dtype.kind, str(a.dtype))


def allocation(name: str, value: object, n_rows: int, row_bytes: int, what: str) -> None:
    """Refuse, before allocating, a result of ``n_rows`` rows of ``row_bytes`` bytes that does
    not fit the C ``long`` or :func:`memory_budget`; ``name``/``value`` are what the user set
    that asks for it (e.g. ``dt``)."""
    if n_rows > C_LONG_MAX:
        raise ParameterError(name, value, f"a {what} of at most {C_LONG_MAX} rows (the C long); "
                                          f"this asks for {n_rows}")
    need = n_rows * row_bytes
    budget = memory_budget()
    if need > budget:
        raise ParameterError(name, value, f"a {what} within the memory budget of "
                                          f"{_bytes(budget)} ($HSSV_MEMORY_BUDGET); this asks "
                                          f"for {_bytes(need)} ({n_rows} rows): record fewer "
                                          f"rows (record_every) or a shorter horizon")


def _bytes(n: int) -> str:
    for unit in ("B", "KiB", "MiB", "GiB", "TiB"):
        if n < 1024 or unit == "TiB":
            return f"{n:.3g} {unit}" if unit != "B" else f"{n} B"
        n /= 1024
    return f"{n} B"  # pragma: no cover


def changed_fields(obj: object, names: tuple[str, ...]) -> list[str]:
    """The fields among ``names`` whose value differs from the dataclass default: the ones
    a user set, to name in a refusal that involves several fields."""
    fields = {f.name: f for f in dataclasses.fields(obj)}  # type: ignore[arg-type]
    out = []
    for n in names:
        f = fields[n]
        default = f.default if f.default is not dataclasses.MISSING else None
        if getattr(obj, n) != default:
            out.append(n)
    return out
