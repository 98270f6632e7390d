"""IGM from Python: every returned q is checked through the DGM (independent of
the solver), failures raise lwrsim.IgmError with the reason and numbers."""

import numpy as np
import pytest

import lwrsim
from lwrsim.cli.app import main

FAR_SEED = np.array([0.0, 0.5, 0.0, -1.0, 0.0, 0.8, 0.0])


@pytest.fixture(scope="module")
def robot():
    return lwrsim.Robot.load()


def pose_error(t, target):
    """Position error (m) and rotation angle (rad) between two 4x4 transforms."""
    m = target[:3, :3] @ t[:3, :3].T
    s = 0.5 * np.linalg.norm([m[2, 1] - m[1, 2], m[0, 2] - m[2, 0], m[1, 0] - m[0, 1]])
    c = 0.5 * (np.trace(m) - 1.0)
    return np.linalg.norm(t[:3, 3] - target[:3, 3]), np.arctan2(s, c)


def test_lab_example_is_out_of_reach(robot):
    with pytest.raises(lwrsim.IgmError) as info:
        robot.igm([2, 2, 2, 2, 2, 2], FAR_SEED)
    e = info.value
    assert isinstance(e, ValueError)
    assert e.reason == "out of reach"
    assert e.distance == pytest.approx(np.sqrt(12.0), abs=1e-12)  # ~3.46 m from the shoulder
    assert e.reach == pytest.approx(0.79, abs=1e-15)  # 0.40 + 0.39 m, identity tool
    assert "3.4641 m" in str(e) and "0.7900 m" in str(e) and "[2.000000, 2.000000, 2.000000]" in str(e)
    centre, radius = lwrsim.reach(robot)
    assert np.allclose(centre, 0.0) and radius == pytest.approx(0.79)


def test_random_poses_near_and_far_seed(robot):
    rng = np.random.default_rng(7)
    qs = robot.random_configurations(200, rng)
    near_iters, far_ok = [], 0
    for q_true in qs:
        target = robot.dgm(q_true)
        q, rep = robot.igm(target, q_true + rng.uniform(-0.01, 0.01, 7))
        ep, eo = pose_error(robot.dgm(q), target)
        assert ep < 1e-10 and eo < 1e-10
        near_iters.append(rep.iterations)
        try:
            q, rep = robot.igm(target, FAR_SEED)
        except lwrsim.IgmError as e:
            assert e.reason in ("joint limit", "no convergence")
            assert e.residual_p >= 1e-10 or e.residual_o >= 1e-10
            continue
        ep, eo = pose_error(robot.dgm(q), target)
        assert ep < 1e-10 and eo < 1e-10, "a returned q must reach the pose"
        assert np.all(q >= robot.q_min) and np.all(q <= robot.q_max)
        far_ok += 1
    assert np.median(near_iters) <= 3 and np.mean(np.array(near_iters) <= 4) >= 0.97
    assert far_ok >= 198  # >= 99 %


def test_transform_and_pose_targets_agree(robot):
    q_true = np.array([0.3, 0.6, 0.2, -1.2, 0.4, 0.25, 0.1])
    q1, _ = robot.igm(robot.dgm(q_true), q_true + 0.02)
    q2, _ = robot.igm(robot.pose(q_true), q_true + 0.02)
    assert np.allclose(q1, q2, atol=1e-9)
    # Nearest the seed: from a seed next to q_true the answer is q_true's branch.
    assert np.max(np.abs(q1 - q_true)) < 0.05


def test_limits_objective_stays_farther_from_the_limits(robot):
    rng = np.random.default_rng(3)
    mid = 0.5 * (robot.q_min + robot.q_max)
    half = 0.5 * (robot.q_max - robot.q_min)
    better = 0
    for q_true in robot.random_configurations(20, rng):
        target = robot.dgm(q_true)
        q_s, _ = robot.igm(target, q_true, objective="seed")
        q_l, _ = robot.igm(target, q_true, objective="limits")
        ep, eo = pose_error(robot.dgm(q_l), target)
        assert ep < 1e-10 and eo < 1e-10
        better += np.sum(((q_l - mid) / half) ** 2) <= np.sum(((q_s - mid) / half) ** 2) + 1e-9
    assert better >= 18


def test_bad_arguments_are_named(robot):
    with pytest.raises(ValueError, match="q_seed must have 7"):
        robot.igm(robot.pose(FAR_SEED), np.zeros(6))
    with pytest.raises(ValueError, match="target must be a 4x4"):
        robot.igm(np.zeros(5), FAR_SEED)
    with pytest.raises(ValueError, match="objective"):
        robot.igm(robot.pose(FAR_SEED), FAR_SEED, objective="nearest")
    with pytest.raises(ValueError, match="tol_p"):
        robot.igm(robot.pose(FAR_SEED), FAR_SEED, tol_p=-1.0)


def test_cli_ik(capsys, robot):
    x = robot.pose(np.array([0.3, 0.6, 0.2, -1.2, 0.4, 0.25, 0.1]))
    assert main(["igm", *map(str, x)]) == 0
    out = capsys.readouterr().out
    assert "q (rad)" in out and "converged" in out
    assert main(["igm", "2", "2", "2", "2", "2", "2"]) == 2
    err = capsys.readouterr().err
    assert "out of reach" in err and "0.7900 m" in err
    assert (
        main(["igm", "0.4", "0.1", "0.5", "0", "180", "0", "--deg", "--seed", "0", "30", "0", "-60", "0", "60", "0"])
        == 0
    )
