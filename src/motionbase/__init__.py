"""motionbase: verified, code-generated dynamics and model-based control of a 3-DoF motion platform."""

from motionbase.params import ParameterError, Params
from motionbase.platform import Plant, Platform, WorkspaceError

__all__ = ["ParameterError", "Params", "Plant", "Platform", "WorkspaceError"]
__version__ = "0.1.0"
