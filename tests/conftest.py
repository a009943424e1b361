import numpy as np
import pytest

import hmfreduced as h


@pytest.fixture
def rng():
    return np.random.default_rng(12345)


def regime1a_params(N=20, k=1.0, gamma_mean=0.05, gamma_std=0.005, F=200.0, seed=3):
    """Strong coupling, <gamma> << k, F >> Kbar, gamma_1: the paper's conditions for regime 1a."""
    g = h.draw_gamma(N, gamma_mean, gamma_std, seed=seed)
    return h.Params(N=N, K=k * N, F=F, gamma=g)
