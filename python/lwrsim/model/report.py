"""A robot described in text: its MDH table, parameters, limits and consistency."""

from __future__ import annotations

import numpy as np

from .robot import PARAMS_PER_JOINT, Robot


def robot_report(robot: Robot) -> str:
    """What `lwrsim robot` prints and a report shows of a robot: the MDH table, the
    standard parameters, the limits and each link's consistency check."""
    deg = np.degrees
    lines = [f"{robot.name}: {robot.description}", f"file: {robot.source}", ""]
    lines.append("Modified DH table (Khalil-Kleinfinger)")
    lines.append(f"{'joint':>8} {'sigma':>5} {'alpha(deg)':>10} {'d(m)':>8} {'theta0(deg)':>11} {'r(m)':>8}")
    for name, (sigma, alpha, d, th, r) in zip(robot.joint_names, robot.mdh):
        lines.append(f"{name:>8} {int(sigma):>5} {deg(alpha):>10.2f} {d:>8.4f} {deg(th):>11.2f} {r:>8.4f}")
    g = robot.gravity_vector
    lines.append(f"gravity (world): [{g[0]:g}, {g[1]:g}, {g[2]:g}] m/s^2")
    for label, t in (("base", robot.base), ("tool", robot.tool)):
        lines.append(
            f"{label} transform: translation [{', '.join(f'{x:g}' for x in t[:3, 3])}] m, "
            f"rotation {'identity' if np.allclose(t[:3, :3], np.eye(3)) else np.round(t[:3, :3], 6).tolist()}"
        )
    lines.append("")
    lines.append("Standard parameters (SI; inertia about O_j in frame j)")
    names = [
        "Ia",
        "Fvm",
        "Fcm",
        "offm",
        "XX",
        "XY",
        "XZ",
        "YY",
        "YZ",
        "ZZ",
        "MX",
        "MY",
        "MZ",
        "M",
        "Fvl",
        "Fcl",
        "offl",
    ]
    lines.append(f"{'param':>6} " + " ".join(f"{n:>10}" for n in robot.joint_names))
    chi = robot.parameters().reshape(robot.dof, PARAMS_PER_JOINT)
    for k, name in enumerate(names):
        lines.append(f"{name:>6} " + " ".join(f"{chi[j, k]:>10.5g}" for j in range(robot.dof)))
    lines.append("")
    lines.append("Limits")
    lines.append(f"{'joint':>8} {'q_min':>10} {'q_max':>10} {'qd_max':>10} {'qdd_max':>10} {'tau_max':>9}")
    for j, name in enumerate(robot.joint_names):
        rev = robot.revolute[j]
        f = np.degrees if rev else (lambda x: x)
        u = "deg" if rev else "m"
        lines.append(
            f"{name:>8} {f(robot.q_min[j]):>7.1f}{u:>3} {f(robot.q_max[j]):>7.1f}{u:>3} "
            f"{f(robot.qd_max[j]):>6.1f}{u + '/s':>4} "
            + (f"{f(robot.qdd_max[j]):>6.1f}{u + '/s2':>4} " if np.isfinite(robot.qdd_max[j]) else f"{'unknown':>10} ")
            + f"{robot.tau_max[j]:>5.1f} N*m"
        )
    lines.append("")
    lines.append("Physical consistency (inertia about the centre of mass)")
    lines.append(
        f"{'joint':>8} {'mass(kg)':>9} {'com (m, frame j)':>28} {'principal moments (kg*m^2)':>36} {'triangle':>9}  ok"
    )
    for name, c in zip(robot.joint_names, robot.consistency()):
        com = " ".join(f"{x:>8.4f}" for x in c.com)
        ev = " ".join(f"{x:>11.3e}" for x in c.eigenvalues)
        lines.append(
            f"{name:>8} {c.mass:>9.4f} {com:>28} {ev:>36} {c.triangle_margin:>9.2%}  {'yes' if c.consistent else 'NO'}"
        )
    total = sum(c.mass for c in robot.consistency())
    lines.append(f"total mass {total:.3f} kg")
    return "\n".join(lines)
