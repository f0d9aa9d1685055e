"""The matrix exponential of a batch of small matrices, vectorised over the batch.

Each reset needs ``e^{A tau}`` and ``int_0^tau e^{A s} ds`` for one ``tau`` per environment (the
pulse's duration, the fraction of a solver step the pulse still acts in). ``scipy.linalg.expm``
takes a batch but computes it one matrix at a time in Python, about 0.2 ms per matrix; here the
same algorithm, scaling and squaring with the degree-13 Padé approximant (Higham 2005, "The
scaling and squaring method for the matrix exponential revisited", Algorithm 2.3), runs as a few
stacked products and one stacked solve for the whole batch. Each matrix gets its own scaling, so a
matrix's result does not depend on the others in its batch.
"""

from __future__ import annotations

import numpy as np

from jointgym.dynamics import libm

#: Padé-13 coefficients b_0..b_13 and the 1-norm bound below which no scaling is needed
_B = (
    64764752532480000.0, 32382376266240000.0, 7771770303897600.0, 1187353796428800.0,
    129060195264000.0, 10559470521600.0, 670442572800.0, 33522128640.0, 1323241920.0,
    40840800.0, 960960.0, 16380.0, 182.0, 1.0,
)
_THETA_13 = 5.371920351148152
#: matrices exponentiated at once (a matrix's result does not depend on the others in its chunk)
_CHUNK = 1024


def expm_batch(M: np.ndarray) -> np.ndarray:
    """``e^M`` for every matrix of ``M``, shape (..., n, n); finite entries required."""
    M = np.asarray(M, dtype=np.float64)
    if M.ndim < 2 or M.shape[-1] != M.shape[-2]:
        raise ValueError(f"M must have shape (..., n, n), got {M.shape}")
    if not np.all(np.isfinite(M)):
        raise ValueError("M must be finite (no NaN or inf)")
    shape = M.shape
    n = shape[-1]
    A = M.reshape(-1, n, n)
    if len(A) > _CHUNK:  # the products' temporaries stay a few megabytes whatever the batch
        return np.concatenate([_expm(A[i:i + _CHUNK]) for i in range(0, len(A), _CHUNK)]).reshape(shape)
    return _expm(A).reshape(shape)


def _expm(A: np.ndarray) -> np.ndarray:
    """``expm_batch`` of a stack (E, n, n) of finite matrices."""
    n = A.shape[-1]
    norm = np.abs(A).sum(axis=1).max(axis=1)  # 1-norm of each matrix
    with np.errstate(divide="ignore"):
        squarings = np.maximum(0, np.ceil(libm.log2(norm / _THETA_13))).astype(np.int64)
    squarings[norm == 0.0] = 0
    A = A / (2.0 ** squarings)[:, None, None]
    eye = np.eye(n)
    A2 = A @ A
    A4 = A2 @ A2
    A6 = A4 @ A2
    b = _B
    U = A @ (A6 @ (b[13] * A6 + b[11] * A4 + b[9] * A2) + b[7] * A6 + b[5] * A4 + b[3] * A2 + b[1] * eye)
    V = A6 @ (b[12] * A6 + b[10] * A4 + b[8] * A2) + b[6] * A6 + b[4] * A4 + b[2] * A2 + b[0] * eye
    R = np.linalg.solve(V - U, V + U)
    for i in range(int(squarings.max(initial=0))):
        todo = squarings > i
        R[todo] = R[todo] @ R[todo]
    return R
