"""The URDFs of the shipped mechanisms, written from their chosen geometry (``python -m model.presets``).

Each number is chosen here, with its reason; the URDF repeats the reasons as comments, and
``tests/test_mechanism.py`` checks that the committed files are what this module writes.

Frames (docs/conventions.md §2): the base link's frame is at the platform's origin in the
neutral pose, x forward, y right, z down; every joint coordinate is 0 at neutral (each leg's
joint frames point along the leg there), so that the URDF's zero is the neutral pose.
"""

from __future__ import annotations

import argparse
import math
from dataclasses import dataclass
from pathlib import Path

import numpy as np

ROOT = Path(__file__).resolve().parents[1]
FOLDER = ROOT / "src" / "motionbase" / "presets" / "mechanisms"


@dataclass(frozen=True)
class Body:
    """A link's inertial: mass (kg), CoM (m, link frame), principal moments about it (kg m², link axes)."""

    mass: float
    com: tuple[float, float, float]
    moments: tuple[float, float, float]
    why: str


def paired_angles(centre: float, half: float) -> list[float]:
    """Six angles in pairs at 120°: ``centre`` + 120° k ± ``half`` (radians), counter-clockwise from above."""
    out = []
    for k in range(3):
        mid = centre + 2 * math.pi * k / 3
        out += [mid - half, mid + half]
    return out


def circle(radius: float, angle: float, z: float) -> np.ndarray:
    """A point at ``radius`` and ``angle`` from the x axis, seen from above (z down: y right is clockwise)."""
    return np.array([radius * math.cos(angle), -radius * math.sin(angle), z])


def frame_along(direction: np.ndarray, side: np.ndarray | None = None) -> np.ndarray:
    """A rotation whose z axis is ``direction`` (and whose x axis lies along ``side``, projected)."""
    z = direction / np.linalg.norm(direction)
    hint = np.array([0.0, 0.0, 1.0]) if side is None else side
    x = hint - z * (z @ hint)
    if np.linalg.norm(x) < 1e-9:
        x = np.array([1.0, 0.0, 0.0]) - z * z[0]
    x /= np.linalg.norm(x)
    return np.column_stack([x, np.cross(z, x), z])


def rpy(R: np.ndarray) -> tuple[float, float, float]:
    """URDF's roll, pitch, yaw of R = Rz(yaw) Ry(pitch) Rx(roll)."""
    pitch = math.atan2(-R[2, 0], math.hypot(R[0, 0], R[1, 0]))
    return (math.atan2(R[2, 1], R[2, 2]), pitch, math.atan2(R[1, 0], R[0, 0]))


def _numbers(values) -> str:
    return " ".join(repr(float(v)) for v in values)


class Writer:
    """A URDF document, element by element."""

    def __init__(self, name: str, header: list[str]):
        self.lines = [
            '<?xml version="1.0"?>',
            "<!-- Written by model/presets.py. Do not edit: run `python -m model.presets`.",
        ]
        self.lines += [f"     {line}" for line in header] + ["-->", f'<robot name="{name}">']

    def comment(self, text: str) -> None:
        """An XML comment line."""
        self.lines.append(f"  <!-- {text} -->")

    def link(self, name: str, body: Body | None = None) -> None:
        """A link, massless without ``body``."""
        if body is None:
            self.lines.append(f'  <link name="{name}"/>')
            return
        ixx, iyy, izz = body.moments
        self.lines += [
            f'  <link name="{name}">  <!-- {body.why} -->',
            "    <inertial>",
            f'      <origin xyz="{_numbers(body.com)}" rpy="0 0 0"/>',
            f'      <mass value="{body.mass!r}"/>',
            f'      <inertia ixx="{ixx!r}" ixy="0.0" ixz="0.0" iyy="{iyy!r}" iyz="0.0" izz="{izz!r}"/>',
            "    </inertial>",
            "  </link>",
        ]

    def joint(self, name: str, kind: str, parent: str, child: str, xyz=(0, 0, 0), R=None, axis=None, limit=None):
        """A joint; ``R`` its origin's rotation, ``limit`` (lower, upper, effort, velocity)."""
        angles = (0.0, 0.0, 0.0) if R is None else rpy(R)
        self.lines += [
            f'  <joint name="{name}" type="{kind}">',
            f'    <parent link="{parent}"/>',
            f'    <child link="{child}"/>',
            f'    <origin xyz="{_numbers(xyz)}" rpy="{_numbers(angles)}"/>',
        ]
        if axis is not None:
            self.lines.append(f'    <axis xyz="{_numbers(axis)}"/>')
        if limit is not None:
            lower, upper, effort, velocity = limit
            self.lines.append(
                f'    <limit lower="{lower!r}" upper="{upper!r}" effort="{effort!r}" velocity="{velocity!r}"/>'
            )
        self.lines.append("  </joint>")

    def text(self) -> str:
        """The document."""
        return "\n".join([*self.lines, "</robot>", ""])


# -- hexapod: 6-UPS, a full flight simulator's electric hexapod --------------------------------

HEXAPOD = {
    "base_radius": (2.0, "chosen: the base joints of a full flight simulator's hexapod lie on a circle of ~4 m"),
    "base_half_angle": (math.radians(10), "chosen: each pair 20° apart (0.69 m), room for two actuators' clevises"),
    "platform_radius": (1.2, "chosen: the cockpit's frame, 2.4 m across, carries the upper joints"),
    "platform_half_angle": (
        math.radians(10),
        "chosen: pairs 0.42 m apart, 120° from each other, 60° off the base pairs",
    ),
    "height": (1.9, "chosen: neutral height of the upper joints above the lower ones; legs 2.32 m, 35° from vertical"),
    "stroke": (0.7, "chosen: ±0.35 m of ball-screw travel about the neutral length"),
    "effort": (30000.0, "chosen: N, the actuator's peak force, 3.6x the 8.4 kN a leg holds at rest"),
    "velocity": (0.8, "chosen: m/s, 4800 rpm of the motor through the 10 mm lead"),
}
HEXAPOD_BODIES = {
    "top": Body(
        4000.0,
        (0.0, 0.0, -1.0),
        (2947.0, 5667.0, 7947.0),
        "payload: the paper's 4 t cockpit and its inertia (Appendix B), CoM 1 m above the joints (chosen)",
    ),
    "cylinder": Body(
        90.0,
        (0.0, 0.0, 0.55),
        (15.0, 15.0, 0.5),
        "chosen: motor, gear, screw and tube, CoM 0.55 m up the leg; slender tube m L²/12, L = 1.4 m",
    ),
    "rod": Body(
        30.0,
        (0.0, 0.0, -0.6),
        (3.6, 3.6, 0.02),
        "chosen: the screw's nut and rod, CoM 0.6 m below the ball; m L²/12, L = 1.2 m",
    ),
}


def hexapod_geometry() -> tuple[list[np.ndarray], list[np.ndarray]]:
    """The base joints b_i and the platform joints a_i (base frame at neutral), legs 1-6."""
    g = {k: v for k, (v, _) in HEXAPOD.items()}
    # pairs of the base centred at 0°, 120°, 240° (the front pair ahead), of the platform at 60° off them;
    # leg i joins a base joint to the nearer joint of the next platform pair (the usual 6-UPS crossing)
    base_angles = paired_angles(0.0, g["base_half_angle"])
    top_angles = paired_angles(math.pi / 3, g["platform_half_angle"])
    top_angles = top_angles[-1:] + top_angles[:-1]  # base joint 2k+1 meets the platform joint before it
    base = [circle(g["base_radius"], a, g["height"]) for a in base_angles]
    top = [circle(g["platform_radius"], a, 0.0) for a in top_angles]
    return base, top


def hexapod_urdf() -> str:
    """The hexapod's URDF: a floating platform, six legs of universal joint, ball screw and ball."""
    base, top = hexapod_geometry()
    stroke, effort, velocity = (HEXAPOD[k][0] for k in ("stroke", "effort", "velocity"))
    w = Writer("hexapod", [f"{k} = {v!r}: {why}" for k, (v, why) in HEXAPOD.items()])
    w.link("base")
    w.link("top", HEXAPOD_BODIES["top"])
    w.comment("the platform's pose: x, y, z, roll, pitch, yaw (docs/mechanisms.md)")
    w.joint("top_float", "floating", "base", "top")
    for i, (b, a) in enumerate(zip(base, top), start=1):
        leg = a - b
        R = frame_along(leg)
        w.comment(
            f"leg {i}: universal joint at the base, ball screw along z, ball at the platform "
            f"({np.linalg.norm(leg):.4f} m at neutral)"
        )
        w.link(f"leg{i}_cross")
        w.link(f"leg{i}_cylinder", HEXAPOD_BODIES["cylinder"])
        w.link(f"leg{i}_rod", HEXAPOD_BODIES["rod"])
        w.joint(f"leg{i}_ux", "revolute", "base", f"leg{i}_cross", b, R, (1, 0, 0), (-0.7, 0.7, 1e4, 5.0))
        w.joint(
            f"leg{i}_uy", "revolute", f"leg{i}_cross", f"leg{i}_cylinder", axis=(0, 1, 0), limit=(-0.7, 0.7, 1e4, 5.0)
        )
        w.joint(
            f"leg{i}_slide",
            "prismatic",
            f"leg{i}_cylinder",
            f"leg{i}_rod",
            (0.0, 0.0, float(np.linalg.norm(leg))),
            axis=(0, 0, 1),
            limit=(-stroke / 2, stroke / 2, effort, velocity),
        )
    return w.text()


# -- rotary hexapod: 6-RSS, a home cockpit's crank-and-rod hexapod -----------------------------

ROTARY = {
    "base_radius": (0.55, "chosen: the motors' shafts on a circle 1.1 m across, under a seat's frame"),
    "base_half_angle": (math.radians(10), "chosen: each pair's motors 0.19 m apart, back to back, cranks turned apart"),
    "crank": (0.25, "chosen: a 250 mm lever, the upper size of home rigs' cranks"),
    "platform_radius": (0.5, "chosen: the seat frame's joints 1 m across"),
    "platform_half_angle": (
        math.radians(7),
        "chosen: pairs 0.12 m apart, 60° off the base pairs: rods square to the cranks at neutral",
    ),
    "height": (0.45, "chosen: neutral height of the upper joints above the crank shafts; rods 0.495 m"),
    "crank_range": (math.radians(80), "chosen: rad, ±80° of crank travel, short of the lever's dead centre"),
    "effort": (200.0, "chosen: N m, a 750 W servo through a 50:1 gearbox, peak"),
    "velocity": (6.0, "chosen: rad/s, 3000 rpm through the 50:1 gearbox"),
}
ROTARY_BODIES = {
    "top": Body(
        200.0,
        (0.0, 0.0, -0.45),
        (25.0, 33.0, 25.0),
        "payload: seat, frame, pedals and a pilot, 200 kg (chosen), a 1.0 x 0.7 x 1.0 m box, CoM 0.45 m up",
    ),
    "crank": Body(
        1.8,
        (0.0, 0.125, 0.0),
        (0.0094, 0.0003, 0.0094),
        "chosen: a 250 mm steel lever of 1.8 kg, CoM at mid-length, m L²/12",
    ),
}
ROD_MASS = 1.2  # kg, chosen: a steel tube with two rod ends


def rotary_geometry() -> tuple[list[np.ndarray], list[np.ndarray], list[np.ndarray], list[np.ndarray]]:
    """Crank shafts' points c_i, their axes s_i, the crank tips' directions t_i at neutral, platform joints a_i."""
    g = {k: v for k, (v, _) in ROTARY.items()}
    base_angles = paired_angles(0.0, g["base_half_angle"])
    top_angles = paired_angles(math.pi / 3, g["platform_half_angle"])
    top_angles = top_angles[-1:] + top_angles[:-1]
    shafts = [circle(g["base_radius"], a, g["height"]) for a in base_angles]
    # each shaft radial, its crank horizontal at neutral and turned away from its pair's partner,
    # towards the platform joint it drives
    axes = [circle(1.0, a, 0.0) for a in base_angles]
    tips = []
    for k, s in enumerate(axes):
        tangent = np.cross(np.array([0.0, 0.0, 1.0]), s)
        away = 1.0 if k % 2 == 0 else -1.0
        tips.append(away * tangent / np.linalg.norm(tangent))
    top = [circle(g["platform_radius"], a, 0.0) for a in top_angles]
    return shafts, axes, tips, top


def rotary_hexapod_urdf() -> str:
    """The rotary hexapod's URDF: a floating platform, six cranks, rods with a universal joint and a ball."""
    shafts, axes, tips, top = rotary_geometry()
    crank, crank_range, effort, velocity = (ROTARY[k][0] for k in ("crank", "crank_range", "effort", "velocity"))
    w = Writer("rotary-hexapod", [f"{k} = {v!r}: {why}" for k, (v, why) in ROTARY.items()])
    w.link("base")
    w.link("top", ROTARY_BODIES["top"])
    w.comment("the platform's pose: x, y, z, roll, pitch, yaw (docs/mechanisms.md)")
    w.joint("top_float", "floating", "base", "top")
    for i, (c, s, t, a) in enumerate(zip(shafts, axes, tips, top), start=1):
        R_shaft = np.column_stack([s, t, np.cross(s, t)])  # x the shaft's axis, y the crank at neutral
        tip = c + crank * t
        rod = a - tip
        R_rod = R_shaft.T @ frame_along(rod, side=s)  # the universal joint's frame in the crank's
        length = float(np.linalg.norm(rod))
        w.comment(
            f"leg {i}: motor-driven crank, universal joint at its tip, rod ({length:.4f} m), ball at the platform"
        )
        w.link(f"leg{i}_crank", ROTARY_BODIES["crank"])
        w.link(f"leg{i}_cross")
        w.link(
            f"leg{i}_rod",
            Body(
                ROD_MASS,
                (0.0, 0.0, length / 2),
                (ROD_MASS * length**2 / 12,) * 2 + (0.0004,),
                "chosen: a 1.2 kg tube between two rod ends, CoM at mid-length, m L²/12",
            ),
        )
        w.joint(
            f"leg{i}_motor",
            "revolute",
            "base",
            f"leg{i}_crank",
            c,
            R_shaft,
            (1, 0, 0),
            (-crank_range, crank_range, effort, velocity),
        )
        w.joint(
            f"leg{i}_ua",
            "revolute",
            f"leg{i}_crank",
            f"leg{i}_cross",
            (0.0, crank, 0.0),
            R_rod,
            (1, 0, 0),
            (-1.2, 1.2, 1e3, 20.0),
        )
        w.joint(f"leg{i}_ub", "revolute", f"leg{i}_cross", f"leg{i}_rod", axis=(0, 1, 0), limit=(-1.2, 1.2, 1e3, 20.0))
    return w.text()


def rod_lengths() -> list[float]:
    """The rotary hexapod's rod lengths, the closure points' distance from the universal joints."""
    shafts, _, tips, top = rotary_geometry()
    return [float(np.linalg.norm(a - (c + ROTARY["crank"][0] * t))) for c, t, a in zip(shafts, tips, top)]


MARKER = "# -- the closures: one ball joint per leg, written by model/presets.py"


def closures(points: list[tuple[str, np.ndarray, np.ndarray]]) -> str:
    """``[[mechanism.closure]]`` tables: (link, its point, the platform's point) per leg."""
    out = []
    for link, point, to_point in points:
        out += ["[[mechanism.closure]]", f'link = "{link}"', f"point = [{', '.join(repr(float(v)) for v in point)}]"]
        out += ['to = "top"', f"to_point = [{', '.join(repr(float(v)) for v in to_point)}]", ""]
    return "\n".join(out)


def hexapod_closures() -> str:
    """The hexapod's closures: each rod's ball centre (its frame's origin) to its platform joint."""
    _, top = hexapod_geometry()
    return closures([(f"leg{i}_rod", np.zeros(3), a) for i, a in enumerate(top, start=1)])


def rotary_closures() -> str:
    """The rotary hexapod's closures: each rod's far end to its platform joint."""
    _, _, _, top = rotary_geometry()
    return closures(
        [(f"leg{i}_rod", np.array([0.0, 0.0, length]), a) for i, (length, a) in enumerate(zip(rod_lengths(), top), 1)]
    )


PRESETS = {"hexapod": (hexapod_urdf, hexapod_closures), "rotary-hexapod": (rotary_hexapod_urdf, rotary_closures)}


def files(folder: Path = FOLDER) -> dict[Path, str]:
    """Every file this module writes, by path: the URDFs, and the parameter files with their closures."""
    out = {}
    for name, (urdf, closure_tables) in PRESETS.items():
        out[folder / f"{name}.urdf"] = urdf()
        toml = (folder / f"{name}.toml").read_text()
        head = toml[: toml.index(MARKER)]
        rest = toml[toml.index(MARKER) :].split("\n", 1)[0]
        out[folder / f"{name}.toml"] = head + rest + "\n" + closure_tables()
    return out


def main() -> None:
    """Write the URDFs and the closures into ``src/motionbase/presets/mechanisms/``."""
    argparse.ArgumentParser(description=__doc__.splitlines()[0]).parse_args()
    for path, text in files().items():
        if (path.read_text() if path.is_file() else None) == text:
            print(f"unchanged {path}")
            continue
        path.write_text(text)
        print(f"wrote {path}")


if __name__ == "__main__":
    main()
