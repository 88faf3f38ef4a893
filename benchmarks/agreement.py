"""The judges against each other over a matrix of gaits: the planned verdict against ideal tracking
in the full co-simulation, and the fast path against the full co-simulation for the paper's delay,
its lag and the DC motors.

For every gait of the matrix (cycle time x step length x double support x feet) and every (xed,
xsd) of a grid at the stated resolution, a candidate is judged by:

* the plan: its planned ZMP margin (``cosim pattern``'s verdict, the scenario's support rule);
* ideal tracking in the full co-simulation (``cosim simulate --mode ideal``): the walk's one verdict
  (``cosim.model.verdict``);
* for each actuator model, the filter's fast path (``cosim run``) and its full co-simulation
  (``cosim run --plant``), over the candidates whose plan is stable (the ones the filter passes on).

Prints the confusion matrices and writes ``agreement.csv`` (one row per candidate and judge) and
the results page ``docs/results/agreement.md`` (its header names this command, the commit, the
date and the machine).  The rows are journaled as they finish: a second run with the same --out
computes only what is missing.  Asserts nothing (a benchmark).

    python benchmarks/agreement.py [--quick] [--resolution-steps 2] [--cycles 2] [--workers 2]
                                   [--tc 3 6 12 20] [--out out/agreement] [--page docs/results/agreement.md]
                                   [--page-only] [--rejudge-margin] [--rejudge-fast] [--rejudge-chain]
                                   [--rejudge-plant MODEL ...] [--refine [--refine-all MODEL ...]]

``--rejudge-fast`` judges the journaled planned-stable candidates again by the fast path alone (a
change to it leaves the other judges' rows as they were); the page names each row's commit.
``--rejudge-chain`` does the same for the fast path's chain (``filter.real_trajectory: chain``, rows
``<model>_chain``, on flat feet only); the page compares it with the co-simulation as it does the
fast path.
``--rejudge-plant`` does the same for the named models' full co-simulation (after a change to it).
``--rejudge-margin`` judges every journaled row's margin again by the verdict's margin rule
(``cosim.model.verdict.margin_holds``), exactly, for a rule at least as strict as the rows' own.
``--refine`` runs the full co-simulation again at half its time step (and half its communication
step) on every candidate where a model's fast path and its co-simulation disagree: a refined step
is an invariance the trusted judge must keep, and where its verdict moves, the disagreement lies
within the judge's own resolution (rows ``<model>_refined``; the page's disagreement table gives them).
With ``--refine-all``, every candidate of the named models is judged so, and the confusion table adds
the fast path and the co-simulation against the co-simulation at half its step.
"""

from __future__ import annotations

import argparse
import itertools
import json
import os
import re
import sys
import tempfile
import time
from concurrent.futures import ProcessPoolExecutor, as_completed
from pathlib import Path

import numpy as np
import pandas as pd
from compare import machine, provenance_line, replace_block, git_commit as _git_commit  # the benchmarks' one description of the code and machine

ROOT = Path(__file__).resolve().parents[1]
MODELS = {"delay": "paper_delay", "lag": "paper_lag", "dc": "paper_dc"}
BEGIN, END = "<!-- agreement: written by benchmarks/agreement.py -->", "<!-- end of the agreement -->"
KEY = ["tc_s", "ds_m", "dsf", "feet", "xed_m", "xsd_m"]  # what names a candidate: its gait and (xed, xsd)
FULL = {"tc": [3.0, 6.0, 12.0, 20.0], "ds": [0.06, 0.12], "dsf": [0.2, 0.3], "feet": ["rolling", "flat"]}
QUICK = {"tc": [6.0], "ds": [0.06], "dsf": [0.2], "feet": ["flat"]}


def gait_overrides(tc: float, ds: float, dsf: float, feet: str, cycles: float) -> list[str]:
    return [f"gait.cycle_time={tc}", f"gait.step_length={ds}", f"gait.double_support_fraction={dsf}",
            f"gait.feet={feet}", f"gait.cycles={cycles}", "plant.gif=false"]


def judge(gait: tuple, xed: float, xsd: float, cycles: float, models: list[str]) -> list[dict]:
    """Every judge's verdict on one candidate (rows: judge, stable, margin, status, reason)."""
    from cosim.pipeline import run_simulation
    from cosim.errors import UserError
    from cosim.model.kinematics import UnreachableError
    from cosim.model.setup import pattern_of, setup
    from cosim.model.trajectory import PatternError
    from cosim.model.verdict import margin_holds
    from cosim.scenario import load

    tc, ds, dsf, feet = gait
    over = gait_overrides(tc, ds, dsf, feet, cycles)
    key = dict(zip(KEY, (*gait, xed, xsd)))
    rows = []

    def row(judge_name, stable, margin, status, reason, seconds):
        rows.append(dict(key, judge=judge_name, stable=bool(stable), margin_m=margin, status=status,
                         reason=reason, seconds=seconds))

    start = time.perf_counter()
    try:
        scenario = load(ROOT / "scenarios" / "paper_delay.yaml", over)
        s = setup(scenario)
        margin = pattern_of(s, xed, xsd).min_margin()[0]
    except (UserError, UnreachableError, PatternError) as exc:
        row("plan", False, float("nan"), "unreachable", str(exc).splitlines()[0], time.perf_counter() - start)
        return rows
    holds = margin_holds(margin)  # the one verdict's margin rule (cosim.model.verdict)
    row("plan", holds, margin, "stable" if holds else "unstable_pattern", "", time.perf_counter() - start)
    start = time.perf_counter()
    with tempfile.TemporaryDirectory(prefix="cosim-agree-") as tmp:
        try:
            sim = run_simulation(load(ROOT / "scenarios" / "paper_delay.yaml", over + ["plant.mode=ideal"]),
                                 Path(tmp), xed, xsd, frames=False)
            summ = sim.summary["simulation"]
            row("ideal", summ["stable"], summ["margin_m"] if summ["margin_m"] is not None else float("nan"),
                summ["status"], summ["verdict_reason"], time.perf_counter() - start)
        except UserError as exc:
            row("ideal", False, float("nan"), "error", str(exc).splitlines()[0], time.perf_counter() - start)
    if not holds:
        return rows  # the filter passes only planned-stable candidates on to the actuators
    return rows + judge_actuators(gait, xed, xsd, cycles, models, ("fast", "chain", "plant"))


REFINE = 0.5  # the refined co-simulation's time step and communication step, as fractions of the scenario's


def judge_refined(gait: tuple, xed: float, xsd: float, cycles: float, model: str) -> list[dict]:
    """The full co-simulation's verdict on a candidate at REFINE times its scenario's time step and
    communication step (their ratio kept: the same coupling and exchange, a finer physics): one row,
    as ``judge_actuators`` gives its rows."""
    from cosim.filter import absolute_fmus, evaluate_candidate
    from cosim.scenario import load

    over = gait_overrides(*gait, cycles) + ["filter.real_trajectory=plant"]
    plant = load(ROOT / "scenarios" / f"{MODELS[model]}.yaml", over).data["plant"]
    step, exchange = REFINE * plant["time_step"], REFINE * plant["communication_step"]
    sc = load(ROOT / "scenarios" / f"{MODELS[model]}.yaml",
              over + [f"plant.time_step={step!r}", f"plant.communication_step={exchange!r}"])
    start = time.perf_counter()
    r = evaluate_candidate(absolute_fmus(sc.data), sc.source, xed, xsd)
    return [dict(zip(KEY, (*gait, xed, xsd)), judge=f"{model}_refined", stable=r.status.value == "stable",
                 margin_m=r.margin_real_m, status=r.status.value, reason=r.reason, seconds=time.perf_counter() - start,
                 time_step_s=step)]


def disagreements(rows: pd.DataFrame, models, screen: str = "fast") -> list[tuple[str, tuple]]:
    """(model, candidate) wherever a model's fast path (or its ``screen``) and its co-simulation disagree."""
    out = []
    for m in models:
        f = rows[rows.judge == f"{m}_{screen}"].set_index(KEY)
        q = rows[rows.judge == f"{m}_plant"].set_index(KEY)
        out += [(m, k) for k in sorted(f.index.intersection(q.index))
                if bool(f.loc[k, "stable"]) != bool(q.loc[k, "stable"])]
    return out


def judge_actuators(gait: tuple, xed: float, xsd: float, cycles: float, models: list[str], modes) -> list[dict]:
    """The fast path's and the full co-simulation's verdicts (``modes``) on a planned-stable candidate."""
    from cosim.filter import absolute_fmus, evaluate_candidate
    from cosim.scenario import load

    over = gait_overrides(*gait, cycles)
    key = dict(zip(KEY, (*gait, xed, xsd)))
    rows = []
    for model in models:
        for mode in modes:
            start = time.perf_counter()
            if mode == "chain" and gait[3] != "flat":
                continue  # the chain stands on flat feet only (filter.real_trajectory: chain)
            # fast: one joint at a time (filter.real_trajectory: standalone, which auto is off flat feet)
            extra = [f"filter.real_trajectory={'standalone' if mode == 'fast' else mode}"]
            sc = load(ROOT / "scenarios" / f"{MODELS[model]}.yaml", over + extra)
            r = evaluate_candidate(absolute_fmus(sc.data), sc.source, xed, xsd)
            rows.append(dict(key, judge=f"{model}_{mode}", stable=r.status.value == "stable", margin_m=r.margin_real_m,
                             status=r.status.value, reason=r.reason, seconds=time.perf_counter() - start))
    return rows


def confusion_table(rows: pd.DataFrame, models, refined: bool = True) -> list[str]:
    """The markdown table of the confusion counts: the plan against ideal tracking, and each
    model's fast path against its full co-simulation (and, with ``refined``, both against the
    co-simulation at the refined step where every candidate has it: ``refined_pairs``)."""
    out = ["| screen | truth | judged | both stable | false stable | false unstable | both unstable | agree |",
           "|---|---|---|---|---|---|---|---|"]
    for screen, truth in screen_pairs(rows, models) + (refined_pairs(rows, models) if refined else []):
        c = confusion(rows, screen, truth)
        out.append(f"| {screen} | {truth} | {c['n']} | {c['both_stable']} | {c['false_stable']} | "
                   f"{c['false_unstable']} | {c['both_unstable']} | {c['agree']:.0%} |")
    return out


def screen_pairs(rows: pd.DataFrame, models) -> list[tuple[str, str]]:
    """(screen, truth): the plan against ideal tracking, and per model its fast path and, where
    judged, its chain (``filter.real_trajectory: chain``) against its full co-simulation."""
    judged = set(rows.judge)
    return [("plan", "ideal")] + [(f"{m}_fast", f"{m}_plant") for m in models] + \
        [(f"{m}_chain", f"{m}_plant") for m in models if f"{m}_chain" in judged]


def refined_pairs(rows: pd.DataFrame, models) -> list[tuple[str, str]]:
    """(screen, truth) pairs against the co-simulation at the refined step, for the models whose
    every co-simulated candidate was also judged so (``--refine-all``): the fast path against it,
    and the co-simulation at its scenario's step against it (the trusted judge against itself)."""
    out = []
    for m in models:
        plant = set(rows[rows.judge == f"{m}_plant"].set_index(KEY).index)
        fine = set(rows[rows.judge == f"{m}_refined"].set_index(KEY).index)
        if plant and plant <= fine:
            out += [(f"{m}_fast", f"{m}_refined"), (f"{m}_plant", f"{m}_refined")]
    return out


def readme_block(rows: pd.DataFrame, command: str, models) -> str:
    return "\n".join([BEGIN, "", *confusion_table(rows, models, refined=False), "",
                      f"Written by `{command}` at {_commits(rows)}, {machine()}; the date, "
                      "the matrix, the margin rule and every "
                      "disagreement: [docs/results/agreement.md](docs/results/agreement.md).", "", END])


def _kind(reason: str) -> str:
    """A verdict's reason without its numbers and times (the kind of reason, to count them by)."""
    text = reason.split(" at t = ")[0].split(" (")[0]
    return re.sub(r"-?\d+(\.\d+)?", "x", text)


def confusion(rows: pd.DataFrame, screen: str, truth: str) -> dict:
    """Counts of (screen says stable?, truth says stable?) over the candidates both judged, and
    the share on which the two agree (``agree``; NaN with none judged)."""
    a = rows[rows.judge == screen].set_index(KEY)
    b = rows[rows.judge == truth].set_index(KEY)
    both = a.index.intersection(b.index)
    s, t = a.loc[both, "stable"].astype(bool), b.loc[both, "stable"].astype(bool)
    n, agreeing = int(len(both)), int((s == t).sum())
    return {"n": n, "both_stable": int((s & t).sum()), "false_stable": int((s & ~t).sum()),
            "false_unstable": int((~s & t).sum()), "both_unstable": int((~s & ~t).sum()),
            "agree": agreeing / n if n else float("nan")}


def _commits(rows: pd.DataFrame) -> str:
    """The commit of the code that judged the rows, per judge where they differ (a fast path judged
    again after a change to it)."""
    if "commit" not in rows:
        return f"commit {_git_commit()}"
    every = sorted(set(rows["commit"]))
    if len(every) == 1:
        text = f"commit {every[0]}"
    else:
        by = rows.groupby("commit")["judge"].apply(lambda j: ", ".join(sorted(set(j))))
        text = "commits " + "; ".join(f"{c} ({judges})" for c, judges in by.items())
    if "margin_rule" in rows:  # rows judged again by a later margin rule (--rejudge-margin)
        rules = sorted(set(rows["margin_rule"].dropna()))
        if rules:
            text += f", their margins judged by the margin rule of commit {', '.join(rules)} (`--rejudge-margin`)"
    return text


def page(rows: pd.DataFrame, command: str, matrix: dict, resolution_steps: int, cycles: float, models) -> str:
    lines = ["# The judges against each other", "",
             provenance_line(command, _commits(rows)), "",
             f"Gait matrix: Tc {matrix['tc']} s x Ds {matrix['ds']} m x double support {matrix['dsf']} x feet "
             f"{matrix['feet']}; (xed, xsd) on a grid of {resolution_steps + 1} x {resolution_steps + 1} over "
             f"[0, Ds/2] each; walks from rest of {cycles:g} steps; the default support rule (`touching`).", ""]
    plan = rows[rows.judge == "plan"]
    total = len(matrix["tc"]) * len(matrix["ds"]) * len(matrix["dsf"]) * len(matrix["feet"]) * (resolution_steps + 1) ** 2
    lines += [f"Candidates judged: {len(plan)} of the matrix's {total}, of which "
              f"{int((plan.status == 'unreachable').sum())} unreachable and {int(plan.stable.sum())} stable in their "
              "plan.", "",
              *confusion_table(rows, models)]
    stable_plans = plan[plan.stable.astype(bool)]
    flat = int((stable_plans.feet == "flat").sum())
    lines += ["", "The screens: `MODEL_fast` is the fast path one joint at a time (`filter.real_trajectory: "
              "standalone`), `MODEL_chain` its chain (`chain`, flat feet only). The default, `auto`, is the chain "
              "on flat feet for these three models (each joint runs its own joint-interface FMU) and one joint at a "
              f"time otherwise: {flat} of the {len(stable_plans)} planned-stable candidates here are on flat feet, so "
              f"on {'all of them' if flat == len(stable_plans) else f'those {flat}'} the default fast path's verdicts "
              "are the `_chain` rows."]
    cost = rows.groupby("judge")["seconds"].agg(["count", "sum"])
    lines += ["", "What each judge cost here (the journal's `seconds` summed over the candidates it judged, each "
              "from the scenario to its verdict; the machine's two workers at once): " +
              "; ".join(f"{j} {cost.loc[j, 'sum'] / 60:.1f} min over {int(cost.loc[j, 'count'])}"
                        for j in cost.index) + "."]
    lines += ["", "False stable: the screen passes a candidate its truth rejects (it falls, tips, slides or its "
              "windowed ZMP leaves the support); false unstable: the screen throws away one its truth walks "
              "stably.  The fast path and the plant are compared over the candidates whose plan is stable (the "
              "ones the filter passes on).", "",
              "Why the fast path rejects what the co-simulation walks (false unstable), by its reason:", ""]
    for m in models:
        f = rows[rows.judge == f"{m}_fast"].set_index(KEY)
        q = rows[rows.judge == f"{m}_plant"].set_index(KEY)
        both = f.index.intersection(q.index)
        reasons = pd.Series([_kind(f.loc[k, "reason"]) for k in both
                             if not f.loc[k, "stable"] and q.loc[k, "stable"]], dtype=str)
        for reason, n in reasons.value_counts().items():
            lines.append(f"- {m}: {n} x {reason}")
    lines += ["",
              "Why the plan says unstable where ideal tracking walks (false unstable), by gait:", ""]
    c = confusion(rows, "plan", "ideal")
    if c["false_unstable"]:
        p = rows[rows.judge == "plan"].set_index(KEY)
        i = rows[rows.judge == "ideal"].set_index(KEY)
        both = p.index.intersection(i.index)
        fu = [k for k in both if not p.loc[k, "stable"] and i.loc[k, "stable"]]
        lines += ["| Tc (s) | Ds (m) | double support | feet | xed (m) | xsd (m) | planned margin (mm) | ideal windowed margin (mm) |",
                  "|---|---|---|---|---|---|---|---|"]
        lines += [f"| {k[0]:g} | {k[1]:g} | {k[2]:g} | {k[3]} | {k[4]:g} | {k[5]:g} | {p.loc[k, 'margin_m'] * 1000:.2f} | "
                  f"{i.loc[k, 'margin_m'] * 1000:.2f} |" for k in fu]
    else:
        lines += ["None in this matrix."]
    lines += ["", "## The margin rule", ""] + margin_rule_table(rows, models)
    lines += ["", "## Walks on an edge", ""] + edge_table(rows, models)
    lines += ["", "## Where the fast path and the co-simulation disagree", "",
              "Each disagreement's margins (the walk's windowed margin, mm; a status other than `stable` or "
              "`unstable_real` has none worth reading). A margin within micrometres of zero is a walk that "
              "rocks from one rest of its soles to the next, its ZMP at the edge it turns over "
              "([the judges](../judges.md#where-the-robot-rests-when-the-chain-is-out-of-shape)).", ""]
    lines += disagreement_table(rows, models)
    summary = refined_summary(rows, models)
    if summary:
        lines += ["", f"The full co-simulation at {REFINE:g} times its time step and communication step "
                  "(`--refine`): a refined step is an invariance the trusted judge must keep, and where its "
                  "verdict moves, the disagreement lies within the judge's own resolution.", ""] + summary
    if any(screen.endswith("_chain") for screen, _ in screen_pairs(rows, models)):
        lines += ["", "## Where the chain and the co-simulation disagree", "",
                  "The fast path's chain (`filter.real_trajectory: chain`, flat feet only): the six actuators on one "
                  "chain, the whole robot free in the plane, linearised about its own state, each foot's heel and toe on "
                  "the floor while the floor pushes them ([the judges](../judges.md#the-chain)). Its disagreements "
                  "with the full co-simulation, as above:", ""]
        lines += disagreement_table(rows, models, "chain")
    lines += ["", "## The fast path and the co-simulation, candidate by candidate", "",
              "Each planned-stable candidate's verdicts, fast / plant per actuator model (`stable`, or the status).", ""]
    lines += candidate_table(rows, models)
    return "\n".join(lines) + "\n"



STRICTER = (1e-3, 2e-3, 5e-3)  # m: the margin rules the page also counts the rows by


def stricter(rows: pd.DataFrame, min_margin: float) -> pd.DataFrame:
    """The rows judged with a stricter margin rule: stable only with a margin of at least
    ``min_margin``.  Exact for any rule at least the verdict's MIN_MARGIN (a row stable by the
    verdict passed every other check; one unstable stays unstable), and the plan's stricter
    rule drops the candidates it no longer passes on to the actuators."""
    out = rows.copy()
    out["stable"] = out["stable"].astype(bool) & (out["margin_m"].fillna(-np.inf) >= min_margin)
    plan = out[out.judge == "plan"].set_index(KEY)["stable"]
    passed = {k for k, v in plan.items() if v}
    actuator = ~out.judge.isin(["plan", "ideal"])
    keep = ~actuator | pd.Series([tuple(r) in passed for r in out[KEY].itertuples(index=False)], index=out.index)
    return out[keep]


def margin_rule_table(rows: pd.DataFrame, models) -> list[str]:
    """Agreement and false stables under the verdict's margin rule and stricter ones."""
    from cosim.model.verdict import MIN_MARGIN

    pairs = screen_pairs(rows, models)
    out = [f"Every judge calls a margin stable from `MIN_MARGIN` = {MIN_MARGIN * 1000:g} mm on "
           "([the judges](../judges.md#a-zmp-on-an-edge)): a ZMP nearer the edge is a foot turning about it. "
           "The same rows counted under stricter rules (exact: a stricter rule only turns stable rows unstable, "
           "and the plan passes fewer candidates on); agree / false stable, of the candidates judged:", "",
           "| margin rule (mm) | " + " | ".join(f"{a} against {b}" for a, b in pairs) + " |",
           "|" + "---|" * (len(pairs) + 1)]
    for rule in (MIN_MARGIN, *STRICTER):
        judged = stricter(rows, rule)
        cells = []
        for a, b in pairs:
            c = confusion(judged, a, b)
            cells.append(f"{c['agree']:.0%} / {c['false_stable']} of {c['n']}")
        out.append(f"| {rule * 1000:g}{' (the verdict)' if rule == MIN_MARGIN else ''} | " + " | ".join(cells) + " |")
    return out


def edge_table(rows: pd.DataFrame, models) -> list[str]:
    """The margins each judge gives the walks both put on an edge: the candidates whose fast and
    plant margins are both within MIN_MARGIN of zero (either side), per model, with the range of each."""
    from cosim.model.verdict import MIN_MARGIN

    out = [f"The candidates whose windowed margins, in the fast path and in the plant, both lie within `MIN_MARGIN` "
           f"({MIN_MARGIN * 1000:g} mm) of zero, either side: walks resting on an edge of a sole, which the verdict "
           "calls unstable in both judges. Per model, how many, and the range of each judge's margin over them "
           "(mm): the sign each gives a ZMP on an edge, and how far from zero it puts it.", "",
           "| model | walks | fast path's margins | plant's margins |", "|---|---|---|---|"]

    def span(values):
        v = np.array([x for x in values if np.isfinite(x)]) * 1000
        return f"{v.min():+.3f} to {v.max():+.3f}" if len(v) else "n/a"

    for m in models:
        f = rows[rows.judge == f"{m}_fast"].set_index(KEY)["margin_m"]
        q = rows[rows.judge == f"{m}_plant"].set_index(KEY)["margin_m"]
        both = f.index.intersection(q.index)
        near = [k for k in both if abs(f.loc[k]) < MIN_MARGIN and abs(q.loc[k]) < MIN_MARGIN]
        out.append(f"| {m} | {len(near)} | {span(f.loc[near])} | {span(q.loc[near])} |")
    return out


def disagreement_table(rows: pd.DataFrame, models, screen: str = "fast") -> list[str]:
    """The markdown table of the candidates on which a model's fast path (or its ``screen``) and
    its plant disagree, with the co-simulation at the refined step where ``--refine`` judged it."""
    out = [f"| Tc (s) | Ds (m) | double support | feet | xed (m) | xsd (m) | model | {screen} | {screen} margin (mm) | "
           "plant | plant margin (mm) | plant at half step | its margin (mm) |", "|" + "---|" * 13]
    judges = (screen, "plant", "refined")
    by = {(m, j): rows[rows.judge == f"{m}_{j}"].set_index(KEY) for m in models for j in judges}
    for m, k in disagreements(rows, models, screen):
        cells = []
        for j in judges:
            if k not in by[m, j].index:
                cells += ["not run", "n/a"]
                continue
            r = by[m, j].loc[k]
            margin = r["margin_m"]
            cells += [str(r["status"]), f"{margin * 1000:.3f}" if np.isfinite(margin) else "n/a"]
        out.append(f"| {k[0]:g} | {k[1]:g} | {k[2]:g} | {k[3]} | {k[4]:g} | {k[5]:g} | {m} | " + " | ".join(cells) + " |")
    return out if len(out) > 2 else ["None in this matrix."]


def refined_summary(rows: pd.DataFrame, models) -> list[str]:
    """How the co-simulation at the refined step judges the disagreements, per model."""
    out = []
    for m in models:
        pairs = disagreements(rows, [m])
        fine = rows[rows.judge == f"{m}_refined"].set_index(KEY)
        plant = rows[rows.judge == f"{m}_plant"].set_index(KEY)
        run = [k for _, k in pairs if k in fine.index]
        if not run:
            continue
        moved = sum(bool(fine.loc[k, "stable"]) != bool(plant.loc[k, "stable"]) for k in run)
        out.append(f"- {m}: {len(run)} of its {len(pairs)} disagreements judged at half the step; the co-simulation's "
                   f"verdict moves to the fast path's on {moved}")
    return out


def candidate_table(rows: pd.DataFrame, models) -> list[str]:
    """The markdown table of every candidate the fast path judged: its gait, (xed, xsd) and, per
    model, the fast path's and the plant's status."""
    by = {j: rows[rows.judge == j].set_index(KEY)["status"] for j in rows.judge.unique()}
    keys = sorted(set().union(*(set(by[f"{m}_fast"].index) for m in models if f"{m}_fast" in by)))
    head = "| Tc (s) | Ds (m) | double support | feet | xed (m) | xsd (m) | " + " | ".join(models) + " |"
    out = [head, "|" + "---|" * (6 + len(models))]
    for k in keys:
        cells = [f"{by[f'{m}_fast'].get(k, 'n/a')} / {by[f'{m}_plant'].get(k, 'n/a')}" if f"{m}_plant" in by else "n/a"
                 for m in models]
        out.append(f"| {k[0]:g} | {k[1]:g} | {k[2]:g} | {k[3]} | {k[4]:g} | {k[5]:g} | " + " | ".join(cells) + " |")
    return out


def _rewrite(journal: Path, rows: list[dict]) -> None:
    """The journal rewritten whole, to a temporary file first (a run stopped half-way leaves the old one)."""
    tmp = journal.with_suffix(".tmp")
    tmp.write_text("".join(json.dumps(r) + "\n" for r in rows))
    tmp.replace(journal)


def _rejudge_margin(done: list[dict], journal: Path, commit: str) -> list[dict]:
    """Every journaled row's margin judged by the verdict's margin rule of ``commit``: a row stays
    stable only if its margin holds (``margin_holds``), and a candidate whose plan no longer holds
    loses its actuator rows (the filter would not pass it on).  Exact when the rule is at least as
    strict as the one the rows were judged by (every earlier rule was a positive margin): a row
    stable then passed every other check, and an unstable one stays unstable.  Each row keeps its
    commit and records the rule's (``margin_rule``).  The rule is ``stricter`` at MIN_MARGIN, the
    same re-judging the page's margin-rule table does."""
    from cosim.filter.candidate import REAL_ZMP
    from cosim.model.verdict import MIN_MARGIN, WINDOWED, margin_reason

    # what each judge's margin is of, as its reason names it: the walk's one verdict's for the plant
    # and ideal tracking, the fast path's for the fast path
    what = {"plant": WINDOWED, "ideal": WINDOWED, "fast": REAL_ZMP, "refined": WINDOWED}
    judged = stricter(pd.DataFrame(done), MIN_MARGIN)["stable"]
    out = []
    for i, stable in judged.items():
        r = dict(done[i], stable=bool(stable), margin_rule=commit)
        if r["judge"] == "plan" and r["status"] != "unreachable":
            r["status"] = "stable" if stable else "unstable_pattern"
        elif not stable and r["status"] == "stable":  # the rule turns a walk unstable: its verdict's status and reason
            r["status"] = "unstable_real"
            r["reason"] = margin_reason(what[r["judge"].split("_")[-1]], r["margin_m"])
        out.append(r)
    _rewrite(journal, out)
    return out


def _rejudge_judge(done: list[dict], journal: Path, args, commit: str, mode: str = "fast",
                  models: list[str] | None = None) -> list[dict]:
    """The ``mode`` rows ("fast", or "plant" for the co-simulation) of ``models`` (default: the
    page's) of every journaled planned-stable candidate, judged again; the journal rewritten whole
    (``_rewrite``).  A model's co-simulation judged again drops its rows at the refined step, which
    were of the co-simulation before (``--refine`` judges them again)."""
    models = models or args.models
    stable = [r for r in done if r["judge"] == "plan" and r["stable"]]
    print(f"judging {len(stable)} planned-stable candidates again by the {mode} judge of {', '.join(models)}",
          flush=True)
    fresh = []
    start = time.perf_counter()
    with ProcessPoolExecutor(max_workers=args.workers) as pool:
        futures = [pool.submit(judge_actuators, (r["tc_s"], r["ds_m"], r["dsf"], r["feet"]), r["xed_m"], r["xsd_m"],
                               args.cycles, models, (mode,)) for r in stable]
        for k, future in enumerate(as_completed(futures), 1):
            fresh += [dict(r, commit=commit) for r in future.result()]
            if k % 10 == 0 or k == len(futures):
                print(f"  {k}/{len(futures)} in {time.perf_counter() - start:.0f} s", flush=True)
    again = {(tuple(r[f] for f in KEY), r["judge"]) for r in fresh}
    stale = {f"{m}_refined" for m in models} if mode == "plant" else set()
    kept = [r for r in done if (tuple(r[f] for f in KEY), r["judge"]) not in again and r["judge"] not in stale]
    rows = kept + fresh
    _rewrite(journal, rows)
    return rows


def _refine(done: list[dict], journal: Path, args, commit: str) -> list[dict]:
    """The refined co-simulation (``judge_refined``) of every disagreement not yet judged so, and
    of every candidate the fast path judged for the models of ``--refine-all``; its rows appended
    to the journal as they finish."""
    rows = pd.DataFrame(done)
    have = {(r["judge"], tuple(r[f] for f in KEY)) for r in done}
    wanted = disagreements(rows, args.models)
    for m in args.refine_all or []:
        wanted += [(m, k) for k in sorted(rows[rows.judge == f"{m}_plant"].set_index(KEY).index)]
    todo = sorted({(m, k) for m, k in wanted if (f"{m}_refined", k) not in have})
    print(f"judging {len(todo)} candidates again at {REFINE:g} times the co-simulation's step", flush=True)
    return _journal_as_they_finish([(judge_refined, (k[:4], k[4], k[5], args.cycles, m)) for m, k in todo],
                                   journal, done, commit, args.workers)


def _journal_as_they_finish(calls: list, journal: Path, done: list[dict], commit: str, workers: int) -> list[dict]:
    """``calls`` ((function, arguments), each function returning rows) run in a process pool; each
    row stamped with ``commit`` and appended to the journal and to ``done`` as its call finishes
    (a run stopped half-way keeps what it finished)."""
    start = time.perf_counter()
    with ProcessPoolExecutor(max_workers=workers) as pool, open(journal, "a") as f:
        futures = [pool.submit(function, *arguments) for function, arguments in calls]
        for k, future in enumerate(as_completed(futures), 1):
            for r in future.result():
                r["commit"] = commit
                f.write(json.dumps(r) + "\n")
                done.append(r)
            f.flush()
            if k % 10 == 0 or k == len(futures):
                print(f"  {k}/{len(futures)} in {time.perf_counter() - start:.0f} s", flush=True)
    return done


def main(argv=None) -> None:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--quick", action="store_true", help="one gait (flat, Tc 6 s, Ds 6 cm), for the tests")
    ap.add_argument("--tc", type=float, nargs="+", help="cycle times (s) instead of the matrix's")
    ap.add_argument("--resolution-steps", type=int, default=2, help="grid steps over [0, Ds/2] (2: a 3 x 3 grid)")
    ap.add_argument("--cycles", type=float, default=2, help="steps of each walk from rest")
    ap.add_argument("--models", nargs="+", default=list(MODELS), choices=list(MODELS))
    ap.add_argument("--workers", type=int, default=os.cpu_count() or 1)
    ap.add_argument("--out", type=Path, default=ROOT / "out" / "agreement")
    ap.add_argument("--page", type=Path, default=ROOT / "docs" / "results" / "agreement.md")
    ap.add_argument("--readme", type=Path, default=ROOT / "README.md",
                    help="the README whose block is rewritten (the full matrix only)")
    ap.add_argument("--page-only", action="store_true", help="write the page from what is journaled; judge nothing")
    ap.add_argument("--rejudge-margin", action="store_true",
                    help="judge every journaled row's margin again by the verdict's margin rule (margin_holds), "
                         "rewriting the journal; exact when the rule is at least as strict as the rows' own")
    ap.add_argument("--rejudge-fast", action="store_true",
                    help="judge the journaled planned-stable candidates again by the fast path alone (after a change "
                         "to it; the plan, ideal-tracking and co-simulation rows are kept, each with its commit)")
    ap.add_argument("--rejudge-chain", action="store_true",
                    help="judge the journaled planned-stable candidates on flat feet by the fast path's chain "
                         "(filter.real_trajectory: chain; the other rows kept, each with its commit)")
    ap.add_argument("--rejudge-plant", nargs="+", choices=list(MODELS), metavar="MODEL",
                    help="judge the journaled planned-stable candidates again by these models' full co-simulation "
                         "(after a change to it; their rows at the refined step are dropped)")
    ap.add_argument("--refine", action="store_true",
                    help="run the full co-simulation again at half its step on every disagreement of a fast path "
                         "with it (rows <model>_refined; resumable)")
    ap.add_argument("--refine-all", nargs="+", choices=list(MODELS), metavar="MODEL",
                    help="with --refine: on every candidate of these models, not only the disagreements (the page "
                         "then compares the fast path and the co-simulation with the co-simulation at half its step)")
    args = ap.parse_args(argv)
    matrix = dict(QUICK if args.quick else FULL)
    if args.tc:
        matrix["tc"] = args.tc
    args.out.mkdir(parents=True, exist_ok=True)
    journal = args.out / "rows.jsonl"
    done = [json.loads(line) for line in journal.read_text().splitlines()] if journal.exists() else []
    seen = {tuple(r[f] for f in KEY) for r in done}
    tasks = []
    for gait in itertools.product(matrix["tc"], matrix["ds"], matrix["dsf"], matrix["feet"]):
        grid = np.round(np.linspace(0.0, gait[1] / 2, args.resolution_steps + 1), 9)
        tasks += [(gait, float(a), float(b)) for a in grid for b in grid if (*gait, float(a), float(b)) not in seen]
    if args.page_only:
        tasks = []
    commit = _git_commit()  # the code that judges them (each row records it)
    if args.rejudge_margin:
        done = _rejudge_margin(done, journal, commit)
        tasks = []
    if args.rejudge_fast:
        done = _rejudge_judge(done, journal, args, commit)
        tasks = []
    if args.rejudge_chain:
        done = _rejudge_judge(done, journal, args, commit, "chain")
        tasks = []
    if args.rejudge_plant:
        done = _rejudge_judge(done, journal, args, commit, "plant", args.rejudge_plant)
        tasks = []
    if args.refine:
        done = _refine(done, journal, args, commit)
        tasks = []
    if not done and not tasks:  # nothing journaled and nothing to judge: no page of nothing, no empty journal
        sys.exit(f"agreement.py: no rows in {journal}: run it without --page-only first")
    print(f"{len(tasks)} candidates to judge ({len(seen)} journaled in {journal})", flush=True)
    done = _journal_as_they_finish([(judge, (g, a, b, args.cycles, args.models)) for g, a, b in tasks],
                                   journal, done, commit, args.workers)
    rows = pd.DataFrame(done)
    rows.to_csv(args.out / "agreement.csv", index=False)
    command = "python benchmarks/agreement.py" + (" --quick" if args.quick else "") + \
        (f" --tc {' '.join(f'{t:g}' for t in args.tc)}" if args.tc else "") + \
        (f" --resolution-steps {args.resolution_steps}" if args.resolution_steps != 2 else "") + \
        (f" --cycles {args.cycles:g}" if args.cycles != 2 else "") + \
        (" --rejudge-margin" if args.rejudge_margin else "") + (" --rejudge-fast" if args.rejudge_fast else "") + \
        (" --rejudge-chain" if args.rejudge_chain else "") + \
        (f" --rejudge-plant {' '.join(args.rejudge_plant)}" if args.rejudge_plant else "") + \
        (" --refine" if args.refine else "") + (f" --refine-all {' '.join(args.refine_all)}" if args.refine_all else "")
    text = page(rows, command, matrix, args.resolution_steps, args.cycles, args.models)
    args.page.parent.mkdir(parents=True, exist_ok=True)
    args.page.write_text(text)
    if matrix == FULL and args.readme.is_file():  # a smaller matrix is not the README's result
        written = replace_block(args.readme.read_text(), BEGIN, END, readme_block(rows, command, args.models))
        if written is not None:
            args.readme.write_text(written)
    print(text)


if __name__ == "__main__":
    main()
