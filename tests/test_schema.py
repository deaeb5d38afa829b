"""The typed-table declarations (cosim.schema): what each kind accepts, what it refuses,
and that the message names the place, the value and what is allowed."""
from __future__ import annotations

import dataclasses
import math
from pathlib import Path

import numpy as np
import pytest

from cosim import scenario as S
from cosim import schema
from cosim.schema import Range, SpecError


@dataclasses.dataclass(frozen=True, kw_only=True)
class Table:
    """A table for the tests."""

    length: float = schema.number(schema.REQUIRED, 0.0, 2.0, unit="m", help="how long", lo_open=True)
    count: int = schema.whole(1, 1, 5)
    on: bool = schema.flag(False)
    mode: str = schema.choice("a", ("a", "b"))
    ks: list[float] | None = schema.numbers(None, 0.0, size=2, items="k1, k2", unit="N/m")
    logs: list[str] = schema.names(["x"], ("x", "y"))
    label: str = schema.text("")


def where(key: str) -> str:
    return f"t.toml: [table] {key}".rstrip()


def parse(table: dict) -> Table:
    return schema.parse(Table, table, where)


def test_a_table_parses_to_its_typed_instance_with_defaults() -> None:
    t = parse({"length": 1, "ks": [1, 2.5], "count": np.int64(3)})
    assert t == Table(length=1.0, count=3, ks=[1.0, 2.5])
    assert isinstance(t.length, float) and isinstance(t.count, int) and t.logs == ["x"]
    assert t.logs is not parse({"length": 1}).logs          # a list default is not shared
    assert list(schema.specs(Table)) == ["length", "count", "on", "mode", "ks", "logs", "label"]


@pytest.mark.parametrize("table, message", [
    ({}, "t.toml: [table] length is required: a number in (0, 2] m (how long)"),
    ({"length": 0.0}, "t.toml: [table] length = 0.0 is outside the allowed range (0, 2] m (how long)"),
    ({"length": 2.5}, "length = 2.5 is outside the allowed range (0, 2] m"),
    ({"length": math.nan}, "length must be a number in (0, 2] m, got nan"),
    ({"length": True}, "length must be a number in (0, 2] m, got True"),
    ({"length": "1"}, "length must be a number in (0, 2] m, got '1'"),
    ({"length": 1, "count": 2.0}, "count must be a whole number in [1, 5], got 2.0"),
    ({"length": 1, "count": True}, "count must be a whole number in [1, 5], got True"),
    ({"length": 1, "count": 6}, "count = 6 is outside the allowed range [1, 5]"),
    ({"length": 1, "on": 1}, "on must be true or false, got 1"),
    ({"length": 1, "mode": "c"}, "mode = 'c' is not one of a, b"),
    ({"length": 1, "ks": [1.0]}, "ks must be a list of 2 numbers (k1, k2), got [1.0]"),
    ({"length": 1, "ks": [1.0, -1.0]}, "ks: -1.0 is outside the allowed range [0, inf) N/m"),
    ({"length": 1, "logs": ["z"]}, "logs: 'z' is not one of x, y"),
    ({"length": 1, "label": 3}, "label must be a string, got 3"),
    ({"length": 1, "lenght": 1}, "t.toml: [table] lenght: unknown key (did you mean 'length'?)"),
])
def test_a_bad_value_is_refused_naming_the_place_the_value_and_what_is_allowed(table: dict, message: str) -> None:
    with pytest.raises(SpecError) as info:
        parse(table)
    assert message in str(info.value)


def test_a_table_that_is_not_a_table_is_refused() -> None:
    with pytest.raises(SpecError, match=r"t.toml: \[table\] must be a table, got 3"):
        parse(3)   # type: ignore[arg-type]


def test_the_callers_error_class_is_raised() -> None:
    class MyError(ValueError):
        pass

    with pytest.raises(MyError):
        schema.parse(Table, {}, where, MyError)


def test_ranges_open_and_closed() -> None:
    r = Range(0.0, 1.0, lo_open=True)
    assert 0.0 not in r and 1e-300 in r and 1.0 in r and 1.0 + 1e-12 not in r
    assert str(r) == "(0, 1]" and str(Range(lo=-5)) == "[-5, inf)" and str(Range()) == "(-inf, inf)"
    assert not Range().bounded and Range(hi=0).bounded


def test_the_scenario_is_typed_and_its_tables_record_what_config_json_held() -> None:
    scn = S.load("vertical_acrylic")
    assert scn.robot.start_s == 0.6 and scn.robot.modules == "rigid" and scn.gait.stop_after_m == 1.0
    tables = scn.tables()
    assert list(tables) == list(S.TABLES)
    assert list(tables["can"]) == [*S.SCHEMA["can"], "fault", "sdo"]
    assert tables["gait"]["speed_m_s"] == 0.5 and tables["springs"]["stiffness_Nm_per_deg"] is None


def test_replace_checks_the_new_value_as_a_file_would() -> None:
    scn = S.load("vertical_acrylic")
    assert scn.replace("gait", ramp_s=1).gait.ramp_s == 1.0
    assert scn.gait.ramp_s == 0.5                       # the original is unchanged (frozen)
    with pytest.raises(S.ScenarioError, match=r"\[gait\] ramp_s = 20 is outside the allowed range \[0, 10\] s"):
        scn.replace("gait", ramp_s=20)
    assert str(scn.path).endswith("vertical_acrylic.toml") and Path(scn.path).exists()  # type: ignore[arg-type]
