"""How large each study of ``make reproduce`` is, as one options object passed in (not module
globals a test patches): :data:`FULL` is the report's size, :data:`QUICK` runs every study's
code on a few cases, starts and samples (the reproduce test, ``hssv reproduce --size quick``).
The numbers of a quick report are not the report's: its summary says which size it is."""

from __future__ import annotations

from dataclasses import dataclass, field

from ..base.errors import ParameterError
from ..control.scheduling import DESIGNS
from ..scenarios.paper_runs import PULSE_GRID
from ..studies.saturation_checks import HULL_CASES, SaturationSize
from ..studies.roa_study import ROA_CHECK_SAMPLES, ROA_GRID
from .design_study import ROBUSTNESS_SAMPLES
from .envelope_study import LMI_ITERATIONS, N_MC, N_MC_SAT_LMI
from .falsification_study import MC_PLANTS, MPC_MC_PLANTS, MPC_SEARCH_BUDGET, SEARCH_BUDGET
from ..studies.falsification import DESIGNS as FALSIFY_DESIGNS
from .mpc_study import MC_RUNS
from .robust_mpc_study import MANOEUVRE_T, N_VEHICLES
from .robust_study import RELS, STARTS_PER_VEHICLE
from .paper_scenarios import OFF_DESIGN_SPEEDS
from . import sensor_study as sensor
from .shipped_sweeps import SHIPPED_GRID, SHIPPED_MC


@dataclass(frozen=True, kw_only=True)
class StudySize:
    """The sizes of every study of :data:`hssv_casadi.reproduction.compute.STUDIES`.

    Parameters
    ----------
    name : str
        "full" or "quick" (recorded in ``summary.json`` as ``study_size``).
    saturation : SaturationSize
        The saturation study's cases, simulated starts and grids.
    roa_samples : int
        Simulated starts inside, and again on the boundary of, each Riccati ROA estimate.
    roa_grid : int
        Points per axis of the ROA study's empirical slices.
    robustness_samples : int
        Plants of the robust-design section's +-10 % sampling.
    sweep_grid : int
        Points per axis of the shipped ROA maps.
    sweep_mc : int
        Plants of each shipped Monte Carlo (and of the memory on/off Monte Carlo).
    envelope_mc, envelope_mc_sat_lmi : int
        Plants of the envelope Monte Carlo (sat-lmi apart).
    mpc_mc_runs : int
        Plants of the MPC's Monte Carlo (one closed loop of 400 solves each).
    mpc_speeds : tuple of float
        The speeds [m/s] of the MPC's off-design runs (its model stays at 75 m/s); the
        headline's table has a column a speed of the state feedbacks' (60 and 90 m/s), so
        both sizes keep these.
    mpc_pulse_grid : tuple of float
        The pulse amplitudes [m/s^2] the MPC's largest survived pulse walks through.
    envelope_lmi_designs : tuple of str
        The designs whose rate-bounded LMI is bisected and proved along the profile.
    envelope_lmi_iterations : tuple of int
        Bisection steps of the gridded decays and of the proved one.
    robust_mpc_vehicles : int
        Vehicles of the robust MPC's manoeuvre (the onset's worst corner first).
    robust_mpc_t_final : float
        The manoeuvre's length [s] (a multiple of the MPC period).
    falsify_budget, falsify_mc : int
        Runs of each batch design's worst-case search and plants of its Monte Carlo.
    falsify_mpc_budget, falsify_mpc_mc : int
        The same for the MPC (one simulate_mpc a run).
    falsify_designs : tuple of str
        The designs searched.
    sensor_designs, sensor_suites, sensor_rates, sensor_levels : tuple
        The sensor study's grid (docs/estimation.md §7).
    sensor_run_cases : tuple or None
        Its nonlinear runs, (design, suite, rate) each; None: the whole grid at noise level 1.
    sensor_cert_cases : tuple
        Its certificates, (design, suite, rate) each.
    robust_rels : tuple of float
        The box sizes of the robust-certificate study (docs/robust.md).
    robust_starts : int
        Starts on 0.99 x the robust region's boundary per worst vehicle.
    """

    name: str
    saturation: SaturationSize = field(default_factory=SaturationSize)
    roa_samples: int = ROA_CHECK_SAMPLES
    roa_grid: int = ROA_GRID
    robustness_samples: int = ROBUSTNESS_SAMPLES
    sweep_grid: int = SHIPPED_GRID
    sweep_mc: int = SHIPPED_MC
    envelope_mc: int = N_MC
    envelope_mc_sat_lmi: int = N_MC_SAT_LMI
    mpc_mc_runs: int = MC_RUNS
    mpc_speeds: tuple = OFF_DESIGN_SPEEDS
    mpc_pulse_grid: tuple = PULSE_GRID
    envelope_lmi_designs: tuple = DESIGNS
    envelope_lmi_iterations: tuple = LMI_ITERATIONS
    robust_mpc_vehicles: int = N_VEHICLES
    robust_mpc_t_final: float = MANOEUVRE_T
    falsify_budget: int = SEARCH_BUDGET
    falsify_mc: int = MC_PLANTS
    falsify_mpc_budget: int = MPC_SEARCH_BUDGET
    falsify_mpc_mc: int = MPC_MC_PLANTS
    falsify_designs: tuple = FALSIFY_DESIGNS
    sensor_designs: tuple = sensor.DESIGNS
    sensor_suites: tuple = sensor.SUITES
    sensor_rates: tuple = sensor.RATES
    sensor_levels: tuple = sensor.NOISE_LEVELS
    sensor_run_cases: tuple | None = None
    sensor_cert_cases: tuple = sensor.CERT_CASES
    robust_rels: tuple = RELS
    robust_starts: int = STARTS_PER_VEHICLE

    def __post_init__(self) -> None:
        if self.name not in ("full", "quick"):
            raise ParameterError("StudySize.name", self.name, "'full' or 'quick'")
        if not set(self.envelope_lmi_designs) <= set(DESIGNS) or not self.envelope_lmi_designs:
            raise ParameterError("StudySize.envelope_lmi_designs", self.envelope_lmi_designs,
                                 f"some of {DESIGNS}")
        if not isinstance(self.saturation, SaturationSize):
            raise ParameterError("StudySize.saturation", self.saturation, "a SaturationSize")
        if not set(self.falsify_designs) <= set(FALSIFY_DESIGNS) or not self.falsify_designs:
            raise ParameterError("StudySize.falsify_designs", self.falsify_designs,
                                 f"some of {FALSIFY_DESIGNS}")
        for f in ("roa_samples", "roa_grid", "robustness_samples", "sweep_grid", "sweep_mc",
                  "envelope_mc", "envelope_mc_sat_lmi", "mpc_mc_runs", "falsify_budget",
                  "falsify_mc", "falsify_mpc_budget", "falsify_mpc_mc"):
            v = getattr(self, f)
            if isinstance(v, bool) or not isinstance(v, int) or v < 2:
                raise ParameterError(f"StudySize.{f}", v, "an integer >= 2")
        v = self.robust_mpc_vehicles
        if isinstance(v, bool) or not isinstance(v, int) or v < 1:
            raise ParameterError("StudySize.robust_mpc_vehicles", v, "an integer >= 1")
        t = self.robust_mpc_t_final
        if isinstance(t, bool) or not isinstance(t, (int, float)) or not 0.0 < t <= 10.0:
            raise ParameterError("StudySize.robust_mpc_t_final", t, "a time in (0, 10] s")


#: ``make reproduce``'s sizes: the numbers of report.md, docs/ and the README.
FULL = StudySize(name="full")
#: The same code on a few of everything (minutes, not tens of minutes).
QUICK = StudySize(
    name="quick",
    saturation=SaturationSize(n_samples=16, grid=5, scan=6, tradeoff_alphas=(1.0, 2.0),
                              hull_cases=HULL_CASES[:1], sos_cases=((2.0, 0),),
                              contraction_etas=(0.9, 1.05)),
    roa_samples=16, roa_grid=5, robustness_samples=100, sweep_grid=7, sweep_mc=40,
    envelope_mc=4, envelope_mc_sat_lmi=2, mpc_mc_runs=6,
    mpc_pulse_grid=PULSE_GRID[::3], envelope_lmi_designs=DESIGNS[:1],
    envelope_lmi_iterations=(2, 1), robust_mpc_vehicles=2, robust_mpc_t_final=0.4,
    falsify_budget=24, falsify_mc=24, falsify_mpc_budget=2, falsify_mpc_mc=2,
    falsify_designs=("ladrc", "mpc"), sensor_designs=("lqr-rate",),
    sensor_suites=("depth", "depth+pitch+q"), sensor_rates=(1000.0,), sensor_levels=(1.0,),
    sensor_run_cases=(("lqr-rate", "depth+pitch+q", 1000.0),), sensor_cert_cases=(),
    robust_rels=(0.10,), robust_starts=1)
SIZES = {"full": FULL, "quick": QUICK}

__all__ = ["StudySize", "FULL", "QUICK", "SIZES"]
