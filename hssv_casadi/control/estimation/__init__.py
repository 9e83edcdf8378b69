"""Sampled output feedback: every design's controller from a sensor suite as a CasADi Function
``hssv_ctrl_<kind>`` (``output_feedback``), its numpy reference (``reference``), and the
Python-hosted sampled loop (``sampled_loop``); docs/estimation.md."""
