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


def test_same_bytes_as_savetxt_next_to_ties_and_powers_of_ten(tmp_path):
    """The writer decides the 10th digit on the exact product where it can and
    formats exactly where the number is next to a tie: both give printf's digits."""
    rng = np.random.default_rng(2)
    # decimals of 11 significant digits ending in 5 (ties of the 10-digit rounding,
    # as far as binary holds them), at every exponent %.10g writes in fixed notation and beyond
    ties = rng.integers(10**10, 10**11, 2000) // 10 * 10 + 5
    values = [ties * 10.0**e for e in range(-25, 3)]
    powers = 10.0 ** np.arange(-20, 15)
    values += [np.nextafter(powers, 0), powers, np.nextafter(powers, np.inf), powers * (1 - 5e-11)]
    values += [rng.standard_normal(5000) * np.exp(rng.uniform(-60, 60, 5000))]
    column = np.concatenate(values)
    table = np.column_stack([column, -column])
    write_csv(tmp_path / "a.csv", table, "x,minus_x")
    _savetxt(tmp_path / "b.csv", table, "x,minus_x")
    assert (tmp_path / "a.csv").read_bytes() == (tmp_path / "b.csv").read_bytes()


def test_a_header_in_utf_8_as_savetxt_writes_it(tmp_path):
    table = np.arange(6.0).reshape(3, 2)
    write_csv(tmp_path / "a.csv", table, "t,q_Gelenk_ä,q_关节")
    _savetxt(tmp_path / "b.csv", table, "t,q_Gelenk_ä,q_关节")
    assert (tmp_path / "a.csv").read_bytes() == (tmp_path / "b.csv").read_bytes()
