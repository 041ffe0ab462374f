"""Type stubs of the native module (see the package docstring)."""

from os import PathLike
from typing import Any, Dict, List, Mapping, Optional, Sequence, Union

import numpy as np
import numpy.typing as npt

_Path = Union[str, "PathLike[str]"]
_Set = Union[Mapping[str, Any], Sequence[str], None]
_FloatArray = npt.NDArray[np.float64]

class ScenarioError(Exception):
    """A scenario that cannot be read, parsed, overridden or validated."""

class RunError(Exception):
    """A run, check, sweep or comparison that could not start or go on."""

class Scenario:
    """A scenario: the CLI's TOML schema (unknown keys rejected)."""

    @staticmethod
    def from_file(path: _Path) -> "Scenario": ...
    @staticmethod
    def from_toml(text: str, name: str = "<toml>") -> "Scenario": ...
    def set(self, key: str, value: Any) -> "Scenario":
        """Override one field (as ``--set key=value``); ScenarioError names a bad key."""
    def get(self, key: str) -> Any:
        """The value of one field (dotted path, defaults included)."""
    def validate(self) -> None: ...
    def to_toml(self) -> str: ...
    @property
    def origin(self) -> str: ...

class Run:
    """The results of a whole run."""

    @property
    def summary(self) -> Dict[str, Any]: ...
    @property
    def stop_reason(self) -> str: ...
    @property
    def stop_message(self) -> str: ...
    @property
    def converged(self) -> bool: ...
    @property
    def telemetry(self) -> Dict[str, _FloatArray]:
        """Column name → float64 array, the columns of telemetry.csv."""
    @property
    def files(self) -> List[str]: ...
    @property
    def adapter(self) -> Optional[str]: ...

class Servo:
    """What the scenario's (the paper's) law would command at a frame."""

    @property
    def twist(self) -> _FloatArray:
        """[v_x, v_y, v_z, w_x, w_y, w_z], camera frame."""
    @property
    def e_v(self) -> _FloatArray: ...
    @property
    def e_omega(self) -> _FloatArray: ...
    @property
    def depth_estimate(self) -> float: ...

class Observation:
    """One camera frame."""

    @property
    def index(self) -> int: ...
    @property
    def t(self) -> float: ...
    @property
    def image(self) -> Optional[npt.NDArray[np.uint8]]:
        """H×W×3 uint8 (None with projected features); drawn on first read."""
    @property
    def features(self) -> _FloatArray:
        """N×2 pixels, NaN where missing."""
    @property
    def desired_features(self) -> _FloatArray: ...
    @property
    def homography(self) -> Optional[_FloatArray]:
        """G (3×3), reference pixels → current pixels."""
    @property
    def joints(self) -> _FloatArray: ...
    @property
    def camera_pose(self) -> _FloatArray:
        """True camera pose, world ← optical frame, 4×4."""
    @property
    def servo(self) -> Optional[Servo]: ...

class Sim:
    """A scenario's arm run, stepped one camera frame per call."""

    def __init__(
        self, scenario: Union[Scenario, _Path], projected: bool = False, *, set: _Set = None
    ) -> None: ...
    def reset(self) -> Observation: ...
    def step(
        self,
        twist: Optional[Sequence[float]] = None,
        joint_velocities: Optional[Sequence[float]] = None,
    ) -> Observation: ...
    @property
    def observation(self) -> Observation: ...
    @property
    def done(self) -> bool: ...
    @property
    def stop_reason(self) -> Optional[str]: ...
    @property
    def stop_message(self) -> Optional[str]: ...
    @property
    def joint_names(self) -> List[str]: ...
    @property
    def intrinsics(self) -> _FloatArray: ...
    @property
    def frame_dt(self) -> float: ...
    def summary(self) -> Dict[str, Any]: ...
    def telemetry(self) -> Dict[str, _FloatArray]: ...
    def write(self, out: _Path) -> Run: ...

def run(
    scenario: Union[Scenario, _Path],
    *,
    set: _Set = None,
    projected: bool = False,
    out: Optional[_Path] = None,
    frames: bool = False,
) -> Run: ...
def check(scenario: Union[Scenario, _Path], set: _Set = None) -> List[str]: ...
def sweep(
    file: _Path,
    out: _Path,
    jobs: Optional[int] = None,
    shard: Optional[str] = None,
    projected: bool = False,
    keep_runs: bool = False,
) -> Dict[str, Any]: ...
def compare(
    scenario: Union[Scenario, _Path],
    laws: Union[str, Sequence[str]],
    out: _Path,
    *,
    set: _Set = None,
    projected: bool = False,
) -> List[Dict[str, Any]]: ...
