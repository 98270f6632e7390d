"""Dynamic identification (`lwrsim.identify`): the procedure and its result
(procedure.py: `identify`, `Identification`, `Measurements`), the physically
consistent fit (consistent.py), the validation that tests extrapolation
(validation.py), the excitation trajectories (excitation.py), the identified
robot written as a robot file (robotfile.py) and what `lwrsim identify` writes
(report.py)."""

from .procedure import (
    ExtrapolationWarning,
    Identification,
    IdentificationError,
    Measurements,
    identify,
    identify_measurements,
    load_measurements,
)

__all__ = [
    "ExtrapolationWarning",
    "Identification",
    "IdentificationError",
    "Measurements",
    "identify",
    "identify_measurements",
    "load_measurements",
]
