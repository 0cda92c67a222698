"""motionbase: verified, code-generated dynamics and model-based control of a 3-DoF motion platform."""

from motionbase.controller import Controller
from motionbase.cueing import cue
from motionbase.params import ParameterError, Params
from motionbase.platform import Plant, Platform, WorkspaceError
from motionbase.simulate import Result, simulate

__all__ = [
    "Controller",
    "ParameterError",
    "Params",
    "Plant",
    "Platform",
    "Result",
    "WorkspaceError",
    "cue",
    "simulate",
]
__version__ = "0.1.0"
