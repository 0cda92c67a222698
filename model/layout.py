"""The flat parameter vector shared by every kernel, defined once.

Each entry is ``(key, shape, symbol)``: the dotted TOML key of docs/conventions.md §5, the shape of
its value, and the name of its SymPy symbol. Matrices are stored row by row. Codegen
writes this table into ``generated/mb_layout.h`` and the compiled extension exports it,
so the runtime packs ``Params`` with exactly the order the kernels were generated for.
"""

from __future__ import annotations

import math

PARAM_LAYOUT: tuple[tuple[str, tuple[int, ...], str], ...] = (
    ("gravity", (), "g"),
    ("payload.mass", (), "m"),
    ("payload.inertia", (3, 3), "I_c"),
    ("payload.com_offset", (3,), "d"),
    ("geometry.platform_joints", (3, 3), "a"),
    ("geometry.base_joints", (3, 3), "b"),
    ("geometry.leg_length_min", (), "l_min"),
    ("geometry.leg_length_max", (), "l_max"),
    ("synchronizer.inertia_mass", (), "M_sync"),
    ("synchronizer.gravity_mass", (), "m_sync"),
    ("pneumatic.force", (), "F_const"),
    ("pneumatic.damping", (), "b_pn"),
    ("pneumatic.coulomb", (), "f_pn"),
    ("pneumatic.coulomb_smoothing", (), "v_pn"),
    ("legs.viscous", (), "b_leg"),
    ("legs.coulomb", (), "f_leg"),
    ("legs.coulomb_smoothing", (), "v_leg"),
    ("legs.cylinder_mass", (), "m_cyl"),
    ("legs.rod_mass", (), "m_rod"),
    ("legs.cylinder_com", (), "c_cyl"),
    ("legs.rod_com", (), "c_rod"),
    ("legs.cylinder_inertia", (), "I_cyl"),
    ("legs.rod_inertia", (), "I_rod"),
    ("motor.torque_constant", (), "K_a"),
    ("motor.resistance", (), "R_a"),
    ("motor.inductance", (), "L_a"),
    ("motor.back_emf", (), "K_b"),
    ("motor.rotor_inertia", (), "J_m"),
    ("motor.viscous", (), "b_m"),
    ("motor.screw_ratio", (), "r"),
    ("control.natural_frequency", (), "omega"),
    ("control.damping_ratio", (), "zeta"),
    ("control.filter_hz", (), "f_f"),
    ("control.rate_hz", (), "f_s"),
    ("limits.voltage", (), "v_max"),
    ("limits.current", (), "i_max"),
    ("workspace.heave", (2,), "z_ws"),
    ("workspace.roll", (2,), "phi_ws"),
    ("workspace.pitch", (2,), "theta_ws"),
    # read by the C runtime only (src/libmb/): the command governor, the stop and the park
    ("safety.velocity", (3,), "v_gov"),
    ("safety.acceleration", (3,), "a_gov"),
    ("safety.jerk", (3,), "j_gov"),
    ("safety.saturation_time", (), "t_sat"),
    ("safety.park_pose", (3,), "x_park"),
)


def _offsets() -> dict[str, tuple[int, tuple[int, ...]]]:
    table, offset = {}, 0
    for key, shape, _ in PARAM_LAYOUT:
        table[key] = (offset, shape)
        offset += math.prod(shape)
    return table


PARAM_OFFSETS = _offsets()
N_PARAMS = sum(math.prod(shape) for _, shape, _ in PARAM_LAYOUT)
