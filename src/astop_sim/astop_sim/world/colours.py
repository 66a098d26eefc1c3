"""
The scene's colours, shared by the world's markers and the live view (no ROS, no physics).

RGB(A) components are in [0, 1].
"""

from __future__ import annotations

#: Colours of the drones in the scene (RViz markers, the Foxglove view), RGB in [0, 1], cycled
#: in the order of the fleet.
DRONE_COLOURS = ((0.85, 0.37, 0.01), (0.11, 0.62, 0.47), (0.46, 0.44, 0.70),
                 (0.91, 0.16, 0.54), (0.40, 0.65, 0.12), (0.90, 0.67, 0.01))


def value_colour(value: float, low: float, high: float) -> tuple[float, float, float, float]:
    """Location colour by value: dark blue (lowest) to yellow (highest), RGBA in [0, 1]."""
    t = 0.5 if high <= low else (value - low) / (high - low)
    return (0.2 + 0.75 * t, 0.25 + 0.6 * t, 0.6 - 0.5 * t, 1.0)
