"""motionbase: verified, code-generated dynamics and model-based control of a 3-DoF motion platform.

The package's face: what a user calls, named from the layers below it (``core`` → ``studies`` →
``outputs``; ``apps`` sits above, docs/architecture.md), so that nobody needs a layer's module
path. Every name is listed, one line each, in docs/architecture.md ("Public names"). Importing it
loads NumPy and the compiled kernels only: SciPy, python-control, matplotlib, pandas, plotly and
JSBSim are imported inside the functions that use them.
"""

from motionbase._kernels import PARAM_LAYOUT  # noqa: E402
from motionbase.core.controller import Controller  # noqa: E402
from motionbase.core.params import ParameterError, Params  # noqa: E402
from motionbase.core.platform import Plant, Platform, WorkspaceError  # noqa: E402
from motionbase.core.result import STATUS_BITS, Result, SensorFault  # noqa: E402
from motionbase.core.scenarios import Scenario  # noqa: E402
from motionbase.core.scenarios import make as make_scenario  # noqa: E402
from motionbase.core.scenarios import paper as paper_scenario  # noqa: E402
from motionbase.core.simulate import release_pages, simulate  # noqa: E402
from motionbase.core.version import __version__ as __version__  # noqa: E402
from motionbase.outputs.c_params import c_params_header, write_c_params  # noqa: E402
from motionbase.outputs.fmu import command_signals, export_fmu  # noqa: E402
from motionbase.outputs.sweep_files import read_table as read_sweep_table  # noqa: E402
from motionbase.outputs.sweep_files import run_into as run_sweep  # noqa: E402
from motionbase.outputs.tables import read_timeseries  # noqa: E402
from motionbase.outputs.view import figure as view_figure  # noqa: E402
from motionbase.outputs.view import write_html as write_view  # noqa: E402
from motionbase.studies.cueing import CueResult, cue  # noqa: E402
from motionbase.studies.flight import Flight, FlightError  # noqa: E402
from motionbase.studies.flight import from_jsbsim as jsbsim_flight  # noqa: E402
from motionbase.studies.flight import read_csv as read_flight  # noqa: E402
from motionbase.studies.flight import write_csv as write_flight  # noqa: E402
from motionbase.studies.frequency import SOURCES as BODE_SOURCES  # noqa: E402
from motionbase.studies.frequency import Bode, bandwidth, bode, model_tf, sampled_tf  # noqa: E402
from motionbase.studies.frequency import measure as measure_response  # noqa: E402
from motionbase.studies.linear import linearize  # noqa: E402
from motionbase.studies.mpc import Mpc, MpcCommand, optimum  # noqa: E402
from motionbase.studies.mpc import Settings as MpcSettings  # noqa: E402
from motionbase.studies.omct import OMCT, omct  # noqa: E402
from motionbase.studies.perception import head_motion, perceive  # noqa: E402
from motionbase.studies.score import score  # noqa: E402
from motionbase.studies.sweep import Sweep, SweepError, payload_batch  # noqa: E402
from motionbase.studies.sweep import load as load_sweep  # noqa: E402
from motionbase.studies.tune import tune  # noqa: E402
from motionbase.studies.washout import CuedCommand, Washout  # noqa: E402

__all__ = [
    "BODE_SOURCES",
    "Bode",
    "Controller",
    "CueResult",
    "CuedCommand",
    "Flight",
    "FlightError",
    "Mpc",
    "MpcCommand",
    "MpcSettings",
    "OMCT",
    "PARAM_LAYOUT",
    "ParameterError",
    "Params",
    "Plant",
    "Platform",
    "Result",
    "STATUS_BITS",
    "Scenario",
    "SensorFault",
    "Sweep",
    "SweepError",
    "Washout",
    "WorkspaceError",
    "bandwidth",
    "bode",
    "c_params_header",
    "command_signals",
    "cue",
    "export_fmu",
    "head_motion",
    "jsbsim_flight",
    "linearize",
    "load_sweep",
    "make_scenario",
    "measure_response",
    "model_tf",
    "omct",
    "optimum",
    "paper_scenario",
    "payload_batch",
    "perceive",
    "read_flight",
    "read_sweep_table",
    "read_timeseries",
    "release_pages",
    "run_sweep",
    "sampled_tf",
    "score",
    "simulate",
    "tune",
    "view_figure",
    "write_c_params",
    "write_flight",
    "write_view",
]
