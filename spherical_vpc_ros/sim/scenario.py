"""Scenario files (YAML): one encounter's geometry, sensors, controller settings and seed.

Every key is documented in ``config/scenarios/README.md``; unknown keys are refused so that a
typo never silently falls back to a default.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field, fields, replace
from pathlib import Path
from typing import Any, Literal

import yaml

from spherical_vpc_ros.core.errors import ConfigError
from spherical_vpc_ros.core.vpc.settings import VpcSettings

SensorMode = Literal["virtual", "camera"]
Lens = Literal["pinhole", "equidistant"]


@dataclass(frozen=True)
class AircraftInit:
    """Initial aircraft state (world NED)."""

    position_ned: tuple[float, float, float] = (-2.0, -0.2, -1.0)
    yaw: float = 0.0
    forward_speed_mps: float = 0.2


@dataclass(frozen=True)
class ObjectSpec:
    """The object: start position, constant velocity (NED) and its safety sphere."""

    position_ned: tuple[float, float, float] = (0.0, 0.0, -0.5)
    velocity_ned: tuple[float, float, float] = (0.0, 0.0, 0.0)
    safety_radius_m: float = 0.5
    size_m: float = 0.01  # rendered diameter: the paper's 1:100 scale of a 1 m object
    contrast: float = -40.0  # gray levels at full coverage (negative: darker than the sky)
    visibility_m: float = 1e3  # contrast attenuation length


@dataclass(frozen=True)
class CameraSpec:
    """One camera of the rig: a perspective camera (a section of the sphere, fig. 1a) or an
    equidistant fisheye (its image width spanning ``horizontal_fov``, which may exceed 180°).
    The default looks ahead; the paper's camera looked at azimuth 135°."""

    name: str = "camera"
    lens: Lens = "pinhole"
    width: int = 640
    height: int = 480
    horizontal_fov: float = math.radians(90.0)
    distortion: tuple[float, ...] = ()  # CameraInfo.d of the lens model (empty: none)
    mount_azimuth: float = 0.0
    mount_elevation: float = 0.0
    pixel_noise_px: float = 0.5

    def __post_init__(self) -> None:
        if self.lens not in ("pinhole", "equidistant"):
            raise ConfigError(f"camera.lens = {self.lens!r}: allowed 'pinhole' or 'equidistant'")
        top = math.pi if self.lens == "pinhole" else math.radians(270.0)
        if not 0 < self.horizontal_fov < top:
            raise ConfigError(
                f"camera.horizontal_fov = {math.degrees(self.horizontal_fov):.4g}°: allowed "
                f"(0, {math.degrees(top):.0f})° for a {self.lens} lens"
            )


def frames_to_confirm(target_snr: float) -> float:
    """Frames the detector needs to confirm a steady target of single-frame SNR
    ``target_snr`` (inf: never; ``DetectorSettings.frames_to_confirm``)."""
    from spherical_vpc_ros.core.detection.detector import DetectorSettings  # (numba: lazily)

    return DetectorSettings().frames_to_confirm(target_snr)


def check_target_snr(target_snr: float | None) -> None:
    """A clear error for a camera target the detector would never confirm (None: ungated)."""
    if target_snr is not None and not math.isfinite(frames_to_confirm(target_snr)):
        raise ConfigError(
            f"sensor.target_snr = {target_snr!r}: the detector never confirms a "
            "target that faint (docs/detection.md); null reports every detection"
        )


@dataclass(frozen=True)
class SensorSpec:
    """Feature sensor: the paper's virtual point (full sphere) or a real camera section."""

    mode: SensorMode = "virtual"
    rate_hz: float = 25.0
    feature_noise: float = math.radians(0.1)  # virtual point: σ of σ and γ noise (rad)
    delay_s: float = 0.0  # image-processing delay
    miss_probability: float = 0.0
    detect_after_s: float = 0.0  # the object is first seen at this time
    camera: CameraSpec = field(default_factory=CameraSpec)
    # A rig of several cameras (replaces ``camera`` when given); the first that images the
    # object gives the feature, tagged with that camera's name.
    cameras: tuple[CameraSpec, ...] = ()
    # Bound the avoider's σ, γ and s* to what the rig sees (vpc.avoidance.coverage), unless
    # the scenario gives that coverage itself.
    coverage_from_rig: bool = True
    # A camera's detector reports a target only once its track is confirmed — its HMM score
    # at the target, built by frames in which the target (of this single-frame SNR) is
    # detected and worn down by those it is not, reaching the threshold (sim.sensors.
    # TrackConfirmation; 6, the evidence cap: two frames in a row) — and then while the
    # track coasts through up to ``track_coast_frames`` frames without a detection. None:
    # every frame's detection is reported. The virtual point (no detector) is never gated.
    target_snr: float | None = 6.0
    track_coast_frames: int = 5

    def __post_init__(self) -> None:
        if self.mode not in ("virtual", "camera"):
            raise ConfigError(f"sensor.mode = {self.mode!r}: allowed 'virtual' or 'camera'")
        if self.track_coast_frames < 0:
            raise ConfigError(
                f"sensor.track_coast_frames = {self.track_coast_frames!r}: allowed ≥ 0"
            )
        check_target_snr(self.target_snr)
        names = [c.name for c in self.rig]
        if len(set(names)) != len(names):
            raise ConfigError(f"sensor.cameras: names must differ, got {names}")

    @property
    def rig(self) -> tuple[CameraSpec, ...]:
        """The cameras of the rig (``cameras``, or the one ``camera``)."""
        return self.cameras or (self.camera,)


@dataclass(frozen=True)
class MocapSpec:
    """Mocap position + yaw stream."""

    rate_hz: float = 100.0
    position_noise_m: float = 0.001
    yaw_noise_rad: float = 0.003


@dataclass(frozen=True)
class WindSpec:
    """Constant wind plus white gusts (NED, m/s), acting through linear drag."""

    velocity_ned: tuple[float, float, float] = (0.0, 0.0, 0.0)
    gust_std_mps: float = 0.0
    drag_per_s: float = 0.3


@dataclass(frozen=True)
class Scenario:
    """One encounter."""

    name: str = "encounter"
    description: str = ""
    duration_s: float = 30.0
    seed: int = 0
    stop_after_resume_s: float | None = 4.0  # end the run this long after RESUME (None: never)
    expected_stop_time_s: float | None = None  # the paper's figure, if it gives one
    stop_time_tolerance_s: float = 3.0
    aircraft: AircraftInit = field(default_factory=AircraftInit)
    object: ObjectSpec = field(default_factory=ObjectSpec)
    sensor: SensorSpec = field(default_factory=SensorSpec)
    mocap: MocapSpec = field(default_factory=MocapSpec)
    wind: WindSpec = field(default_factory=WindSpec)
    vpc: VpcSettings = field(default_factory=VpcSettings)

    def __post_init__(self) -> None:
        if not self.duration_s > 0:
            raise ConfigError(f"duration_s = {self.duration_s}: allowed > 0")
        if not self.sensor.rate_hz > 0 or not self.mocap.rate_hz > 0:
            raise ConfigError("sensor.rate_hz and mocap.rate_hz must be > 0")
        if not 0 <= self.sensor.miss_probability < 1:
            raise ConfigError(
                f"sensor.miss_probability = {self.sensor.miss_probability}: allowed [0, 1)"
            )
        if self.sensor.delay_s < 0:
            raise ConfigError("sensor.delay_s must be ≥ 0")
        if self.object.safety_radius_m <= 0:
            raise ConfigError("object.safety_radius_m must be > 0")


def _build(cls: type, data: dict[str, Any], where: str) -> Any:
    known = {f.name: f for f in fields(cls)}
    kwargs: dict[str, Any] = {}
    if data is not None and not isinstance(data, dict):
        section = where.rstrip(".") or "the scenario"
        raise ConfigError(f"{section} must be a mapping of keys, got {data!r}")
    for key, value in (data or {}).items():
        name = key[:-4] if key.endswith("_deg") else key
        if name not in known:
            raise ConfigError(f"unknown scenario key {where}{key}; allowed {sorted(known)}")
        default = getattr(cls(), name) if name != "vpc" else None
        if name == "vpc":
            value = VpcSettings.from_dict(value)
        elif name == "cameras":
            if not isinstance(value, list):
                raise ConfigError(f"{where}cameras must be a list of cameras, got {value!r}")
            value = tuple(
                _build(CameraSpec, item, f"{where}cameras[{i}].") for i, item in enumerate(value)
            )
        elif hasattr(default, "__dataclass_fields__"):
            value = _build(type(default), value, f"{where}{name}.")
        elif key.endswith("_deg"):
            value = math.radians(float(value))
        else:
            value = _scalar(value, default, f"{where}{key}")
        kwargs[name] = value
    return cls(**kwargs)


def _scalar(value: Any, default: Any, key: str) -> Any:
    """Convert one value to the type of its default, or say which key is wrong and why."""
    try:
        if isinstance(default, tuple):
            converted = tuple(float(v) for v in value)
            if default and len(converted) != len(default):
                raise ConfigError(f"{key} needs {len(default)} numbers, got {value!r}")
            return converted
        if isinstance(default, bool):
            if not isinstance(value, bool):
                raise ConfigError(f"{key} = {value!r}: expected true or false")
            return value
        if isinstance(default, int) and not isinstance(default, bool):
            if isinstance(value, bool) or int(value) != float(value):
                raise ConfigError(f"{key} = {value!r}: expected an integer")
            return int(value)
        if isinstance(default, float) or (default is None and isinstance(value, int | float)):
            return None if value is None else float(value)
        if isinstance(default, str) and not isinstance(value, str):
            raise ConfigError(f"{key} = {value!r}: expected a string")
    except ConfigError:
        raise
    except (TypeError, ValueError):
        raise ConfigError(f"{key} = {value!r}: expected {type(default).__name__}") from None
    return value


def load_scenario(path: str | Path) -> Scenario:
    """Load and validate a scenario YAML."""
    try:
        with open(path, encoding="utf-8") as stream:
            data = yaml.safe_load(stream) or {}
        if not isinstance(data, dict):
            raise ConfigError(f"the file must hold a mapping of keys, got {data!r}")
        data.setdefault("name", Path(path).stem)
        return _build(Scenario, data, "")
    except (ConfigError, yaml.YAMLError, TypeError, ValueError) as error:
        raise ConfigError(f"scenario file {path}: {error}") from None


def scenario_from_dict(data: dict[str, Any]) -> Scenario:
    """Build a scenario from a mapping (same keys as the YAML). The avoider cruises at
    ``vpc.model.forward_speed_mps``; a file that sets only ``aircraft.forward_speed_mps``
    means that speed for both (else the aircraft would start at one and fly the other)."""
    scenario = _build(Scenario, data, "")
    aircraft, vpc = (data or {}).get("aircraft") or {}, (data or {}).get("vpc") or {}
    model = vpc.get("model") if isinstance(vpc, dict) else None
    if "forward_speed_mps" in aircraft and not (
        isinstance(model, dict) and "forward_speed_mps" in model
    ):
        scenario = cruising_at(scenario, scenario.aircraft.forward_speed_mps)
    return scenario


def cruising_at(scenario: Scenario, speed_mps: float) -> Scenario:
    """A copy whose avoider cruises at ``speed_mps`` (``vpc.model.forward_speed_mps``)."""
    model = replace(scenario.vpc.model, forward_speed_mps=speed_mps)
    return replace(scenario, vpc=replace(scenario.vpc, model=model))


def with_seed(scenario: Scenario, seed: int) -> Scenario:
    """A copy with another seed."""
    return replace(scenario, seed=seed)
