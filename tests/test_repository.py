"""Comments and docs stand on the repository: no citations of files outside it, no machine paths."""

import os
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
TEXT_SUFFIXES = {".py", ".md", ".toml", ".txt", ".cfg", ".yml", ".yaml", ".sh", ".json"}
TEXT_NAMES = {"Makefile", "run"}  # .ci/run
SKIP_DIRS = {"runs", "build", "__pycache__"}
# Built from pieces so that this file does not match itself.
FORBIDDEN = ("FACTS" + ".md", "/" + "work/", "/" + "home/", "/" + "root/")


def _text_files():
    for folder, dirs, files in os.walk(ROOT):
        here = Path(folder)
        dirs[:] = [
            d
            for d in dirs
            if d not in SKIP_DIRS
            and not d.endswith(".egg-info")
            and (not d.startswith(".") or (here == ROOT and d == ".ci"))
        ]
        for name in files:
            path = here / name
            if path.suffix in TEXT_SUFFIXES or name in TEXT_NAMES:
                yield path


def test_no_file_cites_a_file_outside_the_repository_or_a_machine_path():
    found = []
    for path in _text_files():
        text = path.read_text(errors="replace")
        for number, line in enumerate(text.splitlines(), 1):
            found += [f"{path.relative_to(ROOT)}:{number}: {s}" for s in FORBIDDEN if s in line]
    assert found == []


def test_the_walk_covers_the_code_and_the_ci_script():
    files = {p.relative_to(ROOT).as_posix() for p in _text_files()}
    assert {"Makefile", ".ci/run", "README.md", "envs/scene.py", "tools/setup_check.py"} <= files


def test_every_bench_is_listed_in_benchmarks_and_there_are_at_most_ten():
    benches = sorted(p.stem for p in (ROOT / "experiments" / "bench").glob("bench_*.py"))
    text = (ROOT / "BENCHMARKS.md").read_text()
    assert 1 <= len(benches) <= 10
    assert [b for b in benches if f"python -m experiments.bench.{b}" not in text] == []


BENCHMARKS_MAX_LINES = 400
"""The project's budget for BENCHMARKS.md: its history is in git, not in the file."""


def test_benchmarks_stays_within_its_line_budget():
    lines = (ROOT / "BENCHMARKS.md").read_text().splitlines()
    assert len(lines) <= BENCHMARKS_MAX_LINES, f"BENCHMARKS.md has {len(lines)} lines"


def test_the_file_tree_of_experiments_readme_names_every_module_and_config():
    text = (ROOT / "experiments" / "README.md").read_text()
    tree = text.split("```", 2)[1]
    files = [
        p
        for p in (ROOT / "experiments").rglob("*")
        if p.suffix in {".py", ".toml"} and p.name != "__init__.py" and "__pycache__" not in p.parts
    ]
    assert files
    assert sorted(p.name for p in files if p.name not in tree) == []
