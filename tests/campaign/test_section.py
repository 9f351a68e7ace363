"""The field section (corrugation model) and the thermal model, against independent references."""

from __future__ import annotations

import dataclasses
import math

import numpy as np
import pytest
from scipy import integrate, signal

from fieldkit.campaign.plan import CampaignPlan, CorrugationPlan, RunsPlan, SectionPlan
from fieldkit.campaign.section import FieldSection, corrugation_tracks
from fieldkit.campaign.thermal import (
    heat_of,
    plant_at_temperature,
    schedule,
    trial_order,
)
from fieldkit.plant.params import get_preset
from fieldkit.plant.road.iso import spatial_psd

WB = 4.6


def test_corrugation_rms_and_correlation_are_exact() -> None:
    spec = CorrugationPlan(rms_m=0.004, left_right_correlation=0.3)
    left, right = corrugation_tracks(spec, 16000, 0.02, np.random.default_rng(1))
    # sample statistics over the section, independent of how the tracks were drawn
    assert np.sqrt(np.mean(left**2)) == pytest.approx(0.004, rel=1e-12)
    assert np.sqrt(np.mean(right**2)) == pytest.approx(0.004, rel=1e-12)
    assert np.mean(left * right) / 0.004**2 == pytest.approx(0.3, abs=1e-12)
    assert abs(np.mean(left)) < 1e-12


def test_corrugation_psd_peaks_at_its_wavelength() -> None:
    spec = CorrugationPlan(rms_m=0.005, wavelength_m=1.5, relative_bandwidth=0.02)
    left, _ = corrugation_tracks(spec, 2**17, 0.02, np.random.default_rng(2))
    f, pxx = signal.welch(left, fs=1 / 0.02, nperseg=2**14)
    peak = f[np.argmax(pxx)]
    # resolution 1/(2^14 * 0.02) = 0.003 1/m; the band's sd is 0.02/1.5 = 0.013 1/m
    assert peak == pytest.approx(1 / 1.5, abs=0.015)
    # variance by Parseval equals the RMS^2
    assert integrate.trapezoid(pxx, f) == pytest.approx(0.005**2, rel=0.05)


def test_corrugation_at_wheelbase_over_three_hardly_excites_pitch() -> None:
    """The geometric filter: front-rear difference over sum for a band at n = 3/wb.

    Reference: for PSD S(n), var(q_f - q_r) / var(q_f + q_r) =
    int S sin^2(pi n wb) dn / int S cos^2(pi n wb) dn, computed here by quadrature of the
    Gaussian band; the drive's sampled inputs must agree (long section: many patches).
    """
    spec = CorrugationPlan(rms_m=0.005, wavelength_m=WB / 3, relative_bandwidth=0.02)
    plan = SectionPlan(length_m=4000.0, dx_m=0.02, roughness_gd_n0_m3=1e-12, corrugation=spec)
    sec = FieldSection.from_plan(plan)
    v = np.full(150_000, 15 / 3.6)
    w = sec.drive(v, 10.0, 0.0, 200.0, wheelbase_m=WB)
    diff = w.q_m[:, 0] - w.q_m[:, 2]
    summ = w.q_m[:, 0] + w.q_m[:, 2]
    measured = np.var(diff) / np.var(summ)
    n_c = 3 / WB
    n = np.linspace(n_c * 0.8, n_c * 1.2, 20001)
    s = np.exp(-0.5 * ((n - n_c) / (0.02 * n_c)) ** 2)
    expected = integrate.trapezoid(s * np.sin(np.pi * n * WB) ** 2, n) / integrate.trapezoid(
        s * np.cos(np.pi * n * WB) ** 2, n
    )
    assert expected < 0.04  # the pitch null
    assert measured == pytest.approx(expected, rel=0.35)  # ~40 patches of ~10 m each


def test_random_surface_has_the_planned_roughness() -> None:
    plan = SectionPlan(length_m=3000.0, roughness_gd_n0_m3=800e-6, n_cut_per_m=0.0)
    sec = FieldSection.from_plan(plan)
    z = sec.surface.profile(0.95)
    n, g = spatial_psd(z, sec.surface.dx_m)
    band = (n > 0.05) & (n < 2.0)
    fitted = np.exp(np.mean(np.log(g[band] * (n[band] / 0.1) ** 2)))  # Gd(n0) from n^-2 fit
    assert fitted == pytest.approx(800e-6, rel=0.15)  # Welch scatter of the band mean


def test_ramp_fades_inputs_in_without_a_step() -> None:
    sec = FieldSection.from_plan(SectionPlan(corrugation=CorrugationPlan(rms_m=0.005)))
    w = sec.drive(np.full(30000, 4.0), 20.0, 0.0, 10000.0, wheelbase_m=WB, ramp_s=2.0)
    assert np.all(w.q_m[0] == 0.0)
    # qdot is the derivative of q (ramp included): compare with a central difference at
    # 10 kHz, whose error on the surface's shortest wave (0.04 m at 4 m/s: 100 Hz) is
    # (2 pi 100 / 1e4)^2 / 6 = 0.07 %
    num = np.gradient(w.q_m[:, 0], 1e-4)
    assert np.max(np.abs(num[5:-5] - w.qdot_mps[5:-5, 0])) < 2e-3 * np.max(np.abs(num))


def test_schedule_matches_numerical_integration_of_the_heat_balance() -> None:
    plan = CampaignPlan(runs=RunsPlan(controllers=("passive", "bp-ts"), runs_per_controller=3))
    th, r = plan.thermal, plan.runs
    slots = schedule(plan)
    assert [(s.controller, s.index) for s in slots] == trial_order(plan)
    # piecewise-constant heat flow of the same trial, integrated by solve_ivp
    phases: list[tuple[float, float, bool]] = []  # (duration, heat, is the logged run)
    for k, (ctrl, _) in enumerate(trial_order(plan)):
        if k:
            phases += [(r.return_s, th.heat_return_w, False), (r.rest_s, th.heat_rest_w, False)]
            if ctrl != trial_order(plan)[k - 1][0]:
                phases.append((r.controller_change_s, th.heat_rest_w, False))
        phases += [(r.lead_in_s, heat_of(th, ctrl), False), (r.duration_s, heat_of(th, ctrl), True)]
    temp, t_now = th.start_degc, 0.0
    run_ends: list[tuple[float, float]] = []
    for dur, heat, is_run in phases:
        sol = integrate.solve_ivp(
            lambda _t, y, h=heat: [(h - th.conductance_w_per_k * (y[0] - th.ambient_degc))
                                   / th.capacity_j_per_k],
            (0.0, dur), [temp], rtol=1e-10, atol=1e-10,
        )  # fmt: skip
        temp = float(sol.y[0, -1])
        t_now += dur
        if is_run:
            run_ends.append((t_now, temp))
    for slot, (t_end, t_degc) in zip(slots, run_ends, strict=True):
        assert slot.start_s + r.duration_s == pytest.approx(t_end, abs=1e-9)
        assert slot.oil_end_degc == pytest.approx(t_degc, abs=1e-6)
    # active runs heat the oil faster than passive ones
    assert slots[-1].oil_end_degc - slots[-1].oil_start_degc > (
        slots[0].oil_end_degc - slots[0].oil_start_degc
    )


def test_interleaved_order_cycles_the_controllers() -> None:
    plan = CampaignPlan(runs=RunsPlan(controllers=("passive", "bp-ts"), runs_per_controller=2))
    inter = dataclasses.replace(
        plan, campaign=dataclasses.replace(plan.campaign, order="interleaved")
    )
    assert trial_order(plan) == [("passive", 0), ("passive", 1), ("bp-ts", 0), ("bp-ts", 1)]
    assert trial_order(inter) == [("passive", 0), ("bp-ts", 0), ("passive", 1), ("bp-ts", 1)]


def test_plant_at_temperature() -> None:
    base = get_preset("paper")
    same = plant_at_temperature(base, 40.0, 40.0)
    assert same.hps == base.hps
    warm = plant_at_temperature(base, 50.0, 40.0)
    # ideal gas at fixed volume: stiffness k = r F0^2 / (pa0 Va0) scales as T_ref / T
    ratio = (40.0 + 273.15) / (50.0 + 273.15)
    assert warm.hps.stiffness_npm / base.hps.stiffness_npm == pytest.approx(ratio, rel=1e-12)
    assert warm.hps.oil_density_kgpm3 == pytest.approx(900.0 / (1 + 7e-4 * 10), rel=1e-12)
    # laminar pipe loss scales with viscosity: VG 46 halves between ~40 and ~60 degC
    nu_ratio = math.exp(-math.log(46 / 6.8) / 60 * 10)
    assert warm.hps.c2_pipe_Ns2pm2 / base.hps.c2_pipe_Ns2pm2 == pytest.approx(
        nu_ratio * warm.hps.oil_density_kgpm3 / 900.0, rel=1e-12
    )
    with pytest.raises(ValueError, match="above absolute zero"):
        plant_at_temperature(base, -300.0)
