"""The `realistic` rig's axis behaves as a real one (issue 16), on the linked rig.

Each figure is checked against an independent computation from the rig file's
own values (read here with tomllib, not from the simulator).
"""

from __future__ import annotations

import math
import tomllib

import numpy as np

from feedrig.rig import TrapezoidTest, open_rig, resolve_rig


def _rig_file(name: str) -> dict:
    with open(resolve_rig(name), "rb") as f:
        return tomllib.load(f)


def test_cruise_needs_the_guide_friction_not_a_viscous_drag() -> None:
    """At 0.3 m/s constant speed the drive's thrust K_F i is what the LuGre guide
    predicts in gross sliding, F_c + sigma_2 v (F_s = F_c: no Stribeck term at
    0.3 m/s anyway), less the detent ripple's mean over the window (3 pole
    pitches: ~0), within 5 %. The old viscous guide damping took ~1.1 kN here."""
    doc = _rig_file("realistic")
    fr, mo = doc["friction"], doc["motor"]
    assert fr["model"] == "lugre"
    with open_rig("realistic", seed=0, channels=("encoder_m", "v_fb_m_s", "i_meas_a")) as r:
        tr = r.run(TrapezoidTest(distance_m=0.2, v_max_m_s=0.3, a_max_m_s2=5.0, duration_s=0.8), decimation=4)
    t, c = tr.t_s, tr.channels
    w = (t >= 0.2) & (t < 0.5)  # inside the cruise (0.06 s ramps, 0.67 s at speed)
    x = c["encoder_m"][w]
    v = (x[-1] - x[0]) / (t[w][-1] - t[w][0])
    assert abs(v - 0.3) < 0.003
    thrust_n = mo["thrust_constant_n_a"] * float(np.mean(c["i_meas_a"][w]))
    k = 2.0 * math.pi / mo["pole_pitch_m"]
    ripple_mean_n = float(np.mean(mo["ripple_n"] * np.sin(k * x + mo.get("ripple_phase_rad", 0.0))))
    predicted_n = fr["coulomb_n"] + fr["viscous_n_s_m"] * v
    assert abs((thrust_n + ripple_mean_n) - predicted_n) < 0.05 * predicted_n, (thrust_n, ripple_mean_n, predicted_n)
    assert thrust_n < 100.0  # tens of N, not a kN viscous drag
