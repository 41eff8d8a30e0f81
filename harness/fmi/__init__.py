"""The one layer that opens and drives FMUs; everything else in the harness stands on it.

- `archive`: an FMU file checked, read and extracted (`LoadedFmu`), its model description's variables,
  enumeration items, units and ranges, its states and inputs; clean-up of the extracted files.
- `logger`: the FMI logger callbacks that keep an instance's messages (`FmuLogger`).
- `parameters`: parameter values by name, checked against the model description and split into the
  FMI 2.0 Real and Integer (Enumeration) calls (`ParameterSet`).
- `instance`: one FMI 2.0 instance (Model Exchange or Co-Simulation) instantiated, set up and
  initialised, reset and freed (`FmuInstance`), with every failed call turned into an `FmuError` that
  carries what the FMU logged.
- `evaluator`: f(x, u), outputs and exact Jacobians at arbitrary points through Model Exchange
  (`ModelExchangeEvaluator`).

The Co-Simulation master (harness.cosim), the PRONTO model (harness.pronto.fmi_model) and the tests
open FMUs through `FmuInstance` only.
"""
from harness.fmi.archive import (
                                 DEFAULT_FMU,
                                 INPUT_NAMES,
                                 STATE_NAMES,
                                 FmuError,
                                 FmuFileError,
                                 LoadedFmu,
                                 ModelEvaluationError,
                                 default_fmu_path,
                                 fmu_file_hash,
)
from harness.fmi.evaluator import ModelExchangeEvaluator
from harness.fmi.instance import FmuInstance
from harness.fmi.logger import FmuLogger
from harness.fmi.parameters import ParameterSet

__all__ = ["DEFAULT_FMU", "INPUT_NAMES", "STATE_NAMES", "FmuError", "FmuFileError", "FmuInstance", "FmuLogger",
           "LoadedFmu", "ModelEvaluationError", "ModelExchangeEvaluator", "ParameterSet", "default_fmu_path",
           "fmu_file_hash"]
