"""A described mechanism: its codegen time, and the hexapod's inverse dynamics per call against Pinocchio (issue 33).

- codegen: ``codegen.mechanism.generate`` from the description to C (goal: a new mechanism in <= 60 s with
  its compilation), for each shipped preset;
- the hexapod's inverse dynamics u(x, ẋ, ẍ), the generated C compiled as libmb is (-O3) with a loop over
  seeded states, called in this process through ctypes, beside Pinocchio in the same process: its RNEA
  alone, and its RNEA with the closures' Jacobians and the solve of τ = S_aᵀ u + J_cᵀ λ at a given tree
  state (q, v, a), which is less than ours, which finds that state from x, ẋ, ẍ (goal: <= 5 µs, and
  faster than Pinocchio's).
"""

from __future__ import annotations

import ctypes
import subprocess
import tempfile
import time
from pathlib import Path

import numpy as np
from common import ROOT, print_table, save, time_per_call

from motionbase.core import mechanism as description

PRESETS = ROOT / "src" / "motionbase" / "presets" / "mechanisms"
CFLAGS = ["-O3", "-std=c99", "-fno-math-errno", "-fPIC", "-shared"]  # libmb's (Makefile LIBMB_CFLAGS, setup.py)
STATES = 200
LOOP = r"""
#define _POSIX_C_SOURCE 199309L /* clock_gettime under -std=c99 */
#include <time.h>
#include "mb_hexapod_kernels.h"
/* seconds per call of the inverse dynamics over n states (x, xd, xdd: 18 numbers each), repeated */
double mb_bench_inverse_dynamics(const double *p, const double *states, int n, int repeats, double *u, double *w) {
    const double *arg[4];
    double *res[1] = {u};
    struct timespec start, stop;
    clock_gettime(CLOCK_MONOTONIC, &start);
    for (int r = 0; r < repeats; r++)
        for (int k = 0; k < n; k++) {
            arg[0] = states + 18 * k; arg[1] = arg[0] + 6; arg[2] = arg[0] + 12; arg[3] = p;
            mb_hexapod_inverse_dynamics(arg, res, 0, w, 0);
        }
    clock_gettime(CLOCK_MONOTONIC, &stop);
    return ((stop.tv_sec - start.tv_sec) + 1e-9 * (stop.tv_nsec - start.tv_nsec)) / ((double)n * repeats);
}
"""


def codegen_times() -> list[dict[str, object]]:
    """Seconds to generate each shipped mechanism's C, and to compile it."""
    from codegen.mechanism import SHIPPED, generate

    rows = []
    with tempfile.TemporaryDirectory() as tmp:
        for name in SHIPPED:
            start = time.perf_counter()
            written = generate(PRESETS / f"{name}.toml", Path(tmp) / name)
            generated = time.perf_counter() - start
            source = next(path for path in written if path.suffix == ".c")
            start = time.perf_counter()
            subprocess.run(["gcc", *CFLAGS, str(source), "-o", str(Path(tmp) / f"{name}.so")], check=True)
            compiled = time.perf_counter() - start
            print(
                f"{name}: generated in {generated:.1f} s, compiled (-O3) in {compiled:.1f} s: "
                f"{generated + compiled:.1f} s in all (goal 60 s)"
            )
            rows.append({"mechanism": name, "generate_s": generated, "compile_s": compiled})
    return rows


def main() -> None:
    rows = {"codegen": codegen_times()}
    mech = description.load(PRESETS / "hexapod.toml")
    p = mech.parameter_vector()
    rng = np.random.default_rng(20261213)
    low, high = np.array(mech.workspace).T
    x = rng.uniform(low, high, (STATES, 6))
    xd, xdd = rng.uniform(-0.3, 0.3, (STATES, 6)), rng.uniform(-3.0, 3.0, (STATES, 6))
    states = np.ascontiguousarray(np.hstack([x, xd, xdd]))

    with tempfile.TemporaryDirectory() as tmp:
        loop = Path(tmp) / "loop.c"
        loop.write_text(LOOP)
        library = Path(tmp) / "libhexapod.so"
        folder = ROOT / "generated" / "hexapod"
        subprocess.run(
            ["gcc", *CFLAGS, f"-I{folder}", str(loop), str(folder / "mb_hexapod_kernels.c"), "-o", str(library), "-lm"],
            check=True,
        )
        lib = ctypes.CDLL(str(library))
    lib.mb_bench_inverse_dynamics.restype = ctypes.c_double
    pointer = ctypes.POINTER(ctypes.c_double)
    u, work = np.zeros(6), np.zeros(4096)

    def ours() -> None:
        lib.mb_bench_inverse_dynamics(
            p.ctypes.data_as(pointer),
            states.ctypes.data_as(pointer),
            STATES,
            1,
            u.ctypes.data_as(pointer),
            work.ctypes.data_as(pointer),
        )

    candidates = {"motionbase hexapod inverse dynamics (C)": ours}
    try:
        import pinocchio as pin

        from tests.pinocchio_mechanism import PinocchioMechanism

        engine = PinocchioMechanism(mech)
        trees = [engine.state(*s) for s in zip(x, xd, xdd)]
        model, data = engine.model, engine.data
        S = np.zeros((model.nv, 6))
        S[engine.actuated_v, np.arange(6)] = 1.0
        frames = [f for pair in engine.pairs for f in pair]
        world = pin.ReferenceFrame.LOCAL_WORLD_ALIGNED

        def rnea() -> None:
            for q, v, a, _ in trees:
                pin.rnea(model, data, q, v, a)

        def rnea_and_constraints() -> None:
            for q, v, a, _ in trees:
                tau = pin.rnea(model, data, q, v, a)
                pin.computeJointJacobians(model, data, q)
                pin.updateFramePlacements(model, data)
                J = [pin.getFrameJacobian(model, data, f, world)[:3] for f in frames]
                Jc = np.vstack([J[k] - J[k + 1] for k in range(0, len(J), 2)])
                np.linalg.solve(np.hstack([S, Jc.T]), tau)

        candidates["Pinocchio rnea, the tree alone (Python calls)"] = rnea
        candidates["Pinocchio rnea + closures' Jacobians + solve"] = rnea_and_constraints
        check = np.array([engine.efforts(*s) for s in zip(x[:20], xd[:20], xdd[:20])])
        from model.mechanism import MechanismModel

        mine = MechanismModel(mech).inverse_dynamics
        ours_values = np.array([np.array(mine(*s, p)).ravel() for s in zip(x[:20], xd[:20], xdd[:20])])
        print(
            f"agreement with Pinocchio on 20 states: max |Δu| / |u| = "
            f"{np.max(np.abs(check - ours_values)) / np.max(np.abs(check)):.1e}"
        )
    except ImportError:
        print("pinocchio or casadi not installed: skipping the peers")
    times = {name: t / STATES for name, t in time_per_call(candidates, calls=5).items()}
    rows["inverse_dynamics"] = print_table(
        "the hexapod's inverse dynamics, one state (24 joints, 6 closures)",
        times,
        reference="motionbase hexapod inverse dynamics (C)",
    )
    save("mechanism", rows)


if __name__ == "__main__":
    main()
