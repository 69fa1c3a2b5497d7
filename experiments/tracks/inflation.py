"""The inflate policy's margins for a track a reader made: each gate's bars covered.

`collision.parts.track_parts` grows every part by the cover of its own object's pose bounds;
the margins' scalar `gate_uncertainty` is what consumers that know one number per track use
(the free opening of `collision.gates.free_opening`, the racing line's corridor). Raising it
to the largest cover of any gate's bars keeps them no less cautious than the world.
"""

from __future__ import annotations

import math
from dataclasses import replace
from typing import Any

from collision.gates import bars_cover
from collision.parts import pole_cover
from collision.track import Gate, Margins, Track, Uncertainty
from experiments.tracks.errors import Problems


def _up(x: float) -> float:
    return math.ceil(round(x * 1e6, 3)) / 1e6  # shown to 6 digits, never below the cover


def covered_margins(
    margins: Margins, gates: tuple[Gate, ...], u: Uncertainty, poles: int = 0
) -> Margins:
    """`margins` with `gate_uncertainty` at least every gate's bars cover and
    `obstacle_uncertainty` at least every pole's (the diagonal of its x, y bounds)."""
    g = max((bars_cover(gate, u.gate(i)) for i, gate in enumerate(gates)), default=0.0)
    o = max((pole_cover(u.obstacle(j))[0] for j in range(poles)), default=0.0)
    return replace(
        margins,
        gate_uncertainty=max(margins.gate_uncertainty, _up(g)),
        obstacle_uncertainty=max(margins.obstacle_uncertainty, _up(o)),
    )


def covered_track(p: Problems, margins: Margins, **fields: Any) -> Track:
    """A reader's last step, the same for every format: every problem found is raised (one
    `TrackError` listing them all), else the `Track` of `fields` with `margins` covered and the
    reader's warnings."""
    p.raise_if_any()
    gates, poles = fields["gates"], fields["obstacles"]
    covered = covered_margins(margins, gates, fields["uncertainty"], len(poles))
    return Track(margins=covered, warnings=tuple(p.warnings), **fields)
