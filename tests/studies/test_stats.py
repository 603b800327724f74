import numpy as np
import pytest

from torchiso.studies.stats import mann_whitney_u, rankdata


def test_rankdata_ties():
    assert rankdata(np.array([3.0, 1.0, 3.0, 2.0])).tolist() == [3.5, 1.0, 3.5, 2.0]


def test_identical_samples():
    assert mann_whitney_u([1.0] * 5, [1.0] * 5)[1] == 1.0


def test_separated_samples_are_significant():
    u, p = mann_whitney_u(np.arange(30.0), np.arange(30.0) + 100)
    assert u == 0.0 and p < 1e-9


@pytest.mark.parametrize("seed", range(5))
def test_agrees_with_scipy(seed):
    stats = pytest.importorskip("scipy.stats")
    rng = np.random.default_rng(seed)
    x = rng.normal(size=30).round(1)  # ties on purpose
    y = rng.normal(0.4, size=30).round(1)
    u, p = mann_whitney_u(x, y)
    ref = stats.mannwhitneyu(x, y, alternative="two-sided", method="asymptotic")
    assert u == pytest.approx(ref.statistic)
    assert p == pytest.approx(ref.pvalue, rel=1e-9)
