"""PD control with gravity compensation, written in Python (docs/controllers.md).

    tau = G(q) + Kp (q_d - q) + Kd (qd_d - qd)

with G from the controller's own model. Run it with

    lwrsim.run("joint", controller=PDGravity())

or from a scenario: controller.type = "python", controller.object =
"docs/examples/pd_gravity.py:PDGravity" (relative to the scenario file).
"""

import numpy as np


class PDGravity:
    def __init__(self, kp=(900.0, 900.0, 600.0, 600.0, 300.0, 200.0, 100.0),
                 kd=(60.0, 60.0, 40.0, 40.0, 20.0, 12.0, 6.0)):
        self.kp = np.asarray(kp, dtype=float)
        self.kd = np.asarray(kd, dtype=float)

    def reset(self, ts, model):
        self.model = model          # the controller's Robot: its gravity G(q)

    def command(self, t, measurement, reference):
        q, qd = measurement.q, measurement.qd
        return self.model.gravity(q) + self.kp * (reference.q - q) + self.kd * (reference.qd - qd)
