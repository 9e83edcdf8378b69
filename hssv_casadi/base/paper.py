"""Every number Bai & Song 2022 prints that this code uses or compares against, cited once.

These are the paper's values, exactly as printed (including its printing errors, which
docs/model.md lists with the fix used): presets and reference values for comparison, never
defaults chosen silently. Units SI and radians unless the name says otherwise.
"""

from __future__ import annotations

#: The requested closed-loop poles of the pole-placement design (section 3.1) [1/s].
PAPER_POLES = (-5.0, -15.0, -58.0, -178.0)

#: The paper's printed gain (its Eq. 32), exactly as printed: rows [delta_c, delta_f],
#: columns [z, w, q, theta]. It does NOT place PAPER_POLES on any form of this model
#: (docs/model.md §6): a preset for comparison, never a default.
PAPER_K = ((100.1615, -1.2001, -3.2425, -50.02),
           (-3.4707, 0.4148, 1.0375, 62.8821))

#: The condition number the paper reports for its K (section 3.1).
PAPER_KAPPA_F = 6.2895e5

#: The region-of-attraction numbers (section 3.3, Eqs. 32, 37, 38): sector bounds beta
#: (global and on |y| <= y_max), y_max [m/s], the Riccati eps, the level c3 and the matrix P.
PAPER_ROA = {
    "beta_global": 85.0,
    "beta_interval": 76.0,
    "y_max": 3.5,
    "eps": 0.02,
    "c3": 21.3611,
    "P": [[0.0, 0.0, 0.0, 0.0],
          [0.0, 1.7987, -0.5388, -0.0082],
          [0.0, -0.5388, 0.2496, 0.0038],
          [0.0, -0.0082, 0.0038, 0.0114]],
    "K": [list(row) for row in PAPER_K],
}

#: The LADRC of section 5.1: p = 2, b = 10, omega_c = 6 rad/s, omega_o = 8 rad/s, k_Y = 3.
PAPER_B = 10.0
PAPER_OMEGA_C = 6.0
PAPER_OMEGA_O = 8.0
PAPER_K_Y = 3.0
