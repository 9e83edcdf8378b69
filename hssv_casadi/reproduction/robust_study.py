"""The report's robust-certificate study (docs/robust.md): per shipped design and box size,
the region certified with both servo limits for every vehicle of the +-rel box of
(m, L, n, V, sigma, Cx0) at once, beside the nominal region, and its simulation check on the
worst vehicles (studies.robust_checks)."""

from __future__ import annotations

from dataclasses import dataclass

from ..analysis.saturation.robust_box import ParameterBox
from ..runtime.batch import load_batch
from ..studies import saturation_checks as sc
from ..studies.robust_checks import robust_study

#: Box sizes of the report (relative half-widths) and the starts per worst vehicle.
RELS = (0.02, 0.10)
STARTS_PER_VEHICLE = 4


@dataclass(frozen=True)
class RobustStudy:
    """Rows {name, box, nominal, robust (or None and the reason), ratio_to_nominal, check}."""

    rows: tuple
    rels: tuple

    def as_dict(self) -> dict:
        """JSON-ready."""
        return {"rels": list(self.rels), "rows": list(self.rows)}


def robust_certificate_study(model=None, rels=RELS, designs=sc.SHIPPED,
                             n_per_vehicle: int = STARTS_PER_VEHICLE) -> RobustStudy:
    """Every design of ``designs`` at every box size of ``rels``."""
    batch = load_batch(None if model is None else model.directory) if n_per_vehicle else None
    rows = []
    for name, loop in sc.shipped_loops(None, tuple(designs)):
        for rel in rels:
            rows.append(robust_study(name, loop, ParameterBox.relative(loop.params, rel),
                                     n_per_vehicle=n_per_vehicle, model=batch))
    return RobustStudy(rows=tuple(rows), rels=tuple(rels))


__all__ = ["RobustStudy", "robust_certificate_study", "RELS", "STARTS_PER_VEHICLE"]
