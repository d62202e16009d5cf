from os import PathLike
from pathlib import Path
from typing import Any, Dict, Optional, Union

from ._sandpack import (
    Material as Material,
    Pack as Pack,
    SandpackError as SandpackError,
    World as World,
    __version__ as __version__,
    pack_formats as pack_formats,
    read_container as read_container,
    read_pack as read_pack,
    write_pack as write_pack,
)

_Path = Union[str, PathLike[str]]

class Results:
    folder: Path
    history: Any
    summary: Dict[str, Any]
    snapshots: Dict[str, Pack]
    snapshot_info: Dict[str, Dict[str, Any]]
    experiment: str

def permeability(
    pack: Pack,
    throat: str = "in-face",
    centre: Optional[Any] = None,
    radius: Optional[float] = None,
    reference: Optional[Pack] = None,
    k0: str = "per-direction",
    spheres: str = "centre+6",
    bootstrap: int = 200,
    seed: int = 1,
    solver: str = "shared-pcg",
    conductance: str = "r4-over-d",
    offset_tolerance: float = 1e-6,
) -> Dict[str, Any]:
    """Permeability of `pack` (``sandpack perm``): directions, ellipsoid, tensor and their
    uncertainty as dicts and NumPy arrays."""
def run(
    experiment: Union[_Path, Dict[str, Any], None] = None,
    out: _Path = "results",
    force: bool = False,
    permeability: bool = True,
    checkpoint_every: int = 20000,
) -> Results: ...
def resume(folder: _Path) -> Results: ...
def load_results(folder: _Path, pandas: Optional[bool] = None) -> Results: ...
