"""Test hooks: behaviour that only a test asks for, through an environment variable.

``VESPH_TEST_KILL_AT_STEP=N``: a run (``vesph run``, ``vesph resume``, a study's case) sends
itself SIGKILL right after computing step N, before that step's history row, snapshot and
checkpoint are written, as a power loss there would. tests/test_checkpoint.py kills runs at
chosen steps with it, instead of at timed moments that a loaded machine moves. The variable is
read once, at import; unset (as outside the tests) the hook is one integer comparison a step.
"""

import os
import signal


def _kill_at_step():
    try:
        return int(os.environ.get("VESPH_TEST_KILL_AT_STEP", ""))
    except ValueError:
        return None


KILL_AT_STEP = _kill_at_step()


def after_step(step: int) -> None:
    """Called by the time loop after each step (runner._time_loop), with the new step count."""
    if step == KILL_AT_STEP:
        os.kill(os.getpid(), signal.SIGKILL)
