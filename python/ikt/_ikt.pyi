# Type hints of the native module; the documented API is in __init__.py.
from typing import List, Optional, Tuple

__version__: str

def scenario_json(path: str, sets: List[str]) -> str: ...
def run(
    path: str, sets: List[str], threads: Optional[int] = None, out: Optional[str] = None, progress: bool = True
) -> Tuple[str, str, str, str, bool]: ...
def sweep(
    studies: List[str],
    sets: List[str],
    out: Optional[str] = None,
    trials: Optional[int] = None,
    ticks: Optional[int] = None,
    jobs: Optional[int] = None,
    threads: Optional[int] = None,
    progress: bool = True,
    shard: Optional[Tuple[int, int]] = None,
    report_only: bool = False,
) -> Tuple[List[Tuple[str, str]], int]: ...
def comparable(summary_json: str) -> str: ...
