"""Leg forces (inverse dynamics of the controller model) per call, against peers in one process.

Peers: the interpreted CasADi function (the model factory), a plain NumPy implementation
(``numpy_model.py``), and Pinocchio's ``rnea`` on the equivalent open chain.
"""

from __future__ import annotations

import numpy as np
from common import print_table, save, time_per_call

import motionbase as mb


def main() -> None:
    params = mb.Params.preset("paper")
    platform = mb.Platform(params)
    p = params.vector(mb._kernels.PARAM_LAYOUT)
    x, xd, xdd = np.array([0.1, 0.15, -0.1]), np.array([0.2, -0.5, 0.4]), np.array([3.0, -8.0, 6.0])
    out = np.empty(3)
    candidates = {
        "motionbase Platform.leg_forces (C)": lambda: platform.leg_forces(x, xd, xdd),
        "motionbase Platform.leg_forces(out=)": lambda: platform.leg_forces(x, xd, xdd, out=out),
    }
    reference = platform.leg_forces(x, xd, xdd)
    checks = {}
    try:
        from model.factory import Model

        leg_forces = Model().leg_forces
        candidates["CasADi Function, interpreted (SX)"] = lambda: leg_forces(x, xd, xdd, p)
        checks["CasADi"] = np.array(leg_forces(x, xd, xdd, p)).ravel()
    except ImportError:
        print("casadi not installed: skipping its peer")
    from numpy_model import NumPyPlatform

    numpy_platform = NumPyPlatform(params)
    candidates["NumPy (numpy_model.py)"] = lambda: numpy_platform.leg_forces(x, xd, xdd)
    checks["NumPy"] = numpy_platform.leg_forces(x, xd, xdd)
    try:
        import pinocchio as pin

        from tests.pinocchio_model import PinocchioPlatform

        engine = PinocchioPlatform(params)
        q, v, a = engine._q(x), engine._q(xd), engine._q(xdd)
        candidates["Pinocchio rnea (open chain, no leg mapping)"] = lambda: pin.rnea(engine.model, engine.data, q, v, a)
        checks["Pinocchio"] = engine.leg_forces(x, xd, xdd)
    except ImportError:
        print("pinocchio not installed: skipping its peer")

    for name, value in checks.items():
        error = np.max(np.abs(value - reference)) / np.max(np.abs(reference))
        print(f"agreement with {name}: max |ΔF_a| / |F_a| = {error:.1e}")
    times = time_per_call(candidates, calls=2000)
    rows = print_table("leg forces, one call", times, reference="motionbase Platform.leg_forces (C)")
    save("kernels", rows)


if __name__ == "__main__":
    main()
