"""Linear analysis: exact linearisation from the CasADi Jacobians (``linearize``), level trim
(``trim``), minimal realisations (``minimal``) and eigenvalue conditioning (``conditioning``)."""
