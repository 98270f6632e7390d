"""Small robots for the simulator tests: a one-joint arm about the vertical axis."""

import numpy as np

from lwrsim import _core


def single_joint(inertia=1.0, fv=0.0, fc=0.0, tau_max=1e3, qd_max=10.0):
    """One revolute joint about z (gravity does no work), massless link, all of its
    inertia in the drive (Ia), friction split evenly between motor and link."""
    chi = np.zeros(17)
    chi[0] = inertia  # Ia
    chi[1], chi[2] = fv / 2, fc / 2  # Fvm, Fcm
    chi[14], chi[15] = fv / 2, fc / 2  # Fvl, Fcl
    limits = np.array([[-10.0, 10.0, qd_max, np.inf, tau_max]])
    mdh = np.zeros((1, 5))
    return _core.Robot("one", ["J1"], mdh, chi, limits, [0.0, 0.0, -9.81], np.eye(4), np.eye(4))
