"""Symbolic HSSV model: pure CasADi expressions, no I/O, no solver."""
