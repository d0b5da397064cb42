"""The sweep: config checks, a tiny real sweep, its resume, and the same sweep on a local Ray.

Tiny on purpose: 2 conditions x 1 scene x 2 agents, one move each, a small sampler.
"""

from __future__ import annotations

import json
import tomllib
from pathlib import Path

import numpy as np
import pandas as pd
import pytest

from experiments import store, sweep

CONFIG = """
agents = ["best-object", "best-composition"]
scenes = 1
seed = 5
max_moves = 1
sampler = "n_ess=20,n_start=10,n_particles=200,t_max=4096"

[[condition]]
name = "three"
env = { n_bricks = 3 }

[[condition]]
name = "four-clean"
env = { n_bricks = 4, depth_noise = false }
"""


def _stable(df: pd.DataFrame) -> pd.DataFrame:
    return df[[c for c in df.columns if not c.startswith("t_")]]


def _write(tmp_path: Path, text: str) -> Path:
    path = tmp_path / "sweep.toml"
    path.write_text(text)
    return path


@pytest.mark.parametrize(
    ("text", "message"),
    [
        (CONFIG + "\nbogus = 1\n", "unknown key(s) bogus"),
        (CONFIG.replace('name = "four-clean"', 'name = "three"'), "duplicate condition name"),
        (CONFIG.replace("env = { n_bricks = 3 }", "envs = {}"), "condition 1: unknown key(s) envs"),
        (CONFIG.replace('name = "three"', 'name = "a/b"'), "names the condition's folder"),
        (CONFIG.replace("scenes = 1", "scenes = 0"), "scenes=0 must be at least 1"),
        ("agents = [", "cannot read"),
        # Names that would write outside --out, over the sweep's files, or on a device.
        (CONFIG.replace('name = "three"', 'name = ".."'), "must not start with '.'"),
        (CONFIG.replace('name = "three"', 'name = "."'), "must not start with '.'"),
        (CONFIG.replace('name = "three"', 'name = ".hidden"'), "must not start with '.'"),
        (CONFIG.replace('name = "three"', 'name = "regime.csv"'), "'regime.csv' is reserved"),
        (CONFIG.replace('name = "three"', 'name = "Regime_Map.png"'), "is reserved"),
        (CONFIG.replace('name = "three"', 'name = "nul.txt"'), "'nul.txt' is reserved"),
        (CONFIG.replace('name = "three"', 'name = "COM1"'), "'COM1' is reserved"),
        # Without both rules the regime table has no effect to map: refused before any episode.
        (
            CONFIG.replace('"best-composition"]', '"random"]'),
            "lacks best-composition: every condition of a sweep compares best-object",
        ),
        ('agents = "oracle"\n' + CONFIG.split("\n", 2)[2], "lacks best-object, best-composition"),
    ],
)
def test_bad_configs_exit_2_with_a_message(tmp_path, capsys, text, message):
    with pytest.raises(SystemExit) as exc:
        sweep.main([str(_write(tmp_path, text)), "--out", str(tmp_path / "out")])
    assert exc.value.code == 2
    assert message in capsys.readouterr().err
    assert not (tmp_path / "out").exists()


def test_conditions_take_run_settings_out_of_env():
    conds = sweep.parse_config(tomllib.loads(CONFIG))
    assert [c.name for c in conds] == ["three", "four-clean"]
    assert (conds[1].config.n_bricks, conds[1].config.depth_noise) == (4, False)
    assert conds[1].config.env_kwargs == {} and conds[0].config.max_moves == 1
    assert [s.key for s in conds[0].specs] == ["best-object__s00000", "best-composition__s00000"]


@pytest.fixture(scope="module")
def local_sweep(tmp_path_factory) -> Path:
    tmp = tmp_path_factory.mktemp("sweep")
    out = tmp / "local"
    assert sweep.main([str(_write(tmp, CONFIG)), "--out", str(out), "--quiet"]) == 0
    return out


def test_local_sweep_writes_runs_and_the_regime_table(local_sweep, capsys):
    regime = pd.read_csv(local_sweep / "regime.csv")
    assert regime["condition"].tolist() == ["three", "four-clean"]
    assert regime["scenes"].tolist() == [1, 1]
    for name, bricks in (("three", 3), ("four-clean", 4)):
        run = local_sweep / name
        config = json.loads((run / "config.json").read_text())
        assert (config["n_bricks"], config["seed"], config["max_moves"]) == (bricks, 5, 1)
        episodes, decisions = store.read_tables(run)
        assert sorted(episodes["agent"]) == ["best-composition", "best-object"]
        assert (episodes["bricks_initial"] <= bricks).all()
        row = regime[regime["condition"] == name].iloc[0]
        for agent in ("best-object", "best-composition"):
            assert row[f"mean_{agent}"] == episodes[episodes["agent"] == agent]["successes"].mean()
        bo = episodes.set_index("agent")["successes"]
        assert row["effect"] == bo["best-object"] - bo["best-composition"]
        share = decisions["hstar_multi"].sum() / decisions["hstar_objects"].sum()
        assert row["hstar_multi_share"] == pytest.approx(share)
        grasps = decisions[~decisions["stop"]]
        assert row["grasp_success"] == (grasps["outcome"] == "success").mean()
        assert row["collided_share"] == (grasps["outcome"] == "collided").mean()
        assert row["hstar_valid_share"] == decisions["hstar_valid"].astype(float).mean()
        assert row["missing_graspable"] == decisions["missing_graspable"].mean()
        assert (row["perception"], row["temperature"]) == ("sim", 1.0)
        assert (run / "summary.md").exists() and (run / "boxplot.png").exists()
    assert (local_sweep / "regime_map.png").stat().st_size > 0
    assert "| three |" in (local_sweep / "regime.md").read_text()
    # Resumed: nothing is played again, the same table comes out.
    before = (local_sweep / "regime.csv").read_text()
    config = local_sweep.parent / "sweep.toml"
    assert sweep.main([str(config), "--out", str(local_sweep), "--quiet", "--no-figures"]) == 0
    assert capsys.readouterr().out.startswith("0 episodes played, 4 already stored")
    assert (local_sweep / "regime.csv").read_text() == before


def test_ray_backend_gives_the_local_tables(local_sweep):
    out = local_sweep.parent / "ray"
    config = local_sweep.parent / "sweep.toml"
    args = [str(config), "--out", str(out), "--backend", "ray", "--jobs", "2", "--quiet"]
    assert sweep.main([*args, "--no-figures"]) == 0
    for name in ("three", "four-clean"):
        local, remote = store.read_tables(local_sweep / name), store.read_tables(out / name)
        pd.testing.assert_frame_equal(_stable(local[0]), _stable(remote[0]))
        pd.testing.assert_frame_equal(_stable(local[1]), _stable(remote[1]))
    assert (out / "regime.csv").read_text() == (local_sweep / "regime.csv").read_text()


def test_shipped_perception_config_crosses_the_four_axes():
    root = Path(__file__).resolve().parents[2]
    conds = sweep.load_config(root / "experiments" / "configs" / "perception.toml")
    axes = {
        (
            c.config.perception,
            c.config.temperature,
            c.config.env_kwargs.get("layout", "pile"),
            c.config.env_kwargs.get("palette"),
        )
        for c in conds
    }
    assert len(conds) == len(axes) == 2 * 3 * 2 * 2
    assert {a[0] for a in axes} == {"sim", "osd"} and {a[1] for a in axes} == {1.0, 2.0, 4.0}
    assert all(c.specs[0].agents == ("best-object", "best-composition", "random") for c in conds)
    assert min(len(c.specs) for c in conds) == 3 * 30


def test_shipped_sampler_law_config_pairs_the_two_laws_on_six_conditions():
    # Each one-colour osd condition of the map twice, under each law, with t_max="auto" and a
    # recorded budget; a condition's own sampler is its run's.
    root = Path(__file__).resolve().parents[2]
    conds = sweep.load_config(root / "experiments" / "configs" / "sampler_law.toml")
    laws = {}
    for c in conds:
        s = c.config.sampler
        assert s.t_max == "auto" and s.time_budget == 5.0 and c.config.perception == "osd"
        assert c.config.env_kwargs.get("palette") == 1 and len(c.specs) == 2 * 30
        assert c.name.endswith("-" + s.law)
        laws.setdefault(c.name.rsplit("-", 1)[0], set()).add(s.law)
    assert len(laws) == 6 and all(v == {"paper", "partition"} for v in laws.values())
    plain = sweep.parse_config(tomllib.loads(CONFIG))  # the top-level sampler, where none own
    assert {c.config.sampler.n_ess for c in plain} == {20}


def test_shipped_regime_config_is_a_valid_sweep():
    """The regime sweep the results come from: >= 6 conditions, only scene/sensor kwargs."""
    root = Path(__file__).resolve().parents[2]
    conds = sweep.load_config(root / "experiments" / "configs" / "regime.toml")
    assert len(conds) >= 6 and len({c.name for c in conds}) == len(conds)
    assert all(c.config.temperature == 1.0 for c in conds)
    assert all(set(c.config.env_kwargs) <= {"palette", "layout", "sensor"} for c in conds)
    assert min(len(c.specs) for c in conds) >= 2 * 50
    assert max(len(c.specs) for c in conds) == 2 * 100


def test_only_plays_the_named_conditions(local_sweep, tmp_path, capsys):
    config = local_sweep.parent / "sweep.toml"
    out = tmp_path / "only"
    (out / "three").mkdir(parents=True)
    for item in (local_sweep / "three").iterdir():  # condition "three" already done
        if item.is_file():
            (out / "three" / item.name).write_bytes(item.read_bytes())
    with pytest.raises(SystemExit):
        sweep.main([str(config), "--out", str(out), "--only", "nosuch"])
    assert "--only names nosuch; the conditions: three, four-clean" in capsys.readouterr().err
    args = [str(config), "--out", str(out), "--only", "three", "--quiet", "--no-figures"]
    assert sweep.main(args) == 0
    assert capsys.readouterr().out.startswith("0 episodes played, 2 already stored; 1 of 2")
    assert pd.read_csv(out / "regime.csv")["condition"].tolist() == ["three"]
    assert not (out / "four-clean").exists()


def test_mechanism_columns_pool_the_decisions():
    from experiments.analysis.regime import _mechanism_columns

    decisions = pd.DataFrame(
        {
            "hstar_valid": [True, False, False, True],
            "missing_graspable": [0, 2, 1, 0],
            "missing_graspable_eu": [None, 0.4, 0.2, None],
        }
    )
    assert _mechanism_columns(decisions) == {
        "hstar_valid_share": 0.5,
        "missing_graspable": 0.75,
        "missing_graspable_eu": pytest.approx(0.3),
    }
    old = _mechanism_columns(decisions.drop(columns=["missing_graspable"]))
    assert all(np.isnan(v) for v in old.values())


def test_outcome_columns_share_the_chosen_true_bricks_and_old_runs_have_none():
    from experiments.analysis.regime import _outcome_columns

    decisions = pd.DataFrame(
        {
            "stop": [False, False, False, True],
            "outcome": ["success", "missed", "success", "stop"],
            "chosen_true_objects": [1, 2, 1, 0],
            "chosen_is_object": [True, False, None, None],  # None: the oracle's true object
        }
    )
    cols = _outcome_columns(decisions)
    assert cols["chosen_object_share"] == 0.5 and cols["chosen_multi_share"] == pytest.approx(1 / 3)
    assert cols["grasp_success"] == pytest.approx(2 / 3)
    as_read = decisions.assign(chosen_is_object=["True", "False", None, None])  # from a CSV
    assert _outcome_columns(as_read)["chosen_object_share"] == 0.5
    old = _outcome_columns(decisions.drop(columns=["chosen_is_object"]))
    assert np.isnan(old["chosen_object_share"]) and old["grasp_success"] == cols["grasp_success"]


def test_unusable_out_and_unreachable_ray_exit_2_before_any_episode(tmp_path, capsys):
    config = str(_write(tmp_path, CONFIG))
    (tmp_path / "file").write_text("x")
    (tmp_path / "out").mkdir()
    (tmp_path / "out" / "three").write_text("x")  # a condition's folder is a file
    cases = [
        (["--out", str(tmp_path / "file")], "file is a file, not a folder"),
        (["--out", str(tmp_path / "out")], "three is a file, not a folder"),
        (["--out", str(tmp_path / "new"), "--address", "127.0.0.1:1"], "needs --backend ray"),
        (
            ["--out", str(tmp_path / "new"), "--backend", "ray", "--address", "127.0.0.1:1"],
            "no Ray cluster at --address 127.0.0.1:1",
        ),
    ]
    for args, message in cases:
        with pytest.raises(SystemExit) as exc:
            sweep.main([config, *args])
        assert exc.value.code == 2
        assert message in capsys.readouterr().err
    assert not (tmp_path / "new").exists()


def test_shipped_configs_are_found_by_name_and_by_the_readme_path(tmp_path, monkeypatch):
    monkeypatch.chdir(tmp_path)  # anywhere, e.g. after pip install outside the repository
    assert sweep.shipped_configs() == [
        "confirm",
        "paper",
        "perception",
        "perception_n100",
        "poses",
        "regime",
        "sampler_law",
    ]
    shipped = sweep.find_config(Path("regime"))
    assert shipped.name == "regime.toml" and shipped.is_file()
    for given in ("regime.toml", "experiments/configs/regime.toml"):
        assert sweep.find_config(Path(given)) == shipped
    assert len(sweep.load_config(Path("experiments/configs/regime.toml"))) >= 6
    (tmp_path / "regime.toml").write_text(CONFIG)  # a file of that name here wins
    assert [c.name for c in sweep.load_config(Path("regime.toml"))] == ["three", "four-clean"]
    with pytest.raises(
        ValueError, match=r"no such file.*shipped: confirm, paper, perception, perception_n100, "
    ):
        sweep.load_config(Path("nosuch"))


def test_the_regime_map_draws_conditions_without_the_pair(tmp_path):
    from experiments.analysis.regime import draw_regime_map

    table = pd.DataFrame({"condition": ["a", "b"], "pair_entropy": [0.1, 0.2]})
    assert draw_regime_map(table, tmp_path / "map.png").stat().st_size > 0


def test_the_perception_follow_up_extends_conditions_of_the_map_exactly():
    # perception_n100.toml resumes three conditions of perception.toml in the same folder:
    # the same names must carry the same run settings, only more scenes
    axis = {c.name: c for c in sweep.load_config(Path("experiments/configs/perception.toml"))}
    follow = sweep.load_config(Path("experiments/configs/perception_n100.toml"))
    assert [c.name for c in follow] == [
        "osd-t1-bin-1colour", "osd-t4-bin-1colour", "osd-t1-bin-4colour",
    ]  # fmt: skip
    for cond in follow:
        assert cond.config == axis[cond.name].config
        assert len(cond.specs) == len(axis[cond.name].specs) * 100 // 30


def test_seed_replays_the_configs_conditions_on_other_scenes(local_sweep, tmp_path, capsys):
    config = local_sweep.parent / "sweep.toml"
    with pytest.raises(SystemExit):
        sweep.main([str(config), "--out", str(tmp_path / "bad"), "--seed", "-1"])
    assert "--seed -1 must be 0 or more" in capsys.readouterr().err
    out = tmp_path / "other"
    args = [str(config), "--out", str(out), "--only", "three", "--seed", "9", "--quiet"]
    assert sweep.main([*args, "--no-figures"]) == 0
    assert json.loads((out / "three" / "config.json").read_text())["seed"] == 9
    assert json.loads((local_sweep / "three" / "config.json").read_text())["seed"] == 5
    seeds = {
        name: store.read_tables(folder / "three")[0]["seed"].tolist()
        for name, folder in (("config", local_sweep), ("other", out))
    }
    assert seeds["config"] != seeds["other"]  # other scenes
