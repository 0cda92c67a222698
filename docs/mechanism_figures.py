"""The figures of docs/mechanisms.md: each shipped mechanism at its neutral pose, drawn from its description.

``python docs/mechanism_figures.py`` writes ``docs/figures/mechanism_<name>.png``: the joints (dots) and
the links between them (lines) of the URDF tree at q = neutral, the closures' ball joints (rings), and
the platform's outline through them, the base's dashed; z is drawn up (the base frame's z points down).
"""

from __future__ import annotations

from pathlib import Path

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt  # noqa: E402
import numpy as np  # noqa: E402

from motionbase.core import mechanism as description  # noqa: E402

ROOT = Path(__file__).resolve().parents[1]
PRESETS = ROOT / "src" / "motionbase" / "presets" / "mechanisms"
NAMES = ("hexapod", "rotary-hexapod")
UP = np.diag([1.0, -1.0, -1.0])  # base frame (x forward, y right, z down) to the drawing's (z up)


def draw(name: str, out: Path) -> None:
    """One mechanism's drawing at its neutral pose, as a PNG."""
    mech = description.load(PRESETS / f"{name}.toml")
    f = description.frames(mech, description.joint_trig(mech, mech.neutral, description.NUMPY), description.NUMPY)
    figure = plt.figure(figsize=(6.4, 5.2))
    axes = figure.add_subplot(projection="3d")
    top = mech.frames[mech.platform]
    feet = []
    for closure in mech.closures:
        # the leg: its joints from the base to the ball (the platform's chain is its floating joint: not drawn)
        chain = [s for s in description.ancestors(mech)[mech.frames[closure.link]] if s.joint != mech.joints[0].name]
        joints = [f.origins[s.frame] for s in chain if s.kind != "fixed"]
        u, w = description.closure_points(mech, f, closure, description.NUMPY)
        points = np.array([*joints, u]) @ UP.T
        feet.append(points[0])
        axes.plot(*points.T, "-", color="tab:blue", lw=2.5)
        axes.plot(*points[:-1].T, "o", color="tab:blue", ms=4)
        axes.plot(*(w @ UP.T), "o", mfc="none", mec="tab:red", ms=8)
    axes.plot(*np.array([*feet, feet[0]]).T, "--", color="0.6", lw=1)  # the base's joints
    corners = np.array([description.closure_points(mech, f, c, description.NUMPY)[1] for c in mech.closures])
    outline = np.vstack([corners, corners[:1]]) @ UP.T
    axes.plot(*outline.T, "-", color="tab:red", lw=1.5)
    com = f.origins[top] + f.rotations[top] @ np.array(mech.link(mech.platform).inertial.com)
    axes.plot(*(com @ UP.T), "*", color="k", ms=10)
    span = np.ptp(np.vstack([outline, (com @ UP.T)[None]]), axis=0).max()
    axes.set_box_aspect((1, 1, 0.7))
    axes.set_xlim(-span / 1.4, span / 1.4)
    axes.set_ylim(-span / 1.4, span / 1.4)
    axes.set_xlabel("x forward [m]")
    axes.set_ylabel("−y (left) [m]")
    axes.set_zlabel("−z (up) [m]")
    mass = mech.link(mech.platform).inertial.mass
    axes.set_title(
        f"{name}: {len(mech.closures)} legs, {', '.join(mech.actuated[:1])}… actuated, payload {mass:g} kg (★ its CoM)",
        fontsize=9,
    )
    axes.view_init(elev=22, azim=-60)
    figure.tight_layout()
    figure.savefig(out, dpi=110)
    plt.close(figure)


def main() -> None:
    """Write every shipped mechanism's figure."""
    for name in NAMES:
        out = ROOT / "docs" / "figures" / f"mechanism_{name}.png"
        draw(name, out)
        print(f"wrote {out}")


if __name__ == "__main__":
    main()
