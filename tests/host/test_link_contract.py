"""The Link contract (feedrig.links.base) is the one the rig uses, and every link keeps it."""

from __future__ import annotations

import inspect

import numpy as np

from feedrig import StepTest, open_rig
from feedrig.gains import PAPER_TABLE3
from feedrig.links.base import Link, Refusal, RunResult, TestOutcome, TraceChunk, WholeTestLink, whole_test
from feedrig.links.can_link import CanLink
from feedrig.links.lcm_link import LcmLink
from feedrig.links.linked import LinkedLink

GAINS = PAPER_TABLE3["non_optimized"]


def _members(proto: type) -> set[str]:
    return {n for n, v in vars(proto).items() if callable(v) and not n.startswith("_")}


def test_every_link_implements_the_protocol() -> None:
    need = _members(Link)
    assert {"write_params", "arm_trace", "start_move", "run_ticks", "read_trace", "reset_plant"} <= need
    for cls in (LcmLink, CanLink):
        missing = [n for n in need if not callable(getattr(cls, n, None))]
        assert not missing, (cls.__name__, missing)
    with open_rig("paper-rigid", link="linked") as r:
        lk = r.link
        assert isinstance(lk, LinkedLink)
        assert not [n for n in need if not callable(getattr(lk, n, None))]
        assert isinstance(lk, WholeTestLink) and whole_test(lk) is lk


def test_linked_link_forwards_nothing_implicitly() -> None:
    """No __getattr__: a name the link does not declare is an AttributeError, not the native object's."""
    assert "__getattr__" not in vars(LinkedLink)
    with open_rig("paper-rigid", link="linked") as r:
        assert not hasattr(r.link, "no_such_call")


def test_run_test_signature_is_the_rig_s() -> None:
    """The whole-test call the protocol declares takes what Rig.run passes, in that order."""
    proto = list(inspect.signature(WholeTestLink.run_test).parameters)[1:]
    impl = list(inspect.signature(LinkedLink.run_test).parameters)[1:]
    assert proto == impl


def test_typed_results_of_the_linked_link() -> None:
    with open_rig("paper-rigid", link="linked", seed=3) as r:
        r.set_gains(GAINS)
        lk = r.link
        bad = lk.write_params([("kv", -1.0)])
        assert isinstance(bad, dict) and set(bad) >= set(Refusal.__annotations__) - {"transient"}
        assert bad["param"] == "kv" and bad["code"] < 0 and "allowed" in bad["reason"]
        res = lk.run_test(["ref_m", "encoder_m"], 1, 0, 200, 3, "step", 0.1, 0.01, 0.0, 0.0, 0.0, 200, True)
        assert isinstance(res, RunResult) and res.refused is None and res.ticks_run == 200
        o = res.outcome
        assert isinstance(o, TestOutcome) and o.state == "done" and o.n_samples == 200 and o.faults == []
        assert res.rows is not None and res.rows.shape == (200, 2)
        tr = r.run(StepTest(0.1, 0.01), channels=["ref_m", "encoder_m"])
        chunk = lk.read_trace(1, 0, 200)
        assert isinstance(chunk, TraceChunk) and chunk.crc32 is None
        assert np.array_equal(chunk.samples, tr["encoder_m"])
        refused = lk.run_test(["ref_m"], 1, 0, 200, 3, "warp", 0.1, 0.01, 0.0, 0.0, 0.0, 200, True)
        assert refused.outcome is None and refused.refused is not None
        assert refused.refused["param"] == "move.kind"
