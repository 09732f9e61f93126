#!/usr/bin/env python3
"""Independent continuous-time reference for scenarios/tdof.toml (needs numpy, scipy:
scripts/requirements.txt).

The linear slow-valve loop of chapter 5 in nondimensional time t = t_s/tau, written here from
the equations, not from the project's code:
  plant  eq. 5.9:  P' = -P + xi1 A sqrt(P_i) - xi2 v;   eq. 5.11: m v' = -b v + eta P - F
  valve  eq. 5.24: x'' + 2 zeta wn x' + wn^2 x = wn^2 g u(t - t_d),  A = clamp(x, 0, 1)
  TDOF   eqs. 5.39, 5.41: u = K_y (K_r r - v), continuous (not sampled), no command clamp, no
         anti-windup; the exact dead time t_d (not Pade), u = 0 before t = 0.
Reference step 0.8 at 0, load 0.75 at 5 tau. Integrated with solve_ivp (DOP853, rtol 1e-10) by
the method of steps: the delayed command comes from the dense output of the earlier pieces; a
piece ends at every delay multiple, at the load step and where x crosses 0 or 1 (events), so no
integration step straddles a kink or a jump.

Prints JSON: the metrics of orchestrator/src/metrics.rs on the ticks of `--rate-hz`.
Usage: python3 scripts/tdof_reference.py [--rate-hz 8000]
"""
import argparse
import json

import numpy as np
from scipy import signal
from scipy.integrate import solve_ivp

TAU_S = 0.0625
M_HAT, B_HAT, XI1, XI2, ETA_A, P_I = 0.09, 0.2, 10.0, 10.0, 1.0, 1.0
VALVE_GAIN = 3.75e-6 * 0.72 * 3.7 / 8.125e-6
WN, ZETA, TD = 85 * TAU_S, 0.8, 0.015 / TAU_S
REFERENCE, LOAD, LOAD_AT, END = 0.8, 0.75, 5.0, 10.0
KR_NUM = [38.29, 768.0, 9785.0, 8.71e4, 4.05e5, 9e5, 1e6]
KR_DEN = np.poly([-10.0] * 6)
KY_P, KY_I = 0.0914, 0.914  # K_y = 0.0914 (s + 10)/s = 0.0914 + 0.914/s

AR, BR, CR, DR = signal.tf2ss(KR_NUM, KR_DEN)
NR = AR.shape[0]
# State: [P, v, x, x', z_r (NR), integral of K_y's input].


def command(y):
    v, z, i = y[1], y[4 : 4 + NR], y[4 + NR]
    e = (CR @ z).item() + DR.item() * REFERENCE - v
    return KY_P * e + KY_I * i


def rhs(t, y, delayed, area_mode):
    p, v, x, xd = y[:4]
    z = y[4 : 4 + NR]
    area = {"closed": 0.0, "open": 1.0, "metering": x}[area_mode]
    load = LOAD if t >= LOAD_AT else 0.0
    e = (CR @ z).item() + DR.item() * REFERENCE - v
    return np.concatenate(
        [
            [
                -p + XI1 * area * np.sqrt(P_I) - XI2 * v,
                (-B_HAT * v + ETA_A * p - load) / M_HAT,
                xd,
                WN**2 * (VALVE_GAIN * delayed(t) - x) - 2 * ZETA * WN * xd,
            ],
            (AR @ z + BR[:, 0] * REFERENCE),
            [e],
        ]
    )


def mode_of(x, xd):
    if x < 0 or (x == 0 and xd < 0):
        return "closed"
    if x > 1 or (x == 1 and xd > 0):
        return "open"
    return "metering"


def simulate():
    pieces = []  # (t0, t1, dense output)

    def delayed(t):
        s = t - TD
        if s < 0:
            return 0.0
        for t0, t1, sol in reversed(pieces):
            # Stages at a piece's end reach its delay-multiple edge up to rounding.
            if t0 - 1e-12 <= s <= t1 + 1e-12:
                return command(sol(min(max(s, t0), t1)))
        raise ValueError(f"no history at {s}")

    edges = sorted(set([k * TD for k in range(int(END / TD) + 1)] + [LOAD_AT, END]))
    y = np.zeros(4 + NR + 1)
    t = 0.0
    for edge in edges[1:]:
        while t < edge:
            mode = mode_of(y[2], y[3])

            def leave_low(t, y, *_):
                return y[2]

            def leave_high(t, y, *_):
                return y[2] - 1.0

            leave_low.terminal = leave_high.terminal = True
            events = {"metering": [leave_low, leave_high], "closed": [leave_low], "open": [leave_high]}[mode]
            sol = solve_ivp(
                rhs, (t, edge), y, method="DOP853", rtol=1e-10, atol=1e-13,
                dense_output=True, events=events, args=(delayed, mode),
            )
            pieces.append((t, sol.t[-1], sol.sol))
            t, y = sol.t[-1], sol.y[:, -1].copy()
            if sol.status == 1:  # a kink: step the spool onto the other side
                y[2] = 0.0 if abs(y[2]) < 0.5 else 1.0
                if mode == "metering":
                    y[2] = np.nextafter(y[2], -np.inf if y[3] < 0 else np.inf)
                else:
                    y[2] = np.nextafter(y[2], np.inf if y[3] > 0 else -np.inf)
    def velocity(ts):
        out = []
        for s in ts:
            for t0, t1, sol in reversed(pieces):
                if t0 <= s <= t1:
                    out.append(sol(s)[1])
                    break
        return np.array(out)

    return velocity


def metrics(v, t_s, onset_index):
    window = v[:onset_index]
    v_f = window[-1]
    outside = np.nonzero(np.abs(window - v_f) > 0.02 * abs(v_f))[0]
    return {
        "overshoot_pct": 100 * max(0.0, (window.max() - v_f) / abs(v_f)),
        "settling_time_s": float(t_s[outside[-1] + 1]) if len(outside) else 0.0,
        "final_velocity": float(v_f),
    }


def main():
    parser = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    parser.add_argument("--rate-hz", type=float, default=8000.0)
    args = parser.parse_args()
    dt_s = 1.0 / args.rate_hz
    ticks = np.arange(int(round(END * TAU_S / dt_s)))
    t_s = ticks * dt_s
    velocity = simulate()
    v = velocity(t_s / TAU_S)
    onset = int(np.argmax(t_s / TAU_S >= LOAD_AT))
    print(json.dumps(metrics(v, t_s, onset)))


if __name__ == "__main__":
    main()
