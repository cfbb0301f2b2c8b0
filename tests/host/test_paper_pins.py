"""The paper's rigs are the reproduction: their traces are pinned bit for bit.

The hashes below were computed on main before the `realistic` rig's physics was
rebuilt (issue 16: LuGre guide friction, complex modal report, payload inertia,
drive model). Every new physics is opt-in by rig keys whose defaults keep
today's behaviour, so `paper-rigid` and `paper-flexible` must give exactly the
same bytes: Table 3's three gain sets as 0.1 m steps (study 1 of `feedrig
reproduce`), the 25 Hz / 50 mm sine (study 2) and the payload steps (study 3).
A changed hash here means the reproduction changed: never update it to make a
change pass.
"""

from __future__ import annotations

import hashlib

import numpy as np
import pytest

from feedrig.optim.space import PAPER_TABLE3
from feedrig.rig import SineTest, StepTest, open_rig

CHANNELS = ("ref_m", "encoder_m", "interferometer_m", "v_fb_m_s", "i_cmd_a", "i_meas_a", "u_cmd_v")


def _digest(rig: str, test: StepTest | SineTest, gain_set: str, payload_kg: float | None = None) -> str:
    with open_rig(rig, link="linked", seed=0, payload_kg=payload_kg, channels=CHANNELS) as r:
        r.set_gains(PAPER_TABLE3[gain_set])
        tr = r.run(test)
    h = hashlib.sha256()
    for c in CHANNELS:
        h.update(c.encode())
        h.update(np.ascontiguousarray(tr.channels[c], dtype="<f8").tobytes())
    return h.hexdigest()


# (rig, test, gain set, payload) -> sha256 of the channels' little-endian float64 bytes
CASES = {
    ("paper-rigid", "step", "non_optimized", None): "c8e1e62d02b062b3e3c5b1f64fad2044612ce18526ecb402eb591ce99dfbd271",
    ("paper-rigid", "step", "ga_control_model", None): "04bde3bc7d47900d62ab861324a91ff38766dbf5641f1f8bc8e02570dbc717dd",
    ("paper-rigid", "step", "aga_rigid_flexible", None): "aa5028e4f968f9580c565e7b690adbef89d914ae81555b109d1cbe0bb33e527e",
    ("paper-flexible", "step", "non_optimized", None): "3712f832123d4c6186a8a54e5355c4a2bdfacb51b014cba4e4f2fd481c8d3d92",
    ("paper-flexible", "step", "ga_control_model", None): "709523fd5100c414c6ea42768cdd3bcdcac1fd013f2cff0f5123d3be468fb4e2",
    ("paper-flexible", "step", "aga_rigid_flexible", None): "5f9dfe0ee76a43bbd1988839d675d5f89c80053ba9f39dd913fcab46eaaa573a",
    ("paper-rigid", "sine", "aga_rigid_flexible", None): "8c456f1e39ab62bdf86214dee27a25fdcd82d2f77a521296c71ad83036c1c062",
    ("paper-flexible", "sine", "non_optimized", None): "d4d261676e6ce9a9258b1bb9dd6a6383f54620e541583b1729346c2083f26a53",
    ("paper-flexible", "sine", "aga_rigid_flexible", None): "12bc4af477d0a24e797984b0546530f16184f88da09db770cc7a91cf6311f2e6",
    ("paper-flexible", "step", "aga_rigid_flexible", 10.0): "a1676aaf3e1c922afa58153aa793107b74dfd8280374924927bbc3fe543fbf1e",
    ("paper-flexible", "step", "aga_rigid_flexible", 20.0): "c64a8744c0ab7b3742dc35a69a4d351164f86f842ea0e00b936184b639ba7906",
}

TESTS = {"step": StepTest(amplitude_m=0.1, duration_s=0.1),
         "sine": SineTest(frequency_hz=25.0, amplitude_m=0.05, duration_s=0.2)}


@pytest.mark.parametrize("case", list(CASES), ids=lambda c: "-".join(str(x) for x in c))
def test_paper_trace_is_pinned(case: tuple[str, str, str, float | None]) -> None:
    rig, kind, gs, payload = case
    assert _digest(rig, TESTS[kind], gs, payload) == CASES[case]
