"""One call for every compiled control law, chosen when the engines' loops are compiled.

``law_step(law, e0, e1, e2, u, y, x, fd, v)`` is what both engines call at a control step with
the law's kernel tuple and its state (e0, e1, e2, fd, v) (``start_state`` of the law): the
LQG laws (``controllers/lqg_kernel.py``) or the velocity-feedback laws
(``controllers/velocity_kernel.py``). numba picks the implementation from the tuple's length at
compile time, so each law family compiles into its own loop (no dispatch at run time). Returns
False when the law refuses its input (the LQG law: a non-finite measured force or desired
force); v is then not written.
"""

from __future__ import annotations

from numba import types
from numba.extending import overload

from controllers.lqg_kernel import N_FIELDS as LQG_FIELDS
from controllers.lqg_kernel import lqg_step
from controllers.velocity_kernel import N_FIELDS as VELOCITY_FIELDS
from controllers.velocity_kernel import velocity_step

__all__ = ["law_step"]


def law_step(law, e0, e1, e2, u, y, x, fd, v):  # pragma: no cover - replaced in compiled code
    """Python stand-in: the compiled loops use the overload below."""
    raise NotImplementedError("law_step runs inside numba-compiled loops only")


@overload(law_step)
def _law_step(law, e0, e1, e2, u, y, x, fd, v):  # pragma: no cover - compiled
    if not isinstance(law, types.BaseTuple):
        return None
    if len(law) == LQG_FIELDS:
        def lqg(law, e0, e1, e2, u, y, x, fd, v):
            return lqg_step(law, e0, e1, e2, u, y, x, fd, v)
        return lqg
    if len(law) == VELOCITY_FIELDS:
        def velocity(law, e0, e1, e2, u, y, x, fd, v):
            velocity_step(law, e0, y, fd, v)
            return True
        return velocity
    return None
