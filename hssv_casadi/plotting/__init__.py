"""Figures from result objects, never re-running the model (``figures``), and saved runs side
by side (``saved_runs_figure``). Degrees in plots, labelled."""
