"""Analysis checked by simulation: a certificate is never trusted alone. The ROA checks and
empirical maps (``roa_checks``, ``roa_maps``), the circle-criterion ROA study (``roa_study``),
the checks of the certificates with the servo limits (``saturation_checks``, ``limited_runs``),
the necessary condition on strict regions (``contraction``) and the +-10 % Monte Carlo
(``monte_carlo``)."""
