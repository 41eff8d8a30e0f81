"""harness/data/car_presets.json against the paper's Appendix A, and the FMU's defaults.

The numbers below are typed from the paper's Appendix A (tire table, the
saloon and sports car mass data, the Adams MDI_Demo_Vehicle block), not copied
from the data file. g is not in the paper: 9.81 m/s^2 (docs/paper-errata.md E15).
"""
from __future__ import annotations

import json

import numpy as np
import pytest

from harness.presets import PRESET_FILE, load_parameter_file, load_preset, preset_names

# Appendix A tire table, columns (rear, front); the saloon and the sports car share these tires
PAPER_TIRES = {
    "d_x": (1.355, 1.381), "c_x": (1.61, 1.61), "b_x": (11.919, 11.696), "e_x": (0.0263, 0.0263),
    "c_xbeta": (1.1231, 1.1231), "r_bx1": (13.476, 13.476), "r_bx2": (11.354, 11.354),
    "d_y": (1.3, 1.3), "c_y": (0.9, 0.833), "b_y": (11.478, 15.418), "e_y": (-2.223, -1.256),
    "c_ykappa": (1.0533, 1.0533), "r_by1": (7.7856, 7.7856), "r_by2": (8.1697, 8.1697),
}
# the Adams block's own tire table (rear, front)
PAPER_ADAMS_TIRES = {
    "d_x": (1.48, 1.48), "c_x": (1.37, 1.37), "b_x": (18.22, 18.22), "e_x": (-0.46, -0.46),
    "c_xbeta": (1.1231, 1.1231), "r_bx1": (13.476, 13.476), "r_bx2": (11.354, 11.354),
    "d_y": (1.22, 1.22), "c_y": (1.25, 1.25), "b_y": (17.8, 17.8), "e_y": (0.02, 0.02),
    "c_ykappa": (1.0533, 1.0533), "r_by1": (7.7856, 7.7856), "r_by2": (8.1697, 8.1697),
}
PAPER_CARS = {
    "saloon": dict(m=1150.0, a=1.064, b=1.569, h=0.57,
                   I_b=[[1850, 0, -120], [0, 1630, 0], [-120, 0, 1850]], tires=PAPER_TIRES, driven="front"),
    "sports": dict(m=1480.0, a=1.421, b=1.029, h=0.42,
                   I_b=[[590, 0, -50], [0, 1730, 0], [-50, 0, 1950]], tires=PAPER_TIRES, driven="rear"),
    "adams": dict(m=1528.68, a=1.48, b=1.08, h=0.43,
                  I_b=[[583.39, 0, -1.91], [0, 6129.12, 0], [-1.91, 0, 6022.36]], tires=PAPER_ADAMS_TIRES,
                  driven=None),  # the paper does not say which axle the Adams car drives
}
G = 9.81


def expected_parameters(car: str) -> dict[str, float]:
    c = PAPER_CARS[car]
    out = {"m": c["m"], "a": c["a"], "b": c["b"], "h": c["h"], "g": G,
           "I_zz": float(c["I_b"][2][2]), "I_xz": float(c["I_b"][0][2])}
    for name, (rear, front) in c["tires"].items():
        out[f"{name}_front"] = front
        out[f"{name}_rear"] = rear
    return out


def test_the_preset_file_holds_the_three_cars_of_appendix_a():
    data = json.loads(PRESET_FILE.read_text())
    assert sorted(k for k in data if not k.startswith("_")) == sorted(PAPER_CARS)
    assert set(PAPER_CARS) <= set(preset_names())  # other presets (fitted ones) may come from elsewhere


@pytest.mark.parametrize("car", sorted(PAPER_CARS))
def test_preset_equals_appendix_a(car):
    preset = load_preset(car)
    expected = expected_parameters(car)
    assert set(preset.parameters) == set(expected)
    wrong = {k: (preset.parameters[k], v) for k, v in expected.items() if preset.parameters[k] != v}
    assert not wrong, f"{PRESET_FILE} [{car}] differs from Appendix A (file, paper): {wrong}"
    raw = json.loads(PRESET_FILE.read_text())[car]
    assert raw["inertia_tensor"] == PAPER_CARS[car]["I_b"]
    if PAPER_CARS[car]["driven"] is not None:
        assert preset.driven_axle == PAPER_CARS[car]["driven"]


def test_sports_car_wheelbase_is_the_one_of_figure_4():
    p = load_preset("sports").parameters
    assert p["a"] + p["b"] == pytest.approx(2.45, abs=1e-12)


@pytest.mark.parametrize("car", sorted(PAPER_CARS))
def test_corollary_2_6_holds_for_the_preset(car):
    """d_x^r + d_x^f + d_y^f < (a+b)/h, so the extended mass matrix is never singular (Corollary 2.6)."""
    p = load_preset(car).parameters
    assert p["d_x_rear"] + p["d_x_front"] + p["d_y_front"] < (p["a"] + p["b"]) / p["h"]


def test_preset_names_are_fmu_parameters(fmu):
    md = fmu.model_description
    tunable = {v.name for v in md.modelVariables if v.causality == "parameter" and v.variability == "tunable"}
    for car in PAPER_CARS:
        assert set(load_preset(car).parameters) <= tunable


def test_fmu_default_parameters_are_the_sports_car(fmu, raw_instance):
    sports = load_preset("sports").parameters
    md = fmu.model_description
    starts = {v.name: v.start for v in md.modelVariables if v.causality == "parameter"}
    for name, value in sports.items():
        assert float(starts[name]) == value, name
    assert int(starts["variant"]) == 1 and int(starts["loss_function_form"]) == 1
    # and the binary agrees with its model description
    inst = raw_instance("cs")
    inst.f.setupExperiment(startTime=0.0)
    inst.f.enterInitializationMode()  # getters are allowed from here on (FMI 2.0 state machine)
    names = sorted(sports)
    np.testing.assert_array_equal(inst.get(*names), [sports[n] for n in names])
    assert inst.f.getInteger([fmu.vr["variant"], fmu.vr["loss_function_form"]]) == [1, 1]


# -------------------------------------------------- user parameter files

def test_unknown_preset_lists_the_names():
    with pytest.raises(ValueError) as info:
        load_preset("lorry")
    assert "'lorry'" in str(info.value) and ", ".join(preset_names()) in str(info.value)


@pytest.mark.parametrize("content,fragment", [
    ('{"parameters": {"m": "heavy", "a": 1, "b": 1, "h": 0.5, "I_zz": 1, "I_xz": 0, "g": 9.81}}', "field 'm'"),
    ('{"m": NaN, "a": 1, "b": 1, "h": 0.5, "I_zz": 1, "I_xz": 0, "g": 9.81}', "field 'm'"),
    ('{"m": 1000, "a": 1, "b": 1, "h": 0.5, "I_zz": 1, "g": 9.81}', "missing field(s) I_xz"),
    ('{"m": 1000, "a": 1, "b": 1, "h": 0.5, "I_zz": 1, "I_xz": 0, "g": 9.81, "driven_axle": "both"}',
     "driven_axle"),
    ('{"m": 1000,\n "a": }', "line 2 column"),
    ('[1, 2]', "JSON object"),
])
def test_bad_parameter_file_names_file_and_field(tmp_path, content, fragment):
    path = tmp_path / "car.json"
    path.write_text(content)
    with pytest.raises(ValueError) as info:
        load_parameter_file(path)
    assert str(path) in str(info.value) and fragment in str(info.value)


def test_car_file_names_unknown_and_missing_parameters(tmp_path):
    """A user's car file: a misspelt name is refused with a hint, missing tire coefficients are refused
    (not silently taken from some preset), and "base" starts from a preset explicitly."""
    from harness.presets import TIRE_PARAMETERS
    body = {"m": 1100.0, "a": 1.0, "b": 1.5, "h": 0.5, "I_zz": 1500.0, "I_xz": 0.0, "g": 9.81}
    path = tmp_path / "hatch.json"
    path.write_text(json.dumps({"parameters": body}))
    with pytest.raises(ValueError) as info:
        load_parameter_file(path)
    assert str(path) in str(info.value) and "missing tire coefficient(s) d_x_front" in str(info.value)
    path.write_text(json.dumps({"base": "saloon", "driven_axle": "front", "parameters": {**body, "I_z": 1.0}}))
    with pytest.raises(ValueError, match=r"unknown parameter 'I_z' \(did you mean 'I_zz'\?\)"):
        load_parameter_file(path)
    path.write_text(json.dumps({"base": "lorry", "parameters": body}))
    with pytest.raises(ValueError, match="base 'lorry' is not a car preset"):
        load_parameter_file(path)
    path.write_text(json.dumps({"base": "saloon", "parameters": {**body, "d_y_front": 0.9}}))
    car = load_parameter_file(path)
    saloon = load_preset("saloon")
    assert car.parameters["m"] == 1100.0 and car.parameters["d_y_front"] == 0.9
    assert all(car.parameters[k] == saloon.parameters[k] for k in TIRE_PARAMETERS if k != "d_y_front")
    assert car.driven_axle == saloon.driven_axle
    full = {**saloon.parameters, **body}
    path.write_text(json.dumps({"driven_axle": "front", "parameters": full}))
    assert load_parameter_file(path).parameters == full


def test_model_parameters_are_the_fmus(fmu_path):
    """presets' list of names is the model description's parameters (the car file's vocabulary)."""
    from harness.fmi import LoadedFmu
    from harness.presets import MODEL_PARAMETERS, SETTINGS
    with LoadedFmu.load(fmu_path) as fmu:
        names = [v.name for v in fmu.model_description.modelVariables if v.causality == "parameter"]
    assert sorted(names) == sorted(MODEL_PARAMETERS + SETTINGS)
