"""The speed benchmarks refuse a bad physics mode or count before building anything."""

import pytest

from experiments.bench import bench_contention, bench_protocol, bench_steps


@pytest.mark.parametrize(
    ("main", "argv", "message"),
    [
        (bench_steps.main, ["--physics", "full,slow"], "each mode must be one of"),
        (bench_steps.main, ["--episodes", "0"], "--episodes=0 must be at least 1"),
        (bench_protocol.main, ["--physics", "slow"], "each mode must be one of"),
        (bench_protocol.main, ["--physics", "full,sleep", "--jobs", "2"], "give --jobs 1"),
        (bench_contention.main, ["--stages", "physics"], "unknown stage"),
        (bench_contention.main, ["--reps", "0"], "must be at least 1"),
    ],
)
def test_bad_arguments_are_refused_at_once(main, argv, message, capsys):
    with pytest.raises(SystemExit) as exc:
        main(argv)
    assert exc.value.code == 2
    assert message in capsys.readouterr().err
