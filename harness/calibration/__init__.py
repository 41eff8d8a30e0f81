"""Calibration of LT-CAR parameters from traces alone (`python -m harness calibrate`); see docs/calibration.md."""
from harness.calibration.problem import (
    DEFAULT_SIGNALS,
    CalibrationProblem,
    CalibrationResult,
    build_problem,
    calibrate,
    case_data,
    parse_bounds,
    start_car_name,
)
from harness.calibration.sensitivity import CaseData, CaseResponse, respond
from harness.calibration.solver import CalibrationError

__all__ = ["DEFAULT_SIGNALS", "CalibrationError", "CalibrationProblem", "CalibrationResult", "CaseData", "CaseResponse",
           "build_problem", "calibrate", "case_data", "parse_bounds", "respond",
           "start_car_name"]
