"""The evaluation record: per-scene patch quality and pooled pair-probability figures."""

import numpy as np
from perception_synth import render_pile, synth_model

from experiments.evaluate.perception import Evaluation
from experiments.evaluate.quality import patch_quality
from perception import segment


def test_evaluation_pools_scenes_and_finds_the_worst():
    model = synth_model()
    ev = Evaluation()
    frames = {seed: render_pile(seed, n_boxes=12) for seed in (950, 951)}
    for seed, (rgb, depth, seg, cam) in frames.items():
        ev.add(seed, rgb, depth, seg, cam, model)
    s = ev.summary()
    q = [patch_quality(segment(r, d, c, model).segment_map, t) for r, d, t, c in frames.values()]
    assert s["scenes"] == 2 and s["seeds"] == [950, 951]
    assert s["patches"] == sum(x.n_patches for x in q)
    assert s["purity_pooled"] == sum(x.n_pure for x in q) / s["patches"]
    assert s["purity_worst_scene"] == min(x.purity for x in q)
    assert s["worst_scene_seed"] == (950, 951)[int(np.argmin([x.purity for x in q]))]
    assert s["purity_pooled"] >= 0.9 and s["spanning_pooled"] <= 0.1
    assert s["touching_pairs"]["n"] == sum(len(e) for e in ev.edge_prob)
    table = np.array(s["touching_reliability"])
    assert table.shape == (10, 5) and table[:, 2].sum() == s["touching_pairs"]["n"]
    assert s["touching_pairs"]["auc"] >= 0.9
