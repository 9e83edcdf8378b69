"""The specification a worst-case search falsifies: signal temporal logic over one run, and its
quantitative semantics (robustness) computed vectorised from a batch's metrics
(docs/falsification.md §2).

Every part is a predicate on a dimensionless signal, so that the conjunction (the minimum of
the parts' robustness) compares like with like:

=============  ==========================================  =================================
part           STL                                         robustness from the run's metrics
=============  ==========================================  =================================
divergence     G_[0,T] (lw < 0), lw = log10(|w| / W)       log10(W / max|w|)
planing        G_[0,T] (wn < 1), wn = |w| / w_onset        1 - max|w| / w_onset
servo          G_[0,T] (an < 1 and rn < 1)                 1 - max(max|delta| / delta_max,
               an = max_i |delta_i| / delta_max,                   max|delta'| / rate_max)
               rn = max_i |delta_i'| / rate_max
settling       F_[T,T] (en < 1), en = |z - r| / tol        1 - |z(T) - r(T)| / tol
=============  ==========================================  =================================

The planing part is exact because the transom's immersion argument ``L|w|/(R V) - R'``
(docs/model.md §4) is increasing in ``|w|`` at constant parameters: ``G (h' = 0)`` holds iff
``max|w| < w_onset = R' R V / L``, and its robustness in ``|w|`` units is a positive multiple
of ``1 - max|w|/w_onset``. Each robustness is the STL quantitative semantics of its formula on
the sampled signal (rows 0..n_steps of the RK4 loop), because the batch engine's peaks are
maxima over the same rows; :func:`hssv_casadi.studies.falsification_rtamt.rtamt_robustness` evaluates the same formula on a
trajectory with ``rtamt``, and the tests check the two agree.

A run that left the engine's sane bounds (divergence, docs/batch.md) has no last sample; its
robustness is capped at ``-(T - t_div) / T`` (earlier divergence is worse, always < 0).
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from ..base import vectors as layout
from ..base.errors import ParameterError
from ..runtime.batch import BatchResult
from ..runtime.checks import DEFAULT_BOUNDS

#: The parts a spec may combine, in the order they are reported.
SPEC_PARTS: tuple[str, ...] = ("divergence", "planing", "servo", "settling")
#: The default spec: no divergence, no planing contact, settled at the end of the run. The
#: servo part is left out by default: with limited servos it is >= 0 by construction (the
#: servo cannot pass its limits) and 0 whenever it saturates, which hides the other parts.
DEFAULT_SPEC: tuple[str, ...] = ("divergence", "planing", "settling")
#: The |w| bound of the divergence part [m/s]: the batch engine's sane bound on w
#: (:data:`hssv_casadi.runtime.checks.DEFAULT_BOUNDS`), so "violated" is "diverged" as the
#: Monte Carlo counts it.
W_DIVERGENCE = DEFAULT_BOUNDS["w"]
#: The settling tolerance on |z(T) - r| [m]: a fifth of the 5 cm start of the paper's runs.
SETTLE_TOL = 0.01
#: |w| below this counts as this in the log of the divergence part [m/s] (log10(0) = -inf).
W_FLOOR = 1.0e-12


@dataclass(frozen=True)
class Spec:
    """A conjunction of :data:`SPEC_PARTS` with their thresholds.

    Attributes
    ----------
    parts : tuple of str
        The parts (each one of :data:`SPEC_PARTS`, no repeats).
    w_divergence : float
        W of the divergence part [m/s].
    settle_tol : float
        tol of the settling part [m].
    """

    parts: tuple[str, ...] = DEFAULT_SPEC
    w_divergence: float = W_DIVERGENCE
    settle_tol: float = SETTLE_TOL

    def __post_init__(self) -> None:
        if (not isinstance(self.parts, tuple) or not self.parts
                or any(p not in SPEC_PARTS for p in self.parts)
                or len(set(self.parts)) != len(self.parts)):
            raise ParameterError("spec", self.parts,
                                 f"a non-empty tuple of distinct parts of {SPEC_PARTS}")
        for name in ("w_divergence", "settle_tol"):
            v = getattr(self, name)
            if isinstance(v, bool) or not isinstance(v, (int, float)) or not (
                    math.isfinite(v) and v > 0.0):
                raise ParameterError(f"spec.{name}", v, "a positive finite number")

    def formula(self, t_final: float) -> str:
        """The spec as ``rtamt`` STL text for a run of ``t_final`` seconds (from t = 0)."""
        text = {"divergence": "always(lw < 0)", "planing": "always(wn < 1)",
                "servo": "always((an < 1) and (rn < 1))",
                "settling": f"eventually[{t_final!r}:{t_final!r}](en < 1)"}
        return " and ".join(f"({text[p]})" for p in self.parts)


def parse_spec(text: str, **thresholds) -> Spec:
    """The Spec of ``text``: ``"default"``, ``"all"`` or a comma list of :data:`SPEC_PARTS`.

    Parameters
    ----------
    text : str
        e.g. ``"divergence"``, ``"divergence,planing"``.
    **thresholds
        ``w_divergence`` [m/s], ``settle_tol`` [m].

    Returns
    -------
    Spec
        The conjunction.

    Raises
    ------
    ParameterError
        An unknown part, an empty list, a repeat or a bad threshold.
    """
    if not isinstance(text, str):
        raise ParameterError("spec", text, f"'default', 'all' or a comma list of {SPEC_PARTS}")
    if text == "default":
        parts = DEFAULT_SPEC
    elif text == "all":
        parts = SPEC_PARTS
    else:
        parts = tuple(p.strip() for p in text.split(","))
    return Spec(parts=parts, **thresholds)


@dataclass(frozen=True)
class RunMetrics:
    """What the robustness needs of n runs, one value (or row) a run (SI, radians).

    Attributes
    ----------
    peak_w : (n,) max |w| over the rows kept, and over the state that left the bounds [m/s]
    peak_angle : (n,) max over both servos of max |delta| [rad]
    peak_rate : (n,) max over both servos of max |delta'| [rad/s]
    final_error : (n,) z - r at the last row [m]
    diverged_at_s : (n,) time the run left its bounds [s], NaN where it did not
    w_onset, delta_max, rate_max : (n,) each run's planing onset [m/s] and servo limits
    t_final : float, the horizon [s]
    """

    peak_w: np.ndarray
    peak_angle: np.ndarray
    peak_rate: np.ndarray
    final_error: np.ndarray
    diverged_at_s: np.ndarray
    w_onset: np.ndarray
    delta_max: np.ndarray
    rate_max: np.ndarray
    t_final: float

    def __len__(self) -> int:
        return self.peak_w.shape[0]

    @property
    def diverged(self) -> np.ndarray:
        """(n,) bool: the run left its sane bounds."""
        return ~np.isnan(self.diverged_at_s)


def limits_of(params) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """(w_onset [m/s], delta_max [rad], rate_max [rad/s]) of each Params of ``params``."""
    return (np.array([p.vehicle.planing_onset_w for p in params]),
            np.array([p.actuators.delta_max for p in params]),
            np.array([p.actuators.rate_max for p in params]))


def metrics_from_batch(res: BatchResult, t_final: float) -> RunMetrics:
    """The :class:`RunMetrics` of a batch run on Params objects (``res.params``)."""
    if res.params is None:
        raise ParameterError("res.params", None, "a batch run on Params objects")
    m = res.metric
    div = res.diverged
    w_exit = np.abs(res.x_final[:, layout.index(res.state_names, "w")])
    peak_w = np.where(div, np.fmax(m("peak_abs_w"), w_exit), m("peak_abs_w"))
    onset, dmax, rmax = limits_of(res.params)
    return RunMetrics(
        peak_w=peak_w,
        peak_angle=np.fmax(m("peak_delta_c"), m("peak_delta_f")),
        peak_rate=np.fmax(m("peak_delta_c_rate"), m("peak_delta_f_rate")),
        final_error=m("z_final") - res.depth_setpoints,
        diverged_at_s=res.diverged_at_s, w_onset=onset, delta_max=dmax, rate_max=rmax,
        t_final=float(t_final))


def robustness(spec: Spec, met: RunMetrics) -> dict[str, np.ndarray]:
    """Each part's robustness and their conjunction ``"total"``, vectorised over the runs.

    Parameters
    ----------
    spec : Spec
        The parts and thresholds.
    met : RunMetrics
        The runs' metrics.

    Returns
    -------
    dict
        part -> (n,) robustness (dimensionless; > 0 satisfied, < 0 violated), and
        ``"total"`` -> (n,) their minimum, capped at ``-(T - t_div)/T`` for a diverged run.
    """
    out = {}
    for part in spec.parts:
        if part == "divergence":
            r = np.log10(spec.w_divergence / np.fmax(met.peak_w, W_FLOOR))
        elif part == "planing":
            r = 1.0 - met.peak_w / met.w_onset
        elif part == "servo":
            r = 1.0 - np.fmax(met.peak_angle / met.delta_max, met.peak_rate / met.rate_max)
        else:
            r = 1.0 - np.abs(met.final_error) / spec.settle_tol
        out[part] = r
    total = np.min(np.vstack([out[p] for p in spec.parts]), axis=0)
    div = met.diverged
    cap = -(met.t_final - np.where(div, met.diverged_at_s, 0.0)) / met.t_final
    out["total"] = np.where(div, np.fmin(total, np.fmin(cap, -1e-12)), total)
    return out
