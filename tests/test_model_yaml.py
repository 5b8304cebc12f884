"""Model files: round trip, and bad files fail with the file and the key named."""

import math

import pytest
import yaml

from models.loader import bundled_model_path, default_model_path, load_model
from models.physics_vehicle import PhysicsVehicle
from models.quad_params import QuadParams
from models.schema import SchemaError, dump_document
from models.vehicle import PilotCommand


def write(tmp_path, doc, name="m.yaml"):
    p = tmp_path / name
    p.write_text(yaml.safe_dump(doc) if not isinstance(doc, str) else doc)
    return p


def default_doc():
    return PhysicsVehicle().to_dict()


def test_bundled_physics_loads_and_round_trips(tmp_path):
    m = load_model(bundled_model_path("physics_default"))
    assert isinstance(m, PhysicsVehicle) and m.params == QuadParams()
    p = tmp_path / "copy.yaml"
    dump_document(m.to_dict(), p)
    m2 = load_model(p)
    assert m2.params == m.params and m2.gains == m.gains
    for model in (m, m2):
        model.reset()
    cmd = PilotCommand(0.05, -0.02, 0.3, 0.6)
    for _ in range(400):
        a, b = m.step(cmd, 0.0025), m2.step(cmd, 0.0025)
        assert a == b  # bit-identical


def test_default_model_path_exists():
    assert default_model_path().exists()


@pytest.mark.parametrize(
    "mutate, key",
    [
        (lambda d: d["params"].pop("mass_kg"), "params.mass_kg"),
        (lambda d: d["params"].__setitem__("mass_kg", -1.0), "params.mass_kg"),
        (lambda d: d["params"].__setitem__("ixx_kg_m2", 0.0), "params.ixx_kg_m2"),
        (lambda d: d["params"].__setitem__("arm_length_m", "long"), "params.arm_length_m"),
        (lambda d: d["params"].__setitem__("thrust_coeff_n_s2", float("nan")), "params.thrust_coeff_n_s2"),
        (lambda d: d["params"].__setitem__("wings", 2), "params.wings"),
        (lambda d: d["stability"]["roll"].pop("kp"), "stability.roll.kp"),
        (lambda d: d["stability"]["pitch"].__setitem__("kd", -3.0), "stability.pitch.kd"),
        (lambda d: d.__setitem__("extra", 1), "extra"),
        (lambda d: d.pop("schema_version"), "schema_version"),
        (lambda d: d.__setitem__("schema_version", 99), "schema_version"),
        (lambda d: d.pop("stability"), "stability"),
    ],
)
def test_bad_files_name_file_and_key(tmp_path, mutate, key):
    d = default_doc()
    mutate(d)
    p = write(tmp_path, d)
    with pytest.raises(SchemaError) as e:
        load_model(p)
    msg = str(e.value)
    assert str(p) in msg and f"'{key}'" in msg


def test_not_yaml_and_wrong_kind(tmp_path):
    with pytest.raises(SchemaError, match="not valid YAML"):
        load_model(write(tmp_path, "kind: [unclosed"))
    with pytest.raises(SchemaError, match="'kind'"):
        load_model(write(tmp_path, {"kind": "zeppelin", "schema_version": 1}))
    with pytest.raises(SchemaError, match="top level must be a mapping"):
        load_model(write(tmp_path, "- 1\n- 2\n"))
    with pytest.raises(SchemaError, match="cannot read"):
        load_model(tmp_path / "missing.yaml")


def test_to_dict_is_finite_yaml():
    d = default_doc()
    text = yaml.safe_dump(d)
    assert "inf" not in text.lower() and "nan" not in text.lower()
    assert all(math.isfinite(v) for v in d["params"].values())
