"""Physically consistent least squares: the weighted least-squares fit of the
standard parameters subject to, per link, a positive definite pseudo-inertia
matrix (Wensing, Kim, Slotine 2017), friction coefficients and drive inertias
>= 0 and optional user bounds, regularised toward the a-priori model by the
log-determinant (Bregman) divergence between pseudo-inertias (Lee, Wensing,
Park 2019). A semidefinite program with exponential cones, given to the
Clarabel interior-point solver directly (its conic form is small: no modelling
layer to compile).

    J = [[Σ, h], [hᵀ, m]],  Σ = ½ tr(I) 1 - I (∫ r rᵀ dm about O_j),  h = MS,  m = M

J ≻ 0 is exactly m > 0 and a positive definite inertia about the centre of mass
that meets the triangle inequality strictly (its Schur complement
Σ - h hᵀ / m is the second moment about the centre of mass).
"""

from __future__ import annotations

import math
import warnings

import numpy as np

from ..errors import UsageError
from ..model.robot import PARAM_NAMES, PARAMS_PER_JOINT

INERTIAL = ("XX", "XY", "XZ", "YY", "YZ", "ZZ", "MX", "MY", "MZ", "M")
NONNEGATIVE = ("Ia", "Fvm", "Fcm", "Fvl", "Fcl")
# J̃ = L⁻¹ J L⁻ᵀ ⪰ EPS_PSD 1 (J0 = L Lᵀ the a-priori link's): a strict margin,
# since the robot file refuses links on the boundary (MuJoCo too); relative to
# the a-priori link, so a link may shrink to a thousandth of it, not further.
EPS_PSD = 1e-3


class SolverWarning(UserWarning):
    """The convex solver reported an inaccurate solution (the report says so)."""


def pseudo_inertia(chi_link: np.ndarray) -> np.ndarray:
    """4 × 4 pseudo-inertia of one joint's standard parameters."""
    p = dict(zip(PARAM_NAMES, chi_link))
    i = np.array([[p["XX"], p["XY"], p["XZ"]], [p["XY"], p["YY"], p["YZ"]], [p["XZ"], p["YZ"], p["ZZ"]]])
    j = np.zeros((4, 4))
    j[:3, :3] = 0.5 * np.trace(i) * np.eye(3) - i
    j[:3, 3] = j[3, :3] = [p["MX"], p["MY"], p["MZ"]]
    j[3, 3] = p["M"]
    return j


def bregman(j: np.ndarray, j0: np.ndarray) -> float:
    """Log-det divergence D(J‖J0) = -log det(J0⁻¹ J) + tr(J0⁻¹ J) - 4 (>= 0, 0 iff J = J0)."""
    a = np.linalg.solve(j0, j)
    sign, logdet = np.linalg.slogdet(a)
    return float(np.inf if sign <= 0 else -logdet + np.trace(a) - 4.0)


def _svec(m: np.ndarray) -> np.ndarray:
    """Clarabel's PSD-triangle vector: upper triangle column by column, the
    off-diagonal entries times √2."""
    k = m.shape[0]
    return np.array([m[i, j] * (1.0 if i == j else math.sqrt(2.0)) for j in range(k) for i in range(j + 1)])


class ConsistentProblem:
    """The SDP for one robot and one choice of free parameters, set up once;
    `solve(h, g, lam)` for any data reduced to its normal equations (`reduce`;
    u the free parameters, scaled) and any regularisation weight λ:

        min uᵀH u - 2 gᵀu + λ Σ_links D(J_j(u) ‖ J0_j)
        s.t. J_j(u) ⪰ ε_j 1, friction and drive inertias >= 0, user bounds.

    log det J (in D) is the usual conic form: [[J, Z], [Zᵀ, diag Z]] ⪰ 0 with Z
    lower triangular and t_i <= log Z_ii (exponential cones), so
    Σ t_i <= log det J at the optimum.
    """

    def __init__(self, robot, free: np.ndarray, bounds: dict | None = None):
        n = robot.dof
        self.robot = robot
        self.chi0 = robot.parameters()
        self.free = np.asarray(free, dtype=bool)
        self.index = np.flatnonzero(self.free)
        nv = len(self.index)
        self.nv = nv
        # Variables scaled by the a-priori magnitude (masses at least 0.1 kg,
        # the rest at least 0.01), so the solver sees numbers of order one.
        scale = np.array(
            [max(abs(x), 0.1 if PARAM_NAMES[c % PARAMS_PER_JOINT] == "M" else 1e-2) for c, x in enumerate(self.chi0)]
        )
        self.scale = scale[self.index]
        pos = {int(c): i for i, c in enumerate(self.index)}
        unknown = set(bounds or {}) - set(robot.joint_names)
        if unknown:
            raise UsageError(f"bounds: unknown joint(s) {sorted(unknown)} (joints: {robot.joint_names})")

        def affine(j, fn):
            """fn(chi_link) linear in the link's parameters -> (constant, {u index: coefficient})."""
            o = PARAMS_PER_JOINT * j
            link0 = np.where(self.free[o : o + PARAMS_PER_JOINT], 0.0, self.chi0[o : o + PARAMS_PER_JOINT])
            const = fn(link0)
            coef = {}
            for k in range(PARAMS_PER_JOINT):
                if self.free[o + k]:
                    e = np.zeros(PARAMS_PER_JOINT)
                    e[k] = self.scale[pos[o + k]]
                    coef[pos[o + k]] = fn(e) - fn(np.zeros(PARAMS_PER_JOINT))
            return const, coef

        # Linear inequalities a·u + c >= 0 (rows), and the 4x4 PSD blocks.
        lin_a, lin_c = [], []

        def geq(const, coef):
            row = np.zeros(nv)
            for i, v in coef.items():
                row[i] = v
            lin_a.append(row)
            lin_c.append(float(const))

        self.psd = []  # per link: (j, constant J̃, {i: B̃_i})
        for j in range(n):
            o = PARAMS_PER_JOINT * j
            for name in NONNEGATIVE:
                c = o + PARAM_NAMES.index(name)
                if self.free[c]:
                    geq(0.0, {pos[c]: 1.0})
            if not any(self.free[o + PARAM_NAMES.index(k)] for k in INERTIAL):
                continue
            # Each link's J in the frame of its a-priori one: J̃ = L⁻¹ J L⁻ᵀ with
            # J0 = L Lᵀ. Congruence keeps J ⪰ 0, makes J0 the identity (every link's
            # cone of order one, however small the link) and D(J‖J0) = D(J̃‖1).
            j0 = pseudo_inertia(self.chi0[o : o + PARAMS_PER_JOINT])
            linv = np.linalg.inv(np.linalg.cholesky(j0))
            const, coef = affine(j, lambda chi, linv=linv: linv @ pseudo_inertia(chi) @ linv.T)
            self.psd.append((j, const, coef))
            b = (bounds or {}).get(robot.joint_names[j], {})
            get = {k: (lambda chi, k=k: chi[PARAM_NAMES.index(k)]) for k in INERTIAL}
            if "mass" in b:
                lo, hi = (float(v) for v in b["mass"])
                cm, am = affine(j, get["M"])
                geq(cm - lo, am)
                geq(hi - cm, {i: -v for i, v in am.items()})
            for key, sign in (("com_min", 1.0), ("com_max", -1.0)):
                if key in b:
                    for axis, lim in zip(("MX", "MY", "MZ"), b[key]):
                        # sign · (MS - lim · M) >= 0
                        def fn(chi, axis=axis, lim=float(lim), sign=sign):
                            return sign * (chi[PARAM_NAMES.index(axis)] - lim * chi[PARAM_NAMES.index("M")])

                        geq(*affine(j, fn))
        self.lin_a = np.array(lin_a).reshape(-1, nv)
        self.lin_c = np.array(lin_c)
        self._cache: dict[bool, tuple] = {}

    def _constraints(self, regularised: bool):
        """A, b, cones over x = [u, (Z_j lower triangle (10), t_j (4)) per link]."""
        if regularised in self._cache:
            return self._cache[regularised]
        import clarabel
        import scipy.sparse as sp

        nv = self.nv
        extra = 14 * len(self.psd) if regularised else 0
        nx = nv + extra
        blocks_a, blocks_b, cones = [], [], []
        if len(self.lin_a):
            a = np.zeros((len(self.lin_a), nx))
            a[:, :nv] = -self.lin_a
            blocks_a.append(a)
            blocks_b.append(self.lin_c)
            cones.append(clarabel.NonnegativeConeT(len(self.lin_a)))
        tril = [(r, c) for r in range(4) for c in range(r + 1)]
        for l, (_j, const, coef) in enumerate(self.psd):  # noqa: E741 - l: the link, as in the docs
            eps = EPS_PSD
            # J̃(u) - ε 1 ⪰ 0
            a = np.zeros((10, nx))
            for i, bm in coef.items():
                a[:, i] = -_svec(bm)
            blocks_a.append(a)
            blocks_b.append(_svec(const - eps * np.eye(4)))
            cones.append(clarabel.PSDTriangleConeT(4))
            if not regularised:
                continue
            zoff = nv + 14 * l
            # [[J, Z], [Zᵀ, diag Z]] ⪰ 0
            m0 = np.zeros((8, 8))
            m0[:4, :4] = const
            a = np.zeros((36, nx))
            for i, bm in coef.items():
                m = np.zeros((8, 8))
                m[:4, :4] = bm
                a[:, i] = -_svec(m)
            for k, (r, c) in enumerate(tril):
                m = np.zeros((8, 8))
                m[r, 4 + c] = m[4 + c, r] = 1.0
                if r == c:
                    m[4 + r, 4 + r] = 1.0
                a[:, zoff + k] = -_svec(m)
            blocks_a.append(a)
            blocks_b.append(_svec(m0))
            cones.append(clarabel.PSDTriangleConeT(8))
            # (t_i, 1, Z_ii) in the exponential cone: t_i <= log Z_ii
            for i in range(4):
                a = np.zeros((3, nx))
                a[0, zoff + 10 + i] = -1.0
                a[2, zoff + tril.index((i, i))] = -1.0
                blocks_a.append(a)
                blocks_b.append(np.array([0.0, 1.0, 0.0]))
                cones.append(clarabel.ExponentialConeT())
        out = (sp.csc_matrix(np.vstack(blocks_a)), np.concatenate(blocks_b), cones, nx)
        self._cache[regularised] = out
        return out

    def reduce(self, a: np.ndarray, y: np.ndarray):
        """Normal equations H = AᵀA, g = Aᵀy over the scaled free parameters u
        (‖A χ - y‖² = uᵀH u - 2 gᵀu + const; A over all 17n columns, the fixed
        parameters already moved to y). Small (free × free) whatever the samples."""
        a = a[:, self.index] * self.scale[None, :]
        return a.T @ a, a.T @ y

    def solve(self, h: np.ndarray, g: np.ndarray, lam: float):
        """Standard parameters (17n; the fixed ones a priori) and the status
        ("optimal", "optimal_inaccurate" or the solver's failure)."""
        import clarabel
        import scipy.sparse as sp

        regularised = lam > 0 and bool(self.psd)
        a, b, cones, nx = self._constraints(regularised)
        nv = self.nv
        p = np.zeros((nx, nx))
        p[:nv, :nv] = 2.0 * h
        q = np.zeros(nx)
        q[:nv] = -2.0 * g
        if regularised:
            for l, (_j, _const, coef) in enumerate(self.psd):  # noqa: E741 - l: the link, as in the docs
                for i, bm in coef.items():
                    q[i] += lam * float(np.trace(bm))  # tr(J0⁻¹ J) = tr(J̃)
                q[nv + 14 * l + 10 : nv + 14 * l + 14] = -lam
        settings = clarabel.DefaultSettings()
        settings.verbose = False
        # A stalled solve (Clarabel's "InsufficientProgress", seen with a tight
        # friction prior) is tried again with the objective divided by a scale
        # that puts its linear term at 1e-2 (the minimiser is the same). Not an
        # "AlmostSolved" one: there the rescaled solve met its tolerances with
        # a worse objective (by 1e-5 relative, on simulated data) than the
        # unscaled near-solution, which is kept, with the warning.
        rescale = 100.0 * float(np.max(np.abs(q)))
        for unit in (1.0, rescale) if rescale > 1.0 else (1.0,):
            try:
                sol = clarabel.DefaultSolver(sp.csc_matrix(np.triu(p / unit)), q / unit, a, b, cones, settings).solve()
            except Exception as e:  # noqa: BLE001 - the solver's own error, reported by name
                return None, f"solver error: {e}"
            status = str(sol.status)
            if status in ("Solved", "AlmostSolved"):
                break
        if status == "Solved":
            status = "optimal"
        elif status == "AlmostSolved":
            status = "optimal_inaccurate"
        else:
            return None, status
        x = np.asarray(sol.x)
        u = x[:nv]
        chi = self.chi0.copy()
        chi[self.index] = self.scale * u
        # Inequalities hold to the solver's tolerance: a coefficient of -1e-10 is 0.
        for j in range(self.robot.dof):
            for name in NONNEGATIVE:
                c = PARAMS_PER_JOINT * j + PARAM_NAMES.index(name)
                if self.free[c] and chi[c] < 0:
                    chi[c] = 0.0
        return chi, status


def warn_inaccurate(status: str) -> str | None:
    if status == "optimal_inaccurate":
        msg = (
            "the SDP solver (Clarabel) reported an inaccurate solution: the estimates meet the "
            "constraints but may not be the optimum"
        )
        warnings.warn(msg, SolverWarning, stacklevel=3)
        return msg
    return None
