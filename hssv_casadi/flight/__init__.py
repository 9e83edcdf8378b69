"""Flight code: what leaves the toolchain to run elsewhere (docs/flight-code.md, docs/fmu.md):
``export`` (a controller Function as self-contained C99 with the init/step/reset API),
``sampled_designs`` (the shipped designs sampled), ``output_feedback`` (control/estimation's
controllers as exportable designs), ``sampled_loop`` (the plant period and the Python-hosted
loop), ``harness`` (the C loop and its build), ``target`` (the Cortex-M7 build and its sizes),
``fmu`` (the plant and the closed loop as FMUs: FMI 2.0 co-simulation around the generated C,
FMI 3.0 model exchange through CasADi's DaeBuilder)."""
