"""``hssv plot``'s work: saved runs (``hssv simulate --out DIR``) loaded and drawn side by
side into one PNG."""

from __future__ import annotations

from pathlib import Path

from ..plotting.figures import save
from ..plotting.saved_runs_figure import runs_figure
from ..runtime.saved_runs import SavedRun, load_run


def plot_saved_runs(folders, out, title: str = "Saved runs") -> list[SavedRun]:
    """Load the runs saved in ``folders``, draw them side by side and write the PNG ``out``;
    the loaded runs, in order."""
    saved = [load_run(d) for d in folders]
    save(runs_figure(saved, title), Path(out))
    return saved
