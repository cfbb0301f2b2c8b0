"""feedrig joint-id: a joint's stiffness and damping from a frequency response by the
half-power method (the paper's Section 2.2.3), measured (--frf FILE.csv) or simulated from
a rig's mechanics (--rig with --band-hz)."""

from __future__ import annotations

import argparse
import json
from pathlib import Path

import numpy as np

from feedrig.cli import UsageError, emit, float_option, int_option, parse_float_list
from feedrig.joint_id import JOINT_KEYS

POINTS = ("motor", "encoder", "mirror", "payload", "guide")


def add_parser(sub: argparse._SubParsersAction) -> None:  # type: ignore[type-arg]
    p = sub.add_parser(
        "joint-id", help="joint stiffness K, damping ratio and damping c from a frequency response (half-power method)",
        description="Half-power identification of a joint carrying --mass-kg from a receptance |H(f)| [m/N]: "
                    "measured (--frf FILE.csv with columns frequency_hz,magnitude_m_per_n) or simulated from a "
                    "rig's mechanics (--rig, --band-hz). c uses the dimensionally correct 4 pi f_r xi M; the "
                    "paper prints 4 M pi^2 f_r^2 xi, which is N/m.")
    p.add_argument("--mass-kg", type=float_option("--mass-kg", 0.0, 1.0e6, lo_open=True, unit="kg"), required=True, metavar="KG", help="mass carried by the joint [kg], > 0")
    p.add_argument("--frf", metavar="FILE.csv", help="measured receptance: CSV with frequency_hz,magnitude_m_per_n")
    p.add_argument("--rig", default=None, help="simulate the receptance of this rig (name or file) instead")
    p.add_argument("--load-kg", type=float_option("--load-kg", 0.0, 1000.0, unit="kg"), default=None, metavar="KG", help="payload for --rig [kg]")
    p.add_argument("--band-hz", default=None, metavar="F1,F2", help="--rig: frequency band around the resonance [Hz]")
    p.add_argument("--points", type=int_option("--points", 3, 1_000_000), default=2001, help="--rig: samples over the band (default 2001)")
    p.add_argument("--at", default="mirror", choices=POINTS, help="--rig: displacement point (default mirror)")
    p.add_argument("--relative-to", default="motor", choices=(*POINTS, "none"),
                   help="--rig: displacement relative to this point (default motor: takes out the free axis' "
                        "rigid-body motion); none for the absolute receptance")
    p.add_argument("--force-at", default="motor", choices=POINTS, help="--rig: where the force acts (default motor)")
    p.add_argument("--write-rig", default=None, metavar="OUT.toml",
                   help="write a copy of the --rig file with the identified stiffness and damping in --joint's keys "
                        "(with --frf, --rig is then only that base rig, not simulated)")
    p.add_argument("--joint", default=None, choices=sorted(JOINT_KEYS),
                   help="--write-rig: the joint the response identifies: " + "; ".join(
                       f"{n}: {k}, {c}" for n, (k, c) in sorted(JOINT_KEYS.items())))
    p.add_argument("--json", action="store_true", help="print one JSON object on stdout, nothing else")
    p.add_argument("--out", default=None, metavar="DIR",
                   help="write frf.csv, joint.json and joint.png (|H| with f_r and the half-power points) into DIR")
    p.set_defaults(func=run, seed=0)


def run(args: argparse.Namespace) -> int:
    from feedrig.joint_id import identify_joint, read_frf_csv, rig_receptance

    if args.write_rig is not None:
        if args.joint is None:
            raise UsageError(f"--joint: needed with --write-rig (one of {', '.join(sorted(JOINT_KEYS))}: the rig-file "
                             "keys the identified K and c go to)")
        if args.rig is None:
            raise UsageError("--write-rig: needs --rig, the rig file the identified joint is written into")
    elif args.joint is not None:
        raise UsageError("--joint: only with --write-rig OUT.toml")
    base_only = args.write_rig is not None and args.frf is not None  # --rig is the base, not simulated
    if (args.frf is None) == (args.rig is None) and not base_only:
        raise UsageError("joint-id: give exactly one of --frf FILE.csv (measured) or --rig RIG --band-hz F1,F2 (simulated)")
    if not (np.isfinite(args.mass_kg) and args.mass_kg > 0.0):
        raise UsageError(f"--mass-kg: must be finite and > 0 kg (got {args.mass_kg!r})")
    if args.frf is not None:
        for opt in ("band_hz", "load_kg"):
            if getattr(args, opt) is not None:
                raise UsageError(f"--{opt.replace('_', '-')}: only with --rig (the measured response is what it is)")
        try:
            f, h = read_frf_csv(args.frf)
        except OSError as e:
            raise UsageError(f"--frf: {e}") from None
        source = {"kind": "measured", "file": str(args.frf)}
    else:
        if args.band_hz is None:
            raise UsageError("--band-hz: needed with --rig (the band around the resonance, e.g. 100,150; "
                             "`feedrig modal --rig ...` lists the modes)")
        lo, hi = parse_float_list(args.band_hz, "--band-hz", 2)
        if not (0.0 < lo < hi):
            raise UsageError(f"--band-hz: needs 0 < F1 < F2 Hz (got {args.band_hz!r})")
        if not (3 <= args.points <= 1_000_000):
            raise UsageError(f"--points: must be in [3, 1000000] (got {args.points})")
        if args.load_kg is not None and not (0.0 <= args.load_kg <= 1000.0):
            raise UsageError(f"--load-kg: must be in [0, 1000] kg (got {args.load_kg:g})")
        f = np.linspace(lo, hi, args.points)
        rel = None if args.relative_to == "none" else args.relative_to
        if rel == args.at:
            raise UsageError(f"--relative-to: must differ from --at ({args.at})")
        h = np.abs(rig_receptance(args.rig, f, at=args.at, force_at=args.force_at, relative_to=rel,
                                  payload_kg=args.load_kg))
        source = {"kind": "simulated", "rig": str(args.rig), "payload_kg": args.load_kg, "at": args.at,
                  "relative_to": rel, "force_at": args.force_at, "band_hz": [lo, hi], "points": args.points}
    try:
        e = identify_joint(f, h, args.mass_kg)
    except ValueError as err:
        where = f"--frf {args.frf}" if args.frf is not None else f"--band-hz {args.band_hz}"
        hint = "" if args.frf is not None else " (`feedrig modal --rig ...` lists the modes)"
        raise UsageError(f"{where}: {str(err).removeprefix('joint_id: ')}{hint}") from None
    result = {"source": source, **e.as_dict()}
    if args.write_rig is not None:
        from feedrig.joint_id import write_joint_rig
        from feedrig.rig import RigFileError

        try:
            written = write_joint_rig(args.rig, args.write_rig, args.joint, e, args.load_kg)
        except (ValueError, RigFileError) as err:
            raise UsageError(f"--write-rig {args.write_rig}: {str(err).removeprefix('rig: ')}") from None
        result.update({"rig_file": str(args.write_rig), "joint": args.joint, "written": written})
    if args.out:
        _write_out(Path(args.out), f, h, result)
    text = "\n".join([
        f"resonance f_r          {e.f_r_hz:12.4f} Hz",
        f"half-power f_1, f_2    {e.f1_hz:12.4f} {e.f2_hz:.4f} Hz",
        f"stiffness K            {e.stiffness_n_per_m:12.6g} N/m",
        f"damping ratio xi       {e.damping_ratio:12.6g}",
        f"damping c              {e.damping_n_s_per_m:12.6g} N s/m",
        f"({result['formula']})"]
        + ([f"written to {args.write_rig}: " + ", ".join(f"{k} = {v:.6g}" for k, v in result["written"].items())]
           if args.write_rig is not None else []))
    emit(args, result, text)
    return 0


def _write_out(out: Path, f: np.ndarray, h: np.ndarray, result: dict) -> None:  # type: ignore[type-arg]
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    from feedrig.joint_id import write_frf_csv

    out.mkdir(parents=True, exist_ok=True)
    write_frf_csv(out / "frf.csv", f, h)
    (out / "joint.json").write_text(json.dumps(result, indent=2) + "\n")
    fig, ax = plt.subplots(figsize=(7, 4))
    ax.semilogy(f, h, lw=1.2, label="|H|")
    half = result["peak_m_per_n"] / np.sqrt(2.0)
    ax.axhline(half, color="0.5", lw=0.8, ls=":", label="peak / sqrt(2)")
    for x, name in ((result["f1_hz"], "f_1"), (result["f_r_hz"], "f_r"), (result["f2_hz"], "f_2")):
        ax.axvline(x, color="k" if name == "f_r" else "0.4", lw=0.8, ls="--")
        ax.annotate(name, (x, half), textcoords="offset points", xytext=(3, 6), fontsize=8)
    ax.set_xlabel("frequency [Hz]")
    ax.set_ylabel("receptance |H| [m/N]")
    ax.set_title(f"K = {result['stiffness_n_per_m']:.4g} N/m, xi = {result['damping_ratio']:.4g}, "
                 f"c = {result['damping_n_s_per_m']:.4g} N s/m", fontsize=9)
    ax.grid(True, which="both", alpha=0.3)
    ax.legend(fontsize=8)
    fig.tight_layout()
    fig.savefig(out / "joint.png", dpi=120)
    plt.close(fig)
