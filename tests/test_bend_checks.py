"""The checks in bends, on pairs of scenarios per bend type: a sound design passes every
check, a weak one (less friction) fails the checks it should, each failure naming its
physical cause; the slip the bend's geometry forces is allowed for, lost grip is not."""
from __future__ import annotations

import tomllib
from pathlib import Path

import pytest

from cosim import scenario as S
from cosim.run import run_scenario


def _run(name: str, tmp_path: Path, **pipe) -> dict:
    path = S.SCENARIO_DIR / f"{name}.toml"
    doc = tomllib.loads(path.read_text())
    doc["can"] = {"enabled": False}
    doc["pipe"].update(pipe)
    doc.pop("expect", None)
    return run_scenario(S.parse(doc, path), tmp_path / f"{name}-{pipe}", tqdm=False, plots=False)


@pytest.mark.slow
@pytest.mark.parametrize("sound, weak", [(("elbow45_roll_align", {}), ("elbow45_roll_align", {"mu": 0.3})),
                                         (("elbow90_v2h_mu1", {}), ("elbow90_v2h", {}))])
def test_a_sound_design_passes_every_check_in_a_bend_and_a_weak_one_fails_with_its_cause(sound, weak, tmp_path):
    good = _run(sound[0], tmp_path, **sound[1])
    assert all(c["passed"] for c in good["checks"].values()), {k: c.get("cause") for k, c in good["checks"].items()}
    slip = good["checks"]["no_slip"]
    scrub = slip["bend_scrub"]
    # the bend forces slip on one-speed tracks, and the run's slip is within it, not within
    # the straight-pipe tolerance alone
    assert scrub["allowance_m"] > 0.02 and sum(scrub["per_module_m"]) == pytest.approx(scrub["allowance_m"])
    assert slip["value"] > slip["limit"] - scrub["allowance_m"]
    bad = _run(weak[0], tmp_path, **weak[1])
    failed = {k for k, c in bad["checks"].items() if not c["passed"]}
    assert failed == {"no_slip", "climbs"}
    slip = bad["checks"]["no_slip"]
    assert slip["value"] > 3 * slip["limit"]              # tracks spinning, not scrubbing
    assert "creeping, the robot would stall" in slip["cause"] and "friction short" in slip["cause"]
    assert slip["bend_scrub"]["passes_creeping"] is False
    assert bad["checks"]["climbs"]["cause"].startswith("it travelled")


def test_a_straight_climb_short_of_friction_says_so(tmp_path):
    s = _run("vertical_slip", tmp_path)
    slip = s["checks"]["no_slip"]
    assert not slip["passed"] and slip["bend_scrub"] is None
    assert "short of friction where it starts" in slip["cause"] and "the wall has 0.3" in slip["cause"]
    lo, hi = slip["tracks"][slip["track"]]["where_s_m"]
    assert hi <= 1.9 and hi - lo > 0.5      # it slid all the way down from its start at s = 1.9 m
    assert "slid" in s["checks"]["climbs"]["cause"] and "slid" in s["checks"]["velocity_tracking"]["cause"]
