"""Loops whose speed varies: the rate-bounded parameter-dependent Lyapunov LMI
(``lpv_stability``) and rigorous interval enclosures of CasADi graphs (``interval``)."""
