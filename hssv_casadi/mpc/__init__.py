"""Constrained nonlinear MPC on the project's CasADi graphs (docs/mpc.md)."""
