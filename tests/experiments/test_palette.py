from experiments.palette import PALETTE, SHIPPED_ORDER, planner_color, planner_colors
from planners.registry import available_planner_names


def test_every_registered_planner_has_its_own_colour():
    # other tests of the same process may have registered plugin planners (test-slow, ...)
    names = list(available_planner_names())
    colours = [planner_color(n) for n in names]
    assert len(set(colours)) == len(names)
    assert set(SHIPPED_ORDER) - {"ompl-aorrtc"} >= {n for n in names if n in SHIPPED_ORDER}


def test_shipped_planners_and_six_more_all_have_colours_of_their_own():
    extra = ["my-a", "my-b", "lab-rrt", "plugin-x", "zz", "ours-2"]
    colours = planner_colors([*SHIPPED_ORDER, *extra])
    assert len(set(colours.values())) == 20
    assert planner_colors(extra) == planner_colors(list(reversed(extra)))  # order-free
    assert {colours[n] for n in SHIPPED_ORDER} == {planner_color(n) for n in SHIPPED_ORDER}


def test_palette_is_twenty_distinct_colours_and_names_map_stably():
    assert len(set(PALETTE)) == 20
    assert planner_color("my-plugin") == planner_color("my-plugin")
    assert planner_color("my-plugin") in PALETTE[len(SHIPPED_ORDER) :]
