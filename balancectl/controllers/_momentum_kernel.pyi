"""Type stub of the C kernel (_momentum_kernel.c documents the arguments)."""

import numpy as np

NMAX: int  # most joints the kernel's stack buffers hold
KMAX: int  # most feet

def core(*args: object) -> int: ...
def matvec(A: np.ndarray, x: np.ndarray, out: np.ndarray) -> None: ...
