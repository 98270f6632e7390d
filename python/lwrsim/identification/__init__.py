"""Parts of the identification (`lwrsim.identify`): the physically consistent
fit (consistent.py), the validation that chooses its settings (validation.py)
and the excitation trajectories (excitation.py)."""
