"""The field section: a random ISO 8608 surface plus a narrow-band undulation of the tracks.

The random part is a :class:`fieldkit.plant.road.section.RoadSection` at the plan's
``roughness_gd_n0_m3``; the undulation is a corrugation of each wheel track centred on the
plan's wavelength, a harmonic of the wheelbase (the rear wheels repeat what the front ones
did, so it excites heave but hardly pitch), the two tracks partly correlated; it stays in
the ruts when a run is offset sideways. Its harmonic, amplitude, the roughness and the
tracks' correlation are fitted to Table 6 (:mod:`fieldkit.studies.calibrate_vehicle`).
Heights in m. Why two parts: ``docs/campaign.md``.
"""

from __future__ import annotations

import dataclasses
import math
from dataclasses import dataclass, field

import numpy as np
from numpy.typing import NDArray
from scipy import interpolate

from fieldkit.campaign.plan import CorrugationPlan, SectionPlan
from fieldkit.core.errors import RoadError
from fieldkit.plant.road.inputs import WheelInputs
from fieldkit.plant.road.iso import ISO8608_CLASSES, road_class
from fieldkit.plant.road.section import Coherence, RoadSection, drive_section

FloatArray = NDArray[np.float64]


def _iso_class_of(gd_n0_m3: float) -> str:
    """ISO 8608 class letter whose bounds hold ``Gd(n0)`` [m^3]."""
    for letter in ISO8608_CLASSES:
        if road_class(letter).contains(gd_n0_m3):
            return letter
    raise RoadError(
        f"Gd(n0) = {gd_n0_m3!r} m^3 is outside every ISO 8608 class"
    )  # pragma: no cover


def corrugation_tracks(
    spec: CorrugationPlan, n_x: int, dx_m: float, rng: np.random.Generator
) -> tuple[FloatArray, FloatArray]:
    """Left and right undulation heights [m] on the periodic grid ``k * dx_m``.

    Each track is drawn spectrally with a Gaussian PSD bump at ``1/wavelength_m`` of
    relative standard deviation ``relative_bandwidth``. The second draw is made orthogonal
    to the first (Gram-Schmidt) before mixing, so over the section the RMS of each track is
    exactly ``rms_m`` and their sample correlation exactly ``left_right_correlation``.
    """
    nu = np.fft.rfftfreq(n_x, dx_m)
    n_c = 1.0 / spec.wavelength_m
    shape = np.exp(-0.5 * ((nu - n_c) / (spec.relative_bandwidth * n_c)) ** 2)
    shape[0] = 0.0  # zero mean
    if n_x % 2 == 0:
        shape[-1] = 0.0

    def draw() -> FloatArray:
        coef = rng.standard_normal(nu.size) + 1j * rng.standard_normal(nu.size)
        return np.asarray(np.fft.irfft(np.sqrt(shape) * coef, n=n_x))

    a, b = draw(), draw()
    a = a / math.sqrt(float(np.mean(a * a)))
    b = b - float(np.mean(a * b)) * a
    b = b / math.sqrt(float(np.mean(b * b)))
    rho = spec.left_right_correlation
    left = spec.rms_m * a
    right = spec.rms_m * (rho * a + math.sqrt(max(0.0, 1.0 - rho * rho)) * b)
    return left, right


@dataclass(frozen=True)
class FieldSection:
    """One field section: the random surface and the tracks' undulation.

    Build with :meth:`from_plan`; drive with :meth:`drive`.

    Attributes
    ----------
    plan
        The ``[section]`` table it was built from.
    surface
        The random surface.
    corrugation
        (2, N) left and right undulation heights [m] on the surface's grid (zeros if off).
    track_m
        Track width [m].
    """

    plan: SectionPlan
    surface: RoadSection
    corrugation: FloatArray
    track_m: float
    _splines: dict[int, interpolate.CubicSpline] = field(
        default_factory=dict, init=False, repr=False, compare=False
    )

    @classmethod
    def from_plan(cls, plan: SectionPlan, track_m: float = 1.9) -> FieldSection:
        """Draw the section of a plan (deterministic by ``plan.seed``).

        Parameters
        ----------
        plan
            The ``[section]`` table.
        track_m
            Track width of the sprayer [m].
        """
        base = RoadSection.generate(
            "D",
            plan.length_m,
            plan.dx_m,
            seed=plan.seed,
            convention=plan.convention,
            coherence=Coherence(rho=plan.coherence_rho, lateral_scale=plan.lateral_scale),
            track_m=track_m,
            n_cut_per_m=plan.n_cut_per_m,
        )
        # PSD level: Gd scales the spectrum, so the amplitude scales by sqrt(Gd / Gd_D).
        scale = math.sqrt(plan.roughness_gd_n0_m3 / road_class("D").gd_n0_m3)
        desc = (
            f"field section Gd(n0)={plan.roughness_gd_n0_m3 * 1e6:.1f}e-6 m^3 "
            f"(class {_iso_class_of(plan.roughness_gd_n0_m3)}) {plan.convention} "
            f"seed={plan.seed} L={base.length_m:g}m"
        )
        surface = dataclasses.replace(base, amp=base.amp * scale, description=desc)
        rng = np.random.default_rng(np.random.SeedSequence([plan.seed, 1]))
        left, right = corrugation_tracks(plan.corrugation, base.n_x, base.dx_m, rng)
        return cls(plan, surface, np.stack([left, right]), float(track_m))

    @property
    def description(self) -> str:
        """One line describing the section."""
        c = self.plan.corrugation
        return (
            f"{self.surface.description}; corrugation {c.rms_m * 1e3:.2f} mm RMS at "
            f"{c.wavelength_m:.3f} m, L/R correlation {c.left_right_correlation:+.2f}"
        )

    def _spline(self, side: int) -> interpolate.CubicSpline:
        spl = self._splines.get(side)
        if spl is None:
            z = self.corrugation[side]
            xs = np.arange(z.size + 1) * self.surface.dx_m
            spl = interpolate.CubicSpline(xs, np.append(z, z[0]), bc_type="periodic")
            self._splines[side] = spl
        return spl

    def drive(
        self,
        speed_mps: FloatArray,
        start_m: float,
        lateral_offset_m: float,
        fs_hz: float,
        *,
        wheelbase_m: float,
        ramp_s: float = 0.0,
    ) -> WheelInputs:
        """Wheel inputs of one run.

        Parameters
        ----------
        speed_mps
            (n,) ground speed at each sample [m/s].
        start_m
            Rear-axle position at the first sample [m].
        lateral_offset_m
            Sideways offset of both tracks over the random surface [m], left positive.
        fs_hz
            Sample rate [Hz].
        wheelbase_m
            Axle distance [m].
        ramp_s
            The inputs are faded in over the first ``ramp_s`` seconds with a half-cosine
            window (0: none), so a simulation starting at rest sees no step.
        """
        base = drive_section(
            self.surface, speed_mps, start_m, lateral_offset_m, fs_hz,
            wheelbase_m=wheelbase_m, track_m=self.track_m,
        )  # fmt: skip
        q, qdot = base.q_m.copy(), base.qdot_mps.copy()
        v = base.speed_mps
        if self.plan.corrugation.rms_m > 0.0:
            # the same trapezoidal distance as drive_section
            dist = np.concatenate(([0.0], np.cumsum(0.5 * (v[1:] + v[:-1]) / fs_hz)))
            x_rear = start_m + dist
            for side in (0, 1):
                spl = self._spline(side)
                dspl = spl.derivative()
                for axle, x in ((0, x_rear + wheelbase_m), (2, x_rear)):
                    q[:, axle + side] += spl(x)
                    qdot[:, axle + side] += dspl(x) * v
        if ramp_s > 0.0:
            t = base.t_s
            u = np.clip(t / ramp_s, 0.0, 1.0)
            w = 0.5 - 0.5 * np.cos(np.pi * u)
            dw = np.where(t < ramp_s, 0.5 * np.pi / ramp_s * np.sin(np.pi * u), 0.0)
            qdot = qdot * w[:, None] + q * dw[:, None]
            q = q * w[:, None]
        return WheelInputs(base.t_s, q, qdot, v, f"{base.road}; {self.description}", fs_hz)
