"""motionbase: verified, code-generated dynamics and model-based control of a 3-DoF motion platform.

``import motionbase`` loads the core (``motionbase.core``: NumPy and the compiled kernels) and the
two studies it names, ``motionbase.cue`` (``motionbase.studies.cueing``) and ``motionbase.linearize``
(``motionbase.studies.linear``), whose SciPy and python-control load where they are used.
The layers, each importing only the ones before it: ``core`` → ``studies`` → ``outputs`` →
``apps`` (docs/architecture.md).
"""

__version__ = "0.1.0"

from motionbase.core.controller import Controller  # noqa: E402
from motionbase.core.params import ParameterError, Params  # noqa: E402
from motionbase.core.platform import Plant, Platform, WorkspaceError  # noqa: E402
from motionbase.core.result import Result  # noqa: E402
from motionbase.core.simulate import simulate  # noqa: E402
from motionbase.studies.cueing import cue  # noqa: E402
from motionbase.studies.linear import linearize  # noqa: E402

__all__ = [
    "Controller",
    "ParameterError",
    "Params",
    "Plant",
    "Platform",
    "Result",
    "WorkspaceError",
    "cue",
    "linearize",
    "simulate",
]
