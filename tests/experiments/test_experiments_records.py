"""What a run records of its agents and utility (``agents.json``), and the resumes it refuses:
a learned agent's model file replaced, a custom agent's source edited."""

from __future__ import annotations

import hashlib
import json
from pathlib import Path

import gymnasium
import numpy as np
import pytest
from test_experiments_perception import SMALL  # the small runs of those tests

from agents import describe_agent, describe_utility, make_agent
from agents.learned import N_FEATURES
from experiments import compare, store

TESTS = Path(__file__).resolve().parents[1]


class _Slots(gymnasium.Env):
    """The spaces of ``agents.learned.DecisionEnv(top_k=2)``, nothing behind them: enough to
    make and save an (untrained) policy."""

    observation_space = gymnasium.spaces.Box(-np.inf, np.inf, (2 * N_FEATURES,), np.float32)
    action_space = gymnasium.spaces.Discrete(3)


def _policy(path: Path, algo: str = "ppo", seed: int = 0) -> Path:
    import stable_baselines3 as sb3

    cls = {"ppo": sb3.PPO, "dqn": sb3.DQN}[algo]
    cls("MlpPolicy", _Slots(), seed=seed, device="cpu").save(path)
    return path


def _sha256(path: Path) -> str:
    return hashlib.sha256(Path(path).read_bytes()).hexdigest()


def test_records_of_builtin_learned_and_custom_agents_and_the_utility(tmp_path):
    assert describe_agent(make_agent("best-object"), "best-object") == {
        "kind": "agents.rules:BestObject",
        "name": "best-object",
        "spec": "best-object",
    }
    model = _policy(tmp_path / "ppo.zip")
    ppo = describe_agent(make_agent("ppo", path=model), "ppo")
    assert ppo["model_sha256"] == _sha256(model) and ppo["path"] == str(model)
    assert ppo["kind"] == "agents.learned:PolicyAgent" and ppo["algo"] == "ppo"
    grasp = describe_agent(make_agent("learned-grasp"), "learned-grasp")
    shipped = Path(__file__).resolve().parents[2] / "agents"
    meta = json.loads((shipped / grasp["path"]).read_text())
    assert grasp["model_sha256"] == _sha256(shipped / grasp["path"])
    assert grasp["weights_sha256"] == meta["sha256"] == _sha256(shipped / meta["weights"])
    custom = describe_agent(make_agent("custom_agents:TallestFirst"), "custom_agents:TallestFirst")
    assert custom["kind"] == "custom_agents:TallestFirst" and custom["name"] == "tallest-first"
    assert custom["source_sha256"] == _sha256(TESTS / "experiments" / "custom_agents.py")
    utility = describe_utility(None)
    assert utility["model_sha256"] == _sha256(shipped / "grasp_success.json")


def test_a_learned_agent_of_another_algorithm_is_refused_naming_the_file(tmp_path):
    model = _policy(tmp_path / "ppo.zip")
    with pytest.raises(ValueError, match=rf"cannot load {model} as a dqn model"):
        make_agent("dqn", path=model)


def test_a_resume_with_another_model_under_the_same_path_is_refused(tmp_path, capsys):
    model = _policy(tmp_path / "ppo.zip", seed=0)
    out = tmp_path / "run"
    argv = ["--agents", "best-object,ppo", "--agent-path", f"ppo={model}", "--out", str(out)]
    assert compare.main([*argv, "--scenes", "1", *SMALL]) == 0
    record = json.loads((out / store.AGENTS_FILE).read_text())
    first = _sha256(model)
    assert record["agents"]["ppo"]["model_sha256"] == first
    assert set(record["agents"]) == {"best-object", "ppo"} and "utility" in record
    _policy(model, seed=1)  # another model saved to the same file
    capsys.readouterr()
    assert compare.main([*argv, "--scenes", "2", *SMALL]) == 2
    err = capsys.readouterr().err
    assert f"agents.ppo.model_sha256: stored '{first}', now '{_sha256(model)}'" in err
    assert len(store.finished_keys(out)) == 2  # nothing more was played


def test_a_resume_with_an_edited_custom_agent_is_refused(tmp_path, capsys, monkeypatch):
    source = tmp_path / "grumpy_agent.py"
    source.write_text(
        "from agents import Decision\n\n\nclass Grumpy:\n    name = 'grumpy'\n\n"
        "    def decide(self, belief):\n        return Decision.finish(self.name, 'no')\n"
    )
    monkeypatch.syspath_prepend(str(tmp_path))
    out = tmp_path / "run"
    argv = ["--agents", "best-object,grumpy_agent:Grumpy", "--scenes", "1", "--out", str(out)]
    assert compare.main([*argv, *SMALL]) == 0  # a plain class, no constructor arguments
    _, decisions = store.read_tables(out)
    assert set(decisions["cf_grumpy_agent:Grumpy_stop"]) == {True}
    before = _sha256(source)
    source.write_text(source.read_text() + "# one comment\n")
    capsys.readouterr()
    assert compare.main([*argv, *SMALL]) == 2
    err = capsys.readouterr().err
    assert "agents.grumpy_agent:Grumpy.source_sha256" in err and before in err


@pytest.mark.parametrize(
    ("agent", "message"),
    [
        ("custom_agents:Boom", "decide raised RuntimeError: boom"),
        ("custom_agents:Nothing", "decide returned None, not an agents.Decision"),
    ],
)
def test_a_failing_counterfactual_agent_is_named_with_its_traceback(
    tmp_path, capsys, agent, message
):
    out = tmp_path / "run"
    argv = ["--agents", f"best-object,{agent}", "--scenes", "1", "--out", str(out), *SMALL]
    assert compare.main(argv) == 1
    err = capsys.readouterr().err
    kind = agent  # the import path is the class's module and name
    assert f"agent {agent!r} ({kind}) in episode best-object__s00000, step 0: {message}" in err
    trace = store.failure_path(out, "best-object__s00000")
    assert f"traceback in {trace}" in err
    assert "Traceback (most recent call last)" in trace.read_text()
    assert compare.main([*argv, "--traceback"]) == 1
    assert "Traceback (most recent call last)" in capsys.readouterr().err
    # No episode finished: the directory takes the corrected command, with other settings.
    fixed = ["--agents", "best-object", "--scenes", "1", "--out", str(out), *SMALL, "--seed", "6"]
    assert compare.main(fixed) == 0
    assert store.load_config(out).seed == 6 and not trace.exists()
