"""The user's loop of the margin benchmarks: four states, two inputs, eight basis functions
with cross terms, 1 ms, 35 s (a lateral-directional loop of the size a control engineer
writes: sideslip, roll rate, yaw rate, bank angle; aileron and rudder).

Only the public API is used, so that ``bench_step_library.py --against REV`` can run the
same loop on an older revision.
"""

from __future__ import annotations

import casadi as ca
import numpy as np
from scipy.signal import place_poles

from oc_mod import AdaptiveLoop, Robustness

# x = [beta, p, r, phi]; u = [aileron, rudder]
A = np.array([[-0.25, 0.0, -1.0, 0.08],
              [-8.0, -2.0, 0.6, 0.0],
              [3.0, -0.05, -0.4, 0.0],
              [0.0, 1.0, 0.0, 0.0]])
B = np.array([[0.0, 0.02], [6.0, 0.8], [0.2, -2.5], [0.0, 0.0]])
# the reference model: A + B Kx with Kx placing the poles (the matching condition holds)
KX = -place_poles(A, B, [-1.5, -2.0, -3.0, -4.0]).gain_matrix
Am = A + B @ KX
Bm = B @ np.array([[1.0, 0.0], [0.0, 1.0]])
# the true uncertainty, in the span of the basis (Theta* known: the theorem rows judge it)
THETA = np.array([[0.3, -0.1], [-0.8, 0.2], [0.1, 0.4], [0.5, -0.2],
                  [-0.4, 0.1], [0.2, 0.3], [0.6, -0.5], [-0.1, 0.2]])


def basis(x):
    """Eight functions with cross terms."""
    return ca.vertcat(x[0], x[1], x[2], x[3], x[0] * x[1], x[1] * x[2], x[0] * x[3],
                      ca.tanh(x[1]))


def command(t):
    """Roll-rate and yaw-rate doublets over the whole horizon."""
    t = np.asarray(t, dtype=float)
    return np.array([0.3 * np.sign(np.sin(0.5 * t)), 0.1 * np.sign(np.sin(0.3 * t + 0.5))])


def burst(t):
    """The same doublets for 15 s, then a quiet tail (the margin scenario)."""
    t = np.asarray(t, dtype=float)
    return np.where(t < 15.0, command(t), 0.0)


def user_loop() -> AdaptiveLoop:
    """The loop (a new object each call: nothing is shared between timings)."""
    return AdaptiveLoop.matched(A, B, Am, Bm, np.eye(4), basis=basis, theta_star=THETA,
                                command=command, tf=35.0, dt=1e-3, name="lateral4",
                                robustness=Robustness(command=burst, tf=35.0, tail=15.0,
                                                      detrend=0))
