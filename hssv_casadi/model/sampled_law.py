"""The generic sampled controller ``hssv_ctrl_linear``: its parameter vector ``pc`` and packer.

A discrete linear output-feedback law, run at the controller's sample instants
(docs/sensors.md §5)::

    dy      = y - y0
    u       = u0 + Cu xhat + Dy dy + Dr r
    xhat+   = Ac xhat + By dy + Br r + Bu (u - u0) + cx

with ``y`` the measurement (at most :data:`NY_MAX` entries, padded with zeros), ``r`` = [depth
reference [m], its rate [m/s]], ``xhat`` the controller's state (at most :data:`NXH_MAX`,
padded), ``u`` the two servo commands [rad]. The form covers a static output feedback
(Dy only), an observer-based state feedback with a steady-state Kalman filter in current-
estimator form (``Cu = K (I - M C)``, ``Dy = K M``, ``Ac = A (I - M C)``, ``By = A M``,
``Bu = B``; ``cx = B (u0 - u_trim)`` when the filter runs in deviations from a trim that is
not the law's own offset) and a discretised LESO + LADRC. Every matrix is in ``pc``, padded
to the fixed maximum sizes, so a new design or suite needs no recompile.
"""

from __future__ import annotations

import casadi as ca
import numpy as np

from ..base.errors import ParameterError

#: Largest measurement vector and controller state of the compiled law.
NY_MAX = 6
NXH_MAX = 8
NU = 2
NR = 2

#: The blocks of pc, in order: (name, rows, columns); each block row-major.
PC_BLOCKS: tuple[tuple[str, int, int], ...] = (
    ("u0", NU, 1), ("y0", NY_MAX, 1), ("Ac", NXH_MAX, NXH_MAX), ("By", NXH_MAX, NY_MAX),
    ("Br", NXH_MAX, NR), ("Bu", NXH_MAX, NU), ("Cu", NU, NXH_MAX), ("Dy", NU, NY_MAX),
    ("Dr", NU, NR), ("cx", NXH_MAX, 1),
)


def _offsets() -> dict[str, tuple[int, int, int]]:
    out, k = {}, 0
    for name, r, c in PC_BLOCKS:
        out[name] = (k, r, c)
        k += r * c
    return out


#: name -> (offset in pc, rows, columns).
PC_OFFSETS = _offsets()
#: Length of pc.
N_PC: int = sum(r * c for _, r, c in PC_BLOCKS)


def law(y, r, xhat, pc):
    """(u, xhat_next) of the law for CasADi (or numpy) vectors of the padded sizes."""
    def blk(name):
        k, nr, nc = PC_OFFSETS[name]
        if isinstance(pc, np.ndarray):
            return pc[k:k + nr * nc].reshape(nr, nc)
        return ca.reshape(pc[k:k + nr * nc], nc, nr).T     # row-major
    dy = y - blk("y0")
    u = blk("u0") + blk("Cu") @ xhat + blk("Dy") @ dy + blk("Dr") @ r
    xn = blk("Ac") @ xhat + blk("By") @ dy + blk("Br") @ r + blk("Bu") @ (u - blk("u0")) \
        + blk("cx")
    return u, xn


def function() -> ca.Function:
    """``hssv_ctrl_linear``: (y[6], r[2], xhat[8], pc) -> (u[2], xhat_next[8])."""
    y = ca.SX.sym("y", NY_MAX)
    r = ca.SX.sym("r", NR)
    xhat = ca.SX.sym("xhat", NXH_MAX)
    pc = ca.SX.sym("pc", N_PC)
    u, xn = law(y, r, xhat, pc)
    return ca.Function("hssv_ctrl_linear", [y, r, xhat, pc], [u, xn],
                       ["y", "r", "xhat", "pc"], ["u", "xhat_next"])


def pack(*, ny: int, nxh: int, u0=None, y0=None, Ac=None, By=None, Br=None, Bu=None,
         Cu=None, Dy=None, Dr=None, cx=None) -> np.ndarray:
    """The flat pc of a law with ``ny`` measurements and ``nxh`` controller states.

    Each matrix is given at its true size (``Ac`` nxh x nxh, ``By`` nxh x ny, ``Br`` nxh x 2,
    ``Bu`` nxh x 2, ``Cu`` 2 x nxh, ``Dy`` 2 x ny, ``Dr`` 2 x 2; ``u0`` 2, ``y0`` ny, ``cx``
    nxh); None
    is zero. Padded with zeros to the compiled sizes. A wrong shape or a non-finite entry is a
    ParameterError naming the block.

    Parameters
    ----------
    ny, nxh : int
        Measurements (1 .. NY_MAX) and controller states (0 .. NXH_MAX).
    u0, y0, Ac, By, Br, Bu, Cu, Dy, Dr, cx : array_like, optional
        The law's blocks (module docstring).

    Returns
    -------
    numpy.ndarray
        pc (:data:`N_PC`,).
    """
    if isinstance(ny, bool) or not isinstance(ny, int) or not 1 <= ny <= NY_MAX:
        raise ParameterError("ny", ny, f"an integer in [1, {NY_MAX}]")
    if isinstance(nxh, bool) or not isinstance(nxh, int) or not 0 <= nxh <= NXH_MAX:
        raise ParameterError("nxh", nxh, f"an integer in [0, {NXH_MAX}]")
    true = {"u0": (NU, 1), "y0": (ny, 1), "Ac": (nxh, nxh), "By": (nxh, ny), "Br": (nxh, NR),
            "Bu": (nxh, NU), "Cu": (NU, nxh), "Dy": (NU, ny), "Dr": (NU, NR), "cx": (nxh, 1)}
    given = dict(u0=u0, y0=y0, Ac=Ac, By=By, Br=Br, Bu=Bu, Cu=Cu, Dy=Dy, Dr=Dr, cx=cx)
    pc = np.zeros(N_PC)
    for name, (k, nr, nc) in PC_OFFSETS.items():
        v = given[name]
        if v is None:
            continue
        a = np.asarray(v, dtype=float)
        want = true[name]
        if a.size != want[0] * want[1] or (a.ndim == 2 and a.shape != want):
            raise ParameterError(f"pc.{name}", a.shape, f"shape {want[0]}x{want[1]}")
        if not np.all(np.isfinite(a)):
            raise ParameterError(f"pc.{name}", v, "finite entries")
        block = np.zeros((nr, nc))
        block[:want[0], :want[1]] = a.reshape(want)
        pc[k:k + nr * nc] = block.ravel()
    return pc


def unpack(pc) -> dict[str, np.ndarray]:
    """The padded blocks of a pc, by name."""
    pc = np.asarray(pc, dtype=float)
    if pc.shape != (N_PC,):
        raise ParameterError("pc", pc.shape, f"a vector of {N_PC} numbers")
    return {n: pc[k:k + r * c].reshape(r, c) for n, (k, r, c) in PC_OFFSETS.items()}
