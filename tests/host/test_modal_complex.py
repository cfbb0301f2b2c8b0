"""`feedrig modal` reports the damped system's modes (issue 16).

The damping ratios come from the eigenvalues of the damped state matrix, checked
here against numpy.linalg.eig of a state matrix assembled independently from the
exported modal data and the rig file; the undamped table carries none.
"""

from __future__ import annotations

import json
import tomllib
from pathlib import Path

import numpy as np
import pytest

from feedrig import _native  # type: ignore[attr-defined]
from feedrig.cli import main
from feedrig.rig import resolve_rig

RIGS = sorted(p.stem for p in Path(resolve_rig("paper-rigid")).parent.glob("*.toml"))


def _independent_state_matrix(rig: str, payload_kg: float | None, tmp: Path, pre_rolling: bool) -> np.ndarray:
    """[0 I; -K -D] from the exported modal file (omega, damping, guide shape) and the rig file's friction."""
    path = resolve_rig(rig)
    out = tmp / f"{rig}-{payload_kg}.toml"
    _native.export_modal(str(path), payload_kg, str(out))
    data = tomllib.loads(out.read_text())
    with open(path, "rb") as f:
        fr = tomllib.load(f).get("friction", {})
    w = 2.0 * np.pi * np.asarray(data["frequencies_hz"], dtype=float)
    n = len(w)
    d = np.asarray(data["damping"], dtype=float) if "damping" in data else np.diag(
        2.0 * np.asarray(data["damping_ratio"]) * w)
    pg = np.asarray(data["shapes"]["guide"], dtype=float)
    k = np.diag(w * w)
    c = float(fr.get("viscous_n_s_m", 0.0))
    if pre_rolling:
        k = k + float(fr["stiffness_n_m"]) * np.outer(pg, pg)
        c += float(fr.get("damping_n_s_m", 0.0))
    d = d + c * np.outer(pg, pg)
    return np.block([[np.zeros((n, n)), np.eye(n)], [-k, -d]])


def _cases() -> list[tuple[str, float | None, str]]:
    out = []
    for rig in RIGS:
        with open(resolve_rig(rig), "rb") as f:
            lugre = tomllib.load(f).get("friction", {}).get("model") == "lugre"
        for payload in (None, 10.0):
            out.append((rig, payload, "sliding"))
            if lugre:
                out.append((rig, payload, "pre-rolling"))
    return out


@pytest.mark.parametrize("case", _cases(), ids=lambda c: f"{c[0]}-{c[1]}-{c[2]}")
def test_complex_modes_are_the_eigenvalues_of_the_state_matrix(case: tuple[str, float | None, str],
                                                              tmp_path: Path) -> None:
    rig, payload, lin = case
    path = str(resolve_rig(rig))
    a = np.asarray(_native.rig_state_matrix(path, payload, lin))
    a_ind = _independent_state_matrix(rig, payload, tmp_path, lin == "pre-rolling")
    assert a.shape == a_ind.shape
    # omega round-trips through Hz at ~1e-16 relative: omega^2 differs in the last bits
    assert np.allclose(a, a_ind, rtol=1e-12, atol=1e-9 * np.abs(a).max())
    lam = np.linalg.eig(a_ind).eigenvalues
    amax = np.abs(lam).max()
    modes = _native.rig_complex_modes(path, payload, lin)
    n_eig = 0
    for m in modes:
        if m["kind"] == "rigid":
            zeros = lam[np.abs(lam) <= 1e-6 * amax]
            assert len(zeros) == m["multiplicity"]
            n_eig += m["multiplicity"]
            continue
        z = complex(m["real_1_s"], m["imag_rad_s"])
        nearest = lam[np.argmin(np.abs(lam - z))]
        assert abs(nearest - z) <= 1e-7 * abs(z), (m, nearest)
        if m["kind"] == "oscillatory":
            assert m["imag_rad_s"] > 0.0
            assert m["damping_ratio"] == pytest.approx(-nearest.real / abs(nearest), rel=1e-7, abs=1e-12)
            assert m["damped_frequency_hz"] == pytest.approx(abs(nearest.imag) / (2 * np.pi), rel=1e-7)
            assert m["natural_frequency_hz"] == pytest.approx(abs(nearest) / (2 * np.pi), rel=1e-7)
            n_eig += 2
        else:
            assert m["kind"] == "real" and abs(nearest.imag) <= 1e-9 * abs(nearest)
            assert m["time_constant_s"] == pytest.approx(-1.0 / nearest.real, rel=1e-7)
            n_eig += 1
    assert n_eig == len(lam)


@pytest.mark.parametrize("rig", RIGS)
def test_modal_lists_no_damping_ratio_the_eigenvalues_do_not_have(rig: str, tmp_path: Path,
                                                                  capsys: pytest.CaptureFixture[str]) -> None:
    assert main(["modal", "--rig", rig, "--json"]) == 0
    obj = json.loads(capsys.readouterr().out)
    assert all("damping_ratio" not in m for m in obj["modes"])  # the undamped table has none
    mats = [_independent_state_matrix(rig, None, tmp_path, False)]
    tables = [obj["complex_modes"]]
    if obj["complex_modes_pre_rolling"] is not None:
        mats.append(_independent_state_matrix(rig, None, tmp_path, True))
        tables.append(obj["complex_modes_pre_rolling"])
    for a, table in zip(mats, tables):
        lam = np.linalg.eig(a).eigenvalues
        osc = np.abs(lam.imag) > 1e-9 * np.abs(lam)
        zetas = -lam[osc].real / np.abs(lam[osc])
        for m in table:
            zr = m["damping_ratio"]
            if m["kind"] != "oscillatory":
                assert zr is None or zr != zr  # NaN / null: real and rigid poles have no damping ratio
                continue
            assert np.min(np.abs(zetas - zr)) <= 1e-7, (rig, m)
    # the text form says which table is which
    assert main(["modal", "--rig", rig]) == 0
    text = capsys.readouterr().out
    assert "damped modes: eigenvalues of the damped state matrix" in text
    assert "undamped normal modes of (K, M) -- no damping ratio" in text


def test_paper_flexible_damped_modes_are_the_audited_ones() -> None:
    """The issue's audit: 21.9 Hz at zeta 0.33 (not '79.55 Hz, zeta 3.20'), a real pole at 3371 1/s."""
    modes = _native.rig_complex_modes(str(resolve_rig("paper-flexible")), None, "sliding")
    osc = [m for m in modes if m["kind"] == "oscillatory"]
    assert osc[0]["natural_frequency_hz"] == pytest.approx(21.886, abs=0.01)
    assert osc[0]["damping_ratio"] == pytest.approx(0.330, abs=0.001)
    real = [m for m in modes if m["kind"] == "real"]
    assert any(abs(1.0 / m["time_constant_s"] - 3371.2) < 1.0 for m in real)
    assert max(m["damping_ratio"] for m in osc) < 1.0
