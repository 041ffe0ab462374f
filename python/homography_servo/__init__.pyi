"""Type stubs of homography_servo (the classes and functions live in the Rust extension)."""

from os import PathLike
from pathlib import Path
from typing import Any, Dict, List, Mapping, Optional, Sequence, Tuple, Union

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

class Servo:
    """What the paper's law would command now."""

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
    def servo(self) -> Optional[Servo]: ...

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
