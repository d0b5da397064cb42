"""Each of these is written once in the product; a second copy is a defect to fold into the one."""

from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[1]
PACKAGES = ("agents", "envs", "perception", "sampler", "brickpile", "experiments")
ONE_PLACE = {
    "read_bytes()).hexdigest()": "brickpile/plugins.py",  # file_digest
    ".digest()[:4]": "experiments/protocol.py",  # name_seed
    'proportion_ci(method="wilson")': "experiments/analysis/statistics.py",  # wilson_interval
    "class PluginRegistry": "brickpile/plugins.py",
    "after.append((env.snapshot()": "experiments/train/grasp_data.py",  # try_each
}


def _holders(needle: str) -> list[str]:
    return sorted(
        p.relative_to(ROOT).as_posix()
        for package in PACKAGES
        for p in (ROOT / package).rglob("*.py")
        if needle in p.read_text()
    )


@pytest.mark.parametrize(("needle", "home"), sorted(ONE_PLACE.items()))
def test_written_once(needle, home):
    assert _holders(needle) == [home]
