"""The results pages say what their commands measure: a small case of each page's verdict columns,
measured again here with the page's own functions."""

from __future__ import annotations

import re
import sys
from pathlib import Path

import pytest

from cosim.model.verdict import MIN_MARGIN

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT / "benchmarks"))


def rows(page: Path) -> list[list[str]]:
    out = []
    for line in page.read_text().splitlines():
        if line.startswith("| ") and not line.startswith("| Tc") and not line.startswith("| case"):
            out.append([c.strip() for c in line.strip("|").split("|")])
    return out


@pytest.mark.parametrize("rule,start", [("touching", "rest"), ("feet", "rest"), ("touching", "mid_stride"),
                                        ("feet", "mid_stride")])
def test_the_paper_verdicts_page_gives_the_planned_verdicts_at_tc_3(rule, start):
    import paper_verdicts

    (row,) = [r for r in rows(ROOT / "docs" / "results" / "paper_verdicts.md") if r[:3] == ["3", rule, start]]
    margin, when = paper_verdicts.planned(3.0, rule, start)
    page_margin, page_when = (float(x) for x in re.match(r"(-?[\d.]+) at ([\d.]+)", row[3]).groups())
    assert margin * 1000 == pytest.approx(page_margin, abs=0.01) and when == pytest.approx(page_when, abs=1e-3)
    assert row[4] == ("stable" if margin >= MIN_MARGIN else "UNSTABLE")


def test_the_paper_verdicts_page_gives_ideal_trackings_fall_at_tc_3():
    import paper_verdicts

    (row,) = [r for r in rows(ROOT / "docs" / "results" / "paper_verdicts.md") if r[:3] == ["3", "touching", "rest"]]
    assert paper_verdicts.ideal(3.0, "touching", "rest") == row[5]


def test_the_sma_joints_page_gives_the_shipped_scenarios_sizing():
    """The shipped SMA walker's bundles on the page are what the sizing gives today."""
    import sma_joints
    from cosim.actuation.sizing import size_actuators
    from cosim.actuation.spec import actuator_specs
    from cosim.master.runs import pattern_torques
    from cosim.model.setup import requested_pattern
    from cosim.scenario import load

    s, pattern, _, _ = requested_pattern(load(sma_joints.SCENARIO, ["plant.gif=false"]))
    _, table = pattern_torques(s, pattern)
    sizing = size_actuators(s, table, actuator_specs(s.scenario["actuators"]))
    wires = sma_joints.bundles({j: v.as_row() for j, v in sizing.items()})
    line = "- worm 60 MPa: " + "; ".join(f"{j} {w}" for j, w in wires.items())
    assert line in (ROOT / "docs" / "results" / "sma_joints.md").read_text().splitlines()


def test_the_agreement_page_gives_the_fast_paths_verdicts_on_a_candidate():
    """One candidate of the page's table (the first at Tc 3 s), judged again by the fast path for
    every actuator model: the statuses are the page's (the co-simulation's are left to the
    benchmark: minutes each)."""
    import agreement

    lines = (ROOT / "docs" / "results" / "agreement.md").read_text().splitlines()
    start = lines.index("## The fast path and the co-simulation, candidate by candidate")
    header = next(line for line in lines[start:] if line.startswith("| Tc (s)"))
    models = [c.strip() for c in header.strip("|").split("|")][6:]
    row = next([c.strip() for c in line.strip("|").split("|")] for line in lines[start:] if line.startswith("| 3 |"))
    gait = (float(row[0]), float(row[1]), float(row[2]), row[3])
    judged = agreement.judge_actuators(gait, float(row[4]), float(row[5]), 2, models, ("fast",))
    assert [r["status"] for r in judged] == [cell.split(" / ")[0] for cell in row[6:]]


def test_the_joint_give_page_gives_the_fast_paths_verdict_both_ways():
    """The page's candidate judged again by the fast path through the lag's standalone model and
    through its joint FMU (joint_give.fast_run, the page's own function): the margins and verdicts
    are the page's (the co-simulation's row is left to the benchmark)."""
    import joint_give
    from agreement import MODELS, gait_overrides
    from cosim.model.body import JOINTS
    from cosim.scenario import load

    page = (ROOT / "docs" / "results" / "joint_give.md").read_text()
    command = re.search(r"`python benchmarks/joint_give.py ([^`]*)`", page).group(1).split()
    a = dict(zip(command[::2], command[1::2]))
    yaml = ROOT / "scenarios" / f"{MODELS[a['--model']]}.yaml"
    over = gait_overrides(float(a["--tc"]), float(a["--ds"]), float(a["--dsf"]), a["--feet"], 2) + \
        ["filter.real_trajectory=standalone"]  # the page's fast path: one joint at a time, as joint_give runs it
    standalone = [f"actuators.{j}.standalone_fmu={ROOT / joint_give.SIBLING[a['--model']]}" for j in JOINTS]
    by_run = {r[0]: r for r in rows(ROOT / "docs" / "results" / "joint_give.md")}
    for name, extra in (("standalone", standalone), ("joint FMU", [])):
        *_, result, verdict = joint_give.fast_run(load(yaml, over + extra), float(a["--xed"]), float(a["--xsd"]))
        row = by_run[f"fast path, {name}"]
        assert verdict == row[1] and result.margin_real_m * 1000 == pytest.approx(float(row[2]), abs=0.01)


def _design_rows() -> list[list[str]]:
    return [r for r in rows(ROOT / "docs" / "results" / "design.md") if r[0] in ("paper_delay", "paper_lag", "paper_dc",
                                                                                 "sma_walker")]


def test_the_readme_headline_is_the_design_pages_table():
    import design_headline

    page = [line for line in (ROOT / "docs" / "results" / "design.md").read_text().splitlines() if line.startswith("|")]
    readme = (ROOT / "README.md").read_text()
    block = readme.split(design_headline.START, 1)[1].split(design_headline.END, 1)[0]
    assert [line for line in block.splitlines() if line.startswith("|")] == page and len(page) == 2 + len(_design_rows())


def test_the_design_pages_fastest_dc_walk_walks_with_its_margin(tmp_path):
    """The page's command for the DC robot's fastest walk, run again: it walks, with the page's margin."""
    import json
    import subprocess

    (row,) = [r for r in _design_rows() if r[0] == "paper_dc"]
    if row[3] == "none walks":
        pytest.skip("the page records no walk for the DC robot")
    text = (ROOT / "docs" / "results" / "design.md").read_text()
    command = re.search(r"- paper_dc: `cosim simulate (.*?)`", text).group(1).split()
    sim = subprocess.run([sys.executable, "-m", "cosim", "simulate", *[c.replace('"', "") for c in command],
                          "--set", "plant.gif=false", "--out", str(tmp_path / "sim")], cwd=ROOT, capture_output=True,
                         text=True)
    assert sim.returncode == 0, sim.stdout + sim.stderr
    summary = json.loads((tmp_path / "sim" / "summary.json").read_text())["simulation"]
    assert summary["stable"] and summary["margin_m"] * 1000 == pytest.approx(float(row[9]), abs=0.01)


def test_the_design_vs_grid_pages_best_grid_point_walks_with_its_margin(tmp_path):
    """The grid's best (xed, xsd) on the page, walked again at the page's gait: its margin."""
    import json
    import subprocess

    text = (ROOT / "docs" / "results" / "design_vs_grid.md").read_text()
    gait = re.search(r"`scenarios/(\w+)\.yaml` at a fixed gait: Tc ([\d.]+) s, step ([\d.]+) cm, double support "
                     r"([\d.]+), (\w+) feet, ([\d.]+) steps", text).groups()
    best, xed, xsd = (float(x) for x in re.search(r"best margin (-?[\d.]+) mm at \(xed, xsd\) = \(([\d.]+), "
                                                  r"([\d.]+)\) cm", text).groups())
    sets = [f"gait.cycle_time={gait[1]}", f"gait.step_length={float(gait[2]) / 100}",
            f"gait.double_support_fraction={gait[3]}", f"gait.feet={gait[4]}", f"gait.cycles={gait[5]}",
            "plant.gif=false"]
    sim = subprocess.run([sys.executable, "-m", "cosim", "simulate", f"scenarios/{gait[0]}.yaml", "--xed", str(xed / 100),
                          "--xsd", str(xsd / 100), *[x for s in sets for x in ("--set", s)], "--out",
                          str(tmp_path / "sim")], cwd=ROOT, capture_output=True, text=True)
    assert sim.returncode == 0, sim.stdout + sim.stderr
    summary = json.loads((tmp_path / "sim" / "summary.json").read_text())["simulation"]
    assert summary["stable"] and summary["margin_m"] * 1000 == pytest.approx(best, abs=0.01)


def test_the_speed_limits_page_the_best_pattern_at_each_limit_is_stable():
    """Each actuator model's row: at the page's speed limit, its best (xed, xsd) is stable by the
    fast path that judged it (the bisection's verdict at that cycle time, for one candidate)."""
    import speed_limits
    from cosim.filter import absolute_fmus, evaluate_candidate
    from cosim.scenario import load

    judged = 0
    for row in rows(ROOT / "docs" / "results" / "speed_limits.md"):
        name, limit, best = row[0], row[1], row[3]
        if name not in speed_limits.CASES or limit == "none":
            continue
        xed, xsd = (float(v) / 100 for v in re.match(r"\(([-\d.e]+), ([-\d.e]+)\)", best).groups())
        file, overrides = speed_limits.CASES[name]
        scenario = load(ROOT / "scenarios" / f"{file}.yaml", overrides + [f"gait.cycle_time={limit}"])
        result = evaluate_candidate(absolute_fmus(scenario.data), scenario.source, xed, xsd)
        assert result.status.value == "stable", (name, result.reason)
        assert result.margin_real_m * 1000 == pytest.approx(float(row[4]), abs=0.01)
        judged += 1
    assert judged >= 1
