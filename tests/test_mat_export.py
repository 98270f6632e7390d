"""MATLAB files of runs: the names and values of timeseries.npz, through scipy.io."""

import subprocess
import sys

import numpy as np
import pytest
import scipy.io

import lwrsim


def _lwrsim(*args, cwd):
    return subprocess.run(
        [sys.executable, "-m", "lwrsim.cli", *args], capture_output=True, text=True, cwd=cwd, check=False
    )


def _same_as_npz(run_dir):
    npz = np.load(run_dir / "timeseries.npz")
    mat = scipy.io.loadmat(run_dir / "timeseries.mat")
    assert set(npz.files) == {k for k in mat if not k.startswith("__")}
    assert [str(x[0]) for x in mat["joint_names"].ravel()] == list(npz["joint_names"])
    for key in npz.files:
        if key == "joint_names":
            continue
        a = npz[key]
        np.testing.assert_array_equal(mat[key].reshape(a.shape) if a.ndim > 1 else mat[key].ravel(), a, err_msg=key)
    assert mat["t"].shape == (len(npz["t"]), 1)  # samples along the rows


def test_run_format_mat_has_the_npz_names_and_values(tmp_path):
    p = _lwrsim("run", "validate", "--plant", "analytic", "--no-figures", "--format", "mat", "--out", "r", cwd=tmp_path)
    assert p.returncode == 0, p.stderr
    _same_as_npz(tmp_path / "r")


def test_compare_format_mat_writes_one_per_plant(tmp_path):
    p = _lwrsim("compare", "validate", "--no-figures", "--format", "mat", "--out", "c", cwd=tmp_path)
    assert p.returncode == 0, p.stderr
    for plant in ("analytic", "mujoco"):
        _same_as_npz(tmp_path / "c" / plant)


def test_result_save_mat_refuses_non_finite_and_an_existing_file(tmp_path):
    res = lwrsim.run("validate", plant="analytic")
    path = res.save_mat(tmp_path / "x.mat")
    assert scipy.io.loadmat(path)["q"].shape == res.q.shape
    with pytest.raises(lwrsim.LwrsimError, match="exists: pass --force"):
        res.save_mat(path)  # nothing overwritten without force
    assert res.save_mat(path, force=True) == path
    with pytest.warns(DeprecationWarning, match="Result.save_mat"):
        res.to_mat(tmp_path / "old.mat")  # the old name, kept for one release
    res.arrays["q"] = res.q.copy()
    res.arrays["q"][3, 1] = np.nan
    with pytest.raises(ValueError, match="non-finite values in 'q'"):
        res.save_mat(tmp_path / "y.mat")
    assert not (tmp_path / "y.mat").exists()


def test_format_mat_is_written_with_the_run_directory(tmp_path):
    # timeseries.mat is one of the run directory's files, written inside it before it is
    # moved into place: the run and its .mat appear together or not at all.
    out = tmp_path / "r"
    p = _lwrsim("run", "validate", "--no-figures", "--format", "mat", "--out", str(out), cwd=tmp_path)
    assert p.returncode == 0, p.stderr
    assert "timeseries.mat" in (out / ".lwrsim-run").read_text()
    assert lwrsim.load_run(out).scenario["output"]["mat"] is True
