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


@pytest.fixture(autouse=True, scope="session")
def _sigint_as_in_a_terminal():
    """The Ctrl-C tests need SIGINT's usual disposition, in this process and in the commands it starts.
    A shell without job control starts a background command (``make test &``) with SIGINT ignored,
    and every child inherits that (seen: every Ctrl-C test failed in such a run); restore the
    default, which is what a user's terminal gives."""
    import signal

    if signal.getsignal(signal.SIGINT) is signal.SIG_IGN:
        signal.signal(signal.SIGINT, signal.default_int_handler)
    yield


def interrupt_when_ready(proc, ready, what: str, timeout: float = 120.0, settle: float = 0.0):
    """SIGINT to the command ``proc`` once ``ready()`` holds (polled; ``settle`` s more), then its
    (stdout, stderr, seconds from the signal to its exit); killed and reaped if anything fails."""
    import signal
    import time

    try:
        deadline = time.monotonic() + timeout
        while not ready():
            assert proc.poll() is None, proc.communicate()
            assert time.monotonic() < deadline, f"{what} within {timeout:g} s"
            time.sleep(0.05)
        time.sleep(settle)
        t_sig = time.monotonic()
        proc.send_signal(signal.SIGINT)
        out, err = proc.communicate(timeout=30)
        return out, err, time.monotonic() - t_sig
    finally:
        if proc.poll() is None:
            proc.kill()
            proc.communicate()                  # reaps it and closes the pipes
