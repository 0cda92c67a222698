"""The score of a cue: what the pilot feels on the platform against what they feel in the vehicle.

The score (:func:`score`) is the literature's: the perception threshold a dead zone on the
vehicle's and on the platform's perceived signal, then their difference; beside it the plain RMS
and the false cues. It takes any two perceived signal sets, so any cueing is scored alike.
"""

from __future__ import annotations

from typing import Any

import numpy as np

from motionbase.core.params import Params
from motionbase.studies import perception
from motionbase.studies.flight import MOTION_CHANNELS, Flight
from motionbase.studies.washout import CuedCommand

CUED_CHANNELS = ("fx", "fy", "fz", "p", "q")  # what a heave-roll-pitch platform can cue (not yaw)


def felt(signal: np.ndarray, threshold: float | np.ndarray) -> np.ndarray:
    """The perception threshold as a dead zone on a perceived signal: sgn(y) max(|y| − threshold, 0)."""
    return np.sign(signal) * np.maximum(np.abs(signal) - threshold, 0.0)


def _channel_sums(v: np.ndarray, p: np.ndarray, threshold: float) -> dict[str, float]:
    """What one channel's score adds up over samples: the vehicle's and the platform's perceived ``v``, ``p``."""
    dv, dp = felt(v, threshold), felt(p, threshold)
    vehicle_felt, platform_felt = np.abs(v) > threshold, np.abs(p) > threshold
    false = platform_felt & ~vehicle_felt  # felt on the platform, nothing felt in the vehicle
    wrong = platform_felt & vehicle_felt & (p * v < 0)  # both felt, opposite signs
    return {
        "error": float(np.sum((dp - dv) ** 2)),
        "fixed": float(np.sum(dv**2)),
        "linear": float(np.sum((p - v) ** 2)),
        "vehicle": float(np.sum(v**2)),
        "false_cue": float(np.sum(np.where(false | wrong, dp, 0.0) ** 2)),
        "false": int(np.sum(false)),
        "wrong": int(np.sum(wrong)),
        "peak": float(np.max(np.abs(p - v))),
    }


def _channel_score(sums: dict[str, float], count: int, threshold: float) -> dict[str, float]:
    """The scores of one channel from its sums over ``count`` samples."""

    def rms(key: str) -> float:
        return float(np.sqrt(sums[key] / count))

    error, fixed = rms("error"), rms("fixed")
    return {
        "rms_error_platform": error,
        "rms_error_fixed_base": fixed,
        "ratio": error / fixed if fixed > 0 else (0.0 if error == 0 else float("inf")),
        "rms_linear_error_platform": rms("linear"),
        "rms_linear_error_fixed_base": rms("vehicle"),
        "peak_error_platform": sums["peak"],
        "false_cue_share": sums["false"] / count,
        "wrong_sign_share": sums["wrong"] / count,
        "rms_false_cue": rms("false_cue"),
        "threshold": float(threshold),
    }


class Scorer:
    """:func:`score` of perceived signals that arrive in chunks: each channel's sums carried.

    One chunk gives :func:`score`'s numbers exactly; several give the same up to the rounding
    of adding the chunks' sums (about 1e-16 relative).
    """

    THRESHOLDS = (
        np.concatenate([perception.FORCE_THRESHOLDS, perception.RATE_THRESHOLDS]),
        np.concatenate([perception.MODERN_FORCE_THRESHOLDS, perception.MODERN_RATE_THRESHOLDS]),
    )

    def __init__(self) -> None:
        self.count = 0
        self.sums: list[list[dict[str, float]]] = [[{} for _ in MOTION_CHANNELS] for _ in self.THRESHOLDS]

    def add(self, vehicle: tuple[np.ndarray, np.ndarray], platform: tuple[np.ndarray, np.ndarray]) -> None:
        """The next chunk's perceived (f̂, ω̂) of the vehicle and of the platform."""
        v, p = np.hstack(vehicle), np.hstack(platform)
        self.count += len(v)
        for sums, thresholds in zip(self.sums, self.THRESHOLDS):
            for k, total in enumerate(sums):
                for key, value in _channel_sums(v[:, k], p[:, k], thresholds[k]).items():
                    total[key] = max(total.get(key, value), value) if key == "peak" else total.get(key, 0) + value

    def result(self) -> dict[str, dict[str, Any]]:
        """Per channel: the scores of :func:`score`."""
        out: dict[str, dict[str, Any]] = {}
        standard, modern = self.THRESHOLDS
        for k, name in enumerate(MOTION_CHANNELS):
            out[name] = _channel_score(self.sums[0][k], self.count, standard[k])
            sensitivity = _channel_score(self.sums[1][k], self.count, modern[k])
            out[name]["modern"] = {
                key: sensitivity[key]
                for key in ("rms_error_platform", "rms_error_fixed_base", "ratio", "false_cue_share", "threshold")
            }
        return out


def score(
    vehicle: tuple[np.ndarray, np.ndarray], platform: tuple[np.ndarray, np.ndarray], rate: float
) -> dict[str, dict[str, Any]]:
    """Per channel: the perceived error in the literature's form, the plain RMS, and the false cues.

    ``vehicle`` and ``platform`` are the perceived (f̂, ω̂) of :func:`perception.perceive`. The
    threshold is a dead zone on each perceived signal, the vehicle's and the platform's
    separately (:func:`felt`), and the error is the difference of what is felt,
    e = felt(ŷ_platform) − felt(ŷ_vehicle): a motion below threshold is not felt, on either side,
    and a platform's motion above it is an error however small the vehicle's. A fixed base
    feels nothing, so its error is felt(ŷ_vehicle). Beside it: the plain RMS of ŷ_platform −
    ŷ_vehicle (``rms_linear_*``, no threshold); the false cues, the share of time the platform
    is felt while the vehicle is not (``false_cue_share``), felt with the sign opposite to the
    vehicle's felt one (``wrong_sign_share``), and the RMS of what is felt then
    (``rms_false_cue``, over the whole run); and the same error with the lower thresholds of
    :data:`perception.MODERN_FORCE_THRESHOLDS` and :data:`perception.MODERN_RATE_THRESHOLDS`
    (``modern``: the score's sensitivity to them). Lower is better everywhere; a ``ratio``
    (platform / fixed base) above 1 is a cue worse than no motion. :class:`Scorer` scores a
    run that arrives in chunks.
    """
    scorer = Scorer()
    scorer.add(vehicle, platform)
    return scorer.result()


def platform_perception(
    params: Params, x: np.ndarray, xd: np.ndarray, xdd: np.ndarray, rate: float
) -> tuple[np.ndarray, np.ndarray]:
    """The pilot's perceived (f̂, ω̂) on the platform moving along x, ẋ, ẍ (sampled at ``rate``)."""
    f, omega = perception.head_motion(x, xd, xdd, np.array(params.cueing.head_position), params.gravity)
    return perception.perceive(f, omega, rate, params.gravity)


def vehicle_perception(params: Params, flight: Flight, t: np.ndarray, rate: float) -> tuple[np.ndarray, np.ndarray]:
    """The pilot's perceived (f̂, ω̂) in the vehicle, at the times ``t`` (uniform at ``rate``)."""
    f, omega = flight.at(t)
    return perception.perceive(f, omega, rate, params.gravity)


class TiltFelt:
    """How often the canals feel a tilt's rotation, over chunks: :func:`tilt_rotation_share`."""

    def __init__(self, rate: float):
        self.canals = perception.Stream(perception.canal_tf(), rate)
        self.count, self.felt, self.peak = 0, np.zeros(2, dtype=np.int64), np.zeros(2)

    def add(self, roll_rate: np.ndarray, pitch_rate: np.ndarray) -> None:
        """The next chunk's tilt rates in roll and pitch, rad/s."""
        felt = self.canals(np.column_stack([roll_rate, pitch_rate, np.zeros(len(roll_rate))]))
        self.count += len(felt)
        self.felt += [int(np.sum(np.abs(felt[:, k]) > perception.RATE_THRESHOLDS[k])) for k in (0, 1)]
        self.peak = np.maximum(self.peak, [np.max(np.abs(roll_rate)), np.max(np.abs(pitch_rate))])

    def result(self) -> dict[str, float]:
        """The shares of time felt and the peak tilt rates, as :func:`tilt_rotation_share`."""
        return {
            "roll": int(self.felt[0]) / self.count,
            "pitch": int(self.felt[1]) / self.count,
            "peak_tilt_rate_roll": float(self.peak[0]),
            "peak_tilt_rate_pitch": float(self.peak[1]),
        }


def tilt_rotation_share(command: CuedCommand, t: np.ndarray, rate: float) -> dict[str, float]:
    """Share of time the canals' response to the tilt alone exceeds the roll and pitch thresholds."""
    y = command.channels(t)
    share = TiltFelt(rate)
    share.add(y[:, 1, 4], y[:, 1, 3])  # roll tilt, pitch tilt
    return share.result()
