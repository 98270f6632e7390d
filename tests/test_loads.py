"""Payloads and external wrenches: the payload merge against the closed forms of
a rigid body on the tool (ΔG = -J_cᵀ m g, ΔA = m J_cᵀ J_c + J_ωᵀ I J_ω), the joint
torques of a wrench against Jᵀ w and the IDM's own tool wrench, both plants'
accelerations against the IDM with the load, and scenario runs agreeing between
the plants."""

from __future__ import annotations

import copy

import numpy as np
import pytest

import lwrsim
from lwrsim import _core
from lwrsim.model.loads import inertia_matrix, with_payload
from lwrsim.plants.mujoco import MujocoPlant
from lwrsim.scenario import Scenario, ScenarioError

PAYLOAD = {"mass": 2.0, "com": [0.02, -0.01, 0.08], "inertia": [0.01, 0.012, 0.008, 0.001, 0.0, -0.0005]}


def skew(v):
    return np.array([[0, -v[2], v[1]], [v[2], 0, -v[0]], [-v[1], v[0], 0]])


@pytest.fixture(scope="module")
def tooled(default_doc):
    """The LWR with a turned and offset tool (so the tool transform matters), no friction."""
    doc = copy.deepcopy(default_doc)
    doc["tool"] = {"translation": [0.01, -0.02, 0.12], "bryant_deg": [10.0, -20.0, 30.0]}
    return lwrsim.Robot.from_dict(doc).without_friction()


def point_jacobian(robot, q, com):
    """Jacobian (3 × n) of the payload's centre of mass and the angular one."""
    t = robot.dgm(q)
    jac = robot.jacobian(q)
    r = t[:3, :3] @ np.asarray(com)  # tool point → centre of mass, world frame
    return jac[:3] - skew(r) @ jac[3:], jac[3:], t[:3, :3]


def test_payload_merge_matches_the_rigid_body_closed_forms(tooled):
    loaded = with_payload(tooled, PAYLOAD)
    rng = np.random.default_rng(0)
    m = PAYLOAD["mass"]
    for q in rng.uniform(-1.5, 1.5, (5, 7)):
        j_c, j_w, rot = point_jacobian(tooled, q, PAYLOAD["com"])
        g = tooled.gravity_vector
        np.testing.assert_allclose(loaded.gravity(q) - tooled.gravity(q), -j_c.T @ (m * g), rtol=0, atol=1e-11)
        i_world = rot @ inertia_matrix(PAYLOAD["inertia"]) @ rot.T
        d_a = m * j_c.T @ j_c + j_w.T @ i_world @ j_w
        np.testing.assert_allclose(loaded.inertia(q) - tooled.inertia(q), d_a, rtol=0, atol=1e-11)


def test_wrench_torques_are_jacobian_transpose(tooled):
    rng = np.random.default_rng(1)
    f, mom = rng.normal(size=3) * 10, rng.normal(size=3)
    point = [0.0, 0.0, 0.05]
    w = [{"body": "tool", "point": point, "force": f.tolist(), "moment": mom.tolist()}]
    for q in rng.uniform(-1.5, 1.5, (5, 7)):
        j_p, j_w, _ = point_jacobian(tooled, q, point)
        tau = np.array(_core.external_torques(tooled, w, q, 0.0))
        np.testing.assert_allclose(tau, j_p.T @ f + j_w.T @ mom, rtol=0, atol=1e-12)
        # The IDM's tool wrench is what the tool exerts on the world: minus ours, at the tool point.
        at_tool = [{"body": "tool", "force": f.tolist(), "moment": mom.tolist()}]
        qd, qdd = rng.normal(size=7), rng.normal(size=7)
        idm = tooled.idm(q, qd, qdd, wrench=np.concatenate([-f, -mom]))
        np.testing.assert_allclose(
            tooled.idm(q, qd, qdd) - np.array(_core.external_torques(tooled, at_tool, q, 0.0)), idm, rtol=0, atol=1e-10
        )


def test_profiles_scale_the_wrench(tooled):
    q = np.full(7, 0.3)
    base = {"body": 3, "point": [0.05, 0.0, 0.0], "force": [0.0, 7.0, 1.0], "moment": [0.5, 0.0, 0.0]}
    full = np.array(_core.external_torques(tooled, [base], q, 0.0))
    assert np.all(full[4:] == 0.0) and np.any(full[:4] != 0.0)  # only the joints up to link 4
    cases = [
        ({"profile": "step", "t_start": 0.5}, [(0.49, 0.0), (0.5, 1.0), (2.0, 1.0)]),
        ({"profile": "ramp", "t_start": 0.2, "t_end": 0.6}, [(0.1, 0.0), (0.3, 0.25), (0.6, 1.0), (1.0, 1.0)]),
        (
            {"profile": "table", "times": [0.0, 1.0, 2.0], "scale": [0.0, 2.0, -1.0]},
            [(-1.0, 0.0), (0.5, 1.0), (1.5, 0.5), (3.0, -1.0)],
        ),
    ]
    for extra, points in cases:
        for t, s in points:
            tau = np.array(_core.external_torques(tooled, [dict(base, **extra)], q, t))
            np.testing.assert_allclose(tau, s * full, rtol=1e-12, atol=1e-14)


WRENCHES = [
    {"body": "tool", "point": [0.0, 0.0, 0.1], "force": [10.0, -5.0, 20.0], "moment": [1.0, 0.5, -2.0]},
    {"body": 3, "point": [0.05, 0.0, 0.0], "force": [0.0, 7.0, 0.0], "moment": [0.0, 0.0, 0.3]},
]


@pytest.mark.parametrize("plant", ["analytic", "mujoco", "mujoco-native"])
def test_plants_accelerate_as_the_idm_with_the_load(tooled, plant):
    """After a tiny step from a random state under a random torque, each plant's
    q̈ satisfies the IDM of the robot carrying the payload, with the wrenches:
    IDM_loaded(q, q̇, q̈) = τ + Jᵀ w. MuJoCo gets the payload as a body of its own."""
    loaded = with_payload(tooled, PAYLOAD)
    rng = np.random.default_rng(2)
    dt = 1e-6
    for _ in range(3):
        q, qd, tau = rng.uniform(-1, 1, 7), rng.uniform(-1, 1, 7), rng.uniform(-20, 20, 7)
        if plant == "analytic":
            p = _core.AnalyticPlant(loaded)
            _core.set_external_wrenches(p, WRENCHES)
        else:
            p = MujocoPlant(tooled, timestep=dt, payload=PAYLOAD, external_wrench=WRENCHES, friction=False)
            if plant == "mujoco-native":
                p = p.native()
        p.reset(q, qd)
        p.step(tau, dt)
        qq, v, a, _ = (np.asarray(x) for x in p.measurement())
        # Tool wrench from the Jacobian (independent), link wrench from the core.
        j_p, j_w, _ = point_jacobian(tooled, qq, WRENCHES[0]["point"])
        ext = j_p.T @ WRENCHES[0]["force"] + j_w.T @ WRENCHES[0]["moment"]
        ext += np.array(_core.external_torques(tooled, WRENCHES[1:], qq, 0.0))
        residual = loaded.idm(qq, v, a) - (tau + ext)
        # The analytic plant's q̈ is its step's (Δq̇/h at the midpoint): O(h) off the end state.
        tol = 1e-4 if plant == "analytic" else 1e-9
        assert np.abs(residual).max() < tol * np.abs(tau).max()


def test_scenario_payload_and_wrench_agree_between_plants():
    """The joint experiment with an unmodelled payload and a push on the tool:
    the deflection it causes is the same on both plants."""
    settings = dict(timing__duration=1.5, payload__mass=3.0, payload__com=[0.0, 0.0, 0.1], payload__in_model=False)
    push = [{"link": "tool", "force": [0.0, 30.0, 0.0], "profile": "ramp", "t_start": 0.5, "t_end": 0.7}]
    sc = Scenario.load("joint")
    doc = copy.deepcopy(sc.resolved)
    doc["external_wrench"] = push
    loaded_sc = Scenario.from_dict(doc, source="joint+push", base_dir=sc.base_dir)
    dq = {}
    for plant in ("analytic", "mujoco"):
        free = lwrsim.run("joint", plant=plant, timing__duration=1.5)
        loaded = lwrsim.run(loaded_sc, plant=plant, **settings)
        dq[plant] = loaded.arrays["q"] - free.arrays["q"]
        assert loaded.scenario["payload"]["mass"] == 3.0
    scale = np.abs(dq["analytic"]).max()
    assert scale > 1e-4  # the load is felt
    assert np.abs(dq["mujoco"] - dq["analytic"]).max() < 0.05 * scale
    # Known to the controller's model, the payload is compensated: a smaller error.
    known = lwrsim.run("joint", plant="analytic", **dict(settings, payload__in_model=True))
    unknown = lwrsim.run("joint", plant="analytic", **settings)
    assert known.summary["max_position_error"] < 0.5 * unknown.summary["max_position_error"]


@pytest.mark.parametrize(
    "section, value, message",
    [
        ("payload", {"com": [0, 0, 0.1]}, r"payload.mass': missing"),
        ("payload", {"mass": 1.0, "inertia": [1.0, 1.0, 3.0, 0, 0, 0]}, "triangle inequality"),
        ("payload", {"mass": 1.0, "inertia": [-1.0, 1.0, 1.0, 0, 0, 0]}, "positive semi-definite"),
        ("payload", {"mass": 1.0, "com": [0, 0]}, r"payload.com': expected a list of 3"),
        (
            "external_wrench",
            [{"link": 9, "force": [1, 0, 0]}],
            r"external_wrench\[0\].link': expected \"tool\" or a link number 1..7",
        ),
        (
            "external_wrench",
            [{"force": [1, 0, 0], "profile": "ramp", "t_start": 1.0, "t_end": 0.5}],
            "must be after t_start",
        ),
        (
            "external_wrench",
            [{"force": [1, 0, 0], "profile": "table", "times": [0, 2, 1], "scale": [0, 1, 0]}],
            "increase strictly",
        ),
        ("external_wrench", [{"force": [1, 0, 0], "t_start": 1.0}], "not a field of the 'constant' profile"),
        ("sensors", {"velocity": "lowpass"}, r"sensors.velocity_fc': missing"),
        ("sensors", {"encoder_counts": 100.5}, "whole numbers"),
        ("sensors", {"velocity": "kalman"}, "expected one of"),
    ],
)
def test_scenario_errors_name_the_field(section, value, message):
    doc = copy.deepcopy(Scenario.load("joint").resolved)
    doc[section] = value
    with pytest.raises(ScenarioError, match=message):
        Scenario.from_dict(doc)
