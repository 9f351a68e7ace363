"""Fig. 5: the observers' estimates on class D at 20 km/h, scored by the tracking index Er
of Eq. (9) (:func:`fieldkit.control.tracking.tracking_index`) and its band-limited form.

:func:`fig5_table` (``fieldkit study fig5``) runs the passive plant and AFSA-BP&T-S under
the valve over several seeds, with the nonlinear observer
(:mod:`fieldkit.control.observer_nonlinear`) and the linear Kalman filter beside it, per
estimated quantity and corner; :func:`fig5_study` is one seed's FL corner (the report's
figure). Measured figures: ``docs/control.md`` ("The nonlinear observer")."""

from __future__ import annotations

from dataclasses import dataclass, field
from typing import TYPE_CHECKING, Any

import numpy as np
import pandas as pd

from fieldkit.control.observer_result import ObserverResult
from fieldkit.core.errors import unknown_name
from fieldkit.core.paper import PAPER_ER_SPRUNG_PCT, PAPER_ER_UNSPRUNG_PCT

if TYPE_CHECKING:
    from matplotlib.figure import Figure

    from fieldkit.control.observer import KalmanTuning
    from fieldkit.sim.result import SimulationResult


OBSERVERS = ("nonlinear", "linear")
"""Observers the study compares: :mod:`fieldkit.control.observer_nonlinear` and the linear
Kalman filter of :mod:`fieldkit.control.observer`."""
SCENARIOS: dict[str, str | None] = {"passive": None, "afsa-bp-ts": "afsa-bp-ts"}
"""Scenarios of :func:`fig5_table`: the passive plant, and AFSA-BP&T-S under the valve."""
NONLINEAR_SENSORS = ("corner_acc", "gyro", "defl", "pressure")
"""Sensor groups of the nonlinear observer in the study (Table 5's strut sensors + gyro)."""
PRESSURE_NOISE_PA = 30e3
"""Pressure sensor noise of the study [Pa] (:attr:`NonlinearTuning.pressure_noise_pa`)."""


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
        from fieldkit.report.style import TEXT_WIDTH_IN

        fig, axes = plt.subplots(2, 1, sharex=True, figsize=(TEXT_WIDTH_IN, 4.6))
        for ax, name, label, er, paper in (
            (axes[0], "vs_fl", "sprung velocity", self.er_sprung_pct, self.paper_sprung_pct),
            (axes[1], "vu_fl", "unsprung velocity", self.er_unsprung_pct, self.paper_unsprung_pct),
        ):
            ax.plot(res.t_s[sel], df[f"{name}_true"].to_numpy()[sel], label="true", lw=1.0)
            ax.plot(res.t_s[sel], df[name].to_numpy()[sel], label="Kalman estimate", lw=0.8)
            ax.set_ylabel(f"{label} [m/s]")
            ax.set_title(f"{label}: Er = {er:.2f} % (paper {paper:.2f} %)", fontsize=9)
        axes[-1].set_xlabel("t [s]")
        # one legend above both panels: never over the data
        handles, labels = axes[0].get_legend_handles_labels()
        fig.legend(handles, labels, loc="upper center", ncols=2, bbox_to_anchor=(0.5, 1.0))
        fig.tight_layout(rect=(0.0, 0.0, 1.0, 0.93))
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
    observer: str = "linear",
    controller: str | None = None,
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
        Use the steady-state (in-loop) filter instead of filterpy's time-varying one
        (linear observer only).
    skip_s
        Start-up time left out of Er [s].
    observer
        ``"linear"`` (the Kalman filter on the linearised plant, corner accelerometers and
        gyros) or ``"nonlinear"`` (:mod:`fieldkit.control.observer_nonlinear`: Eq. (1)
        strut and valve in the model, with the deflection and pressure sensors of Table 5
        beside them).
    controller
        None: the passive plant (ideal actuator, no force). A controller name: that
        controller in the loop under the valve (``fieldkit.control.registry``).
    """
    from fieldkit.control.observer import KalmanTuning

    if observer not in OBSERVERS:
        raise unknown_name("observer", observer, OBSERVERS)
    tun = tuning or KalmanTuning(
        road_class=road.removeprefix("class-").upper(),
        road_convention=convention,
        speed_mps=speed_mps,
    )
    res = observe_simulation(
        seed,
        tun,
        plant=plant,
        road=road,
        speed_mps=speed_mps,
        duration_s=duration_s,
        convention=convention,
        observer=observer,
        controller=controller,
        steady_state=steady_state,
    )
    settings = {
        "plant": plant,
        "road": road,
        "speed_mps": speed_mps,
        "duration_s": duration_s,
        "seed": seed,
        "filter": res.meta.get("filter"),
        "observer": observer,
        "controller": controller or "passive",
        "skip_s": skip_s,
        "sensors": list(res.meta.get("sensors", tun.sensors)),
    }
    return Fig5Result(res.er("vs_fl", skip_s), res.er("vu_fl", skip_s), res, settings)


def simulated_measurements(
    sim: SimulationResult, plant: Any, tuning: KalmanTuning, seed: int
) -> np.ndarray:
    """Noisy sensor readings (N, N_Y) of a simulated run: the accelerometers, gyros and
    deflections of :func:`measurements_from_states` and the chamber pressures
    ``(F0 + F_strut + F_active) / A1`` [Pa], with seeded white noise at the levels of
    ``tuning`` (pressures: :data:`PRESSURE_NOISE_PA`)."""
    from fieldkit.control.observer import sensor_noise
    from fieldkit.control.observer_result import measurements_from_states
    from fieldkit.core import signals as sig
    from fieldkit.plant.linear import corner_matrix

    t = corner_matrix(plant)
    y = measurements_from_states(sim.x, sim.acc, t[:, 1], t[:, 2])
    y[:, sig.Y_PRESSURE : sig.Y_PRESSURE + 4] = sim.chamber_pressure_pa
    y += sensor_noise(tuning, y.shape[0], seed=[seed, 5])
    rng = np.random.default_rng([seed, 6])
    y[:, sig.Y_PRESSURE : sig.Y_PRESSURE + 4] += PRESSURE_NOISE_PA * rng.standard_normal(
        (y.shape[0], 4)
    )
    return y


def observe_simulation(
    seed: int,
    tuning: KalmanTuning,
    *,
    plant: str = "paper",
    road: str = "class-d",
    speed_mps: float = 20.0 / 3.6,
    duration_s: float = 50.0,
    convention: str = "paper",
    observer: str = "nonlinear",
    controller: str | None = None,
    steady_state: bool = True,
) -> ObserverResult:
    """One simulated run (passive, or ``controller`` under the valve) observed by
    ``observer``; the result holds the true outputs."""
    from fieldkit.control.observer import KalmanObserver, plant_model, truth_from_states
    from fieldkit.control.observer_nonlinear import NonlinearObserver, NonlinearTuning
    from fieldkit.control.registry import get_controller
    from fieldkit.plant.params import get_preset
    from fieldkit.plant.road.profile import make_wheel_inputs
    from fieldkit.sim.engine import simulate

    plant_p = get_preset(plant)
    inputs = make_wheel_inputs(road, speed_mps, duration_s, seed=seed, convention=convention)
    ctrl = None if controller is None else get_controller(controller, plant=plant_p)
    actuator = "ideal" if ctrl is None else "valve"
    sim = simulate(plant_p, inputs, ctrl, actuator=actuator, seed=seed)
    dt = float(sim.t_s[1] - sim.t_s[0])
    y = simulated_measurements(sim, plant_p, tuning, seed)
    truth = truth_from_states(sim.x, sim.q_m, plant_model(plant_p, tuning))
    # the ideal actuator's force is a known input; under the valve the nonlinear observer
    # carries the oil (the spool known) and the linear one leaves the force to its force
    # noise, as on recorded runs (fieldkit.checks.observe)
    force = sim.act_force_n if ctrl is None else np.zeros_like(sim.act_force_n)
    if observer == "linear":
        lin = KalmanObserver(plant_model(plant_p, tuning), tuning, dt)
        res = lin.run(y, force, truth=truth, steady_state=steady_state)
        meta = {**res.meta, "sensors": list(tuning.sensors)}
    else:
        ntun = NonlinearTuning(
            kalman=tuning,
            sensors=NONLINEAR_SENSORS,
            pressure_noise_pa=PRESSURE_NOISE_PA,
            valve=ctrl is not None,
            start="rest",
        )
        res = NonlinearObserver(plant_p, ntun, dt).run(y, force, sim.valve_opening, truth=truth)
        meta = {**res.meta, "sensors": list(NONLINEAR_SENSORS)}
    return ObserverResult(res.t_s, res.estimate, res.truth, meta)


def fig5_table(
    seeds: int = 8,
    *,
    observer: str = "nonlinear",
    compare: str | None = "linear",
    scenarios: tuple[str, ...] = tuple(SCENARIOS),
    skip_s: float = 1.0,
    duration_s: float = 50.0,
) -> pd.DataFrame:
    """Fig. 5 over seeds: Er per scenario and estimated quantity, mean over ``seeds`` runs.

    Class D (paper convention) at 20 km/h, 50 s per seed; each scenario of
    :data:`SCENARIOS` simulated once per seed and observed by ``observer`` and, beside it,
    by ``compare``. Index: (scenario, quantity). Columns [%]: those of
    :meth:`ObserverResult.er_report` (``er_pct`` the corners' mean, ``er_min_pct`` the
    worst corner, per corner, band-limited), ``<compare>_er_pct`` and
    ``<compare>_er_min_pct``, and ``paper_er_pct`` (sprung and unsprung velocity only).
    """
    from fieldkit.control.observer import KalmanTuning

    if seeds < 1:
        raise unknown_name("seed count", str(seeds), ["1", "2", "..."])
    for name in (observer, *(() if compare is None else (compare,))):
        if name not in OBSERVERS:
            raise unknown_name("observer", name, OBSERVERS)
    bad = [s for s in scenarios if s not in SCENARIOS]
    if bad:
        raise unknown_name("Fig. 5 scenario", bad[0], list(SCENARIOS))
    tun = KalmanTuning(road_class="D", road_convention="paper", speed_mps=20.0 / 3.6)
    paper = {"sprung velocity": PAPER_ER_SPRUNG_PCT, "unsprung velocity": PAPER_ER_UNSPRUNG_PCT}
    frames = []
    for scen in scenarios:
        main, other = [], []
        for seed in range(seeds):
            kw: dict[str, Any] = {"duration_s": duration_s, "controller": SCENARIOS[scen]}
            res = observe_simulation(seed, tun, observer=observer, **kw)
            main.append(res.er_report(skip_s))
            if compare is not None:
                other.append(
                    observe_simulation(seed, tun, observer=compare, **kw).er_report(skip_s)
                )
        table = sum(main[1:], main[0]) / len(main)
        if compare is not None:
            ref = sum(other[1:], other[0]) / len(other)
            table[f"{compare}_er_pct"] = ref["er_pct"]
            table[f"{compare}_er_min_pct"] = ref["er_min_pct"]
        table["paper_er_pct"] = [paper.get(q, float("nan")) for q in table.index]
        table.index = pd.MultiIndex.from_product(
            [[scen], table.index], names=["scenario", "quantity"]
        )
        frames.append(table)
    out = pd.concat(frames)
    out.attrs.update({"seeds": seeds, "observer": observer, "compare": compare})
    return out


def fig5_lines(table: pd.DataFrame) -> list[str]:
    """The printed form of :func:`fig5_table`: per scenario a heading, then one line per
    estimated quantity starting with its name and the corners' mean Er [%]."""
    compare = table.attrs.get("compare")
    cols = ["er_pct", "er_min_pct", "er_fl", "er_fr", "er_rl", "er_rr"]
    cols += ["body_band_er_pct", "wheel_band_er_pct"]
    if compare is not None:
        cols += [f"{compare}_er_pct", f"{compare}_er_min_pct"]
    cols.append("paper_er_pct")
    lines = [
        f"Fig. 5: Er (Eq. 9) [%], class D (paper PSD) at 20 km/h, 50 s, mean over "
        f"{table.attrs.get('seeds')} seeds; observer {table.attrs.get('observer')}"
        + (f", {compare} beside it" if compare else "")
        + "; band-limited Er: body 0.5-4 Hz, wheel hop 5-15 Hz"
    ]
    width = max(len(q) for q in table.index.get_level_values("quantity"))
    for scen in dict.fromkeys(table.index.get_level_values("scenario")):
        part = table.loc[scen, cols]
        label = "passive plant" if scen == "passive" else f"{scen} under the valve"
        lines.append(f"# {label}")
        lines.append(" " * width + "  " + " ".join(f"{c:>18}" for c in cols))
        for quantity, row in part.iterrows():
            vals = " ".join("-".rjust(18) if np.isnan(v) else f"{v:18.2f}" for v in row)
            lines.append(f"{quantity!s:<{width}}  {vals}")
    return lines
