"""Direct LAPACK helpers: the factor and the solve against numpy, and their refusals."""
import numpy as np
import pytest

from coni_tracker.linalg import finite, solve_right_spd, upper_cholesky

RNG = np.random.default_rng(3)
X = RNG.standard_normal((9, 9))
SPD = X @ X.T + 0.5 * np.eye(9)


def test_upper_cholesky_is_the_upper_factor():
    S = upper_cholesky(SPD)
    np.testing.assert_allclose(S.T @ S, SPD, atol=1e-12)
    assert np.allclose(S, np.triu(S))


@pytest.mark.parametrize('bad', ['indefinite', 'nan', 'inf'])
def test_upper_cholesky_refuses_what_has_no_factor(bad):
    M = SPD.copy()
    if bad == 'indefinite':
        M[4, 4] = -1.0
    else:
        M[2, 5] = M[5, 2] = np.nan if bad == 'nan' else np.inf
    with pytest.raises(np.linalg.LinAlgError):
        upper_cholesky(M)


def test_solve_right_spd_matches_the_inverse_and_falls_back_when_not_spd():
    B = RNG.standard_normal((4, 9))
    np.testing.assert_allclose(solve_right_spd(B, SPD), B @ np.linalg.inv(SPD), atol=1e-10)
    b = B[0]
    np.testing.assert_allclose(solve_right_spd(b, SPD), b @ np.linalg.inv(SPD), atol=1e-10)
    singular = np.diag([1.0, 2.0, 0.0])                   # not positive definite: pinv
    np.testing.assert_allclose(solve_right_spd(np.array([1.0, 4.0, 3.0]), singular),
                               [1.0, 2.0, 0.0])


def test_finite_takes_numbers_arrays_and_sequences():
    assert finite(1.0, 2, np.ones(3), [0.5, -1.0], np.eye(3, dtype=np.float32))
    assert not finite(0.0, [1.0, float('nan')])
    assert not finite(np.array([np.inf, -np.inf]))                  # inf - inf is NaN
    assert not finite(float('inf'), np.zeros(3))
