"""Flight code (docs/flight-code.md): ``export`` (a controller Function as self-contained C99
with the init/step/reset API), ``sampled_designs`` (this branch's sampled designs),
``output_feedback`` (control/estimation's controllers as exportable designs), ``sampled_loop``
(the plant period and the Python-hosted loop), ``harness`` (the C loop and its build),
``target`` (the Cortex-M7 build and its sizes)."""
