"""Studies: one scenario run many times over its variations, on every core or on
a Ray cluster.

    import lwrsim
    from lwrsim import study
    result = lwrsim.batch("joint", study.grid(controller__omega=[20, 40, 60]))
    result = lwrsim.batch("joint", study.monte_carlo(200, 1, {"model": study.link_scale(0.9, 1.1)}))

The variations (variations.py: `grid`, `monte_carlo` and its distributions),
the batch that runs them (batches.py: `batch`, `Batch`), study files (studyfile.py:
`Study`, what `lwrsim sweep` runs) and the Ray backend (ray.py)."""

from .batches import Batch, BatchInterrupted, batch
from .studyfile import Study, builtin_studies, run_study
from .variations import BatchError, Distribution, choice, grid, identified, link_scale, monte_carlo, normal, uniform

__all__ = [
    "Batch",
    "BatchError",
    "BatchInterrupted",
    "Distribution",
    "Study",
    "batch",
    "builtin_studies",
    "choice",
    "grid",
    "identified",
    "link_scale",
    "monte_carlo",
    "normal",
    "run_study",
    "uniform",
]
