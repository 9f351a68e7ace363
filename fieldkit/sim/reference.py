"""A second, plain implementation of the passive nonlinear plant with ``solve_ivp``.

Written independently of :mod:`fieldkit.sim.engine` from the same equations (Eqs. 1-5,
tyre lift-off), in vectorised numpy with an adaptive Runge-Kutta solver, so the tests can
check the compiled engine against it and the benchmark can measure the speed-up. The road
is the linear interpolant of its height samples, as in the engine; ``max_step`` is the
road's sample interval so the solver cannot step over road features."""

from __future__ import annotations

import math
from collections.abc import Callable
from dataclasses import dataclass

import numpy as np
from scipy.integrate import solve_ivp

from fieldkit.core.errors import SimulationError
from fieldkit.plant.params import PlantParams
from fieldkit.plant.road.inputs import WheelInputs


@dataclass(frozen=True)
class ReferenceResult:
    """Histories on the road's time base from the reference solver."""

    t_s: np.ndarray
    """(n,) time [s]."""
    x: np.ndarray
    """(n, 14) state (order of :data:`fieldkit.plant.linear.STATE_NAMES`)."""
    acc: np.ndarray
    """(n, 3) body [m/s^2], pitch, roll [rad/s^2] acceleration."""
    n_rhs: int
    """Number of right-hand-side evaluations the solver made."""


def _rhs_factory(
    plant: PlantParams, inputs: WheelInputs
) -> Callable[[float, np.ndarray], np.ndarray]:
    """Right-hand side ``f(t, x)`` of the passive plant, in plain Python scalars (faster than
    numpy on four-element arrays)."""
    s, h = plant.sprayer, plant.hps
    lev = [(float(p), float(r)) for p, r in s.corner_lever_m]
    m, jp, jr, mu = s.body_mass_kg, s.pitch_inertia_kgm2, s.roll_inertia_kgm2, s.unsprung_mass_kg
    kt, ct = s.tyre_stiffness_npm, s.tyre_damping_Nspm
    t0 = [float(v) for v in s.static_tyre_load_n]
    f0, e, r_ix = h.charge_force_n, h.gas_energy_j, h.polytropic_index
    x_stop = h.max_compression_m
    travel, k_stop = h.travel_m, h.end_stop_stiffness_npm
    c2c, c2e = h.c2_comp_Ns2pm2, h.c2_ext_Ns2pm2
    q = inputs.q_m.tolist()
    dt = 1.0 / inputs.fs_hz
    n = inputs.n

    def rhs(t: float, x: np.ndarray) -> np.ndarray:
        pos = t / dt
        k = min(max(math.floor(pos), 0), n - 2)
        w = pos - k
        qa, qb = q[k], q[k + 1]
        zb, ph, th, vzb, vph, vth = x[0], x[1], x[2], x[7], x[8], x[9]
        dx = np.empty(14)
        dx[:7] = x[7:]
        fz = fp = fr = 0.0
        for i in range(4):
            p, r = lev[i]
            xl = -(zb + p * ph + r * th - x[3 + i])  # compression, Eq. (5)
            vl = -(vzb + p * vph + r * vth - x[10 + i])
            gas = f0 * ((e / (e - f0 * min(xl, x_stop))) ** r_ix - 1.0)  # Eq. (1)
            damp = (c2c if vl >= 0.0 else -c2e) * vl * vl
            over = max(abs(xl) - travel, 0.0)
            stop = k_stop * over if xl > 0.0 else -k_stop * over  # end stops
            strut = gas + damp + stop
            qq = (1.0 - w) * qa[i] + w * qb[i]
            qqd = (qb[i] - qa[i]) / dt  # rate of the linear interpolant
            tyre = max(-kt * (x[3 + i] - qq) - ct * (x[10 + i] - qqd), -t0[i])
            fz += strut
            fp += p * strut
            fr += r * strut
            dx[10 + i] = (tyre - strut) / mu  # Eq. (3)
        dx[7] = fz / m  # Eq. (2)
        dx[8] = fp / jp
        dx[9] = fr / jr
        return dx

    return rhs


def simulate_reference(
    plant: PlantParams,
    inputs: WheelInputs,
    *,
    rtol: float = 1e-5,
    atol: float = 1e-8,
    method: str = "RK45",
) -> ReferenceResult:
    """Integrate the passive nonlinear plant with ``scipy.integrate.solve_ivp``.

    Parameters
    ----------
    plant
        Plant parameters.
    inputs
        Wheel inputs; the solution is reported at their sample times.
    rtol, atol
        Solver tolerances (relative, absolute [state units]). The defaults keep the
        reference close to a tight-tolerance (1e-8) solution on a class-D run; the
        road's sample-to-sample kinks, not the tolerance, bound the step.
    method
        Any explicit ``solve_ivp`` method.
    """
    rhs = _rhs_factory(plant, inputs)
    t = inputs.t_s
    sol = solve_ivp(
        rhs,
        (float(t[0]), float(t[-1])),
        np.zeros(14),
        method=method,
        t_eval=t,
        rtol=rtol,
        atol=atol,
        max_step=1.0 / inputs.fs_hz,
    )
    if not sol.success:
        raise SimulationError(f"reference solver failed on road {inputs.road!r}: {sol.message}")
    x = sol.y.T
    acc = np.array([rhs(tk, xk)[7:10] for tk, xk in zip(t, x, strict=True)])
    return ReferenceResult(t_s=t, x=x, acc=acc, n_rhs=int(sol.nfev))
