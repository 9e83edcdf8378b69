"""Flight code: what leaves the toolchain to run elsewhere. ``fmu`` writes the plant and the
closed loop as Functional Mock-up Units (FMI 2.0 co-simulation around the generated C, FMI 3.0
model exchange of both through CasADi's DaeBuilder; docs/fmu.md)."""
