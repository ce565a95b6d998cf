"""biplab: the forgetting-Q-learning biped experiment, reproduced in open simulation.

Importing ``biplab`` sets ``MUJOCO_GL=egl`` when the user has not chosen a GL backend, because MuJoCo picks its
backend when ``mujoco``/``dm_control`` is first imported and this machine has no display (EGL on Mesa llvmpipe).
"""

import os as _os

_os.environ.setdefault("MUJOCO_GL", "egl")

__version__ = "0.1.0"
