"""The Python API: check_*, compile_*, CompileError, and the compiled machine's JSON."""

from __future__ import annotations

import json
from pathlib import Path

import pytest
from hlsa import Machine, MachineError

import grammarc
from grammarc.source import MAX_BYTES

ROOT = Path(__file__).resolve().parents[2]
SPECS = sorted((ROOT / "specs").glob("*.hgd"))


@pytest.mark.parametrize("spec", SPECS, ids=[s.stem for s in SPECS])
def test_every_spec_is_sound_and_round_trips(spec: Path, tmp_path: Path) -> None:
    report = grammarc.check_file(spec)
    assert report.ok, [d.message for d in report.errors]
    assert report.summary is not None
    m = grammarc.compile_file(spec)
    again = Machine.loads(m.to_json())
    assert again == m and again.sha256() == m.sha256()
    out = tmp_path / "m.json"
    m.save(out)
    assert Machine.load(out) == m


def test_only_the_retry_spec_and_the_recursive_ones_have_warnings() -> None:
    warned = {s.name: [d.code for d in grammarc.check_file(s).warnings] for s in SPECS}
    assert warned.pop("inspection_retry.hgd") == ["W503"]
    for name in ("tidy.hgd", "subassembly.hgd", "cabinet.hgd", "strut_rack.hgd"):  # they nest
        assert warned.pop(name) == ["W503"], name
    assert all(not w for w in warned.values()), warned


def test_compile_error_carries_diagnostics() -> None:
    with pytest.raises(grammarc.CompileError) as exc:
        grammarc.compile_text("primitive e1 { action a cost 2 } command c { S -> e1 }", "m.hgd")
    err = exc.value
    assert [d.code for d in err.diagnostics] == ["E202"]
    assert str(err).startswith("m.hgd:1:30: error[E202]")


def test_compiled_values_are_floats_of_the_exact_ones() -> None:
    m = grammarc.compile_text("states u, v primitive e { action a cost 1/3 prior [u=0.9, v=0.1] "
                              "confidence 4 [1/3] action b cost 0 [2/3] } command c { S -> e S "
                              "[u=0.25, v=0] | e [u=3/4, v=1] }", "x.hgd")
    (a, b) = m.primitives[0].actions
    assert a.cost == pytest.approx(1 / 3) and a.prior == [0.9, 0.1] and a.confidence == [4, 4]
    assert a.probability == pytest.approx([1 / 3, 1 / 3]) and b.probability == pytest.approx(
        [2 / 3, 2 / 3])
    s = m.command().nonterminal("S")
    assert s.productions[0].next == "S" and s.productions[0].probability == [0.25, 0.0]
    assert m.name == "x"


def test_machine_json_is_versioned_and_validated() -> None:
    m = grammarc.compile_file(ROOT / "specs" / "grab_strut.hgd")
    data = json.loads(m.to_json())
    assert data["format"] == "hlsa-machine" and data["version"] == 1
    data["version"] = 99
    with pytest.raises(MachineError, match="version 99"):
        Machine.from_data(data)
    data["version"] = 1
    data["commands"][0]["nonterminals"][0]["productions"][0]["probability"] = [0.9, 0.5]
    with pytest.raises(MachineError, match="sum to"):
        Machine.from_data(data)


def test_empty_binary_non_utf8_and_huge_inputs() -> None:
    assert [d.code for d in grammarc.check_bytes(b"").diagnostics] == ["E106", "E107"]
    assert [d.code for d in grammarc.check_bytes(b"\x00\x01binary").diagnostics] == ["E000"]
    r = grammarc.check_bytes("primitive é".encode("latin-1"))
    assert [d.code for d in r.diagnostics] == ["E000"] and "not UTF-8" in r.diagnostics[0].message
    huge = b"#" * (MAX_BYTES + 1)
    r = grammarc.check_bytes(huge)
    assert [d.code for d in r.diagnostics] == ["E000"] and "too large" in r.diagnostics[0].message
    assert grammarc.check_bytes("\ufeffprimitive e { action a cost 0 } command c { S -> e }"
                                .encode()).ok


def test_a_large_valid_file_is_fine() -> None:
    prims = "primitive a { action x cost 0.1 } primitive b { action y cost 0.1 }\n"
    body = "\n".join(f"N{i} -> a N{i + 1} [0.5] | b b [0.5]" for i in range(20_000))
    report = grammarc.check_text(prims + "command c {\n" + body + "\nN20000 -> a\n}\n")
    assert report.ok and report.summary is not None
    assert report.summary["commands"][0]["productions"] == 40_001
