"""Fig. 5: the Kalman observer's estimates of sprung and unsprung velocity on class D,
scored by the tracking index Er of Eq. (9) (:func:`fieldkit.control.tracking.tracking_index`)."""

from __future__ import annotations

from dataclasses import dataclass, field
from typing import TYPE_CHECKING, Any

import pandas as pd

from fieldkit.core.paper import PAPER_ER_SPRUNG_PCT, PAPER_ER_UNSPRUNG_PCT

if TYPE_CHECKING:
    from matplotlib.figure import Figure

    from fieldkit.control.observer import KalmanTuning
    from fieldkit.control.observer_result import ObserverResult


@dataclass(frozen=True)
class Fig5Result:
    """The Fig. 5 study: Kalman estimates of sprung and unsprung velocity on class D.

    Attributes
    ----------
    er_sprung_pct, er_unsprung_pct
        Er (Eq. 9) of the FL corner sprung (strut-top) and unsprung velocity [%].
    observer
        The full observer result (every output, estimated and true).
    settings
        Plant, road, speed, seed, duration, actuator, filter and tuning of the run.
    """

    er_sprung_pct: float
    er_unsprung_pct: float
    observer: ObserverResult
    settings: dict[str, Any] = field(default_factory=dict)
    paper_sprung_pct: float = PAPER_ER_SPRUNG_PCT
    paper_unsprung_pct: float = PAPER_ER_UNSPRUNG_PCT

    def to_pandas(self) -> pd.DataFrame:
        """Er of sprung and unsprung velocity, fieldkit beside the paper [%]."""
        return pd.DataFrame(
            {
                "fieldkit_er_pct": [self.er_sprung_pct, self.er_unsprung_pct],
                "paper_er_pct": [self.paper_sprung_pct, self.paper_unsprung_pct],
            },
            index=["sprung velocity", "unsprung velocity"],
        )

    def corners(self) -> pd.DataFrame:
        """Er [%] of sprung and unsprung velocity at every corner."""
        from fieldkit.core.signals import CORNERS

        t0 = float(self.settings.get("skip_s", 0.0))
        return pd.DataFrame(
            {
                "sprung_er_pct": [self.observer.er(f"vs_{c}", t0) for c in CORNERS],
                "unsprung_er_pct": [self.observer.er(f"vu_{c}", t0) for c in CORNERS],
            },
            index=list(CORNERS),
        )

    def plot(self, t0_s: float = 0.0, t1_s: float = 5.0) -> Figure:
        """Fig. 5: estimated against true sprung and unsprung velocity (FL corner)."""
        import matplotlib.pyplot as plt

        res = self.observer
        sel = (res.t_s >= t0_s) & (res.t_s <= t1_s)
        df = res.to_pandas()
        fig, axes = plt.subplots(2, 1, sharex=True, figsize=(8, 5.5))
        for ax, name, label, er, paper in (
            (axes[0], "vs_fl", "sprung velocity", self.er_sprung_pct, self.paper_sprung_pct),
            (axes[1], "vu_fl", "unsprung velocity", self.er_unsprung_pct, self.paper_unsprung_pct),
        ):
            ax.plot(res.t_s[sel], df[f"{name}_true"].to_numpy()[sel], label="true", lw=1.0)
            ax.plot(res.t_s[sel], df[name].to_numpy()[sel], label="Kalman estimate", lw=0.8)
            ax.set_ylabel(f"{label} [m/s]")
            ax.set_title(f"{label}: Er = {er:.2f} % (paper {paper:.2f} %)", fontsize=9)
            ax.legend(loc="upper right")
        axes[-1].set_xlabel("t [s]")
        fig.tight_layout()
        return fig


def fig5_study(
    seed: int = 0,
    *,
    plant: str = "paper",
    road: str = "class-d",
    speed_mps: float = 20.0 / 3.6,
    duration_s: float = 50.0,
    convention: str = "paper",
    tuning: KalmanTuning | None = None,
    steady_state: bool = False,
    skip_s: float = 1.0,
) -> Fig5Result:
    """Run the paper's Fig. 5 study: the passive plant on a class-D road, observed.

    The nonlinear plant (``fieldkit.sim.engine.simulate``, passive, Eq. 1 strut) is
    driven by the road; its corner accelerometers and gyros, with seeded white noise at the
    levels of ``tuning``, feed the Kalman observer (designed on the linearised plant), and
    Er (Eq. 9) compares the estimated with the simulated sprung and unsprung velocity. The
    paper ran its observer on a quarter-car model; here it runs on the 7-DOF plant, the
    FL corner is reported (:meth:`Fig5Result.corners` gives all four).

    Parameters
    ----------
    seed
        Road seed; the sensor noise uses ``numpy.random.default_rng([seed, 5])``.
    plant
        Plant preset name.
    road
        Road name (``fieldkit.plant.road.profile.make_wheel_inputs``).
    speed_mps
        Ground speed [m/s] (20 km/h as in Table 4).
    duration_s
        Run length [s].
    convention
        Road PSD convention, ``"paper"`` (doubled, as Table 4) or ``"iso"``.
    tuning
        Observer noise model; by default :class:`fieldkit.control.observer.KalmanTuning`
        for this road and speed.
    steady_state
        Use the steady-state (in-loop) filter instead of filterpy's time-varying one.
    skip_s
        Start-up time left out of Er [s].
    """
    from fieldkit.control.observer import (
        KalmanObserver,
        KalmanTuning,
        plant_model,
        sensor_noise,
        truth_from_states,
    )
    from fieldkit.control.observer_result import measurements_from_states
    from fieldkit.plant.linear import corner_matrix
    from fieldkit.plant.params import get_preset
    from fieldkit.plant.road.profile import make_wheel_inputs
    from fieldkit.sim.engine import simulate

    plant_p = get_preset(plant)
    tun = tuning or KalmanTuning(
        road_class=road.removeprefix("class-").upper(),
        road_convention=convention,
        speed_mps=speed_mps,
    )
    inputs = make_wheel_inputs(road, speed_mps, duration_s, seed=seed, convention=convention)
    sim = simulate(plant_p, inputs, None, actuator="ideal", seed=seed)
    dt = float(sim.t_s[1] - sim.t_s[0])
    t = corner_matrix(plant_p)
    y = measurements_from_states(sim.x, sim.acc, t[:, 1], t[:, 2])
    y += sensor_noise(tun, y.shape[0], seed=[seed, 5])
    model = plant_model(plant_p, tun)
    truth = truth_from_states(sim.x, sim.q_m, model)
    obs = KalmanObserver(model, tun, dt)
    res = obs.run(y, sim.act_force_n, truth=truth, steady_state=steady_state)
    settings = {
        "plant": plant,
        "road": inputs.road,
        "speed_mps": speed_mps,
        "duration_s": duration_s,
        "seed": seed,
        "filter": "steady-state" if steady_state else "filterpy",
        "skip_s": skip_s,
        "sensors": list(tun.sensors),
    }
    return Fig5Result(res.er("vs_fl", skip_s), res.er("vu_fl", skip_s), res, settings)
