"""Docs that cannot drift: what the code and the docs cite must be in the repository.

* every repository path cited (``docs/...``, ``tests/...``, ``src/vesph/...``, ``vesph/...py``,
  ``benchmarks/...``, ``studies/...``) in a tracked text file exists;
* nothing cites a file outside the repository (a restatement of the paper, "SPEC section N",
  ``../shared/``) or an absolute path of a machine: the paper is cited by author and year, its
  equations by their numbers, which docs/numerics.md writes out;
* every `module.name` of vesph that a doc names in backticks (`physics.momentum_pair`,
  `cpu.kick`, `vesph.vtu.read_vtu`) exists.
"""

import importlib
import re
import subprocess
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parent.parent
TEXT = (".py", ".md", ".toml", ".txt")

# Files whose references the refactor of issue 12 (the backends) rewrites; until then they may
# still name "SPEC section N". Remove an entry once its file is clean.
PENDING = {"docs/performance.md"}


def _tracked():
    try:
        out = subprocess.run(["git", "ls-files", "src", "tests", "docs", "benchmarks", "studies",
                              "README.md", "pyproject.toml"], cwd=ROOT, capture_output=True,
                             text=True, check=True).stdout.split()
    except (OSError, subprocess.CalledProcessError):
        pytest.skip("not a git checkout")
    return [f for f in out if f.endswith(TEXT) and (ROOT / f).is_file()]


def _lines(files):
    for f in files:
        for n, line in enumerate((ROOT / f).read_text(encoding="utf-8").splitlines(), 1):
            yield f, n, line


PATH = re.compile(r"(?<![\w/.$-])((?:docs|tests|benchmarks|studies|src/vesph)/[\w./-]*\w)")
PACKAGE_PATH = re.compile(r"(?<![\w/.-])(vesph/[\w/]+\.py)\b")


def test_cited_repository_files_exist():
    missing = []
    for f, n, line in _lines(_tracked()):
        for p in PATH.findall(line):
            if not (ROOT / p).exists():
                missing.append(f"{f}:{n}: {p}")
        for p in PACKAGE_PATH.findall(line):
            if not (ROOT / "src" / p).exists():
                missing.append(f"{f}:{n}: {p}")
    assert not missing, "cited but not in the repository:\n" + "\n".join(missing)


OUTSIDE = re.compile(r"\bSPEC\b|\.\./shared\b|/work/|/home/\w|/Users/\w")


def test_nothing_cites_outside_the_repository():
    me = Path(__file__).resolve().relative_to(ROOT).as_posix()
    found = [f"{f}:{n}: {line.strip()[:100]}" for f, n, line in _lines(_tracked())
             if f not in PENDING and f != me and OUTSIDE.search(line)]
    assert not found, ("references outside the repository (cite the paper's equation or section "
                       "numbers, or a file of the repository):\n" + "\n".join(found))


MODULES = ("physics|rows|params|scheme|backends|wall_setup|diagnostics|device|simulation|"
           "neighbours|case|runner|output|geometry|stability|checkpoint|study|plot|vtu|clumping|"
           "info|bench|validation")
NAME = re.compile(r"`(?:vesph\.)?((?:%s)(?:\.[A-Za-z_]\w*)+)" % MODULES)


def _resolves(dotted: str) -> bool:
    parts = dotted.split(".")
    try:
        obj = importlib.import_module("vesph." + parts[0])
    except ImportError:
        return False
    for p in parts[1:]:
        if hasattr(obj, p):
            obj = getattr(obj, p)
            continue
        try:
            obj = importlib.import_module(f"{obj.__name__}.{p}")
        except (ImportError, AttributeError):
            return False
    return True


def test_code_names_in_docs_exist():
    docs = [f for f in _tracked() if f.endswith(".md")]
    bad = [f"{f}:{n}: {m}" for f, n, line in _lines(docs) for m in NAME.findall(line)
           if not m.endswith((".toml", ".h5", ".py", ".json", ".csv")) and m != "physics.X"
           and not _resolves(m)]
    assert not bad, "docs name code that does not exist:\n" + "\n".join(bad)
