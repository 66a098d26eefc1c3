"""
ROS-free PyBullet world of Crazyflies and their vectorised onboard controller.

``crazyflie`` holds the vehicle parameters, ``control`` the onboard stack (cascaded PID-style
controller, mixer, landing rule, tumble supervisor), ``geofence`` setpoint validation,
``mocap`` the motion-capture noise and ``world`` the PyBullet simulation.
"""

from astop_sim.physics.control import ControllerGains, FleetController
from astop_sim.physics.crazyflie import CrazyflieParams
from astop_sim.physics.errors import PhysicsError
from astop_sim.physics.geofence import check_setpoint, Geofence
from astop_sim.physics.world import (ContactEvent, DroneSpec, DroneStates, EdgeMarker,
                                     LocationMarker, World, WorldConfig)

__all__ = ['ContactEvent', 'ControllerGains', 'CrazyflieParams', 'DroneSpec', 'DroneStates',
           'EdgeMarker', 'FleetController', 'Geofence', 'LocationMarker', 'PhysicsError',
           'World', 'WorldConfig', 'check_setpoint']
