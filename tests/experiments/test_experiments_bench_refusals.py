"""The speed benchmarks and the detector trainer refuse bad arguments before any work."""

import pytest

from experiments.bench import bench_protocol, bench_steps


@pytest.mark.parametrize(
    ("main", "argv", "message"),
    [
        (bench_steps.main, ["--physics", "full,slow"], "each mode must be one of"),
        (bench_steps.main, ["--episodes", "0"], "--episodes=0 must be at least 1"),
        (bench_protocol.main, ["--physics", "slow"], "each mode must be one of"),
        (bench_protocol.main, ["--physics", "full,sleep", "--jobs", "2"], "give --jobs 1"),
    ],
)
def test_bad_arguments_are_refused_at_once(main, argv, message, capsys):
    with pytest.raises(SystemExit) as exc:
        main(argv)
    assert exc.value.code == 2
    assert message in capsys.readouterr().err


@pytest.mark.parametrize(
    ("argv", "message"),
    [
        (["--scenes", "0"], "--scenes=0 must be at least 1"),
        (["--attempts", "-5"], "--attempts=-5 must be at least 1"),
        (["--epochs", "0"], "--epochs=0 must be at least 1"),
        (["--shard", "2/2"], "is not K/N with 0 <= K < N"),
        (["--shard", "a/b"], "is not K/N with 0 <= K < N"),
    ],
)
def test_grasp_detector_trainer_refuses_bad_counts_before_collecting(
    argv, message, capsys, tmp_path
):
    from experiments.train import grasp_detector

    with pytest.raises(SystemExit) as exc:
        grasp_detector.main([*argv, "--data", str(tmp_path / "d")])
    assert exc.value.code == 2
    assert message in capsys.readouterr().err
    assert not (tmp_path / "d").exists()  # nothing collected


def test_parse_shard_by_hand():
    from experiments.train.grasp_data import parse_shard

    assert parse_shard("0/1") == (0, 1) and parse_shard("3/4") == (3, 4)
    for bad in ("2/2", "1", "-1/2", "a/b", "0/0", "1/2/3"):
        with pytest.raises(ValueError, match=r"is not K/N with 0 <= K < N"):
            parse_shard(bad)


def test_utility_trainer_refuses_a_bad_shard_before_collecting(capsys, tmp_path):
    from experiments.train import utility

    with pytest.raises(SystemExit) as exc:
        utility.main(["--data", str(tmp_path / "d"), "--collect", "5", "--shard", "2/2"])
    assert exc.value.code == 2
    assert "is not K/N with 0 <= K < N" in capsys.readouterr().err
    assert not (tmp_path / "d").exists()
