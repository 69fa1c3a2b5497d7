"""`NUMBA_DISABLE_JIT=1` runs the kernel as plain Python with the compiled kernel's answers.

That mode is for debugging and coverage, so it must be the same code: a subprocess with the
JIT off answers a few thousand segments (random and hard cases, NaN rows) and points, and the
answers must equal the compiled ones bit for bit.
"""

from __future__ import annotations

import json
import os
import subprocess
import sys

import numpy as np

from collision import World

_SCRIPT = """
import json, sys
import numpy as np
from collision import World, kernel
from experiments.tracks import default_track_path, load_track
from tests.collision.cases import hard_families, random_segments
assert not hasattr(kernel.segment_hits, "py_func"), "the JIT is on"
world = World.from_track(load_track(default_track_path()))
rng = np.random.default_rng(3)
fams = {"random": random_segments(world, 1500, rng), **hard_families(world, rng)}
p0 = np.concatenate([a for a, _ in fams.values()])
p1 = np.concatenate([b for _, b in fams.values()])
keep = rng.permutation(len(p0))[:2500]
p0, p1 = p0[keep], p1[keep]
p0[::97] = np.nan
np.save(sys.argv[1], np.stack([p0, p1]))
print(json.dumps({
    "collide": world.segments_collide(p0, p1).tolist(),
    "one": [world.segment_collides(a, b) for a, b in zip(p0.tolist(), p1.tolist())],
    "parts": world.segments_hit_parts(p0, p1).tolist(),
    "points": world.points_collide(p1).tolist(),
}))
"""


def test_plain_python_mode_gives_the_compiled_answers(track, tmp_path) -> None:
    seg_file = tmp_path / "segments.npy"
    env = {**os.environ, "NUMBA_DISABLE_JIT": "1"}
    root = os.path.dirname(os.path.dirname(os.path.dirname(os.path.abspath(__file__))))
    env["PYTHONPATH"] = os.pathsep.join([root, env.get("PYTHONPATH", "")])
    run = subprocess.run(
        [sys.executable, "-c", _SCRIPT, str(seg_file)],
        env=env,
        cwd=root,
        capture_output=True,
        text=True,
        timeout=300,
        check=False,
    )
    assert run.returncode == 0, run.stderr[-2000:]
    plain = json.loads(run.stdout)
    p0, p1 = np.load(seg_file)
    world = World.from_track(track)
    collide = world.segments_collide(p0, p1)
    assert collide.any() and not collide.all()
    assert plain["collide"] == collide.tolist() == plain["one"]
    assert plain["parts"] == world.segments_hit_parts(p0, p1).tolist()
    assert plain["points"] == world.points_collide(p1).tolist()
