"""The partial-failure and sensitivity study (issue 12 item 4): a suite per fault condition.

``dexgrip suite FILE --faults FAULTS.yaml`` runs every condition of a faults file
(:mod:`dexgrip_ros.faults`) over the suite with the phase controller, through the node
graph (one graph per condition: the faults are node parameters, a stale memory is a
pre-seeded database) or, with ``--in-process``, through
:func:`~dexgrip_ros.control.closedloop.run_lift` (the same faults applied the same way;
one process per condition, ``--jobs`` in parallel via ``datasets.run_trials``).

Both run a condition's objects in suite order on one memory (as the graph's
memory_node): before each lift the prior is what memory holds for the percept's
material and the last object (:func:`prior_from_store`, what controller_node asks
memory_node), after it the lift's record is folded in (:func:`remember`). Seeds: the
suite's ``--seed`` + the object's index, as ``dexgrip suite``.

Per condition: success (released, not dropped), drops, not lifted, the median hold
safety margin (truth: GF / GF_min - 1), peak grip, slip events; :func:`study_table`
prints them; :func:`plot_study` draws success and margin per condition.
"""

from __future__ import annotations

import json
import sys
from collections.abc import Mapping, Sequence
from pathlib import Path
from typing import Any

import numpy as np

from dexgrip_ros.control.suite import ROW_KEYS
from dexgrip_ros.errors import UserError


# -- memory, as controller_node uses memory_node ----------------------------------------
def prior_from_store(store, percept):
    """The MemoryPrior controller_node builds from memory_node's two lookups."""
    from dexgrip_ros.control.api import MemoryPrior

    rec = store.lookup(percept.material) if percept.material != "unknown" else None
    return MemoryPrior.from_memory(rec, store.last_object())


def remember(store, report) -> None:
    """Fold a lift's report into memory, as controller_node does after a lift."""
    from dexgrip_ros.control.api import ABORTED

    if report.outcome == ABORTED:
        return
    for build, put in ((report.material_record, store.update),
                       (report.last_object_record, store.set_last_object)):
        try:
            rec = build()
            if rec is not None:
                put(rec)
        except (KeyError, TypeError, ValueError, UserError):
            pass


# -- one row per lift ------------------------------------------------------------------
def row_of(condition: str, obj_name: str, score: Mapping[str, Any], outcome: str,
           reason: str) -> dict[str, Any]:
    return {"condition": condition, "controller": "phase", "object": obj_name,
            **{k: score.get(k) for k in ROW_KEYS}, "outcome": outcome, "reason": reason}


def _run_condition(job) -> tuple[int, list[dict[str, Any]]]:
    """One condition over the suite, in this process (a run_trials worker): insuite's loop."""
    k, cond, suite_path, limit, goal_kw, seed = job
    from dexgrip_ros.control.api import LiftGoal
    from dexgrip_ros.control.insuite import run_suite

    goal = LiftGoal(**goal_kw).validate()
    out = run_suite(suite_path, ["phase"], goal, seed=seed, limit=limit, verbose=False,
                    faults=cond)
    rows = [{"condition": cond.name, **r} for r in out["results"]]
    s = summarise_conditions(rows)[cond.name]
    print(f"fault condition {cond.name}: {s['success']}/{len(rows)} released without a drop, "
          f"{s['drops']} dropped, "
          f"{sum(r['wall_s'] for r in rows):.0f} s | {json.dumps(s)}", file=sys.stderr,
          flush=True)
    return k, rows


def run_in_process(conditions: Sequence, suite_path: str | Path, *, limit: int | None = None,
                   goal_kw: Mapping[str, Any] | None = None, seed: int = 0,
                   jobs: int = 1) -> list[dict[str, Any]]:
    """Every condition over the suite in process (``jobs`` conditions in parallel)."""
    from dexgrip_ros.estimation.datasets import run_trials

    goal_kw = dict(goal_kw or {})
    work = [(k, c, str(suite_path), limit, goal_kw, seed) for k, c in enumerate(conditions)]
    jobs = max(1, min(int(jobs), len(work)))
    parts = run_trials(_run_condition, work, jobs, "fault conditions")
    return [r for part in parts for r in part]


# -- summary ------------------------------------------------------------------------------
def summarise_conditions(rows: Sequence[Mapping[str, Any]]) -> dict[str, dict[str, Any]]:
    """Per condition (in order of appearance): success, drops, median margin, ..."""
    from dexgrip_ros.control.suite import group_rows, lift_summary, succeeded

    return {c: {**lift_summary(rs),
                "failed": [r["object"] for r in rs if not succeeded(r)],
                "dropped": [r["object"] for r in rs if r.get("dropped")]}
            for c, rs in group_rows(rows, "condition").items()}


def study_table(summary: Mapping[str, Mapping[str, Any]], descriptions: Mapping[str, str]
                | None = None) -> str:
    """The per-condition summary as a plain-text table."""
    def f(x, fmt):
        return "-" if x is None else format(x, fmt)

    w = max([9] + [len(n) for n in summary])
    lines = [f"{'condition':<{w}} {'success':>9} {'rate':>6} {'drops':>5} {'margin':>7} "
             f"{'peak GF':>8} {'slips':>5}  failed"]
    for name, s in summary.items():
        rate = s["success"] / s["lifts"] if s["lifts"] else 0.0
        lines.append(f"{name:<{w}} {s['success']:>4}/{s['lifts']:<4} {rate:>6.1%} "
                     f"{s['drops']:>5} {f(s['median_hold_safety_margin'], '.2f'):>7} "
                     f"{f(s['median_peak_grip_force_n'], '.1f'):>6} N {s['slip_events']:>5}  "
                     + (", ".join(s["failed"]) or "-"))
    return "\n".join(lines)


def sensitivity(summary: Mapping[str, Mapping[str, Any]], baseline: str = "baseline"
                ) -> list[dict[str, Any]]:
    """The swept constants ranked by effect: lost successes, drops, margin change.

    Conditions named ``<constant> x<factor>`` (faults.sweep_conditions); the effect of a
    constant is its worst factor's (success lost, drops; a drop counts twice) then the
    largest change of the median hold margin (signed: the change of largest magnitude).
    """
    base = summary.get(baseline)
    if base is None:
        return []
    m0 = base["median_hold_safety_margin"]
    by: dict[str, list] = {}
    for name, s in summary.items():
        if " x" not in name:
            continue
        const, factor = name.rsplit(" x", 1)
        by.setdefault(const, []).append((factor, s))
    out = []
    for const, items in by.items():
        lost = max(base["success"] - s["success"] for _, s in items)
        drops = max(s["drops"] for _, s in items)
        dm = [s["median_hold_safety_margin"] - m0 for _, s in items
              if s["median_hold_safety_margin"] is not None and m0 is not None]
        out.append({"constant": const, "success_lost": lost, "drops": drops,
                    "margin_change": max(dm, key=abs) if dm else None,
                    "per_factor": {f: {"success": s["success"], "drops": s["drops"],
                                       "margin": s["median_hold_safety_margin"]}
                                   for f, s in items}})
    out.sort(key=lambda e: (-(e["success_lost"] + 2 * e["drops"]),
                            -abs(e["margin_change"] or 0.0)))
    return out


def plot_study(summary: Mapping[str, Mapping[str, Any]] | Sequence, path: str | Path,
               title: str = "") -> None:
    """Success rate (bars; red: a drop) and median hold margin (dots) per condition.

    ``summary``: one summary, or a list of ``(summary, title)`` panels side by side.
    """
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    panels = [(summary, title)] if isinstance(summary, Mapping) else list(summary)
    widths = [max(4.0, 0.42 * len(s) + 1.5) for s, _ in panels]
    fig, axes = plt.subplots(1, len(panels), figsize=(sum(widths), 4.6), squeeze=False,
                             gridspec_kw={"width_ratios": widths})
    for ax, (summ, ttl) in zip(axes[0], panels, strict=True):
        names = list(summ)
        rate = [s["success"] / s["lifts"] if s["lifts"] else 0 for s in summ.values()]
        drops = [s["drops"] for s in summ.values()]
        margin = [s["median_hold_safety_margin"] for s in summ.values()]
        x = np.arange(len(names))
        ax.bar(x, rate, color=["tab:red" if d else "tab:blue" for d in drops], alpha=0.75)
        ax.axhline(0.95, color="k", ls=":", lw=1)
        ax.set_ylim(0, 1.05)
        ax.set_ylabel("success (released, no drop)")
        ax.set_xticks(x)
        ax.set_xticklabels(names, rotation=60, ha="right", fontsize=8)
        for xi, d in zip(x, drops, strict=True):
            if d:
                ax.text(xi, 0.03, f"{d} drop{'s' if d > 1 else ''}", ha="center", va="bottom",
                        fontsize=7, color="w", rotation=90)
        ax2 = ax.twinx()
        ax2.plot(x, [m if m is not None else np.nan for m in margin], "o", color="tab:orange")
        ax2.set_ylabel("median hold safety margin", color="tab:orange")
        ax2.set_ylim(bottom=0)
        ax.set_title(ttl or "phase controller per condition (red: a drop)", fontsize=10)
    fig.tight_layout()
    fig.savefig(path, dpi=110)
    plt.close(fig)


def markdown_table(doc: Mapping[str, Any]) -> str:
    """A ``dexgrip suite --faults --json`` result as a Markdown table (docs/ROBUSTNESS.md)."""
    def f(x, fmt):
        return "-" if x is None else format(x, fmt)

    lines = ["| condition | what is broken | success | drops | not lifted | median hold margin "
             "| median peak grip (N) | failed (dropped in bold) |",
             "|---|---|---|---|---|---|---|---|"]
    desc = doc.get("conditions", {})
    for name, s in doc["summary"].items():
        failed = ", ".join(f"**{o}**" if o in s["dropped"] else o for o in s["failed"]) or "-"
        lines.append(f"| {name} | {desc.get(name, '')} | {s['success']}/{s['lifts']} "
                     f"({s['success'] / max(s['lifts'], 1):.0%}) | {s['drops']} | "
                     f"{s['not_lifted']} | {f(s['median_hold_safety_margin'], '.2f')} | "
                     f"{f(s['median_peak_grip_force_n'], '.1f')} | {failed} |")
    return "\n".join(lines)


def main(argv: list[str] | None = None) -> int:
    """Render saved ``dexgrip suite --faults --json`` results: tables and one figure."""
    import argparse
    import json

    ap = argparse.ArgumentParser(description=main.__doc__)
    ap.add_argument("results", nargs="+", type=Path, help="JSON files of dexgrip suite --faults")
    ap.add_argument("--plot", type=Path, default=None, help="a PNG with one panel per file")
    ap.add_argument("--titles", default="", help="comma-separated panel titles")
    a = ap.parse_args(argv)
    docs = []
    for p in a.results:
        try:
            docs.append(json.loads(p.read_text()))
        except (OSError, ValueError) as exc:
            raise SystemExit(f"{p}: {exc}") from None
    titles = [t for t in a.titles.split(",")] if a.titles else [""] * len(docs)
    for d in docs:
        print(markdown_table(d))
        if d.get("sensitivity"):
            print("\nmost sensitive:", ", ".join(
                f"{e['constant']} (-{e['success_lost']}, {e['drops']} drops, margin "
                f"{e['margin_change'] or 0:+.2f})" for e in d["sensitivity"]))
        print()
    if a.plot:
        plot_study([(d["summary"], t) for d, t in zip(docs, titles + [""] * len(docs),
                                                      strict=False)], a.plot)
    return 0


def check_conditions(conditions: Sequence) -> None:
    if not conditions:
        raise UserError("faults: no condition to run")


if __name__ == "__main__":
    raise SystemExit(main())
