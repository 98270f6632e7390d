"""A Cartesian impedance controller, written in Python (docs/controllers.md).

The tool is pulled to the pose the reference's joints reach, X_d = DGM(q_d),
through a spring and damper in Cartesian space, gravity compensated, the
redundant joint's motion damped:

    tau = G(q) + J^T (K (x_d - x) - D J qd) - d_null qd

x - x_d: position error and the rotation vector of R_d R^T (world frame); J the
geometric Jacobian at the tool. lwrsim.run("joint", controller=CartesianImpedance()).
"""

import numpy as np
from scipy.spatial.transform import Rotation


class CartesianImpedance:
    def __init__(self, k_lin=3000.0, k_rot=300.0, d_lin=150.0, d_rot=15.0, d_null=5.0):
        self.k = np.diag([k_lin] * 3 + [k_rot] * 3)
        self.d = np.diag([d_lin] * 3 + [d_rot] * 3)
        self.d_null = d_null

    def reset(self, ts, model):
        self.model = model

    def command(self, t, measurement, reference):
        m = self.model
        q, qd = measurement.q, measurement.qd
        goal, now = m.dgm(reference.q), m.dgm(q)
        err = np.concatenate([goal[:3, 3] - now[:3, 3],
                              Rotation.from_matrix(goal[:3, :3] @ now[:3, :3].T).as_rotvec()])
        jac = m.jacobian(q)
        # Jᵀ only (no inverse): well defined at singular poses such as q = 0.
        wrench = self.k @ err - self.d @ (jac @ qd)
        return m.gravity(q) + jac.T @ wrench - self.d_null * qd
