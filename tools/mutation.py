"""Mutation testing of the modules the rest of the suite leans on (cosmic-ray; not run in CI).

Usage (``make mutation`` runs every target)::

    python tools/mutation.py                       # every target, every mutant
    python tools/mutation.py metrics hybrid        # some targets
    python tools/mutation.py ilc --sample 0.25     # a seeded random quarter of the mutants
    python tools/mutation.py --list                # the targets and their test commands
    python tools/mutation.py --report metrics      # the last run's table and survivors again
    python tools/mutation.py --survivors results   # only the last run's survivors (new tests)

cosmic-ray mutates the module file in place (one mutant at a time: an operator swapped, a
number changed, a condition negated ...) and runs the target's fast tests; a mutant is killed
when they fail. The editable install imports the worktree's files, so the ``package-dir``
remapping of ``envs/`` and ``baselines/`` needs nothing special. The file is restored after
every mutant; this script also checks it is unchanged at the end and restores it if not.

:data:`TARGETS` is the one place that names the modules, the functions within them (when only
part of a module is the target) and their tests: update it when a module moves. The session
databases and reports are written under ``.mutation/<target>/``. The score is
killed / (killed + survived); :data:`EQUIVALENT` lists the surviving mutants that were read
and found equivalent (no test can tell them from the original), which the score leaves out.
"""

from __future__ import annotations

import argparse
import ast
import random
import shlex
import subprocess
import sys
from collections.abc import Sequence
from dataclasses import dataclass
from pathlib import Path

ROOT = Path(__file__).resolve().parent.parent
WORK = ROOT / ".mutation"


@dataclass(frozen=True)
class Target:
    """One module (or some functions of it) and the fast tests that must kill its mutants.

    name: short name on the command line. module: path from the repository root.
    tests: pytest arguments (test files, ``-k`` expressions). functions: mutate only inside
    these top-level functions or ``Class.method`` names (empty: the whole module).
    timeout: seconds for one test run before the mutant counts as killed by a hang.
    """

    name: str
    module: str
    tests: tuple[str, ...]
    functions: tuple[str, ...] = ()
    timeout: float = 120.0


TARGETS: tuple[Target, ...] = (
    Target("constraint", "ortho_gym/constraint.py", ("tests/core/test_constraint.py",)),
    Target("metrics", "envs/metrics.py", ("tests/envs/test_metrics.py",)),
    Target(
        "resume",
        "ortho_gym/evaluation/jobs.py",
        ("tests/evaluation/test_resume.py",),
        functions=("plan_jobs",),
    ),
    Target(
        "run",
        "ortho_gym/evaluation/run.py",
        ("tests/evaluation/test_resume.py",),
        functions=("_run_locked",),
    ),
    Target(
        "results",
        "ortho_gym/evaluation/results.py",
        ("tests/evaluation/test_resume.py", "tests/cli/test_results.py"),
        functions=("read_episodes", "row_key", "parse_row"),
    ),
    Target(
        "hybrid",
        "baselines/hybrid.py",
        (
            "tests/baselines/test_hybrid.py",
            "tests/envs/test_paper_claims.py",
            "-k",
            "test_hybrid or PlanarCircle",
        ),
    ),
    Target(
        "ilc",
        "baselines/ilc.py",
        ("tests/baselines/test_ilc.py", "-k", "not polish_sphere and not acceptance"),
    ),
)

#: Surviving mutants read and found equivalent: (target, operator, source line) → why.
_MISSING_RANGE = "for i in range(max(set(range(n)) - finished) + 1)"
_TEXT_CELL = 'row[column] = cell if (cell or column != "failure") else None'
_NUMBER_CELL = 'row[column] = float(cell) if cell != "" else math.nan'

EQUIVALENT: dict[tuple[str, str, str], str] = {
    ("resume", "core/ReplaceBinaryOperator_Sub_BitXor", _MISSING_RANGE): (
        "finished is built as a subset of range(n): the symmetric difference is the difference"
    ),
    ("resume", "core/ReplaceComparisonOperator_Eq_GtE", "if len(finished) == n:"): (
        "finished ⊆ range(n), so len(finished) ≤ n and >= n holds exactly when == n does"
    ),
    (
        "hybrid",
        "core/NumberReplacer",
        "return 2.0 * min(self.damping, self.gamma) if self.damping > 0 else 0.0",
    ): (
        "damping > -1 instead of > 0 (the surviving form): damping ≥ 0 is validated, and at "
        "damping = 0 both branches give 0"
    ),
    ("results", "core/ReplaceComparisonOperator_NotEq_Lt", _TEXT_CELL): (
        "of the text columns only 'failure' is not < 'failure' ('controller', 'env_id' are): "
        "the same truth values as != on every text column"
    ),
    ("results", "core/ReplaceComparisonOperator_NotEq_Gt", _TEXT_CELL): (
        "differs from != only for an empty env_id or controller (None instead of ''), and "
        "parse_row drops such a row either way"
    ),
    ("results", "core/ReplaceComparisonOperator_NotEq_IsNot", _TEXT_CELL): (
        "column comes from the CSV_COLUMNS literals, interned: identity is equality here"
    ),
    ("results", "core/ReplaceComparisonOperator_NotEq_Gt", _NUMBER_CELL): (
        "every non-empty string is > '': the same truth values as != ''"
    ),
    ("results", "core/ReplaceComparisonOperator_NotEq_IsNot", _NUMBER_CELL): (
        "the empty string is a singleton in CPython: identity is equality with ''"
    ),
}


# ---------------------------------------------------------------------------- helpers
def target_named(name: str) -> Target:
    for target in TARGETS:
        if target.name == name:
            return target
    raise SystemExit(f"unknown target {name!r}; targets: {', '.join(t.name for t in TARGETS)}")


def test_command(target: Target) -> str:
    args = ["-m", "pytest", "-x", "-q", "-p", "no:cacheprovider", *target.tests]
    return " ".join(shlex.quote(a) for a in [sys.executable, *args])


def function_lines(path: Path, names: Sequence[str]) -> list[tuple[int, int]]:
    """(first, last) line of each named top-level function or ``Class.method`` of ``path``."""
    tree = ast.parse(path.read_text(encoding="utf-8"))
    found: dict[str, tuple[int, int]] = {}
    for node in tree.body:
        if isinstance(node, ast.FunctionDef | ast.AsyncFunctionDef):
            found[node.name] = (node.lineno, node.end_lineno or node.lineno)
        elif isinstance(node, ast.ClassDef):
            for item in node.body:
                if isinstance(item, ast.FunctionDef | ast.AsyncFunctionDef):
                    end = item.end_lineno or item.lineno
                    found[f"{node.name}.{item.name}"] = (item.lineno, end)
    missing = [n for n in names if n not in found]
    if missing:
        raise SystemExit(f"{path}: no function {missing}; update TARGETS in {__file__}")
    return [found[n] for n in names]


def annotation_spans(path: Path) -> list[tuple[tuple[int, int], tuple[int, int]]]:
    """(start, end) (line, column) of every type annotation of ``path``.

    With ``from __future__ import annotations`` they are never evaluated, so a mutant inside
    one is equivalent by construction; these are skipped before running.
    """
    tree = ast.parse(path.read_text(encoding="utf-8"))
    nodes: list[ast.expr] = []
    for node in ast.walk(tree):
        if isinstance(node, ast.arg | ast.AnnAssign) and node.annotation is not None:
            nodes.append(node.annotation)
        elif isinstance(node, ast.FunctionDef | ast.AsyncFunctionDef) and node.returns is not None:
            nodes.append(node.returns)
    return [
        ((n.lineno, n.col_offset), (n.end_lineno or n.lineno, n.end_col_offset or 0)) for n in nodes
    ]


def write_config(target: Target, directory: Path) -> Path:
    config = directory / "config.toml"
    module = (ROOT / target.module).as_posix()
    config.write_text(
        "[cosmic-ray]\n"
        f'module-path = "{module}"\n'
        f"timeout = {target.timeout}\n"
        "excluded-modules = []\n"
        f"test-command = {test_command(target)!r}\n"
        "\n[cosmic-ray.distributor]\n"
        'name = "local"\n',
        encoding="utf-8",
    )
    return config


def cosmic_ray(*args: str) -> None:
    executable = Path(sys.executable).with_name("cosmic-ray")
    subprocess.run([str(executable), *args], cwd=ROOT, check=True)


def select(target: Target, session: Path, sample: float, seed: int) -> tuple[int, int]:
    """Skip the mutants outside the target's functions or in annotations and, with ``sample``
    < 1, a random share of the rest. Returns (mutants in the target, mutants to run)."""
    from cosmic_ray.work_db import use_db
    from cosmic_ray.work_item import WorkerOutcome, WorkResult

    path = ROOT / target.module
    ranges = function_lines(path, target.functions) if target.functions else []
    annotations = annotation_spans(path)
    rng = random.Random(seed)
    inside = kept = 0
    with use_db(str(session)) as db:
        for item in sorted(db.pending_work_items, key=lambda w: w.job_id):
            start = tuple(item.mutations[0].start_pos)
            line = start[0]
            if ranges and not any(lo <= line <= hi for lo, hi in ranges):
                reason = "outside the target's functions"
            elif any(lo <= start < hi for lo, hi in annotations):
                reason = "in a type annotation"
            else:
                inside += 1
                if rng.random() < sample:
                    kept += 1
                    continue
                reason = "not in the sample"
            db.set_result(
                item.job_id, WorkResult(output=reason, worker_outcome=WorkerOutcome.SKIPPED)
            )
    return inside, kept


@dataclass(frozen=True)
class Survivor:
    operator: str
    line: int
    source: str
    diff: str


def summarize(target: Target, session: Path) -> tuple[dict[str, int], list[Survivor]]:
    """Counts of killed / survived / equivalent / incompetent / skipped and the survivors."""
    from cosmic_ray.work_db import WorkDB, use_db
    from cosmic_ray.work_item import TestOutcome, WorkerOutcome

    lines = (ROOT / target.module).read_text(encoding="utf-8").splitlines()
    annotations = annotation_spans(ROOT / target.module)
    counts = dict.fromkeys(("killed", "survived", "equivalent", "incompetent", "skipped"), 0)
    survivors: list[Survivor] = []
    with use_db(str(session), WorkDB.Mode.open) as db:
        for item, result in db.completed_work_items:
            if result.worker_outcome == WorkerOutcome.SKIPPED:
                counts["skipped"] += 1
                continue
            if result.test_outcome == TestOutcome.INCOMPETENT:
                counts["incompetent"] += 1
                continue
            if result.test_outcome == TestOutcome.KILLED:
                counts["killed"] += 1
                continue
            mutation = item.mutations[0]
            line = mutation.start_pos[0]
            source = lines[line - 1].strip() if line <= len(lines) else ""
            in_annotation = any(lo <= tuple(mutation.start_pos) < hi for lo, hi in annotations)
            if in_annotation or (target.name, mutation.operator_name, source) in EQUIVALENT:
                counts["equivalent"] += 1
                continue
            counts["survived"] += 1
            survivors.append(Survivor(mutation.operator_name, line, source, result.diff or ""))
    return counts, survivors


def score(counts: dict[str, int]) -> float:
    judged = counts["killed"] + counts["survived"]
    return 100.0 * counts["killed"] / judged if judged else float("nan")


def report(target: Target, session: Path) -> str:
    counts, survivors = summarize(target, session)
    text = [
        f"{target.name} ({target.module}): score {score(counts):.1f}% — "
        + ", ".join(f"{k} {v}" for k, v in counts.items())
    ]
    for s in survivors:
        text.append(f"  survived: line {s.line} [{s.operator}] {s.source}")
        text += [f"      {d}" for d in s.diff.splitlines() if d.startswith(("+", "-"))][2:]
    return "\n".join(text)


def reopen_survivors(target: Target, session: Path) -> int:
    """Make the last run's surviving mutants pending again (after new tests); their number."""
    from cosmic_ray.work_db import WorkDB, WorkResultStorage, use_db
    from cosmic_ray.work_item import TestOutcome

    with use_db(str(session), WorkDB.Mode.open) as db:
        ids = [
            item.job_id
            for item, result in db.completed_work_items
            if result.test_outcome == TestOutcome.SURVIVED
        ]
        with db._session_maker.begin() as transaction:  # no public API removes a result
            transaction.query(WorkResultStorage).filter(WorkResultStorage.job_id.in_(ids)).delete()
    return len(ids)


def run(target: Target, sample: float, seed: int, survivors_only: bool = False) -> str:
    directory = WORK / target.name
    directory.mkdir(parents=True, exist_ok=True)
    session = directory / "session.sqlite"
    if survivors_only and not session.exists():
        raise SystemExit(f"{target.name}: no session yet; run it first")
    if not survivors_only:
        session.unlink(missing_ok=True)
    config = write_config(target, directory)
    module = ROOT / target.module
    original = module.read_bytes()
    try:
        baseline = subprocess.run(shlex.split(test_command(target)), cwd=ROOT, check=False)
        if baseline.returncode != 0:
            raise SystemExit(f"{target.name}: the tests fail on the unmutated code")
        if survivors_only:
            print(f"{target.name}: running the {reopen_survivors(target, session)} survivors")
        else:
            cosmic_ray("init", str(config), str(session))
            inside, kept = select(target, session, sample, seed)
            print(f"{target.name}: {inside} mutants in the target, running {kept}", flush=True)
        cosmic_ray("exec", str(config), str(session))
    finally:
        if module.read_bytes() != original:
            module.write_bytes(original)
            print(f"warning: {module} was left mutated; restored", file=sys.stderr)
    text = report(target, session)
    (directory / "report.txt").write_text(text + "\n", encoding="utf-8")
    return text


def main(argv: Sequence[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("targets", nargs="*", help="target names (default: all)")
    parser.add_argument("--sample", type=float, default=1.0, help="share of mutants to run")
    parser.add_argument("--seed", type=int, default=0, help="seed of the sample")
    parser.add_argument("--list", action="store_true", help="print the targets and exit")
    parser.add_argument("--report", action="store_true", help="print the last run's report")
    parser.add_argument(
        "--survivors", action="store_true", help="run the last run's surviving mutants again"
    )
    args = parser.parse_args(argv)
    if not 0.0 < args.sample <= 1.0:
        parser.error(f"--sample must be in (0, 1], got {args.sample}")
    targets = [target_named(n) for n in args.targets] or list(TARGETS)
    if args.list:
        for t in targets:
            where = f" ({', '.join(t.functions)})" if t.functions else ""
            print(f"{t.name}: {t.module}{where}\n    {test_command(t)}")
        return 0
    texts = []
    for target in targets:
        session = WORK / target.name / "session.sqlite"
        if args.report:
            if not session.exists():
                raise SystemExit(f"{target.name}: no session yet; run it first")
            texts.append(report(target, session))
        else:
            texts.append(run(target, args.sample, args.seed, args.survivors))
    print("\n\n".join(texts))
    return 0


if __name__ == "__main__":
    sys.exit(main())
