"""State-feedback design: robust pole placement (``placement``) on a BFGS minimiser
(``optimise``), rate-penalised LQR (``lqr``), LADRC/LESO design (``ladrc_design``) and the
robustness of a gain (``robustness``)."""
