"""Closed-loop frequency response and bandwidth (the paper's Fig. 5).

The model: the computed-torque law makes every axis ẍ = ẍ_d + K_d(ẋ_d − ẋ) + K_p(x_c − x),
with ẋ_d = H x_c, ẍ_d = H² x_c, H(s) = ω_f s/(s + ω_f), so

    T(s) = (H² + K_d H + K_p) / (s² + K_d s + K_p),

as a ``control.TransferFunction``; and its sampled-data twin: the Tustin filter H(z), the
plant's acceleration held over each control period (a double integrator under zero-order
hold). The measurement: the nonlinear complete plant driven by a small multisine on one
axis around an operating point; gain and phase from the DFT over whole periods.

``bode`` returns each curve as a python-control ``FrequencyResponseData`` (``Response``) with
named input and output (``phi_cmd`` → ``phi``), so ``control.bode_plot``,
``control.stability_margins`` and ``control.bandwidth`` take them as they are.
"""

from __future__ import annotations

import dataclasses
import functools
import math
import os
from collections.abc import Iterator
from concurrent.futures import ThreadPoolExecutor
from dataclasses import dataclass
from typing import TYPE_CHECKING, Any

import numpy as np

from motionbase.core.axes import DOF_NAMES, POSE_NAMES
from motionbase.core.guards import check_pose
from motionbase.core.params import Params
from motionbase.core.scenarios import Tabulated
from motionbase.core.simulate import simulate
from motionbase.studies import linear

if TYPE_CHECKING:  # pragma: no cover
    import control

MEASURE_PERIOD = 6.25  # s: the multisine's period; 62,500 samples at 10 kHz, ω0 = 1.005 rad/s
SETTLE = 0.5  # s before the analysed period: the closed loop settles in 0.1 s
AMPLITUDE = {"z": 1e-4, "phi": 1e-4, "theta": 1e-4}  # m or rad per component: small, linear


def _gains(params: Params) -> tuple[float, float, float]:
    c = params.control
    return c.natural_frequency**2, 2 * c.damping_ratio * c.natural_frequency, 2 * math.pi * c.filter_hz


def model_tf(params: Params, controller: str = "computed-torque") -> control.TransferFunction:
    """The continuous closed loop x/x_c of one axis (equal for all three).

    With H = ω_f s/(s + ω_f): T = (ω_f² s² + K_d ω_f s (s + ω_f) + K_p (s + ω_f)²) /
    ((s + ω_f)² (s² + K_d s + K_p)); for the PD baseline (no acceleration feedforward) the
    ω_f² s² term is absent and one (s + ω_f) cancels.
    """
    import control  # python-control (and SciPy) on first use, not at import

    Kp, Kd, w_f = _gains(params)
    pole = np.array([1.0, w_f])  # s + ω_f
    loop = np.array([1.0, Kd, Kp])
    if controller == "computed-torque":
        num = np.polyadd(
            np.polyadd([w_f**2, 0.0, 0.0], Kd * w_f * np.polymul([1.0, 0.0], pole)), Kp * np.polymul(pole, pole)
        )
        return control.tf(num, np.polymul(np.polymul(pole, pole), loop))
    return control.tf(np.polyadd(Kd * w_f * np.array([1.0, 0.0]), Kp * pole), np.polymul(pole, loop))


def sampled_tf(params: Params, controller: str = "computed-torque") -> control.TransferFunction:
    """The sampled-data closed loop: Tustin H(z), acceleration held over each period T.

    Under zero-order hold a double integrator gives X/A = T² (z + 1) / (2 (z − 1)²) and
    V/A = T/(z − 1), so with a = F(z) x_c − K_d v − K_p x, F = H² + K_d H + K_p,

        X/X_c = T² (z + 1) F(z) / (2 (z − 1)² + 2 K_d T (z − 1) + K_p T² (z + 1)),

    built from polynomials (no pole-zero cancellation at z = 1 to trust numerically).
    """
    import control  # python-control (and SciPy) on first use, not at import

    Kp, Kd, w_f = _gains(params)
    T = 1 / params.control.rate_hz
    alpha = 2 / T
    num_h = np.array([w_f * alpha, -w_f * alpha])  # Tustin: H = num_h / den_h
    den_h = np.array([alpha + w_f, -(alpha - w_f)])
    if controller == "computed-torque":
        num_f = np.polyadd(
            np.polyadd(np.polymul(num_h, num_h), Kd * np.polymul(num_h, den_h)), Kp * np.polymul(den_h, den_h)
        )
        den_f = np.polymul(den_h, den_h)
    else:  # PD: no feedforward of the command's acceleration
        num_f, den_f = np.polyadd(Kd * num_h, Kp * den_h), den_h
    loop = np.polyadd(
        np.polyadd(2 * np.array([1.0, -2.0, 1.0]), 2 * Kd * T * np.array([1.0, -1.0])), Kp * T**2 * np.array([1.0, 1.0])
    )
    numerator = np.polymul(T**2 * np.array([1.0, 1.0]), num_f)
    return control.tf(numerator, np.polymul(loop, den_f), T)


def response(system: control.TransferFunction, omega: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Gain (dB) and phase (degrees, unwrapped) of ``system`` at ``omega`` (rad/s)."""
    import control  # python-control (and SciPy) on first use, not at import

    h = np.asarray(control.frequency_response(system, omega).complex).ravel()
    return 20 * np.log10(np.abs(h)), np.degrees(np.unwrap(np.angle(h)))


def bandwidth(omega: np.ndarray, mag_db: np.ndarray, drop_db: float = -3.0) -> float:
    """The first frequency where the gain falls below ``drop_db`` (log interpolation); inf if none."""
    below = np.flatnonzero(mag_db < drop_db)
    if below.size == 0:
        return math.inf
    k = below[0]
    if k == 0:
        return float(omega[0])
    w0, w1, m0, m1 = np.log(omega[k - 1]), np.log(omega[k]), mag_db[k - 1], mag_db[k]
    return float(np.exp(w0 + (drop_db - m0) * (w1 - w0) / (m1 - m0)))


def measurement_frequencies(count: int = 30, low: float = 1.0, high: float = 3000.0) -> np.ndarray:
    """About ``count`` log-spaced harmonics of ω0 = 2π/6.25 s between ``low`` and ``high`` rad/s."""
    w0 = 2 * math.pi / MEASURE_PERIOD
    harmonics = np.unique(np.round(np.geomspace(low / w0, high / w0, count)).astype(int))
    return harmonics * w0


@dataclass(frozen=True)
class Measured:
    """Gain and phase of one axis at one operating point, from the nonlinear plant.

    ``column`` (3, len(omega)), complex: the response of z, φ and θ to this axis's command, the
    column of the 3×3 frequency response (its diagonal entry is ``mag_db`` and ``phase_deg``).
    """

    axis: str
    at: tuple[float, float, float]
    omega: np.ndarray
    mag_db: np.ndarray
    phase_deg: np.ndarray
    column: np.ndarray | None = None

    @property
    def bandwidth(self) -> float:
        """The −3 dB bandwidth (rad/s)."""
        return bandwidth(self.omega, self.mag_db)

    @property
    def peak_db(self) -> float:
        """The largest gain (dB)."""
        return float(self.mag_db.max())


def measure(
    params: Params,
    axis: str,
    *,
    at: tuple[float, float, float] = (0.0, 0.0, 0.0),
    controller: str = "computed-torque",
    omega: np.ndarray | None = None,
) -> Measured:
    """Drive ``axis`` with a multisine around the pose ``at``; gain and phase per frequency, all three outputs.

    Schroeder phases keep the multisine's peak small; all frequencies are harmonics of the
    analysed period, sampled by a whole number of control periods, so the DFT is exact. The
    other two axes' commands stay constant and their responses, divided by the excited command's
    DFT, are the cross-couplings (``Measured.column``).
    """
    if axis not in POSE_NAMES:
        raise ValueError(f"axis must be one of {', '.join(POSE_NAMES)}, got {axis!r}")
    check_pose(params, at)
    omega = measurement_frequencies() if omega is None else np.asarray(omega, dtype=float)
    k = POSE_NAMES.index(axis)
    n = len(omega)
    phases = -math.pi * np.arange(n) * (np.arange(n) + 1) / n  # Schroeder
    rate = params.control.rate_hz
    samples = int(round(MEASURE_PERIOD * rate))
    settle = int(round(SETTLE * rate))
    # one axis: a sum of sines, built from single-axis scenarios' formula
    t = np.arange(settle + samples) / rate
    command = np.tile(np.asarray(at, dtype=float), (len(t), 1))
    rates, accelerations = np.zeros_like(command), np.zeros_like(command)
    a = AMPLITUDE[axis]
    arg = omega[None, :] * t[:, None] + phases[None, :]
    command[:, k] += a * np.sin(arg).sum(axis=1)
    rates[:, k] = a * (omega * np.cos(arg)).sum(axis=1)
    accelerations[:, k] = -a * (omega**2 * np.sin(arg)).sum(axis=1)
    scenario = Tabulated("multisine", np.hstack([command, rates, accelerations]), rate)
    # the closed loop alone: a multisine to 3000 rad/s is far beyond [safety], which the governor
    # would (rightly) smooth away on a platform carrying a person
    run = simulate(
        params, scenario, controller=controller, start="on-trajectory", duration=len(t) / rate, governed=False
    )
    window = slice(settle, settle + samples)
    bins = np.round(omega * MEASURE_PERIOD / (2 * math.pi)).astype(int)
    response_x = np.fft.rfft(run.x[window, :], axis=0)[bins].T  # (3, n): z, φ, θ
    response_c = np.fft.rfft(run.x_cmd[window, k])[bins]
    column = response_x / response_c
    h = column[k]
    pose = (float(at[0]), float(at[1]), float(at[2]))
    return Measured(axis, pose, omega, 20 * np.log10(np.abs(h)), np.degrees(np.unwrap(np.angle(h))), column)


def cores() -> int:
    """The cores this process may run on (its CPU affinity), at least 1."""
    try:
        return max(1, len(os.sched_getaffinity(0)))
    except AttributeError:  # not on Linux
        return max(1, os.cpu_count() or 1)


def _parallel(function: Any, jobs: list, workers: int | None, progress: bool, what: str) -> list:
    """``function`` over ``jobs`` in threads (the closed loop runs without the GIL), results in order."""
    from tqdm import tqdm

    with ThreadPoolExecutor(max_workers=workers or cores()) as pool:
        results = pool.map(function, jobs)
        # disable=None: a bar on a terminal only (stderr), never in a log or a test's capture
        return list(tqdm(results, total=len(jobs), desc=what, unit="run", disable=None if progress else True))


def measure_all(params: Params, jobs: list[dict], workers: int | None = None, progress: bool = False) -> list[Measured]:
    """Several measurements in parallel threads, on ``workers`` threads (default: every core)."""
    return _parallel(lambda job: measure(params, **job), jobs, workers, progress, "measuring")


SURVEY_SHARE = 0.7  # the survey's poses: this share of the declared workspace's bounds, each axis alone


def survey_points(params: Params, share: float = SURVEY_SHARE) -> dict[str, tuple[float, float, float]]:
    """Neutral and ``share`` of each bound of the file's ``[workspace]``, one axis at a time."""
    w = params.workspace
    points = {"neutral": (0.0, 0.0, 0.0)}
    for k, (axis, bounds) in enumerate(zip(DOF_NAMES, (w.heave, w.roll, w.pitch))):
        for bound in reversed(bounds):
            pose = [0.0, 0.0, 0.0]
            pose[k] = share * bound
            shown = f"{pose[k]:+.3g} m" if k == 0 else f"{math.degrees(pose[k]):+.3g}°"
            points[f"{axis} {shown}"] = (pose[0], pose[1], pose[2])
    return points


def corner_points(params: Params, share: float = SURVEY_SHARE) -> dict[str, tuple[float, float, float]]:
    """The eight corners at ``share`` of the file's ``[workspace]`` bounds, every axis off neutral at once."""
    w = params.workspace
    points = {}
    for z, phi, theta in ((z, phi, theta) for z in w.heave for phi in w.roll for theta in w.pitch):
        pose = (share * z, share * phi, share * theta)
        points[f"corner {pose[0]:+.3g} m {math.degrees(pose[1]):+.3g}° {math.degrees(pose[2]):+.3g}°"] = pose
    return points


@dataclass(frozen=True)
class BodeRow:
    """One line of the bandwidth table."""

    filter_hz: float
    axis: str
    model_bandwidth: float
    sampled_bandwidth: float
    measured_bandwidth: float
    model_peak_db: float
    measured_peak_db: float
    linear_bandwidth: float = math.nan  # the sampled-data linearization at the pose (studies.linear)


def model_grid(low: float = 1.0, high: float = 3000.0, count: int = 400) -> np.ndarray:
    """A dense log-spaced grid for the model curves."""
    return np.geomspace(low, high, count)


SOURCES = ("model", "sampled", "simulation")
# the 3×3 responses (Bode.mimo): the two decoupled models, the linearization at the pose, the measurement
MIMO_SOURCES = ("model", "sampled", "linear", "simulation")


@functools.cache
def response_class() -> type[control.FrequencyResponseData]:
    """:class:`Response`, python-control's FRD with the closed loop's DC gain, made on first use.

    python-control (and SciPy behind it) is imported only when a response is made, so that
    importing this module costs no more than the core.
    """
    import control

    class Response(control.FrequencyResponseData):
        """A closed loop's frequency response x/x_c of one axis, as python-control's FRD.

        Its DC gain is the closed loop's exact T(0) = 1 (the law holds x = x_c at rest, for both
        controllers and the sampled loop), so ``control.bandwidth`` (the first frequency the gain
        falls ``dbdrop`` below it) works on measured data too; between the data's frequencies it
        interpolates the gain in dB on a log frequency axis, as :func:`bandwidth`.
        """

        def dcgain(self, warn_infinite: bool = False) -> float:
            """T(0) = 1: the closed loop follows a constant command exactly."""
            return 1.0

        def bandwidth(self, dbdrop: float = -3) -> float:
            """The first frequency (rad/s) where the gain falls ``dbdrop`` dB below the DC gain."""
            if not self.issiso():
                raise TypeError("system should be a SISO system")
            if not isinstance(dbdrop, int | float | np.number) or not float(dbdrop) < 0:
                raise ValueError("expecting dbdrop be a negative scalar in dB")
            mag_db = 20 * np.log10(np.abs(self.complex.ravel()))
            return bandwidth(np.asarray(self.omega), mag_db - 20 * np.log10(self.dcgain()), float(dbdrop))

    return Response


def response_data(omega: np.ndarray, h: np.ndarray, axis: str, name: str) -> control.FrequencyResponseData:
    """The FRD (:func:`response_class`) of ``h`` at ``omega`` (rad/s), input ``<axis>_cmd``, output ``<axis>``."""
    return response_class()(
        np.asarray(h, dtype=complex), np.asarray(omega, dtype=float), inputs=f"{axis}_cmd", outputs=axis, name=name
    )


def curve(system: control.FrequencyResponseData) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """(omega rad/s, gain dB, phase degrees unwrapped) of a SISO FRD, as the figure and bode.csv show it."""
    h = system.complex.ravel()
    return np.asarray(system.omega), 20 * np.log10(np.abs(h)), np.degrees(np.unwrap(np.angle(h)))


def entry(system: control.FrequencyResponseData, i: int, j: int) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """(omega rad/s, gain dB, phase degrees unwrapped) of output ``i`` for input ``j`` of a MIMO FRD."""
    h = np.asarray(system.complex)[i, j]
    with np.errstate(divide="ignore"):  # a decoupled model's zero off-diagonal is -inf dB
        return np.asarray(system.omega), 20 * np.log10(np.abs(h)), np.degrees(np.unwrap(np.angle(h)))


def mimo_data(omega: np.ndarray, h: np.ndarray, name: str) -> control.FrequencyResponseData:
    """The 3×3 FRD of ``h`` (outputs z, φ, θ; inputs ``<axis>_cmd``; len(omega)) at ``omega`` (rad/s)."""
    import control  # python-control (and SciPy) on first use, not at import

    return control.FrequencyResponseData(
        np.asarray(h, dtype=complex),
        np.asarray(omega, dtype=float),
        inputs=[f"{a}_cmd" for a in POSE_NAMES],
        outputs=list(POSE_NAMES),
        name=name,
    )


def coupling_scale(params: Params) -> np.ndarray:
    """The half-range of each axis of ``[workspace]`` (m, rad, rad): the unit of a dimensionless coupling."""
    w = params.workspace
    return np.array([(high - low) / 2 for low, high in (w.heave, w.roll, w.pitch)])


def cross_couplings(system: control.FrequencyResponseData, scale: np.ndarray) -> list[dict]:
    """The peak of every off-diagonal gain of a 3×3 response, largest first.

    Each entry: ``output``, ``input``, ``omega`` (rad/s) at the peak, ``gain`` in the outputs'
    and inputs' units (m/rad, rad/m or rad/rad) and ``relative``, the gain scaled by the axes'
    half-ranges, |H_ij| r_j / r_i: the share of axis i's range that a command over axis j's
    whole range moves it by.
    """
    h = np.abs(np.asarray(system.complex))
    omega = np.asarray(system.omega)
    out = []
    for i, j in ((i, j) for i in range(3) for j in range(3) if i != j):
        k = int(np.argmax(h[i, j]))
        gain = float(h[i, j, k])
        out.append(
            {
                "output": POSE_NAMES[i],
                "input": POSE_NAMES[j],
                "omega": float(omega[k]),
                "gain": gain,
                "relative": gain * float(scale[j] / scale[i]),
            }
        )
    return sorted(out, key=lambda entry: -entry["relative"])


@dataclass(frozen=True)
class Bode:
    """What :func:`bode` returns; unpacks as ``rows, curves`` too.

    ``responses`` maps (filter_hz, axis, source) to a python-control FRD (:func:`response_class`)
    named ``"<source>, <filter> Hz, <axis>"``; source ``model`` (continuous T(s)), ``sampled``
    (the sampled-data model) or ``simulation`` (the nonlinear plant, measured). ``mimo`` maps
    (filter_hz, source) to the full 3×3 response as a MIMO ``FrequencyResponseData`` (inputs
    ``z_cmd``, ``phi_cmd``, ``theta_cmd``; outputs ``z``, ``phi``, ``theta``), cross-couplings
    included, for the sources of ``MIMO_SOURCES``: ``model`` and ``sampled`` (decoupled, their
    off-diagonal zero), ``linear`` (the sampled-data linearization at the pose, studies.linear)
    and ``simulation`` (measured: each axis excited alone, all three measured).
    """

    rows: list[BodeRow]
    responses: dict[tuple[float, str, str], control.FrequencyResponseData]
    mimo: dict[tuple[float, str], control.FrequencyResponseData] = dataclasses.field(default_factory=dict)

    @property
    def curves(self) -> dict[tuple[float, str, str], tuple[np.ndarray, np.ndarray, np.ndarray]]:
        """(omega, mag_db, phase_deg) per (filter_hz, axis, source): every curve the figure shows."""
        return {key: curve(system) for key, system in self.responses.items()}

    def __iter__(self) -> Iterator[Any]:
        return iter((self.rows, self.curves))


def bode(
    params: Params,
    filters: list[float],
    *,
    at=(0.0, 0.0, 0.0),
    workers: int | None = None,
    progress: bool = False,
) -> Bode:
    """Model, sampled-model and measured responses per filter and axis.

    Parameters
    ----------
    params : Params
        The platform.
    filters : list of float
        Derivative-filter break frequencies, Hz.
    at : tuple of float
        The operating point z, φ, θ (m, rad, rad), inside ``[workspace]``.
    workers : int, optional
        Threads measuring the nonlinear plant; default: every core.
    progress : bool
        A progress bar on a terminal (stderr).

    Returns
    -------
    Bode
        ``rows`` (the bandwidth table) and ``responses`` (python-control FRDs); unpacks as
        ``rows, curves`` with ``curves`` mapping (filter_hz, axis, source) to
        (omega, mag_db, phase_deg).
    """
    import control  # python-control (and SciPy) on first use, not at import

    jobs, variants = [], []
    for f in filters:
        p = params.replace(**{"control.filter_hz": f})
        for axis in POSE_NAMES:
            jobs.append((p, {"axis": axis, "at": tuple(at)}))
            variants.append((f, axis, p))
    measured = _parallel(lambda job: measure(job[0], **job[1]), jobs, workers, progress, "bode")
    rows, responses, mimo = [], {}, {}
    grid = model_grid()
    models, linear_h = {}, {}
    for f, _, p in variants:  # the same per axis
        if f in models:
            continue
        models[f] = tuple(
            np.asarray(control.frequency_response(tf, grid).complex).ravel() for tf in (model_tf(p), sampled_tf(p))
        )
        linear_h[f] = linear.frequency_response(linear.linearize(p, tuple(at), "closed-loop"), grid)
        for source, h in zip(("model", "sampled"), models[f]):
            mimo[(f, source)] = mimo_data(grid, np.eye(3)[:, :, None] * h[None, None, :], f"{source}, {f:g} Hz")
        mimo[(f, "linear")] = mimo_data(grid, linear_h[f], f"linear, {f:g} Hz")
        columns = [m.column for (g, _, _), m in zip(variants, measured) if g == f]  # z, φ, θ excited in turn
        omega = next(m.omega for (g, _, _), m in zip(variants, measured) if g == f)
        mimo[(f, "simulation")] = mimo_data(omega, np.stack(columns, axis=1), f"simulation, {f:g} Hz")
    for (f, axis, _), m in zip(variants, measured):
        k = POSE_NAMES.index(axis)
        h_model, h_sampled = models[f]
        h_measured = 10 ** (m.mag_db / 20) * np.exp(1j * np.radians(m.phase_deg))
        for source, omega, h in (
            ("model", grid, h_model),
            ("sampled", grid, h_sampled),
            ("simulation", m.omega, h_measured),
        ):
            responses[(f, axis, source)] = response_data(omega, h, axis, f"{source}, {f:g} Hz, {axis}")
        _, model_db, _ = curve(responses[(f, axis, "model")])
        _, sampled_db, _ = curve(responses[(f, axis, "sampled")])
        rows.append(
            BodeRow(
                filter_hz=f,
                axis=axis,
                model_bandwidth=bandwidth(grid, model_db),
                sampled_bandwidth=bandwidth(grid, sampled_db),
                measured_bandwidth=m.bandwidth,
                model_peak_db=float(model_db.max()),
                measured_peak_db=m.peak_db,
                linear_bandwidth=bandwidth(grid, 20 * np.log10(np.abs(linear_h[f][k, k]))),
            )
        )
    return Bode(rows, responses, mimo)


def workspace_survey(
    params: Params,
    controllers=("computed-torque", "pd"),
    workers: int | None = None,
    progress: bool = False,
    points: dict[str, tuple[float, float, float]] | None = None,
) -> list[dict]:
    """Measured and predicted bandwidth, peak gain and cross-coupling at ``points`` (default :func:`survey_points`).

    One row per controller, point and excited axis: ``bandwidth`` and ``peak_db`` measured on the
    nonlinear plant; ``predicted_bandwidth`` from the sampled-data linearization at the point
    (:func:`linear.linearize`) on a dense grid, ``predicted_at_harmonics`` from the same model at
    the measurement's frequencies, interpolated as the measurement is; ``coupling`` the largest
    gain from this axis's command into another axis (measured, dimensionless as
    :func:`cross_couplings`), into ``coupling_output`` at ``coupling_omega`` rad/s, and
    ``coupling_gain`` the same in units (m/rad, rad/m or rad/rad).
    """
    points = survey_points(params) if points is None else points
    jobs = [
        {"axis": axis, "at": at, "controller": c} for c in controllers for at in points.values() for axis in POSE_NAMES
    ]
    labels = [(c, name) for c in controllers for name in points for _ in POSE_NAMES]
    results = measure_all(params, jobs, workers, progress)
    scale = coupling_scale(params)
    grid = model_grid(1.0, 3000.0, 2000)
    predicted, models = {}, {}
    for c in controllers:
        for name, at in points.items():
            models[(c, name)] = linear.linearize(params, at, "closed-loop", controller=c)
            h = linear.frequency_response(models[(c, name)], grid)
            predicted[(c, name)] = [bandwidth(grid, 20 * np.log10(np.abs(h[k, k]))) for k in range(3)]
    rows = []
    for (c, name), m in zip(labels, results):
        k = POSE_NAMES.index(m.axis)
        at_harmonics = linear.frequency_response(models[(c, name)], m.omega)[k, k]
        assert m.column is not None
        gains = np.abs(m.column) * scale[k] / scale[:, None]
        gains[k] = -np.inf
        i, j = np.unravel_index(int(np.argmax(gains)), gains.shape)
        rows.append(
            {
                "controller": c,
                "point": name,
                "axis": m.axis,
                "bandwidth": m.bandwidth,
                "peak_db": m.peak_db,
                "predicted_bandwidth": predicted[(c, name)][k],
                "predicted_at_harmonics": bandwidth(m.omega, 20 * np.log10(np.abs(at_harmonics))),
                "coupling": float(gains[i, j]),
                "coupling_output": POSE_NAMES[int(i)],
                "coupling_omega": float(m.omega[j]),
                "coupling_gain": float(np.abs(m.column[i, j])),
            }
        )
    return rows
