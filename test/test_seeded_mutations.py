"""The seeded-mutation catalogue (benchmarks/seeded_mutations.py) stays in step with the code.

A mutation whose seeded line has been edited away makes the benchmark stop with an error
(or, matched twice, mutate the wrong place), and one that does not compile is "killed" by
any test: neither says anything about the tests it names. Four had drifted that way
before this check (two altitude-keeping ones, the verdict's broken-sphere one and the
side-edge speed one).
"""

from __future__ import annotations

import importlib.util
import sys
from pathlib import Path
from types import ModuleType

REPO = Path(__file__).resolve().parents[1]


def _catalogue() -> ModuleType:
    spec = importlib.util.spec_from_file_location(
        "seeded_mutations", REPO / "benchmarks" / "seeded_mutations.py"
    )
    assert spec is not None and spec.loader is not None
    module = importlib.util.module_from_spec(spec)
    sys.modules[spec.name] = module  # (its dataclasses look their module up there)
    spec.loader.exec_module(module)
    return module


def test_every_seeded_mutation_finds_its_line_once_and_compiles() -> None:
    mutations = _catalogue().MUTATIONS
    assert len({m.name for m in mutations}) == len(mutations)
    problems = []
    for m in mutations:
        source = (REPO / m.path).read_text(encoding="utf-8")
        if source.count(m.old) != 1 or m.old == m.new:
            problems.append(f"{m.name}: seeded text found {source.count(m.old)}×")
            continue
        try:
            compile(source.replace(m.old, m.new), m.path, "exec")
        except SyntaxError as error:
            problems.append(f"{m.name}: the mutant does not compile ({error.msg})")
        missing = [t for t in m.tests if not (REPO / t.split("::")[0]).is_file()]
        problems += [f"{m.name}: no {t}" for t in missing]
    assert not problems, "\n".join(problems)
