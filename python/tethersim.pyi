"""Type stubs of the tethersim module (SI units: m, s, kg, N, V, A, rad)."""
from typing import Any, Dict, List, Mapping, Sequence, Union

import numpy as np

__version__: str

Value = Union[bool, int, float, Sequence[float]]

class Case:
    """A validated case. c[key] reads a case key; c[key] = value sets it with
    the reader's validation (ValueError naming the key and its range)."""
    name: str
    toml: str
    def __getitem__(self, key: str) -> Value: ...
    def __setitem__(self, key: str, value: Value) -> None: ...
    def keys(self) -> List[str]: ...

def read_case(path: str, overrides: Mapping[str, Value] = ...) -> Case:
    """Reads a case file with overrides (case key -> value). ValueError on bad input."""

def unit(key: str) -> str:
    """SI unit of a case key, e.g. unit('controller.outer_gain') == 'N/(m/s)'."""

def run(case: Case) -> Dict[str, Any]:
    """Simulates a case: {'metrics': run --json summary (units in the names),
    'solver': IDA counters, 'events': [{'time' [s], 'kind', 'detail'}],
    'series': {HDF5 path: read-only np.ndarray, time first}, 'units': {HDF5 path: unit}}.
    Releases the GIL; Ctrl-C raises KeyboardInterrupt."""

def linearize(case: Case) -> Dict[str, Any]:
    """Eq. 11: 'A', 'B', 'C' (np.ndarray), 'poles' (complex np.ndarray, 1/s),
    'transfer_function', ranks, 'jacobian_check' and the rest of linearize --json."""

def sweep(campaign: str, output: str, threads: int = 2, samples: int = 0) -> Dict[str, Any]:
    """Runs a campaign file into the campaign HDF5 file `output`; returns the
    outcome counts per arm (MODEL, or VARIANT.MODEL with [[variant]] tables),
    the sample count and the wall time [s]."""
