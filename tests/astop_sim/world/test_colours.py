"""The scene's colours."""

from astop_sim.world.colours import value_colour


def test_value_colour_runs_from_blue_to_yellow():
    low, high = value_colour(1.0, 1.0, 3.0), value_colour(3.0, 1.0, 3.0)
    assert low[2] > high[2] and high[0] > low[0]
