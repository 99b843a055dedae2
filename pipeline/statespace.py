"""Linear state-space helpers shared by the packages that discretise continuous models."""

from __future__ import annotations

import numpy as np
import scipy.linalg


def van_loan(a: np.ndarray, qc: np.ndarray, dt: float) -> tuple[np.ndarray, np.ndarray]:
    """Exact discretisation of ``x' = A x + w``, ``E[w(t) w(s)'] = Qc delta(t - s)``.

    ``Phi = e^{A dt}`` and ``Q = int_0^dt e^{A s} Qc e^{A' s} ds`` from one matrix exponential
    of ``[[-A, Qc], [0, A']] dt`` (Van Loan, 1978): its lower-right block is ``Phi'`` and
    ``Phi`` times its upper-right block is ``Q``.

    Parameters
    ----------
    a : numpy.ndarray, shape (d, d)
        Continuous system matrix A, 1/s.
    qc : numpy.ndarray, shape (d, d)
        Spectral density of the continuous white noise (``B q B'``), state units^2 per s.
    dt : float
        Sample interval, s.

    Returns
    -------
    phi : numpy.ndarray, shape (d, d)
        Transition matrix.
    q : numpy.ndarray, shape (d, d)
        Process covariance per step (symmetrised).
    """
    d = a.shape[0]
    block = np.zeros((2 * d, 2 * d))
    block[:d, :d] = -a
    block[:d, d:] = qc
    block[d:, d:] = a.T
    e = scipy.linalg.expm(block * dt)
    phi = e[d:, d:].T
    q = phi @ e[:d, d:]
    return phi, 0.5 * (q + q.T)
