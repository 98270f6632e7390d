"""The run directory's CSV writer gives np.savetxt's bytes exactly."""

import numpy as np

from lwrsim.output.result import write_csv


def _savetxt(path, table, header):
    np.savetxt(path, table, delimiter=",", header=header, comments="", fmt="%.10g")


def test_same_bytes_as_savetxt(tmp_path):
    rng = np.random.default_rng(1)
    # magnitudes from 1e-12 to 1e6, integers (clipping flags), zeros, and more
    # rows than one formatting block
    table = rng.standard_normal((1301, 9)) * np.logspace(-12, 6, 9)
    table[:, 2] = rng.integers(0, 2, len(table))
    table[:7, 4] = 0.0
    table[3, 5] = 1e300
    table[4, 5] = -5e-324
    for rows in (table, table[:1], table[:0], table[:, :1]):
        write_csv(tmp_path / "a.csv", rows, "t,x")
        _savetxt(tmp_path / "b.csv", rows, "t,x")
        assert (tmp_path / "a.csv").read_bytes() == (tmp_path / "b.csv").read_bytes()
