"""Type stubs of homography_servo (the classes and functions live in the Rust extension)."""

from os import PathLike
from pathlib import Path
from typing import Any, Dict, List, Mapping, Optional, Sequence, Tuple, Union, overload

import numpy as np
import numpy.typing as npt

_Path = Union[str, "PathLike[str]"]
_ScenarioArg = Union["Scenario", _Path]
_Value = Union[bool, int, float, str, Sequence[Any]]
_Vector = Union[Sequence[float], npt.NDArray[np.float64]]
F64 = npt.NDArray[np.float64]

class ScenarioError(Exception):
    """A scenario that cannot be read, parsed, overridden or validated (names the key)."""

class RunError(Exception):
    """A run, check, sweep or comparison that cannot start or go on."""

class Scenario:
    """A scenario: parsed from a file or text, changed key by key like ``--set``."""

    @staticmethod
    def from_file(path: _Path) -> "Scenario": ...
    @staticmethod
    def from_toml(text: str, base_dir: Optional[_Path] = None) -> "Scenario": ...
    def set(self, key: str, value: _Value) -> None: ...
    def validate(self) -> None: ...
    def to_toml(self) -> str: ...
    @property
    def base_dir(self) -> Path: ...
    @property
    def origin(self) -> str: ...

class Run:
    """A finished run (as ``homography-servo run``)."""

    @property
    def summary(self) -> Dict[str, Any]: ...
    @property
    def telemetry(self) -> Dict[str, F64]: ...
    @property
    def stop_reason(self) -> str: ...
    @property
    def stop_message(self) -> str: ...
    @property
    def converged(self) -> bool: ...
    @property
    def files(self) -> List[Path]: ...

class LawCommand:
    """What the paper's law would command now (a Sim's own law)."""

    @property
    def twist(self) -> F64: ...
    @property
    def e_v(self) -> F64: ...
    @property
    def e_omega(self) -> F64: ...
    @property
    def depth_estimate(self) -> float: ...

class Observation:
    """One camera frame of a Sim."""

    @property
    def t(self) -> float: ...
    @property
    def index(self) -> int: ...
    @property
    def image(self) -> Optional[npt.NDArray[np.uint8]]: ...
    @property
    def features(self) -> F64: ...
    @property
    def desired_features(self) -> F64: ...
    @property
    def homography(self) -> Optional[F64]: ...
    @property
    def joints(self) -> F64: ...
    @property
    def camera_pose(self) -> F64: ...
    @property
    def servo(self) -> Optional[LawCommand]: ...
    @property
    def realised_twist(self) -> F64: ...

class ServoError(Exception): ...
class FrameRefused(ServoError): ...

class Command:
    """What the image-fed Servo commands for one image."""

    @property
    def t(self) -> Optional[float]: ...
    @property
    def twist(self) -> F64: ...
    @property
    def e_v(self) -> F64: ...
    @property
    def e_omega(self) -> F64: ...
    @property
    def depth_estimate(self) -> float: ...
    @property
    def lambda_z(self) -> float: ...
    @property
    def homography(self) -> F64: ...
    @property
    def rotation(self) -> F64: ...
    @property
    def x_f_over_d(self) -> F64: ...
    @property
    def normal(self) -> Optional[F64]: ...
    @property
    def features(self) -> F64: ...
    @property
    def points(self) -> F64: ...
    @property
    def quality(self) -> Dict[str, object]: ...

_Image = npt.NDArray[np.uint8]

class Servo:
    """The image-fed servo (a real robot's loop, or a Sim as a black box): a scenario's, or
    one built from keyword arguments named as the scenario's keys, without a scenario."""

    @overload
    def __init__(
        self,
        scenario: _ScenarioArg,
        *,
        set: Optional[Mapping[str, _Value]] = None,
        **overrides: _Value,
    ) -> None: ...
    @overload
    def __init__(
        self,
        *,
        intrinsics: Mapping[str, float],
        reference: _Image,
        region: Optional[Sequence[Sequence[float]]] = None,
        target: Optional[Mapping[str, _Value]] = None,
        desired: Union[_Image, Sequence[Tuple[float, _Image]]],
        shown: Optional[Sequence[_Image]] = None,
        approach: Optional[Sequence[_Image]] = None,
        front_end: Optional[str] = None,
        features: Optional[Mapping[str, Any]] = None,
        control: Optional[Mapping[str, Any]] = None,
        estimator: Optional[Mapping[str, Any]] = None,
        distortion: Optional[Sequence[float]] = None,
        rate_hz: Optional[float] = None,
        seed: Optional[int] = None,
    ) -> None: ...
    def update(
        self,
        image: npt.NDArray[np.uint8],
        t: float,
        realised_twist: Optional[_Vector] = None,
    ) -> Command: ...
    @property
    def image_size(self) -> Tuple[int, int]: ...
    @property
    def depth_estimate(self) -> float: ...
    @property
    def front_end(self) -> str: ...

class Sim:
    """The arm loop one camera frame per step (arm scenarios only)."""

    def __init__(
        self,
        scenario: _ScenarioArg,
        projected: bool = False,
        *,
        set: Optional[Mapping[str, _Value]] = None,
    ) -> None: ...
    def reset(self) -> Observation: ...
    def step(
        self,
        twist: Optional[_Vector] = None,
        joint_velocities: Optional[_Vector] = None,
    ) -> Observation: ...
    @property
    def done(self) -> bool: ...
    @property
    def stop_reason(self) -> Optional[str]: ...
    @property
    def intrinsics(self) -> Tuple[float, float, float, float]: ...
    @property
    def joint_names(self) -> List[str]: ...
    @property
    def frame_dt(self) -> float: ...
    def summary(self) -> Dict[str, Any]: ...
    def telemetry(self) -> Dict[str, F64]: ...
    def write(self, out: _Path) -> List[Path]: ...

def run(
    scenario: _ScenarioArg,
    *,
    set: Optional[Mapping[str, _Value]] = None,
    projected: bool = False,
    out: Optional[_Path] = None,
    frames: bool = False,
) -> Run: ...
def check(scenario: _ScenarioArg, set: Optional[Mapping[str, _Value]] = None) -> List[str]: ...
def sweep(
    file: _Path,
    out: _Path,
    jobs: Optional[int] = None,
    shard: Optional[str] = None,
    projected: bool = False,
) -> Dict[str, Any]: ...
def compare(
    scenario: _ScenarioArg,
    laws: Union[str, Sequence[str]],
    out: _Path,
    *,
    set: Optional[Mapping[str, _Value]] = None,
    projected: bool = False,
) -> List[Dict[str, Any]]: ...
