"""ARCHITECTURE.md's "How to add" examples run as written and do what the text says."""

import re
from pathlib import Path

import numpy as np
import pytest
from agents_cases import distribution_of, graph_of, top_face

import agents
from agents.planning import hypotheses_from

ARCHITECTURE = Path(__file__).resolve().parents[2] / "ARCHITECTURE.md"


def how_to_add_sections(text: str) -> dict[str, list[str]]:
    """The fenced python blocks of each ``###`` section of the ``## How to add`` part."""
    part = text.split("\n## How to add\n", 1)[1].split("\n## ", 1)[0]
    sections = re.split(r"^### (.+)$", part, flags=re.M)[1:]
    return {
        title.strip(): re.findall(r"```python\n(.*?)```", body, re.S)
        for title, body in zip(sections[::2], sections[1::2], strict=True)
    }


def run_example(title: str) -> dict:
    (code,) = how_to_add_sections(ARCHITECTURE.read_text())[title]
    namespace: dict = {}
    exec(compile(code, f"ARCHITECTURE.md ({title})", "exec"), namespace)
    return namespace


def test_sections_are_split_by_heading_and_only_python_blocks_count():
    text = (
        "# A\n\n## How to add\n\n### One\n\n```python\nx = 1\n```\n\n```bash\nls\n```\n\n"
        "### Two\n\nnot yet\n\n### Three\n\n```python\ny = 2\n```\n\n## Next\n\n"
        "```python\nz = 3\n```\n"
    )
    assert how_to_add_sections(text) == {"One": ["x = 1\n"], "Two": [], "Three": ["y = 2\n"]}


def test_every_example_of_how_to_add_runs():
    sections = how_to_add_sections(ARCHITECTURE.read_text())
    assert {"An agent", "A utility", "A segmenter", "A sensor", "A layout"} <= set(sections)
    assert sections["An agent"] and sections["A utility"]
    try:
        for title, blocks in sections.items():
            for code in blocks:
                exec(compile(code, f"ARCHITECTURE.md ({title})", "exec"), {})
    finally:
        from envs.layouts import LAYOUTS
        from envs.sensor import SENSORS
        from perception import segmenters

        agents._REGISTRY.pop("tallest-first", None)
        segmenters._REGISTRY.pop("grey-osd", None)
        SENSORS.pop("dropout", None)
        LAYOUTS.pop("scattered-bin", None)


def test_agent_example_registers_a_working_agent(paper_belief, empty_belief):
    try:
        namespace = run_example("An agent")
        assert "tallest-first" in agents.available_agents()
        d = namespace["agent"].decide(paper_belief)
        # The merged pair is invalid; of the two 40% bricks (same height) the first wins.
        assert d.segments == frozenset({0}) and d.existence == pytest.approx(0.4)
        assert (d.reason, d.hypothesis) == ("tallest", paper_belief.index[frozenset({0})])
        assert d.expected_utility == pytest.approx(0.4 * d.success)
        assert isinstance(namespace["agent"], agents.DecisionRule)
        stop = namespace["agent"].decide(empty_belief)
        assert stop.stop and stop.reason == "nothing to grasp"
    finally:
        agents._REGISTRY.pop("tallest-first", None)


def test_utility_example_zeroes_tall_objects_and_keeps_the_shipped_value_otherwise():
    namespace = run_example("A utility")
    utility, below_shelf = namespace["utility"], namespace["BelowShelf"]
    # A 19.2 mm high brick and a 60 mm high block, apart: one hypothesis each.
    low, tall = top_face(0.0, 0.0, 0.0318, 0.0318, 0.0192), top_face(0.1, 0.0, 0.03, 0.03, 0.06)
    graph = graph_of([low, tall], [])
    dist = distribution_of(graph, [([0, 1], 1.0)])
    hyps, index, _ = hypotheses_from(graph, dist, utility)
    h_low, h_tall = hyps[index[frozenset({0})]], hyps[index[frozenset({1})]]
    assert h_low.grasp.valid and h_tall.grasp.valid
    shipped = agents.load_grasp_model()
    assert h_low.success == shipped(h_low.grasp, h_low.segments, graph) > 0
    assert h_tall.success == 0.0 < shipped(h_tall.grasp, h_tall.segments, graph)
    # Raising the shelf gives the tall block its shipped value back.
    hyps, index, _ = hypotheses_from(graph, dist, below_shelf(max_top=0.07))
    assert hyps[index[frozenset({1})]].success == shipped(h_tall.grasp, h_tall.segments, graph)
    assert hyps[index[frozenset({0})]].success == h_low.success


def _flat_frames():
    import importlib.util

    path = Path(__file__).resolve().parents[1] / "perception" / "perception_flat.py"
    spec = importlib.util.spec_from_file_location("perception_flat", path)
    module = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(module)
    return module


def test_segmenter_example_is_the_osd_preset_on_grey_images():
    from perception import make_segmenter, segmenters

    try:
        namespace = run_example("A segmenter")
        flat = _flat_frames()
        grey = (90, 90, 90)
        boxes = [(-0.05, 0.0, -0.02, 0.02, 0.02, grey), (0.0, 0.05, -0.02, 0.02, 0.03, grey)]
        rgb, depth, _, camera = flat.box_frame(boxes)
        mine = make_segmenter("grey-osd")(rgb, depth, camera)
        osd = make_segmenter("osd")(rgb, depth, camera)
        assert mine.n_segments == osd.n_segments >= 2
        assert np.array_equal(mine.prob, osd.prob) and np.array_equal(mine.edges, osd.edges)
        record = namespace["pipeline"].describe()["perception"]
        assert (record["name"], record["spec"], record["model"]) == (
            "grey-osd",
            "grey-osd",
            "pair_model_real.npz",
        )
    finally:
        segmenters._REGISTRY.pop("grey-osd", None)


def test_sensor_and_layout_examples_are_plug_ins():
    from envs.layouts import LAYOUTS, BinLayout, Layout, make_layout
    from envs.sensor import SENSORS, Sensor, make_sensor

    try:
        sensor_ns, layout_ns = run_example("A sensor"), run_example("A layout")
        dropout = make_sensor("dropout")
        assert isinstance(dropout, Sensor) and dropout == sensor_ns["Dropout"](0.05)
        depth = np.full((200, 200), 0.9, np.float32)
        out = dropout.depth(depth, 525.0, (0.4, 3.5), np.random.default_rng(0))
        assert out.dtype == np.float32 and set(np.unique(out)) == {0.0, np.float32(0.9)}
        assert abs((out == 0).mean() - 0.05) < 0.01  # 40,000 pixels: sigma 0.1%
        rgb = np.zeros((2, 2, 3), np.uint8)
        assert dropout.rgb(rgb, np.random.default_rng(0)) is rgb
        layout = make_layout("scattered-bin")
        assert isinstance(layout, Layout) and isinstance(layout, BinLayout)
        assert type(layout) is layout_ns["ScatteredInBin"]
    finally:
        SENSORS.pop("dropout", None)
        LAYOUTS.pop("scattered-bin", None)
