"""The complete plant against the same plant in MuJoCo (``mujoco_plant.py``): agreement and speed.

Agreement: the paper scenario's closed loop (``mb.simulate``) records the voltages of every
control period; ``mb.Plant.step`` and the MuJoCo closed chain are both driven alone with them, a
4th-order step at the control period (motionbase's Runge–Kutta–Nyström, MuJoCo's RK4), from the
same state, over three windows of one second each: from rest at t = 0 (the paper's violent
start, currents up to 34 kA), from the loop's state at t = 1 s (tracking), and from rest with
realistic drives (750 V, 150 A: the voltage clip and the current limit at work). The largest
differences of z, φ, θ and of the currents are printed, with the chain's largest gap (rod end to
deck joint). MuJoCo keeps a closed chain closed by Baumgarte stabilization of the connect
constraints: the gap is the spring's offset, set by the velocity-product acceleration of the
joint points (J̇ q̇, not in MuJoCo's reference acceleration) times the time constant squared.
Two more runs show it: at twice the time constant errors and gap grow fourfold; with J̇ q̇ added
to the reference acceleration (``velocity_product``, a diagnostic, not MuJoCo's model) they fall
by one to two orders of magnitude, so what remains of the difference is not the mapping of the
bodies, friction or motors.

Speed: seconds per simulated second of each, in interleaved rounds in one process
(``common.time_per_call``), both plants stepped from a Python loop period by period; beside
them the closed loop in C (``mb.simulate``, controller included) and MuJoCo without its
Python callback (mechanics and constraint solver only, not the same physics: a floor).

How the MJCF maps the model
---------------------------
(details in ``mujoco_plant.py``) slider: slide joint, body mass M_sync, the constant force
(m_sync − M_sync) g − F_const, damping b_pn; payload: pitch then roll hinges in one body
(R = Ry(θ) Rx(φ)), m at d^m with the full I_c^m; legs: cylinder on two hinges at b_i, rod on a
slide whose coordinate is l_i, ``connect`` to the deck joint, transverse inertias at their CoM
and 1e-9 kg m² about the leg axis (zero in the model); rotors: the slide's armature J_m r²;
viscosity: its damping b + b_m r²; current: an integrator actuator's activation (gain r K_a),
di/dt written by a control callback at each RK4 stage; Coulomb tanh laws: the same callback,
into qfrc_applied. Gravity [0, 0, +g] (z down), Newton solver at tolerance 1e-15, connects at
maximal impedance with a time constant of one step (``refsafe`` off).

Measured (``make bench``, benchmarks/results.json ``mujoco_plant``; AMD EPYC, 2 cores, shared,
Python 3.11.7, MuJoCo 3.3.7, h = 1e-4 s)
-----------------------------------------------------------------------------------------------
======================================  ========  ========  ========  =======  =======
window (1 s each), peer                 |Δz| m    |Δφ| rad  |Δθ| rad  |Δi| A   gap m
======================================  ========  ========  ========  =======  =======
from rest (34 kA start), MuJoCo         3.6e-07   1.4e-07   5.4e-08   9.0e-03  9.9e-07
from rest, + J̇ q̇ (diagnostic)           8.7e-09   1.4e-08   1.1e-08   8.9e-03  7.3e-08
tracking, 1-2 s, MuJoCo                 5.7e-09   2.5e-09   6.5e-10   2.2e-03  1.2e-08
tracking, + J̇ q̇ (diagnostic)            1.3e-10   2.0e-10   6.8e-11   9.2e-05  9.8e-10
750 V / 150 A from rest, MuJoCo         1.2e-08   6.4e-09   1.9e-09   2.5e-04  2.3e-08
750 V / 150 A, + J̇ q̇ (diagnostic)       3.5e-10   8.5e-10   1.5e-10   2.5e-04  1.7e-09
======================================  ========  ========  ========  =======  =======

Doubling the time constant multiplies |Δz| by 3.9 and the gap by 4.3 in every window. Per
simulated second: mb.Plant.step from Python 35 ms, MuJoCo with its callback 384 ms (11.0x), MuJoCo
without it 275 ms (7.9x), motionbase's closed loop in C 19 ms (MuJoCo's plant alone 19.9x
slower). Over runs on this shared machine the MuJoCo/Plant.step ratio was 9.9-14.9x.
"""

from __future__ import annotations

import mujoco
import numpy as np
from common import machine, print_table, save, time_per_call
from mujoco_plant import MuJoCoPlant

import motionbase as mb

WINDOW = 1.0  # s of each agreement window
TRACKING_START = 1.0  # s: the second window starts from the closed loop's state here
SPEED_HORIZON = 0.1  # s of simulated time per timed call
CLOSED_LOOP_DURATION = 1.0  # s of the paper scenario per timed mb.simulate call
DRIVES = (750.0, 150.0)  # V, A: realistic drive limits (as docs/cueing.md's), for the clipped and limited window


def drive(params: mb.Params, run: mb.Result, start: int, periods: int, **peer_options) -> dict:
    """Both plants alone on the run's voltages from its state at period ``start``; the largest differences."""
    T = 1.0 / params.control.rate_hz
    substeps = params.simulation.substeps
    plant = mb.Plant(params)
    peer = MuJoCoPlant(params, **peer_options)
    state = np.concatenate([run.x[start], run.xd[start], run.i[start]])
    peer.set_state(state)
    worst, gap = np.zeros(9), 0.0
    for v in run.v[start : start + periods]:
        for _ in range(substeps):
            state = plant.step(state, v, T / substeps)
        peer.step(v, substeps)
        worst = np.maximum(worst, np.abs(peer.state() - state))
        gap = max(gap, peer.constraint_violation())
    return {
        "z_m": float(worst[0]),
        "phi_rad": float(worst[1]),
        "theta_rad": float(worst[2]),
        "current_A": float(worst[6:9].max()),
        "gap_m": gap,
        "peak_current_A": float(np.abs(run.i[start : start + periods]).max()),
        "timeconst_s": float(peer.model.eq_solref[0, 0]),
    }


def speed(params: mb.Params, run: mb.Result, start: int) -> dict[str, float]:
    """Median seconds per simulated second of each implementation, interleaved."""
    T = 1.0 / params.control.rate_hz
    n = int(round(SPEED_HORIZON / T))
    voltages = run.v[start : start + n].copy()
    state = np.concatenate([run.x[start], run.xd[start], run.i[start]])
    plant = mb.Plant(params)
    peer = MuJoCoPlant(params)
    bare = MuJoCoPlant(params)  # activated last; its callbacks are switched off while it runs

    def ours() -> None:
        s = state
        for v in voltages:
            s = plant.step(s, v, T)

    def mujoco_plant() -> None:
        peer.activate()
        peer.set_state(state)
        for v in voltages:
            peer.step(v)

    def mujoco_bare() -> None:
        mujoco.set_mjcb_control(None)
        bare.set_state(state)
        for v in voltages:
            bare.step(v)

    def closed_loop() -> None:
        mb.simulate(params, "paper", duration=CLOSED_LOOP_DURATION)

    per_call = time_per_call(
        {
            "motionbase mb.simulate, closed loop in C": closed_loop,
            "motionbase mb.Plant.step, Python loop": ours,
            "MuJoCo mj_step RK4, Python loop + callback": mujoco_plant,
            "MuJoCo without its callback (mechanics only)": mujoco_bare,
        },
        calls=1,
        rounds=11,
    )
    horizon = {"motionbase mb.simulate, closed loop in C": CLOSED_LOOP_DURATION}
    return {name: t / horizon.get(name, n * T) for name, t in per_call.items()}


def main() -> None:
    """Print the agreement and the speed table; save both to results.json."""
    params = mb.Params.preset("paper")
    rate = params.control.rate_hz
    periods = int(round(WINDOW * rate))
    tracking = int(round(TRACKING_START * rate))
    run = mb.simulate(params, "paper", duration=TRACKING_START + WINDOW, record_hz=rate)
    T = 1.0 / rate

    print(f"\ncomplete plant: motionbase (RKN4) against MuJoCo {mujoco.__version__} (RK4), both at {T:g} s,")
    print("driven alone", end=" ")
    print("by the paper scenario's recorded voltages (largest differences over each window)")
    print(f"{'window, peer':<44} {'τ (s)':>7} {'|Δz| m':>9} {'|Δφ| rad':>9} {'|Δθ| rad':>9} ", end="")
    print(f"{'|Δi| A':>9} {'gap m':>9}")
    limited = params.replace(**{"limits.voltage": DRIVES[0], "limits.current": DRIVES[1]})
    limited_run = mb.simulate(limited, "paper", duration=WINDOW, record_hz=rate)
    agreement: dict[str, dict] = {}
    for window, platform, recorded, start in (
        ("from rest, 0-1 s", params, run, 0),
        ("tracking, 1-2 s", params, run, tracking),
        (f"{DRIVES[0]:g} V / {DRIVES[1]:g} A, 0-1 s", limited, limited_run, 0),
    ):
        rows = agreement[window] = {}
        for variant, options in (
            ("MuJoCo", {}),
            ("τ doubled", {"timeconst": 2 * T}),
            ("+ Jdot qdot (diagnostic)", {"velocity_product": True}),
        ):
            a = rows[variant] = drive(platform, recorded, start, periods, **options)
            label = f"{window}, {variant}"
            print(
                f"{label:<44} {a['timeconst_s']:>7.0e} {a['z_m']:>9.1e} {a['phi_rad']:>9.1e} "
                f"{a['theta_rad']:>9.1e} {a['current_A']:>9.1e} {a['gap_m']:>9.1e}"
            )
        print(
            f"  peak current {rows['MuJoCo']['peak_current_A']:.3g} A; doubling τ multiplies |Δz| by "
            f"{rows['τ doubled']['z_m'] / rows['MuJoCo']['z_m']:.2f} and the gap by "
            f"{rows['τ doubled']['gap_m'] / rows['MuJoCo']['gap_m']:.2f} (4: Baumgarte's offset)"
        )

    times = speed(params, run, tracking)
    rows = print_table(
        "seconds per simulated second (plants from t = 1 s, 1000 periods)",
        times,
        reference="motionbase mb.Plant.step, Python loop",
    )
    ratio_plant = times["MuJoCo mj_step RK4, Python loop + callback"] / times["motionbase mb.Plant.step, Python loop"]
    ratio_loop = times["MuJoCo mj_step RK4, Python loop + callback"] / times["motionbase mb.simulate, closed loop in C"]
    print(f"MuJoCo's plant is {ratio_plant:.1f}x slower than mb.Plant.step (both from Python), ")
    print(f"{ratio_loop:.1f}x slower than motionbase's whole closed loop in C  ({machine()})")
    save(
        "mujoco_plant",
        {
            "mujoco_version": mujoco.__version__,
            "step_s": T,
            "agreement": agreement,
            "seconds_per_simulated_second": rows,
            "mujoco_over_plant_step": ratio_plant,
            "mujoco_over_closed_loop": ratio_loop,
        },
    )


if __name__ == "__main__":
    main()
