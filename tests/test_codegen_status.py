"""The status tables of the generated C come from the status enums (one function reads each
member's meaning), and the modules of slipcas.codegen import each other without a cycle."""
from __future__ import annotations

import ast
import enum
from pathlib import Path

import pytest

from slipcas.codegen.robot_exports import ApexStatus
from slipcas.codegen.status import status_meaning, status_tables
from slipcas.control.adaptive.estimators import EstimatorStatus
from slipcas.control.adaptive.update_law import UpdateStatus
from slipcas.control.deadbeat.solver import DeadbeatStatus
from slipcas.errors import Status

CODEGEN = Path(__file__).resolve().parents[1] / "slipcas" / "codegen"


class _Described(enum.IntEnum):
    A = 0
    B = 1

    @property
    def meaning(self) -> str:
        return {"A": "first", "B": "second"}[self.name]


class _Bare(enum.IntEnum):
    A = 0
    B = 1


def test_status_meaning_reads_the_member():
    """The meaning is written once, beside the enum's members; an enum without one is a
    programming error, not an empty comment in the C header."""
    assert status_meaning(_Described.B) == "second"
    with pytest.raises(AttributeError):
        status_meaning(_Bare.A)


def test_meanings_stand_beside_each_enum():
    """Each package enum carries its meanings (no table of meanings in codegen)."""
    for codes in (Status, DeadbeatStatus, UpdateStatus, ApexStatus, EstimatorStatus):
        assert all(isinstance(s.meaning, str) and s.meaning for s in codes), codes


@pytest.mark.parametrize("table, codes", [("MAP", Status), ("DEADBEAT", DeadbeatStatus), ("UPDATE", UpdateStatus),
                                          ("APEX", ApexStatus), ("ESTIMATOR", EstimatorStatus)])
def test_every_member_has_a_row_with_a_meaning(table, codes):
    rows = status_tables()[table]
    assert [(name, value) for name, value, _ in rows] == [(s.name, int(s)) for s in codes]
    assert all(meaning.strip() for _, _, meaning in rows), rows
    assert status_tables() is status_tables()  # built once


def _codegen_imports() -> dict[str, set[str]]:
    """Which module of slipcas.codegen imports which (anywhere in the file)."""
    mods = {p.stem for p in CODEGEN.glob("*.py")} - {"__init__"}
    graph: dict[str, set[str]] = {m: set() for m in mods}
    for m in mods:
        for node in ast.walk(ast.parse((CODEGEN / f"{m}.py").read_text())):
            if isinstance(node, ast.ImportFrom) and node.module:
                if node.module.startswith("slipcas.codegen."):
                    graph[m].add(node.module.split(".")[2])
                elif node.module == "slipcas.codegen":
                    graph[m] |= {a.name for a in node.names if a.name in mods}
    return graph


def test_codegen_modules_import_each_other_without_a_cycle():
    graph = _codegen_imports()
    state: dict[str, int] = {}

    def visit(m, path):
        state[m] = 1
        for n in sorted(graph.get(m, ())):
            assert state.get(n) != 1, f"import cycle: {' -> '.join(path + [m, n])}"
            if n not in state:
                visit(n, path + [m])
        state[m] = 2

    for m in sorted(graph):
        if m not in state:
            visit(m, [])
    assert graph["spec"] == set()  # the bottom of the package: it imports no other codegen module



def test_describe_refuses_a_code_without_a_meaning():
    import enum  # noqa: F401

    from slipcas.errors import StatusCode, describe

    class Codes(StatusCode):
        OK = 0
        BAD = 1

    with pytest.raises(ValueError, match=r"Codes: no meaning for \['BAD'\]"):
        describe(Codes, {"OK": "fine"})
    describe(Codes, {"OK": "fine", "BAD": "not fine"})
    assert Codes.BAD.meaning == "not fine"
