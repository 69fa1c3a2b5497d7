from experiments.palette import PALETTE, SHIPPED_ORDER, planner_color
from planners.registry import available_planner_names


def test_every_registered_planner_has_its_own_colour():
    # other tests in this process may have registered plugin planners: the shipped ones count
    names = [n for n in available_planner_names() if n.startswith(("biased-", "ompl-"))]
    colours = [planner_color(n) for n in names]
    assert len(set(colours)) == len(names)
    assert set(names) <= set(SHIPPED_ORDER)


def test_palette_is_twenty_distinct_colours_and_names_map_stably():
    assert len(set(PALETTE)) == 20
    assert planner_color("my-plugin") == planner_color("my-plugin")
    assert planner_color("my-plugin") in PALETTE[len(SHIPPED_ORDER) :]
