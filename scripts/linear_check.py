#!/usr/bin/env python3
"""Independent cross-check of docs/validation.md (not part of the test suite; needs numpy, scipy).

Continuous-time step responses of the *linear* slow-valve loop of chapter 5 with the valve dead
time replaced by the first-order Padé approximation the dissertation designed with (§5.4.2.3),
no saturation: G = G_p (eq. 5.14) · G_v (eq. 5.27, gain k_v k_s V_r / A_r = 1.2295) · Padé.
Prints the overshoot of PI, H-infinity (eq. 5.37) and TDOF (eqs. 5.39, 5.41).
Usage: python3 scripts/linear_check.py
"""
import numpy as np
from scipy import signal

M_HAT, B_HAT, XI1, XI2, ETA_A = 0.09, 0.2, 10.0, 10.0, 1.0
VALVE_GAIN = 3.75e-6 * 0.72 * 3.7 / 8.125e-6
WN_HAT, ZETA, TD_HAT = 85 * 0.0625, 0.8, 0.015 / 0.0625


def mul(a, b):
    return np.polymul(a[0], b[0]), np.polymul(a[1], b[1])


def closed(loop):
    return loop[0], np.polyadd(loop[1], loop[0])


plant = ([ETA_A * XI1 / M_HAT], [1, B_HAT / M_HAT + 1, (B_HAT + ETA_A * XI2) / M_HAT])
valve = ([VALVE_GAIN * WN_HAT**2], [1, 2 * ZETA * WN_HAT, WN_HAT**2])
pade = ([-TD_HAT / 2, 1], [TD_HAT / 2, 1])
g = mul(mul(plant, valve), pade)
controllers = {
    "pi": (([0.12, 0.8], [1, 0]), None),
    "hinf": (([178.9, 3318, 4.161e4, 3.879e5, 1.929e6, 4.41e6],
              [1, 200.9, 5439, 7.593e4, 6.178e5, 3.496e6, 3.49e4]), None),
    "tdof": (([0.0914, 0.914], [1, 0]),
             ([38.29, 768, 9785, 8.71e4, 4.05e5, 9e5, 1e6],
              [1, 60, 1500, 2e4, 1.5e5, 6e5, 1e6])),
}
t = np.linspace(0, 10, 20001)  # t̂ = t / tau
for name, (feedback, prefilter) in controllers.items():
    t_ry = closed(mul(feedback, g))
    if prefilter is not None:
        t_ry = mul(prefilter, t_ry)
    _, y = signal.step(signal.TransferFunction(*t_ry), T=t)
    final = y[-1]
    print(f"{name:5s} overshoot {100 * (y.max() - final) / final:6.2f} %  final/reference {final:.4f}")
