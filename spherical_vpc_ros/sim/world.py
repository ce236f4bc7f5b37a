"""The simulated world of one scenario: aircraft plant, object, sensors — no controllers.

Both the ROS-free closed loop (:mod:`.closed_loop`) and the ROS ``sim`` node step this same
object, so the two cannot drift apart.
"""

from __future__ import annotations

import math

import numpy as np

from spherical_vpc_ros.core.state import FeatureMeasurement
from spherical_vpc_ros.sim.plant import PlantCommand, PlantParameters, PlantState, QuadrotorPlant
from spherical_vpc_ros.sim.scenario import Scenario
from spherical_vpc_ros.sim.sensors import DelayLine, FeatureSensor, MocapSample, MocapSensor


def plant_parameters(scenario: Scenario) -> PlantParameters:
    """The simulated aircraft of ``scenario``: its model's mass, gravity and yaw damping."""
    m = scenario.vpc.model
    return PlantParameters(
        mass_kg=m.mass_kg, gravity_mps2=m.gravity_mps2, yaw_damping=m.yaw_damping
    )


class World:
    """Plant, object and sensors of a scenario, advanced by :meth:`advance`."""

    def __init__(self, scenario: Scenario) -> None:
        self.scenario = scenario
        self.rng = np.random.default_rng(scenario.seed)
        a, m = scenario.aircraft, scenario.vpc.model
        c, s = math.cos(a.yaw), math.sin(a.yaw)
        self.truth = PlantState(
            position=np.array(a.position_ned, dtype=float),
            velocity=np.array([c * a.forward_speed_mps, s * a.forward_speed_mps, 0.0]),
            yaw=a.yaw,
        )
        self.plant = QuadrotorPlant(plant_parameters(scenario), self.truth)
        self.mocap = MocapSensor(scenario.mocap, self.rng)
        self.camera = FeatureSensor(scenario.sensor, self.rng)
        self.delay = DelayLine(scenario.sensor.delay_s)
        self.time_s = 0.0
        self.hover = PlantCommand(m.hover_thrust_n, 0.0, 0.0, 0.0)
        self._object_start = np.array(scenario.object.position_ned, dtype=float)
        self._object_velocity = np.array(scenario.object.velocity_ned, dtype=float)
        self._wind = np.array(scenario.wind.velocity_ned, dtype=float)

    @property
    def tick_s(self) -> float:
        """The mocap period: the world's step."""
        return 1.0 / self.scenario.mocap.rate_hz

    def object_position(self, time_s: float | None = None) -> np.ndarray:
        """Object position (NED) at ``time_s`` (default: now)."""
        t = self.time_s if time_s is None else time_s
        return self._object_start + self._object_velocity * t

    def range_m(self) -> float:
        """True distance aircraft → object now."""
        return float(np.linalg.norm(self.object_position() - self.truth.position))

    def sample_mocap(self) -> MocapSample:
        """A mocap sample now."""
        return self.mocap.sample(self.time_s, self.truth)

    def capture_feature(self, roll_est: float, pitch_est: float) -> None:
        """Image the object now (virtual point or camera section) into the delay line."""
        self.delay.push(
            self.camera.capture(
                self.time_s, self.truth, self.object_position(), roll_est, pitch_est
            )
        )

    def ready_feature(self) -> FeatureMeasurement | None:
        """The newest feature whose processing delay has elapsed."""
        return self.delay.pop_ready(self.time_s)

    def advance(self, command: PlantCommand, duration_s: float) -> None:
        """Hold ``command`` for ``duration_s`` (wind gusts drawn once per call)."""
        w = self.scenario.wind
        wind = (
            self._wind + self.rng.normal(0.0, w.gust_std_mps, 3)
            if w.gust_std_mps > 0
            else self._wind
        )
        self.plant.advance(command, duration_s, wind, w.drag_per_s)
        self.time_s += duration_s
