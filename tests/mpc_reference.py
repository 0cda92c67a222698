"""The MPC's receding-horizon step in Python: the reference the C step (mb_mpc_step) is tested against.

This is ``motionbase.studies.mpc.MpcStepper.step`` as it was in Python before the step moved to C
(src/libmb/mb_mpc.c), kept here unchanged in its arithmetic: numpy's products, Python's own
max/min and bisection, ``perception.head_motion`` for the tilts' f_z at the head, and one
``_mpc.solve`` (the C QP solver alone) per axis. tests/test_mpc.py runs both on real flights and
compares their jerks; benchmarks/bench_mpc.py times it beside the C step.
"""

from __future__ import annotations

import numpy as np

from motionbase import _mpc
from motionbase.studies import perception
from motionbase.studies.mpc import BACKOFF, BRAKE_RATE, FAILED, FORCE_AXIS, HARD_OUTPUTS, AxisModel, Mpc, _steady


def safe(model: AxisModel, s: np.ndarray, j: float, dt: float) -> float:
    """The jerk clipped to what keeps the next step inside the bounds, whatever the solver's accuracy.

    The jerk within its bound; the acceleration at the next grid point within its bound (the
    acceleration is linear over a step); the rate at the next grid point within its bound, with
    room for its peak inside the step after;
    and the pose there with room to stop at half the acceleration bound A: |p + v |v| / A|
    within its bound. Each is linear (or monotone) in the jerk, so the clip is an interval;
    where the intervals do not meet, the acceleration's wins (a braking jerk).
    """
    P, V, A, J = model.bounds / BACKOFF  # the true bounds: the back-off is the solver's and this filter's room
    p, v, a = s[:3]
    low, high = -J, J
    low, high = max(low, (-A - a) / dt), min(high, (A - a) / dt)
    braking = (low, high)
    # v' = v + a dt + j dt² / 2 within ±V, and v' + a' dt / 2 = v + 1.5 a dt + j dt² too: then over the next
    # step the rate's peak (v' + a'² / 2|j|, where the jerk turns it inside the step) stays within ±V as well
    low, high = max(low, (-V - v - a * dt) / (dt**2 / 2)), min(high, (V - v - a * dt) / (dt**2 / 2))
    low, high = max(low, (-V - v - 1.5 * a * dt) / dt**2), min(high, (V - v - 1.5 * a * dt) / dt**2)

    # p' = p + v dt + a dt² / 2 + j dt³ / 6, v' as above: stop distance v'|v'| / 2A; both increasing in j
    def ahead(jj: float) -> float:
        vn = v + a * dt + jj * dt**2 / 2
        return p + v * dt + a * dt**2 / 2 + jj * dt**3 / 6 + vn * abs(vn) / A  # braking at A / 2

    if low <= high:
        if ahead(high) > P:  # bisection on the monotone function
            lo_, hi_ = low, high
            for _ in range(40):
                mid = 0.5 * (lo_ + hi_)
                lo_, hi_ = (mid, hi_) if ahead(mid) <= P else (lo_, mid)
            high = max(lo_, low)
        if ahead(low) < -P:
            lo_, hi_ = low, high
            for _ in range(40):
                mid = 0.5 * (lo_ + hi_)
                lo_, hi_ = (lo_, mid) if ahead(mid) >= -P else (mid, hi_)
            low = min(hi_, high)
        return float(np.clip(j, low, high))
    return float(np.clip(j, *braking))


def brake(model: AxisModel, s: np.ndarray) -> float:
    """The fallback with no plan: a jerk that brings the axis to rest at neutral (triple pole at BRAKE_RATE)."""
    w = BRAKE_RATE
    return float(-(3 * w * s[2] + 3 * w**2 * s[1] + w**3 * s[0]))


class ReferenceStepper:
    """The receding-horizon MPC one step at a time in Python (``MpcStepper``'s API), as a live session runs it.

    At each step (every 1/``rate_hz`` s) :meth:`step` takes the vehicle's inputs averaged over
    the step before, advances the vehicle's perception models by them, predicts the perceived
    reference over the horizon (held at the input, or the ``future`` given), solves the three
    axes' QPs warm started from the last plan shifted by one step, falls back on a failed solve
    (the last accepted plan, shifted; with none, a brake to neutral), passes each jerk through
    the safety filter (:func:`safe`) and advances the axes' models by it. :attr:`state` is
    the platform's pose, rate and acceleration per axis at the current step boundary; the
    per-step statuses, iterations and fallbacks are kept.
    """

    def __init__(self, mpc: Mpc, first_inputs: np.ndarray, *, fail: bool = False) -> None:
        first = np.array(first_inputs, dtype=np.float64).reshape(3, 2)
        self.mpc, self.fail = mpc, fail
        self.f0 = float(first[0, 0])  # the heave cannot hold a sustained f_z: the pilot adapted to the first
        first[0, 0] -= self.f0
        N = mpc.settings.horizon
        self._k = 0
        self.s: list[np.ndarray] = []
        self.vehicle: list[list[np.ndarray]] = []  # per axis and channel: the vehicle's perception state
        self._buffers: list[tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray]] = []  # u, z, y, work
        self.plans: list[np.ndarray | None] = [None, None, None]  # the last accepted plans of jerks, shifted
        for axis, model in enumerate(mpc.models):
            self.vehicle.append([_steady(ad, bd, first[axis, ch]) for ch, (ad, bd, _) in enumerate(model.vehicle)])
            self.s.append(mpc._start(model, axis, first[axis]))
            m = model.qp["G"].shape[0]
            self._buffers.append((np.zeros(N), np.zeros(m), np.zeros(m), np.zeros(2 * N + 2 * m)))
        self.statuses: list[np.ndarray] = []
        self.iterations: list[np.ndarray] = []
        self.fallback: list[np.ndarray] = []
        self.head = np.array(mpc.params.cueing.head_position, dtype=np.float64)
        self.drop0 = self._fz(self.state[None])[0]  # the f_z at the head of the start's tilts: the pilot adapted
        self.drop_state = np.zeros(len(mpc.models[0].vehicle[0][1]))  # the heave's otolith on the tilts' drop
        self._before = [s.copy() for s in self.s], self.drop_state.copy()  # the last step's start (:meth:`applied`)

    @property
    def state(self) -> np.ndarray:
        """(3, 3): per axis (heave, roll, pitch) pose, rate and acceleration at the current step boundary."""
        return np.array([s[:3] for s in self.s])

    def step(self, inputs: np.ndarray, future: np.ndarray | None = None) -> np.ndarray:
        """The safe-filtered jerks (3,) over the next 1/``rate_hz`` s for this step's averaged inputs (3, 2).

        ``future``: (N, 3, nchannels) the vehicle's perceived signals over the horizon (a
        preview, as :meth:`Mpc.reference` gives them), or None: the input held.
        """
        mpc = self.mpc
        st = mpc.settings
        N = st.horizon
        dt = 1.0 / st.rate_hz
        self._before = [s.copy() for s in self.s], self.drop_state.copy()
        u_in = np.array(inputs, dtype=np.float64).reshape(3, 2)
        u_in[0, 0] -= self.f0
        jerks = np.zeros(3)
        status_row, its_row = np.zeros(3, dtype=np.int64), np.zeros(3, dtype=np.int64)
        fallback_row = np.zeros(3, dtype=bool)
        tilt_plans = np.zeros((st.horizon + 1, 3, 3))  # the tilts' predicted pose, rate, acceleration
        for axis in (1, 2, 0):  # the tilts first: the heave is told their f_z drop
            model = mpc.models[axis]
            vstates = self.vehicle[axis]
            if self._k > 0:  # at the first step the perception is the first sample's steady state
                for ch, (ad, bd, _) in enumerate(model.vehicle):
                    vstates[ch] = ad @ vstates[ch] + bd * u_in[axis, ch]
            if future is not None:
                r = np.asarray(future)[:, axis, : len(model.vehicle)].T.ravel()
            else:
                r = np.concatenate([hx @ vstates[ch] + hu * u_in[axis, ch] for ch, (hx, hu) in enumerate(model.hold)])
            if self.fail:
                r = np.full_like(r, np.nan)
            if axis == 0 and st.tilt_drop:
                r = r - (1 + st.heave_false_weight) * self._drop_perceived(tilt_plans)
            r = np.ascontiguousarray(r)
            s = self.s[axis]
            u, z, y, work = self._buffers[axis]
            qp = model.qp
            m = qp["G"].shape[0]
            status, its, *_ = _mpc.solve(
                qp,
                s,
                r,
                u,
                z,
                y,
                work,
                st.sigma,
                st.alpha,
                st.eps,
                st.max_iter,
                st.accept,
                N,
                st.checked_steps,
                HARD_OUTPUTS,
            )
            status_row[axis], its_row[axis] = status, its
            plan = self.plans[axis]
            if status == FAILED:
                fallback_row[axis] = True
                if plan is not None and len(plan) > 0:
                    j = float(plan[0])
                    plan = plan[1:]
                else:
                    j = brake(model, s)
                    plan = None
                # the next solve starts from the plan applied (the remaining fallback plan), its multipliers unknown
                u[:], y[:] = 0.0, 0.0
                if plan is not None and st.warm_start:
                    u[: len(plan)] = plan / model.jerk_scale
                z[:] = qp["G"] @ u
            else:
                plan = u[1:] * model.jerk_scale
                j = float(u[0] * model.jerk_scale)
                if st.warm_start:
                    # the warm start: the plan shifted by one step, its multipliers too; z = G u of the shifted
                    # plan (z is the plan's forced response: shifting z itself would be inconsistent with it,
                    # as part of the old forced response becomes the new state's free response)
                    u[:-1], u[-1] = u[1:].copy(), 0.0
                    for block in range(m // N):
                        b = slice(block * N, (block + 1) * N)
                        y[b][:-1], y[b][-1] = y[b][1:].copy(), 0.0
                    z[:] = qp["G"] @ u
                else:
                    u[:], z[:], y[:] = 0.0, 0.0, 0.0
            self.plans[axis] = plan
            j = safe(model, s, j, dt)
            if axis > 0 and st.tilt_drop:
                tilt_plans[:, axis] = self._predict(model, s, j, plan)
            jerks[axis] = j
            self.s[axis] = model.Ad @ s + model.Bd * j
        self._advance_drop(self.drop_state)
        self._k += 1
        self.statuses.append(status_row)
        self.iterations.append(its_row)
        self.fallback.append(fallback_row)
        return jerks

    def applied(self, jerks: np.ndarray) -> None:
        """The platform applied these jerks (3,) over the last step, not those :meth:`step` returned.

        A live runner that braked instead (docs/live.md): the axes, and the heave's otolith on the
        tilts' f_z drop, advance from the step's start by what was applied.
        """
        before, drop_before = self._before
        for axis, model in enumerate(self.mpc.models):
            self.s[axis] = model.Ad @ before[axis] + model.Bd * float(jerks[axis])
        self._advance_drop(drop_before)

    def _advance_drop(self, drop_state: np.ndarray) -> None:
        """The tilts' f_z drop over this step, at its end, into the heave's otolith on it."""
        if self.mpc.settings.tilt_drop:
            ad, bd, _ = self.mpc.models[0].vehicle[0]
            self.drop_state = ad @ drop_state + bd * (self._fz(self.state[None])[0] - self.drop0)

    def _predict(self, model: AxisModel, s: np.ndarray, j: float, plan: np.ndarray | None) -> np.ndarray:
        """(N + 1, 3): the axis' pose, rate, acceleration from now along the jerk j, then the plan (then none)."""
        N = self.mpc.settings.horizon
        jerks = np.zeros(N)
        jerks[0] = j
        if plan is not None:
            jerks[1 : 1 + len(plan[: N - 1])] = plan[: N - 1]
        A, b = model.Ad[:3, :3], model.Bd[:3]  # the axis' own triple integrator
        out = np.zeros((N + 1, 3))
        out[0] = s[:3]
        for i in range(N):
            out[i + 1] = A @ out[i] + b * jerks[i]
        return out

    def _fz(self, pva: np.ndarray) -> np.ndarray:
        """The specific force f_z at the head (M,) of the tilts alone (heave at rest): pva (M, 3 axes, 3)."""
        x, xd, xdd = pva[:, :, 0].copy(), pva[:, :, 1].copy(), pva[:, :, 2].copy()
        x[:, 0] = xd[:, 0] = xdd[:, 0] = 0.0
        f, _ = perception.head_motion(x, xd, xdd, self.head, self.mpc.params.gravity)
        return f[:, FORCE_AXIS[0]]

    def _drop_perceived(self, tilt_plans: np.ndarray) -> np.ndarray:
        """(N,): the heave's otolith output over the horizon of the tilts' planned f_z change (Reid & Nahon's model).

        Two tilts at once lower f_z at the head by g (1 − cos φ cos θ) (and their rates and
        accelerations add centripetal terms), which the per-axis linear model does not see; told
        it, the heave's cost is that of the sum, so it works against the drop's onsets instead of
        adding to them.
        """
        model = self.mpc.models[0]
        drop = self._fz(tilt_plans[1:]) - self.drop0
        return model.hold[0][0] @ self.drop_state + model.forced @ drop
