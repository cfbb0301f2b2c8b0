"""The tuner on rigs: envelope, evaluator (scores, cache, faults, payloads,
parallel workers), ranges, outputs and statistics."""

from __future__ import annotations

import configparser
import json
import math
import re
from pathlib import Path
from typing import Iterator

import numpy as np
import pytest

from feedrig.optim import PAPER_TABLE3, GainSpace, Gains
from feedrig.tuning import (
    RigEvaluator,
    SafetyEnvelope,
    budget_limits,
    check_link_pairs,
    compare_stats,
    default_budget,
    make_optimiser,
    parse_range,
    resolve_envelope,
    space_with_ranges,
    tune,
)
from feedrig.tuning_outputs import DCF_OBJECTS, c_header, dcf_fragment, history_rows

# ---- envelope -----------------------------------------------------------------------------


@pytest.mark.unit
def test_envelope_defaults_without_rig_limits() -> None:
    env = resolve_envelope([("i_limit_a", math.inf), ("u_limit_v", math.inf)], 0.1)
    assert env.travel_min_m == pytest.approx(-0.05)
    assert env.travel_max_m == pytest.approx(0.15)
    assert env.overcurrent_a == math.inf
    assert env.following_error_m == pytest.approx(0.15)
    assert env.sources["travel"] == "default"
    assert set(env.params()) == {"travel_min_m", "travel_max_m", "overcurrent_a", "following_error_m"}


@pytest.mark.unit
def test_envelope_negative_step_and_rig_values() -> None:
    env = resolve_envelope({"i_limit_a": 20.0, "travel_min_m": -0.3}, -0.1)
    assert env.travel_min_m == -0.3 and env.sources["travel"] == "rig"
    assert env.travel_max_m == pytest.approx(0.05)
    assert env.overcurrent_a == pytest.approx(30.0)
    env2 = resolve_envelope({"overcurrent_a": 25.0, "following_error_m": 0.2, "i_limit_a": 20.0}, 0.1)
    assert env2.overcurrent_a == 25.0 and env2.following_error_m == 0.2
    assert env2.sources["overcurrent"] == "rig"


@pytest.mark.unit
def test_envelope_user_values_win() -> None:
    env = resolve_envelope({"i_limit_a": 20.0}, 0.1, travel_m=(-0.01, 0.12), current_limit_a=50.0,
                           following_error_m=0.11)
    assert (env.travel_min_m, env.travel_max_m, env.overcurrent_a, env.following_error_m) == (-0.01, 0.12, 50.0, 0.11)
    assert all(v == "user" for v in env.sources.values())


@pytest.mark.unit
@pytest.mark.parametrize("kw, match", [
    ({"travel_m": (0.2, 0.1)}, "MIN < MAX"),
    ({"travel_m": (0.01, 0.2)}, "contain the start"),
    ({"travel_m": (-0.1, 0.05)}, "contain the start"),
    ({"following_error_m": 0.1}, "exceed the step amplitude"),
    ({"current_limit_a": 0.0}, "current limit"),
])
def test_envelope_rejects(kw: dict[str, object], match: str) -> None:
    with pytest.raises(ValueError, match=match):
        resolve_envelope({}, 0.1, **kw)  # type: ignore[arg-type]


# ---- ranges ---------------------------------------------------------------------------------


@pytest.mark.unit
def test_parse_range_and_space() -> None:
    assert parse_range("kp=50:500") == ("kp", 50.0, 500.0)
    sp = space_with_ranges([parse_range("ti_s=1e-3:1"), parse_range("kv=100:800")])
    assert (sp.ti_s.low, sp.ti_s.high, sp.ti_s.log) == (1e-3, 1.0, True)
    assert (sp.kv.low, sp.kv.high, sp.kv.log) == (100.0, 800.0, False)
    assert sp.ki == GainSpace().ki


@pytest.mark.unit
@pytest.mark.parametrize("text, match", [
    ("kp=500:50", "below HIGH"), ("kp=5:5", "below HIGH"), ("kx=1:2", "GENE"), ("kp", "GENE"),
    ("kp=1", "LOW:HIGH"), ("kp=a:b", "LOW:HIGH"), ("kp=0:5", "> 0"), ("kp=1:inf", "finite"),
])
def test_parse_range_rejects(text: str, match: str) -> None:
    with pytest.raises(ValueError, match=match):
        parse_range(text)


@pytest.mark.unit
def test_make_optimiser_checks() -> None:
    rng = np.random.default_rng(0)
    for alg in ("aga", "aga-prose", "ga", "cmaes", "de"):
        opt = make_optimiser(alg, GainSpace(), rng, population=10, generations=2)
        assert opt.name == alg
    with pytest.raises(ValueError, match="algorithm"):
        make_optimiser("pso", GainSpace(), rng)
    with pytest.raises(ValueError, match="population"):
        make_optimiser("aga", GainSpace(), rng, population=3)


@pytest.mark.unit
def test_every_algorithm_gets_the_same_default_budget() -> None:
    """default_budget: the AGA's population x (generations + 1) whatever the
    algorithm (CMA-ES's lambda of 8 does not shrink it); budget_limits: the
    generation limit does not bind before the budget."""
    assert default_budget() == 5050 and default_budget(None, 100) == 5050
    assert default_budget(8, 3) == 32
    lim = budget_limits(5050)
    assert lim == {"generations": 5050, "max_evaluations": 5050}
    rng = np.random.default_rng(0)
    for alg in ("aga", "aga-prose", "ga", "cmaes", "de"):
        opt = make_optimiser(alg, GainSpace(), rng, **budget_limits(default_budget()))
        assert opt.max_evaluations == 5050, alg
    # DE's iterations are capped by the budget, not by a generation count
    de = make_optimiser("de", GainSpace(), rng, **budget_limits(default_budget()))
    assert de.max_generations == 5050 // 50 - 1


# ---- CAN: one firmware/plant pair per interface ------------------------------------------------


@pytest.mark.unit
@pytest.mark.parametrize("kw, what", [
    ({"workers": 2}, "--workers 2"),
    ({"workers": 1, "loads": [0.0, 10.0]}, "2 loads (--loads)"),
    ({"workers": 3, "loads": [0.0, 10.0]}, "6 pairs at once"),
])
def test_can_refuses_several_pairs_up_front(kw: dict[str, object], what: str) -> None:
    """No CAN bus needed: refused in the constructor, before any rig is opened."""
    with pytest.raises(ValueError, match="--link can: one drive per CAN interface") as e:
        RigEvaluator("paper-flexible", "can", **kw)  # type: ignore[arg-type]
    assert what in str(e.value)
    assert "--workers 1" in str(e.value) and "--link lcm" in str(e.value)
    if "loads" in kw:
        assert "a single load" in str(e.value)


@pytest.mark.unit
def test_can_defaults_to_one_worker_and_other_links_keep_theirs() -> None:
    ev = RigEvaluator("paper-flexible", "can", workers=None)  # nothing is opened before start()
    assert ev.workers == 1
    check_link_pairs("can", 1, 1)
    check_link_pairs("lcm", 4, 3)
    check_link_pairs("linked", 2, 2)
    assert RigEvaluator("paper-flexible", "lcm", workers=3, loads=[0.0, 10.0]).workers == 3


# ---- outputs ---------------------------------------------------------------------------------


@pytest.mark.unit
def test_c_header_field_order_and_values() -> None:
    g = PAPER_TABLE3["aga_rigid_flexible"]
    h = c_header(g, comment="test")
    init = re.search(r"static const fr_gains_t fr_tuned_gains = \{\s*(.*?)\s*\};", h, re.S)
    assert init is not None
    assert [s.strip() for s in init.group(1).split(",")] == [
        "FR_TUNED_KI", "FR_TUNED_TI_S", "FR_TUNED_KV", "FR_TUNED_TV_S", "FR_TUNED_KP"]
    defs = dict(re.findall(r"#define FR_TUNED_(\w+)\s+(\S+)", h))
    assert {k.lower(): float(v) for k, v in defs.items()} == g.as_dict()  # exact round trip
    assert h.count("#ifndef") == 1 and "#endif" in h


EDS_PATH = Path(__file__).resolve().parents[2] / "firmware" / "port" / "canopen" / "feedrig-drive.eds"


@pytest.mark.unit
def test_dcf_fragment_matches_drive_eds() -> None:
    """Every object of the fragment exists in the drive's EDS with the same
    DataType and is writable there; the values round-trip exactly as doubles.
    (The gains are not float32-representable, so a REAL32 value would fail.)"""
    g = Gains(ki=13.453000000000001, ti_s=0.0051330000000000004, kv=1 / 3, tv_s=0.1 + 0.2, kp=math.pi)
    cp = configparser.ConfigParser()
    cp.optionxform = str  # type: ignore[assignment,method-assign]
    cp.read_string(dcf_fragment(g))
    eds = configparser.ConfigParser(strict=False, inline_comment_prefixes=(";",))
    eds.optionxform = str  # type: ignore[assignment,method-assign]
    assert eds.read(EDS_PATH) == [str(EDS_PATH)]
    assert cp.sections() == ["60F6sub1", "60F6sub2", "60F9sub1", "60F9sub2", "60FBsub1"]
    for gene, (idx, sub, _name, _unit) in DCF_OBJECTS.items():
        name = f"{idx:04X}sub{sub}"
        sec, ref = cp[name], eds[name]
        assert int(sec["DataType"], 0) == int(ref["DataType"], 0), name
        assert ref["AccessType"] in ("rw", "rww", "wo"), name
        assert float(sec["ParameterValue"]) == getattr(g, gene)  # exact round trip


@pytest.mark.unit
def test_compare_stats() -> None:
    st = compare_stats({"a": [1.0, 2.0, 3.0, 4.0], "b": [5.0, 6.0, 7.0, 8.0], "c": [1.0, 2.0, 3.0, 4.0]}, 3.5)
    assert st["a"]["mean"] == 2.5 and st["a"]["median"] == 2.5
    assert st["a"]["std"] == pytest.approx(np.std([1, 2, 3, 4], ddof=1))
    assert (st["a"]["min"], st["a"]["max"], st["a"]["reached"]) == (1.0, 4.0, 1)
    assert st["b"]["reached"] == 4
    assert st["a"]["p_value_vs_first"] is None
    assert st["b"]["p_value_vs_first"] == pytest.approx(0.0286, abs=1e-3)  # exact test, 4 vs 4 separated
    assert st["c"]["p_value_vs_first"] == pytest.approx(1.0)


# ---- the evaluator on the linked rig -------------------------------------------------------------


@pytest.fixture(scope="module")
def ev() -> Iterator[RigEvaluator]:
    e = RigEvaluator("paper-flexible", workers=1)
    yield e
    e.close()


@pytest.mark.rig
@pytest.mark.parametrize("name", sorted(PAPER_TABLE3))
def test_evaluator_scores_table3_as_the_cli(name: str, ev: RigEvaluator, capsys: pytest.CaptureFixture[str]) -> None:
    from feedrig.cli import main

    assert main(["step", "--gains", name, "--json"]) == 0
    cli = json.loads(capsys.readouterr().out)
    r = ev.score(PAPER_TABLE3[name])
    assert r.reason == ""
    assert r.fitness == cli["fitness"]  # bit for bit: the same step_metrics call
    load = r.metrics["loads"][0]
    for k in ("iae", "iso", "settling_time_s", "overshoot_pct", "peak_current_a"):
        assert load[k] == cli[k]


@pytest.mark.rig
def test_paper_ordering_on_the_flexible_rig(ev: RigEvaluator) -> None:
    f = {n: ev.score(g).fitness for n, g in PAPER_TABLE3.items()}
    assert f["aga_rigid_flexible"] > f["non_optimized"]


@pytest.mark.rig
def test_cache_never_runs_a_gain_set_twice() -> None:
    a, b = PAPER_TABLE3["non_optimized"], PAPER_TABLE3["aga_rigid_flexible"]
    with RigEvaluator("paper-flexible", workers=1) as e:
        r1 = e.evaluate([a, b, a, Gains(**a.as_dict())])
        assert e.rig_runs == 2 and e.evaluations == 2
        assert r1[0] is r1[2] and r1[0] is r1[3]
        r2 = e.evaluate([b, a])
        assert e.rig_runs == 2 and e.cache_hits == 2
        assert r2[0] is r1[1]
        res = tune(e, "aga", seed=3, population=10, generations=4)
        distinct = {r.gains for r in res.records}
        assert len(distinct) == len(res.records) == res.evaluations
        assert e.rig_runs == 2 + len(distinct - {a, b})


@pytest.mark.rig
def test_faults_are_infeasible_with_the_reason() -> None:
    aga = PAPER_TABLE3["aga_rigid_flexible"]  # overshoots 0.21 mm
    with RigEvaluator("paper-flexible", workers=1, travel_m=(-0.05, 0.1001)) as e:
        r = e.score(aga)
        assert r.fitness == 0.0 and r.reason == "fault: travel_limit"
        assert r.metrics["loads"][0]["fault_time_s"] < 0.1
    with RigEvaluator("paper-flexible", workers=1, current_limit_a=1000.0) as e:
        r = e.score(PAPER_TABLE3["non_optimized"])  # 7.2 kA peak on the ideal rig
        assert (r.fitness, r.reason) == (0.0, "fault: overcurrent")
        refused = e.score(Gains(2.0e4, 0.01, 100.0, 0.01, 100.0))  # ki above the table's 1e4
        assert refused.fitness == 0.0 and refused.reason.startswith("refused: ki")
        assert e.rig_runs == 1  # a refused set never runs


@pytest.mark.rig
def test_divergent_sets_stop_early_on_the_envelope(ev: RigEvaluator) -> None:
    gains = GainSpace().sample(np.random.default_rng(0), 12)
    res = ev.evaluate(gains)
    bad = [r for r in res if r.reason]
    assert bad, "some random gain sets should leave the travel window"
    for r in bad:
        assert r.fitness == 0.0
        assert r.reason in ("fault: travel_limit", "fault: following_error", "fault: overcurrent")


@pytest.mark.rig
def test_robust_worst_and_mean() -> None:
    g = PAPER_TABLE3["aga_rigid_flexible"]
    per = []
    for kg in (0.0, 20.0):
        with RigEvaluator("paper-flexible", workers=1, loads=[kg]) as e:
            per.append(e.score(g).fitness)
    assert per[0] != per[1]
    with RigEvaluator("paper-flexible", workers=1, loads=[0.0, 20.0]) as e:
        r = e.score(g)
        assert r.fitness == min(per)
        assert [ld["fitness"] for ld in r.metrics["loads"]] == per
        assert r.metrics["worst_payload_kg"] == [0.0, 20.0][int(np.argmin(per))]
        assert e.payloads_kg == [0.0, 20.0]
    with RigEvaluator("paper-flexible", workers=1, loads=[0.0, 20.0], combine="mean") as e:
        assert e.score(g).fitness == math.fsum(per) / 2


@pytest.mark.rig
def test_robust_fault_on_one_payload_is_infeasible() -> None:
    g = PAPER_TABLE3["aga_rigid_flexible"]
    with RigEvaluator("paper-flexible", workers=1, loads=[0.0, 20.0], combine="mean",
                      travel_m=(-0.05, 0.1001)) as e:
        r = e.score(g)
        assert r.fitness == 0.0 and r.reason == "fault: travel_limit (0 kg)"
        assert e.rig_runs == 1  # the other payload is not run


def _same_run(a: object, b: object) -> None:
    ra, rb = a.records, b.records  # type: ignore[attr-defined]
    assert len(ra) == len(rb)
    for x, y in zip(ra, rb):
        assert x.gains == y.gains and x.generation == y.generation and x.reason == y.reason
        assert np.float64(x.fitness).tobytes() == np.float64(y.fitness).tobytes()
        assert json.dumps(x.metrics, sort_keys=True) == json.dumps(y.metrics, sort_keys=True)
    assert a.history == b.history  # type: ignore[attr-defined]
    assert a.best_gains == b.best_gains  # type: ignore[attr-defined]


@pytest.mark.rig
@pytest.mark.slow
@pytest.mark.parametrize("alg, loads", [("aga", None), ("de", [0.0, 10.0])])
def test_parallel_equals_serial_bit_for_bit(alg: str, loads: list[float] | None) -> None:
    runs = []
    for w in (1, 2, 3):  # 2: one worker per core here (pinned), 3: more processes than cores
        # w > 1: the worker processes (native_batch=False; on the batch path the threads' share of
        # the sets depends on the machine's load, tests/host/test_batch_eval.py compares the two)
        with RigEvaluator("paper-flexible", workers=w, loads=loads, chunks_per_worker=3,
                          native_batch=w == 1) as e:
            if w > 1:
                e.wait_ready()
            runs.append(tune(e, alg, seed=5, population=10, generations=3))
            if w > 1:
                assert e.chunks_pool > 0  # the pool really ran some of it
    _same_run(runs[0], runs[1])
    _same_run(runs[0], runs[2])


@pytest.mark.rig
def test_same_seed_same_result() -> None:
    out = []
    for seed in (7, 7, 8):
        with RigEvaluator("paper-flexible", workers=1) as e:
            out.append(tune(e, "aga", seed=seed, population=8, generations=3))
    _same_run(out[0], out[1])
    assert [r.gains for r in out[0].records] != [r.gains for r in out[2].records]


@pytest.mark.rig
def test_history_rows_flatten_payloads() -> None:
    with RigEvaluator("paper-flexible", workers=1, loads=[0.0, 10.0]) as e:
        res = tune(e, "ga", seed=1, population=6, generations=1)
        cols, rows = history_rows(res, e.payloads_kg)
    assert "fitness@0kg" in cols and "iae@10kg" in cols
    assert len(rows) == res.evaluations
    ok = [r for r in rows if not r["reason"]]
    for r in ok:
        assert r["fitness"] == min(r["fitness@0kg"], r["fitness@10kg"])


@pytest.mark.rig
def test_envelope_reaches_the_drive() -> None:
    env = SafetyEnvelope(-0.02, 0.13, 123.0, 0.125)
    with RigEvaluator("paper-flexible", workers=1, envelope=env) as e:
        e.start()
        assert e._local is not None
        p = e._local.rigs[0].params()
        assert (p["travel_min_m"], p["travel_max_m"], p["overcurrent_a"], p["following_error_m"]) == \
            (-0.02, 0.13, 123.0, 0.125)


@pytest.mark.rig
def test_link_error_is_retried_once(monkeypatch: pytest.MonkeyPatch) -> None:
    from feedrig.rig import LinkError, Rig

    real = Rig.run
    calls = {"n": 0}

    def flaky(self: Rig, *a: object, **k: object) -> object:
        calls["n"] += 1
        if calls["n"] == 1:
            raise LinkError("lost message (injected)")
        return real(self, *a, **k)  # type: ignore[arg-type]

    g = PAPER_TABLE3["non_optimized"]
    with RigEvaluator("paper-flexible", workers=1) as e:
        ref = e.score(g).fitness
    monkeypatch.setattr(Rig, "run", flaky)
    # the Python path's retry (a split link's; the linked rig's batch path has no transport to fail)
    with RigEvaluator("paper-flexible", workers=1, native_batch=False) as e:
        assert e.score(g).fitness == ref
        assert e._local is not None and e._local.link_retries == 1 and e.rig_runs == 2

    def dead(self: Rig, *a: object, **k: object) -> object:
        raise LinkError("link down (injected)")

    monkeypatch.setattr(Rig, "run", dead)
    with RigEvaluator("paper-flexible", workers=1, native_batch=False) as e:
        with pytest.raises(LinkError, match="link down"):
            e.score(g)


@pytest.mark.lcm
def test_parallel_split_lcm_rigs_equal_serial_linked() -> None:
    """Two worker processes, each with its own LCM rig pair, give the serial linked run."""
    from lcm_env import require_multicast

    require_multicast()
    with RigEvaluator("paper-flexible", workers=1) as e:
        ref = tune(e, "aga", seed=3, population=6, generations=2)
    with RigEvaluator("paper-flexible", link="lcm", workers=2, chunks_per_worker=2) as e:
        e.wait_ready()
        got = tune(e, "aga", seed=3, population=6, generations=2)
    _same_run(ref, got)


def test_transport_faults_are_rerun_not_scored() -> None:
    """A run that only a transport fault ended (a late or missing sample on a loaded machine:
    watchdog, tick_sequence, external) says nothing about the gains: it is run again and
    scored on the re-run, the same score as a clean run; a second one raises LinkError
    instead of scoring the gains infeasible."""
    import dataclasses

    from feedrig.rig import LinkError
    from feedrig.tuning import RigEvaluator

    gains = PAPER_TABLE3["non_optimized"]
    with RigEvaluator("paper-rigid", "linked", workers=1) as ev:
        ev.start()
        clean = ev.score(gains)
        rigs = ev._local  # type: ignore[attr-defined]
        rig = rigs.rigs[0]
        real_run = rig.run
        calls = {"n": 0, "fault_from": 1, "fault_to": 1}

        def flaky(test, **kw):  # type: ignore[no-untyped-def]
            calls["n"] += 1
            tr = real_run(test, **kw)
            if calls["fault_from"] <= calls["n"] <= calls["fault_to"]:
                return dataclasses.replace(tr, faults=["tick_sequence"])
            return tr

        rig.run = flaky  # type: ignore[method-assign]
        again = rigs.evaluate(gains)
        assert calls["n"] == 2 and rigs.link_retries == 1
        assert again.fitness == clean.fitness > 0 and again.reason == ""
        calls.update(n=0, fault_from=1, fault_to=2)
        with pytest.raises(LinkError, match="transport fault"):
            rigs.evaluate(gains)


@pytest.mark.unit
def test_full_dcf_loads_with_canopen_and_writes_the_gains(tmp_path: Path, caplog: pytest.LogCaptureFixture) -> None:
    """The tuner's DCF is the drive's EDS with the gains as ParameterValue and
    [DeviceComissioning]: canopen.import_od takes it (node id, bit rate, values exact), and
    RemoteNode.load_configuration writes the gains by SDO (here to canopen's own SDO server,
    a LocalNode on a virtual bus; tests/host/test_can.py writes them to the drive itself)."""
    import logging

    import canopen

    from feedrig.tuning_outputs import dcf_full

    g = Gains(ki=13.453000000000001, ti_s=0.0051330000000000004, kv=1 / 3, tv_s=0.1 + 0.2, kp=math.pi)
    dcf = tmp_path / "best_gains.dcf"
    dcf.write_text(dcf_full(g, node_id=5, baud_kbit=500))
    with caplog.at_level(logging.WARNING, logger="canopen"):
        od = canopen.import_od(str(dcf))
    assert not [r for r in caplog.records if r.levelno >= logging.WARNING], caplog.text
    assert od.node_id == 5 and od.bitrate == 500_000
    for gene, (idx, sub, _name, _unit) in DCF_OBJECTS.items():
        assert od[idx][sub].value == getattr(g, gene), gene  # exact
    assert od[0x1014].default == 0x85  # $NODEID + 0x80 with the DCF's node id
    assert od[0x1401][1].default == 0x40000305  # RPDO2 with the DCF's node id
    with pytest.raises(ValueError, match="node_id"):
        dcf_full(g, node_id=0)
    with pytest.raises(ValueError, match="baud_kbit"):
        dcf_full(g, baud_kbit=300)

    # load_configuration against canopen's SDO server on a virtual bus
    drive_net, master_net = canopen.Network(), canopen.Network()
    drive_net.connect(interface="virtual", channel="feedrig-dcf-test", receive_own_messages=False)
    master_net.connect(interface="virtual", channel="feedrig-dcf-test", receive_own_messages=False)
    try:
        local = canopen.LocalNode(5, str(EDS_PATH))
        drive_net.add_node(local)
        remote = canopen.RemoteNode(5, od)
        master_net.add_node(remote)
        remote.load_configuration()
        for gene, (idx, sub, _name, _unit) in DCF_OBJECTS.items():
            assert local.sdo[idx][sub].raw == getattr(g, gene), gene
    finally:
        master_net.disconnect()
        drive_net.disconnect()
