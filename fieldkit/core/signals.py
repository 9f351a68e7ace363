"""The array contract: signal names, corner order, actuator names and array layouts.

Every layer names the body accelerations (:data:`BODY_SIGNALS`), the corners
(:data:`CORNERS`) and the actuator models (:data:`ACTUATORS`) by these constants. The
layouts of the measurement and diagnostics vectors are the contract between the plant
engine (``fieldkit.sim.engine``) and the compiled controllers
(``fieldkit.control.kernels``): both sides index those arrays by the constants below and by
nothing else.

Conventions (the paper's, Fig. 2 and Eq. 5):

* ``z`` is vertical, positive up, measured from static equilibrium [m].
* Pitch ``phi`` [rad]: the front corners move by ``-a*phi``, the rear by ``+b*phi``
  (Eq. 5), i.e. positive pitch lifts the rear / dips the nose.
* Roll ``theta`` [rad]: the left corners move by ``+l/2*theta``, the right by
  ``-l/2*theta`` (Eq. 5 with the misprinted ``1/2`` read as ``l/2``).
* Corners are ordered FL, FR, RL, RR everywhere (index 0..3).
* Strut deflection ``defl = z_s - z_u`` [m], positive in extension, zero at static
  equilibrium. Strut compression is ``x_L = -defl`` (Eq. 1's piston displacement).
* Forces on the body are positive up. The active force ``f_i`` acts between wheel and body
  in parallel with the strut, positive pushing the body up (Eq. 2).
"""

from __future__ import annotations

from typing import Literal, get_args

CORNERS: tuple[str, str, str, str] = ("fl", "fr", "rl", "rr")
"""Corner suffixes in array order."""

BODY_SIGNALS: tuple[str, str, str] = ("body_acc", "pitch_acc", "roll_acc")
"""The three body accelerations every ride metric and the paper's Tables 3, 4 and 6 report,
in this order: vertical at the centre of mass [m/s^2], pitch and roll [rad/s^2]."""

Actuator = Literal["valve", "ideal"]
"""Name of an actuator model (:mod:`fieldkit.plant.actuator`): ``"valve"``, the HPS
oil-charging valve of Fig. 1, or ``"ideal"``, a force source without limit or lag."""
ACTUATORS: tuple[Actuator, ...] = get_args(Actuator)
"""The actuator models, the default (``"valve"``) first: the order of the CLI's
``--actuator`` choices and of the studies' runs."""

# --- measurement vector ``y`` handed to a controller at each control tick -------------
# What the sprayer's sensors would report (true values; sensor noise, when simulated, is
# added by the engine from a pre-drawn, seeded noise array of the same layout).
Y_BODY_ACC = 0
"""Body vertical acceleration at the centre of mass, gravity removed [m/s^2]."""
Y_PITCH_ACC = 1
"""Pitch angular acceleration [rad/s^2]."""
Y_ROLL_ACC = 2
"""Roll angular acceleration [rad/s^2]."""
Y_PITCH_RATE = 3
"""Pitch rate (gyro) [rad/s]."""
Y_ROLL_RATE = 4
"""Roll rate (gyro) [rad/s]."""
Y_CORNER_ACC = 5
"""Four sprung accelerations at the strut tops, FL..RR, indices 5..8 [m/s^2]."""
Y_DEFL = 9
"""Four strut deflections z_s - z_u, FL..RR, indices 9..12 [m]."""
Y_PRESSURE = 13
"""Four rodless-chamber pressures, FL..RR, indices 13..16 [Pa]."""
Y_SPEED = 17
"""Ground speed [m/s]."""
Y_UNSPRUNG_ACC = 18
"""Four unsprung (axle) accelerations FL..RR, indices 18..21 [m/s^2]; not every sprayer
has these sensors, controllers that use them say so."""
N_Y = 22
"""Length of the measurement vector."""

# --- controller diagnostics ``d`` logged at each control tick --------------------------
D_ALPHA1 = 0
"""Input expansion factor alpha_1 (variable universe), dimensionless."""
D_ALPHA2 = 1
"""Input expansion factor alpha_2, dimensionless."""
D_BETA = 2
"""Output expansion factor beta, dimensionless."""
D_MODE = 3
"""Controller mode code (0 = off/passive, 1 = active)."""
N_D = 8
"""Length of the diagnostics vector (slots 4..7 are free for a controller's own use)."""
