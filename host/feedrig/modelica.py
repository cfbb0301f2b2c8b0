"""Modelica models of a rig, generated from the rig file (issue 7 cross-check).

Two model forms, both plain Modelica (no Modelica Standard Library, no
connectors: one flat ``model`` per file, so any Modelica tool reads them):

- :func:`fig8_source` -- the paper's Fig. 8 control model: the continuous
  cascade (position P, speed PI on the filtered speed, current PI on the
  filtered current, inverter lag) on a single inertia. Needs a rig whose
  mechanics are one rigid body (``paper-rigid``).
- :func:`modal_source` -- the same electrical side and continuous controller on
  the rig's reduced (modal) mechanics: ``n`` mass-normalised modal coordinates
  with the full modal damping matrix, the motor force entering through the
  motor shape, the encoder (fed back) and mirror (interferometer) outputs.

Everything numeric comes from the rig: the mechanics from
``_native.export_modal`` (the very modal model the C++ plant discretises), the
motor and power stage from the rig TOML (read with :mod:`tomllib`), the drive's
filter and inverter parameters and the default gains from the firmware's
parameter set as the rig opens it (``Rig.params()``: firmware defaults plus the
rig's ``[drive]`` overrides). Reference copies are committed under
``sim/modelica/``; ``python -m feedrig.modelica --check`` (and
tests/host/test_modelica.py) regenerates them and fails if they differ, and
``python -m feedrig.modelica --write`` rewrites them.

The generated models are ideal and linear: a rig with something they do not
model (limits, quantisation, noise, Coulomb friction, thrust ripple, a finite
bus, dead time, loop dividers, feedforward) is refused with the list of what.
"""

from __future__ import annotations

import argparse
import math
import re
import sys
import tempfile
import tomllib
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any, Callable, Mapping, Sequence

import numpy as np
from numpy.typing import NDArray

from feedrig.optim.space import GENE_NAMES, Gains
from feedrig.rig import resolve_rig

__all__ = [
    "ModalData",
    "AxisData",
    "ReferenceModel",
    "REFERENCE_MODELS",
    "modelica_dir",
    "load_modal",
    "load_axis",
    "fig8_source",
    "modal_source",
    "reference_sources",
    "compare_sources",
    "check_reference",
    "write_reference",
    "compare_with_rig",
    "main",
]

FloatArray = NDArray[np.float64]

#: Points of the mechanics the modal export names (X displacement shapes).
POINTS: tuple[str, ...] = ("motor", "encoder", "mirror", "payload", "guide")


def modelica_dir() -> Path:
    """The folder of the committed reference models (``sim/modelica``)."""
    from feedrig import resources

    return resources.modelica_dir()


# ---- data from the rig ------------------------------------------------------------


@dataclass(frozen=True)
class ModalData:
    """The rig's modal mechanics: q'' + D q' + diag(omega^2) q = sum_p phi_p f_p, x_p = phi_p . q."""

    frequencies_hz: FloatArray
    damping: FloatArray
    shapes: dict[str, FloatArray]
    total_mass_kg: float

    @property
    def n(self) -> int:
        return int(self.frequencies_hz.size)

    def sign_fixed(self) -> ModalData:
        """The same model with each mode's sign chosen so that its largest shape entry is positive.

        An eigenvector's sign is arbitrary (it may differ between eigensolver
        builds); flipping mode j flips row and column j of D and entry j of
        every shape and leaves every physical output unchanged. Fixing the
        gauge keeps the generated text the same wherever it is generated.
        """
        s = np.ones(self.n)
        for j in range(self.n):
            col = np.array([self.shapes[p][j] for p in sorted(self.shapes)])
            k = int(np.argmax(np.abs(col)))
            if col[k] < 0.0:
                s[j] = -1.0
        return ModalData(
            frequencies_hz=self.frequencies_hz.copy(),
            damping=self.damping * np.outer(s, s),
            shapes={p: v * s for p, v in self.shapes.items()},
            total_mass_kg=self.total_mass_kg,
        )

    def truncated(self, max_frequency_hz: float | None) -> ModalData:
        """The modes at or below ``max_frequency_hz`` (all if None), with their block of D."""
        if max_frequency_hz is None:
            return self
        keep = np.flatnonzero(self.frequencies_hz <= max_frequency_hz)
        return ModalData(
            frequencies_hz=self.frequencies_hz[keep],
            damping=self.damping[np.ix_(keep, keep)],
            shapes={p: v[keep] for p, v in self.shapes.items()},
            total_mass_kg=self.total_mass_kg,
        )


def load_modal(rig: str | Path, payload_kg: float | None = None) -> ModalData:
    """The rig's modal model as the plant uses it, through ``_native.export_modal``."""
    from feedrig import _native

    path = resolve_rig(rig)
    with tempfile.TemporaryDirectory(prefix="feedrig-modal-") as tmp:
        out = Path(tmp) / "modal.toml"
        _native.export_modal(str(path), payload_kg, str(out))
        with out.open("rb") as f:
            t = tomllib.load(f)
    if t.get("schema") != "feedrig-modal" or t.get("version") != 1:
        raise ValueError(f"export_modal wrote an unexpected schema/version: {t.get('schema')!r} {t.get('version')!r}")
    freqs = np.asarray(t["frequencies_hz"], dtype=np.float64)
    damping = np.asarray(t["damping"], dtype=np.float64).reshape(freqs.size, freqs.size)
    shapes = {p: np.asarray(v, dtype=np.float64) for p, v in t["shapes"].items()}
    return ModalData(freqs, damping, shapes, float(t["total_mass_kg"]))


@dataclass(frozen=True)
class AxisData:
    """Everything but the mechanics: motor, power stage, sensors' points, drive and default gains."""

    rig_name: str
    rig_file: str  # as given in the generated header: relative to the repository if inside it
    payload_kg: float
    resistance_ohm: float
    inductance_h: float
    thrust_constant_n_a: float
    back_emf_v_s_m: float
    lag_s: float
    viscous_n_s_m: float
    encoder_point: str
    mirror_point: str
    drive: dict[str, float]
    gains: Gains
    tick_hz: float


def _get(t: Mapping[str, Any], section: str, key: str, default: Any) -> Any:
    sec = t.get(section, {})
    return sec.get(key, default) if isinstance(sec, Mapping) else default


def _unsupported(t: Mapping[str, Any], drive: Mapping[str, float]) -> list[str]:
    """What the rig has that the continuous linear models do not model."""
    bad: list[str] = []

    def nonzero(section: str, key: str) -> None:
        v = float(_get(t, section, key, 0.0))
        if v != 0.0:
            bad.append(f"{section}.{key} = {v:g}")

    nonzero("motor", "ripple_n")
    nonzero("power_stage", "dead_time_s")
    nonzero("friction", "coulomb_n")
    nonzero("friction", "friction_coefficient")
    nonzero("encoder", "resolution_m")
    nonzero("interferometer", "resolution_m")
    nonzero("interferometer", "noise_sigma_m")
    if int(_get(t, "interferometer", "divider", 1)) != 1:
        bad.append("interferometer.divider != 1")
    bus = float(_get(t, "power_stage", "bus_voltage_v", math.inf))
    if math.isfinite(bus):
        bad.append(f"power_stage.bus_voltage_v = {bus:g} (finite bus)")
    for k in ("i_limit_a", "u_limit_v", "v_limit_m_s"):
        if math.isfinite(drive.get(k, math.inf)):
            bad.append(f"drive.{k} = {drive[k]:g} (limit)")
    for k in ("kvff", "kaff_a_per_m_s2"):
        if drive.get(k, 0.0) != 0.0:
            bad.append(f"drive.{k} = {drive[k]:g} (feedforward)")
    for k in ("speed_div", "pos_div"):
        if drive.get(k, 1.0) != 1.0:
            bad.append(f"drive.{k} = {drive[k]:g} (loop divider)")
    return bad


def _display_path(path: Path) -> str:
    from feedrig import resources

    root = resources.checkout_root() or resources.share_dir()
    try:
        return path.resolve().relative_to(root).as_posix()
    except ValueError:
        return path.as_posix()


def load_axis(rig: str | Path, payload_kg: float | None = None) -> AxisData:
    """Motor, power stage and sensor points from the rig TOML; drive parameters and gains as the rig opens."""
    from feedrig.rig import open_rig

    path = resolve_rig(rig)
    with path.open("rb") as f:
        t = tomllib.load(f)
    with open_rig(path, payload_kg=payload_kg) as r:
        drive = {k: float(v) for k, v in r.params().items()}
        info = r.info
    bad = _unsupported(t, drive)
    if bad:
        raise ValueError(f"rig {path}: the Modelica models are ideal and linear; not modelled: " + "; ".join(bad))
    return AxisData(
        rig_name=str(info["name"]),
        rig_file=_display_path(path),
        payload_kg=float(info["payload_kg"]),
        resistance_ohm=float(t["motor"]["resistance_ohm"]),
        inductance_h=float(t["motor"]["inductance_h"]),
        thrust_constant_n_a=float(t["motor"]["thrust_constant_n_a"]),
        back_emf_v_s_m=float(_get(t, "motor", "back_emf_v_s_m", 0.0)),
        lag_s=float(_get(t, "power_stage", "lag_s", 0.0)),
        viscous_n_s_m=float(_get(t, "friction", "viscous_n_s_m", 0.0)),
        encoder_point=str(_get(t, "encoder", "point", "encoder")),
        mirror_point=str(_get(t, "interferometer", "point", "mirror")),
        drive=drive,
        gains=Gains(**{k: drive[k] for k in GENE_NAMES}),
        tick_hz=float(info["tick_hz"]),
    )


# ---- Modelica text -----------------------------------------------------------------


def _num(x: float) -> str:
    """A Real literal that reads back to the same double (shortest round-trip form)."""
    v = float(x)
    if not math.isfinite(v):
        raise ValueError(f"non-finite value {v!r} cannot be a Modelica literal")
    if v == 0.0:
        return "0.0"
    return repr(v)


def _vec(v: Sequence[float] | FloatArray) -> str:
    return "{" + ", ".join(_num(x) for x in v) + "}"


def _mat(a: FloatArray, indent: str) -> str:
    rows = [", ".join(_num(x) for x in row) for row in a]
    return "[\n" + ";\n".join(indent + r for r in rows) + "]"


def _header(model: str, ax: AxisData, what: Sequence[str]) -> list[str]:
    return [
        f"// {model}.mo -- GENERATED by feedrig.modelica from {ax.rig_file}",
        f"// (rig '{ax.rig_name}', payload {_num(ax.payload_kg)} kg). Do not edit: regenerate with",
        "// `python -m feedrig.modelica --write`; tests/host/test_modelica.py fails when",
        "// this file and the rig disagree. Plain Modelica (no library); docs/modelica.md.",
        "//",
        *(f"// {w}" for w in what),
        "// Step from rest at t_step; the Table 3 comparison simulates 0 .. 0.1 s.",
    ]


def _params_electrical(ax: AxisData) -> list[str]:
    d = ax.drive
    out = [
        "  // motor and power stage: rig [motor], [power_stage] (paper Table 2)",
        f'  parameter Real R_a(unit = "Ohm") = {_num(ax.resistance_ohm)} "winding resistance";',
        f'  parameter Real L_a(unit = "H") = {_num(ax.inductance_h)} "winding inductance";',
        f'  parameter Real K_F(unit = "N/A") = {_num(ax.thrust_constant_n_a)} "thrust constant";',
        f'  parameter Real K_e(unit = "V.s/m") = {_num(ax.back_emf_v_s_m)} "back-EMF constant";',
    ]
    if ax.lag_s > 0.0:
        out.append(f'  parameter Real T_PWM(unit = "s") = {_num(ax.lag_s)} "inverter lag (first order, unity gain)";')
    out += [
        "  // drive: filters, feedback gains and inverter gain (firmware parameters as the rig opens)",
        f'  parameter Real K_PWM(unit = "V") = {_num(d["kpwm"])} "inverter gain, u = K_PWM u_c";',
        f'  parameter Real K_a = {_num(d["ka"])} "current feedback gain";',
        f'  parameter Real T_if(unit = "s") = {_num(d["tif_s"])} "current feedback filter";',
        f'  parameter Real K_vf = {_num(d["kvf"])} "speed feedback gain";',
        f'  parameter Real T_vf(unit = "s") = {_num(d["tvf_s"])} "speed feedback filter";',
        f'  parameter Real K_pf = {_num(d["kpf"])} "position feedback gain";',
        "  // gains (the drive's defaults: paper Table 3 'non-optimized'); override per run",
        f'  parameter Real K_p(unit = "1/s") = {_num(ax.gains.kp)} "position gain";',
        f'  parameter Real K_v(unit = "A.s/m") = {_num(ax.gains.kv)} "speed PI gain";',
        f'  parameter Real T_v(unit = "s") = {_num(ax.gains.tv_s)} "speed PI integration time";',
        f'  parameter Real K_i(unit = "1/A") = {_num(ax.gains.ki)} "current PI gain";',
        f'  parameter Real T_i(unit = "s") = {_num(ax.gains.ti_s)} "current PI integration time";',
        "  // test move",
        '  parameter Real x_step(unit = "m") = 0.1 "position step";',
        '  parameter Real t_step(unit = "s") = 0.0 "time of the step";',
    ]
    return out


def _vars_controller(ax: AxisData) -> list[str]:
    out = [
        '  Real i_a(unit = "A", start = 0.0, fixed = true) "winding current";',
    ]
    if ax.lag_s > 0.0:
        out.append('  Real u_a(unit = "V", start = 0.0, fixed = true) "inverter output voltage";')
    else:
        out.append('  Real u_a(unit = "V") "inverter output voltage";')
    out += [
        '  Real i_fb(unit = "A", start = 0.0, fixed = true) "filtered current feedback";',
        '  Real v_fb(unit = "m/s", start = 0.0, fixed = true) "filtered speed feedback";',
        '  Real z_v(unit = "m", start = 0.0, fixed = true) "speed PI: integral of the speed error";',
        '  Real z_i(unit = "A.s", start = 0.0, fixed = true) "current PI: integral of the current error";',
        '  Real x_ref(unit = "m") "position reference";',
        '  Real v_cmd(unit = "m/s") "speed command";',
        '  Real e_v(unit = "m/s") "speed error";',
        '  Real i_cmd(unit = "A") "current command";',
        '  Real e_i(unit = "A") "current error";',
        '  Real u_c "current PI output (inverter command)";',
        '  Real F_m(unit = "N") "motor force";',
    ]
    return out


def _eqs_controller(ax: AxisData, v_speed: str, v_emf: str) -> list[str]:
    out = [
        "  // continuous cascade (Fig. 8)",
        "  x_ref = if time < t_step then 0.0 else x_step;",
        "  v_cmd = K_p * (x_ref - K_pf * x_enc);",
        "  e_v = v_cmd - v_fb;",
        "  der(z_v) = e_v;",
        "  i_cmd = K_v * (e_v + z_v / T_v);",
        "  e_i = i_cmd - i_fb;",
        "  der(z_i) = e_i;",
        "  u_c = K_i * (e_i + z_i / T_i);",
        f"  T_vf * der(v_fb) = K_vf * {v_speed} - v_fb;",
        "  T_if * der(i_fb) = K_a * i_a - i_fb;",
        "  // power stage and winding",
    ]
    if ax.lag_s > 0.0:
        out.append("  T_PWM * der(u_a) = K_PWM * u_c - u_a;")
    else:
        out.append("  u_a = K_PWM * u_c;")
    out += [
        f"  L_a * der(i_a) = u_a - R_a * i_a - K_e * {v_emf};",
        "  F_m = K_F * i_a;",
    ]
    return out


def fig8_source(rig: str | Path = "paper-rigid", payload_kg: float | None = None,
                model: str = "Fig8Control") -> str:
    """The Fig. 8 control model (continuous cascade + single inertia) of a rigid rig, as Modelica text."""
    ax = load_axis(rig, payload_kg)
    md = load_modal(rig, payload_kg)
    if md.n != 1 or md.frequencies_hz[0] != 0.0:
        raise ValueError(f"rig {ax.rig_file}: Fig. 8 needs a single rigid body (has {md.n} modes); use modal_source")
    phi = 1.0 / math.sqrt(md.total_mass_kg)
    for p in POINTS:
        if not math.isclose(float(md.shapes[p][0]), phi, rel_tol=1e-12):
            raise ValueError(f"rig {ax.rig_file}: shape at {p!r} is not the rigid-body 1/sqrt(m)")
    c_total = float(md.damping[0, 0]) * md.total_mass_kg + ax.viscous_n_s_m
    if c_total != 0.0:
        raise ValueError(f"rig {ax.rig_file}: Fig. 8 has no friction/damping on the inertia (has {c_total:g} N s/m)")
    lines = _header(model, ax, [
        "The paper's Fig. 8 control model: the continuous cascade (position P, speed PI,",
        "current PI, feedback filters, inverter lag, winding with back-EMF) on a single",
        "inertia m; the encoder and the mirror both read the position of the mass.",
    ])
    lines += [
        f'model {model} "Fig. 8: continuous cascade on a single inertia (rig {ax.rig_name})"',
        f'  parameter Real m(unit = "kg") = {_num(md.total_mass_kg)} "moving mass (mechanics + payload)";',
    ]
    lines += _params_electrical(ax)
    lines += [
        '  Real x(unit = "m", start = 0.0, fixed = true) "position of the mass";',
        '  Real v(unit = "m/s", start = 0.0, fixed = true) "speed of the mass";',
    ]
    lines += _vars_controller(ax)
    lines += [
        '  output Real x_enc(unit = "m") "encoder reading (fed back)";',
        '  output Real x_mirror(unit = "m") "interferometer reading";',
        "equation",
    ]
    lines += _eqs_controller(ax, "v", "v")
    lines += [
        "  // single inertia",
        "  der(x) = v;",
        "  m * der(v) = F_m;",
        "  x_enc = x;",
        "  x_mirror = x;",
        f"end {model};",
        "",
    ]
    return "\n".join(lines)


def modal_source(rig: str | Path = "paper-flexible", payload_kg: float | None = None,
                 model: str = "PaperFlexibleModal", max_frequency_hz: float | None = None) -> str:
    """The modal (reduced) mechanics of a rig with the electrical side and the continuous cascade.

    ``max_frequency_hz`` drops the modes above it (None: keep all the plant's modes).
    """
    ax = load_axis(rig, payload_kg)
    full = load_modal(rig, payload_kg).sign_fixed()
    md = full.truncated(max_frequency_hz)
    n = md.n
    dropped = full.n - n
    d = md.damping.copy()
    if ax.viscous_n_s_m != 0.0:  # viscous friction at the guide, as the plant adds it
        pg = md.shapes["guide"]
        d = d + ax.viscous_n_s_m * np.outer(pg, pg)
    omega = 2.0 * math.pi * md.frequencies_hz
    ind = "    "
    what = [
        "The rig's reduced (modal) mechanics, as the C++ plant uses them (export_modal):",
        "n mass-normalised modal coordinates, q'' + D q' + diag(omega)^2 q = phi_motor F_m,",
        "with the full modal damping matrix D; the X position of point p is phi_p . q.",
        "Mode 1 is the rigid-body translation (phi = 1/sqrt(total mass)); mode signs are",
        "fixed so that each mode's largest shape entry is positive. Electrical side and",
        "continuous cascade as in Fig. 8; speed fed back from the encoder, back-EMF from",
        "the motor speed.",
    ]
    if dropped:
        what.append(f"{dropped} of the rig's {full.n} modes (those above {_num(float(max_frequency_hz or 0.0))} Hz) dropped.")
    lines = _header(model, ax, what)
    lines += [
        f'model {model} "Modal mechanics + continuous cascade (rig {ax.rig_name})"',
        f'  parameter Integer n = {n} "modal coordinates";',
        f'  parameter Real m_total(unit = "kg") = {_num(md.total_mass_kg)} "moving mass (mechanics + payload)";',
        f'  parameter Real f[n](each unit = "Hz") = {_vec(md.frequencies_hz)} "mode frequencies";',
        f'  parameter Real omega[n](each unit = "rad/s") = {_vec(omega)} "2 pi f";',
        f'  parameter Real D[n, n](each unit = "1/s") = {_mat(d, ind)} "modal damping matrix";',
        f'  parameter Real phi_motor[n] = {_vec(md.shapes["motor"])} "X shape at the motor (force, back-EMF)";',
        f'  parameter Real phi_encoder[n] = {_vec(md.shapes[ax.encoder_point])} "X shape at the encoder read head ({ax.encoder_point})";',
        f'  parameter Real phi_mirror[n] = {_vec(md.shapes[ax.mirror_point])} "X shape at the interferometer mirror ({ax.mirror_point})";',
    ]
    lines += _params_electrical(ax)
    lines += [
        '  Real q[n](each start = 0.0, each fixed = true) "modal displacements";',
        '  Real qd[n](each start = 0.0, each fixed = true) "modal velocities";',
    ]
    lines += _vars_controller(ax)
    lines += [
        '  Real v_enc(unit = "m/s") "encoder speed";',
        '  Real v_motor(unit = "m/s") "motor speed (back-EMF)";',
        '  output Real x_enc(unit = "m") "encoder reading (fed back)";',
        '  output Real x_mirror(unit = "m") "interferometer reading";',
        "equation",
    ]
    lines += _eqs_controller(ax, "v_enc", "v_motor")
    lines += [
        "  // modal mechanics (vector * vector is the scalar product)",
        "  der(q) = qd;",
        "  der(qd) = -D * qd - omega .^ 2 .* q + phi_motor * F_m;",
        "  x_enc = phi_encoder * q;",
        "  x_mirror = phi_mirror * q;",
        "  v_enc = phi_encoder * qd;",
        "  v_motor = phi_motor * qd;",
        f"end {model};",
        "",
    ]
    return "\n".join(lines)


# ---- committed reference copies ------------------------------------------------------


@dataclass(frozen=True)
class ReferenceModel:
    """One committed model: its file name under sim/modelica and how to generate it."""

    model: str
    rig: str
    generate: Callable[[], str] = field(compare=False)

    @property
    def filename(self) -> str:
        return f"{self.model}.mo"


REFERENCE_MODELS: tuple[ReferenceModel, ...] = (
    ReferenceModel("Fig8Control", "paper-rigid", lambda: fig8_source("paper-rigid", model="Fig8Control")),
    ReferenceModel("PaperFlexibleModal", "paper-flexible",
                   lambda: modal_source("paper-flexible", model="PaperFlexibleModal")),
)


def reference_sources() -> dict[str, str]:
    """File name -> freshly generated text of every reference model."""
    return {r.filename: r.generate() for r in REFERENCE_MODELS}


_NUM = re.compile(r"[-+]?(?:\d+\.\d*|\.\d+|\d+)(?:[eE][-+]?\d+)?")


def compare_sources(committed: str, generated: str, rtol: float = 1e-9, atol: float = 1e-9) -> str | None:
    """None if the two texts agree, else the first difference.

    The text outside numbers must be identical; numbers must agree within
    ``rtol`` (relative) or ``atol`` (absolute, for entries that are round-off
    around zero, such as the 1e-7 cross terms of D), so that a build whose
    eigensolver differs in the last bits still matches while any real change of
    a rig value (far above 1e-9) does not.
    """
    a_txt, b_txt = _NUM.split(committed), _NUM.split(generated)
    if a_txt != b_txt:
        al, bl = committed.splitlines(), generated.splitlines()
        for k, (x, y) in enumerate(zip(al, bl)):
            if _NUM.split(x) != _NUM.split(y):
                return f"line {k + 1}: committed {x.strip()!r} != generated {y.strip()!r}"
        return f"different number of lines ({len(al)} committed, {len(bl)} generated)"
    a_num = [float(x) for x in _NUM.findall(committed)]
    b_num = [float(x) for x in _NUM.findall(generated)]
    for k, (xa, xb) in enumerate(zip(a_num, b_num)):
        if not math.isclose(xa, xb, rel_tol=rtol, abs_tol=atol):
            return f"number {k + 1}: committed {xa!r} != generated {xb!r}"
    return None


def check_reference(folder: Path | None = None) -> dict[str, str]:
    """File name -> difference, for every reference model that is missing or out of date."""
    base = folder or modelica_dir()
    bad: dict[str, str] = {}
    for name, text in reference_sources().items():
        p = base / name
        if not p.exists():
            bad[name] = "missing"
            continue
        diff = compare_sources(p.read_text(encoding="utf-8"), text)
        if diff is not None:
            bad[name] = diff
    return bad


def write_reference(folder: Path | None = None) -> list[Path]:
    """(Re)write every reference model; returns the paths written."""
    base = folder or modelica_dir()
    base.mkdir(parents=True, exist_ok=True)
    out = []
    for name, text in reference_sources().items():
        p = base / name
        p.write_text(text, encoding="utf-8")
        out.append(p)
    return out


# ---- comparison with the linked rig (needs rumoca) --------------------------------------

#: rumoca solver settings of the comparison: explicit adaptive Runge-Kutta at
#: tight tolerance (the implicit "auto"/"bdf" stop on an internal consistency
#: check at rtol 1e-8 for some gain sets; see docs/modelica.md).
RUMOCA_CONFIG: dict[str, Any] = {"solver": "rk-like", "rtol": 1e-10, "atol": 1e-14}

#: reference model -> the Modelica variable holding the encoder speed
SPEED_VARIABLE: dict[str, str] = {"Fig8Control": "v", "PaperFlexibleModal": "v_enc"}


def compare_with_rig(folder: Path | None = None, amplitude_m: float = 0.1,
                     duration_s: float = 0.1) -> list[dict[str, Any]]:
    """Simulate every reference model with rumoca for the Table 3 gain sets and compare with the linked rig.

    One row per (model, gain set): settling times, their relative difference,
    the largest encoder and mirror trace differences and the bound v_peak * T_tick.
    """
    import rumoca

    from feedrig.metrics import step_metrics
    from feedrig.optim.space import PAPER_TABLE3
    from feedrig.rig import StepTest, open_rig

    base = folder or modelica_dir()
    rows: list[dict[str, Any]] = []
    for ref in REFERENCE_MODELS:
        model = rumoca.Session().load(str(base / ref.filename), model=ref.model)
        for gname, g in PAPER_TABLE3.items():
            with open_rig(ref.rig) as rig:
                rig.set_gains(g)
                tr = rig.run(StepTest(amplitude_m, duration_s))
            t = tr.t_s
            r = model.simulate(t=(0.0, float(t[-1])), dt=tr.sample_period_s,
                               config=rumoca.SimConfig(**RUMOCA_CONFIG),
                               params={"K_p": g.kp, "K_v": g.kv, "T_v": g.tv_s, "K_i": g.ki, "T_i": g.ti_s,
                                       "x_step": amplitude_m})
            tm = np.asarray(r.time, dtype=np.float64)
            x_enc = np.interp(t, tm, np.asarray(r["x_enc"], dtype=np.float64))
            x_mir = np.interp(t, tm, np.asarray(r["x_mirror"], dtype=np.float64))
            v_peak = float(np.max(np.abs(np.asarray(r[SPEED_VARIABLE[ref.model]], dtype=np.float64))))
            m_rig = step_metrics(t, tr["ref_m"], tr["encoder_m"])
            m_mo = step_metrics(t, tr["ref_m"], x_enc)
            d_enc = np.abs(tr["encoder_m"] - x_enc)
            rows.append({
                "model": ref.model, "rig": ref.rig, "gains": gname,
                "settling_rig_s": float(m_rig["settling_time_s"]),
                "settling_modelica_s": float(m_mo["settling_time_s"]),
                "settling_rel": float(m_mo["settling_time_s"] / m_rig["settling_time_s"] - 1.0),
                "max_diff_encoder_m": float(d_enc.max()),
                "at_s": float(t[int(np.argmax(d_enc))]),
                "max_diff_mirror_m": float(np.max(np.abs(tr["interferometer_m"] - x_mir))),
                "v_peak_m_s": v_peak,
                "bound_m": v_peak * tr.sample_period_s,
            })
    return rows


def _print_comparison(rows: Sequence[Mapping[str, Any]]) -> None:
    print("| model | rig | gains | settling rig [ms] | settling Modelica [ms] | diff | max diff encoder [mm] "
          "(at [ms]) | max diff mirror [mm] | v_peak T [mm] | ratio |")
    print("|---|---|---|---|---|---|---|---|---|---|")
    for r in rows:
        print(f"| {r['model']} | {r['rig']} | {r['gains']} | {r['settling_rig_s'] * 1e3:.4f} | "
              f"{r['settling_modelica_s'] * 1e3:.4f} | {r['settling_rel'] * 100:+.3f} % | "
              f"{r['max_diff_encoder_m'] * 1e3:.4f} ({r['at_s'] * 1e3:.2f}) | {r['max_diff_mirror_m'] * 1e3:.4f} | "
              f"{r['bound_m'] * 1e3:.4f} | {r['max_diff_encoder_m'] / r['bound_m']:.3f} |")


def main(argv: Sequence[str] | None = None) -> int:
    ap = argparse.ArgumentParser(prog="python -m feedrig.modelica",
                                 description="Generate the Modelica models of a rig (sim/modelica).")
    g = ap.add_mutually_exclusive_group()
    g.add_argument("--write", action="store_true", help="rewrite the committed reference models")
    g.add_argument("--check", action="store_true", help="fail (exit 1) if a reference model is out of date")
    g.add_argument("--rig", help="print the model of this rig (name or path) to stdout")
    g.add_argument("--compare", action="store_true",
                   help="simulate the reference models with rumoca and compare with the linked rig (Table 3)")
    ap.add_argument("--payload-kg", type=float, default=None, help="payload for --rig")
    ap.add_argument("--form", choices=("modal", "fig8"), default="modal", help="model form for --rig")
    ap.add_argument("--model", default=None, help="Modelica model name for --rig")
    ap.add_argument("--max-frequency-hz", type=float, default=None, help="drop modes above (modal form)")
    ap.add_argument("--dir", type=Path, default=None, help="folder of the reference models (default sim/modelica)")
    a = ap.parse_args(argv)
    if a.rig:
        if a.form == "fig8":
            sys.stdout.write(fig8_source(a.rig, a.payload_kg, model=a.model or "Fig8Control"))
        else:
            sys.stdout.write(modal_source(a.rig, a.payload_kg, model=a.model or "RigModal",
                                          max_frequency_hz=a.max_frequency_hz))
        return 0
    if a.compare:
        _print_comparison(compare_with_rig(a.dir))
        return 0
    if a.write:
        for p in write_reference(a.dir):
            print(f"wrote {_display_path(p)}")
        return 0
    bad = check_reference(a.dir)
    for name, why in bad.items():
        print(f"{name}: out of date ({why}); run `python -m feedrig.modelica --write`", file=sys.stderr)
    if not bad:
        print(f"{len(REFERENCE_MODELS)} reference models up to date")
    return 1 if bad else 0


if __name__ == "__main__":
    raise SystemExit(main())
