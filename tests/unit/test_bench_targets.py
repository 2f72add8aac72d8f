"""`bench cycle|transport|codec|sim --check`: measured figures against targets give the exit code.

The figures are fed in; no timing is asserted."""
from __future__ import annotations

import io

from antnav.bench import codec, cycle, sim, transport
from antnav.bench.targets import exit_code


def test_exit_code_is_one_when_any_target_is_missed():
    out = io.StringIO()
    assert exit_code({"a": True, "b": None}, "prog", out) == 0 and out.getvalue() == ""
    assert exit_code({"a": True, "b": False, "c": False}, "prog", out) == 1
    assert out.getvalue().splitlines() == ["prog: target missed: b", "prog: target missed: c"]
    assert exit_code({}, "prog", out) == 0


def test_cycle_targets():
    assert all(cycle.verdicts(17, 1.9, 4.9).values())
    assert list(cycle.verdicts(17, 2.1, 4.9).values()) == [False, True]
    assert list(cycle.verdicts(17, 1.0, 5.1).values()) == [True, False]
    assert list(cycle.verdicts(9, 0.9, 50.0).values()) == [True]  # 9x9 has no p99 target
    assert cycle.verdicts(11, 9.0, 9.0) == {}
    assert exit_code(cycle.verdicts(9, 1.2, 1.2), "c", io.StringIO()) == 1


def test_cycle_check_needs_a_grid_with_targets(capsys):
    assert cycle.main(["--grid", "11", "--cycles", "2", "--check", "--no-pin"]) == 2
    assert "no targets for a 11x11 grid" in capsys.readouterr().err


def test_transport_targets():
    assert list(transport.verdicts(1.2, 16000.0).values()) == [True, True]
    assert list(transport.verdicts(1.6, 16000.0).values()) == [False, True]
    assert list(transport.verdicts(1.2, 1000.0).values()) == [True, False]
    assert list(transport.verdicts(1.2, None).values()) == [True, None]  # recorder not measured: not judged


def _codec_result(publish_us: float, receive_us: float) -> dict:
    us = {name: {"warm": 1.0, "flushed": 10.0} for name in codec.LABELS}
    us["build_encode_publish"]["flushed"] = publish_us
    us["receive_to_handler"]["flushed"] = receive_us
    return {"us": us}


def test_codec_targets():
    assert all(codec.verdicts(_codec_result(30.0, 28.0)).values())
    assert list(codec.verdicts(_codec_result(130.0, 28.0)).values()) == [False, True]
    assert list(codec.verdicts(_codec_result(30.0, 101.0), {"receive_to_handler": 100.0}).values()) == [False]


def _sim_result(p50_s: float, rates: tuple[float, float, float]) -> dict:
    out = {"raycast": {"p50_s": p50_s}}
    for (key, _label), rate in zip(sim.LOCKSTEP_CASES, rates):
        out[key] = {"steps_per_s": rate}
    return out


def test_sim_targets():
    assert all(sim.verdicts(_sim_result(0.4e-3, (900.0, 700.0, 600.0))).values())
    assert list(sim.verdicts(_sim_result(1.2e-3, (900.0, 700.0, 600.0))).values()) == [False, True, True, True]
    assert list(sim.verdicts(_sim_result(0.4e-3, (900.0, 499.0, 600.0))).values()) == [True, True, False, True]
