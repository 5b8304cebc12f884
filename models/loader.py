"""Load any model file by its `kind`: swapping the flown model is a config change."""

from __future__ import annotations

import importlib
from pathlib import Path

from models.schema import SchemaError, load_document
from models.vehicle import VehicleModel

# kind -> "module:class" with a `from_dict(doc, source)` classmethod. Imported lazily so
# loading a physics model never imports the GP code and vice versa.
MODEL_KINDS: dict[str, str] = {
    "physics": "models.physics_vehicle:PhysicsVehicle",
    "hybrid": "models.hybrid:HybridVehicle",
    "augmented": "models.augmented:AugmentedVehicle",
}

DATA_DIR = Path(__file__).parent / "data"


def model_class(kind: str, source: str = "<model>"):
    if kind not in MODEL_KINDS:
        raise SchemaError(f"{source}: 'kind' is {kind!r}, expected one of {sorted(MODEL_KINDS)}")
    module, _, cls = MODEL_KINDS[kind].partition(":")
    return getattr(importlib.import_module(module), cls)


def load_model(path: str | Path) -> VehicleModel:
    """Read a model YAML (physics, hybrid, augmented) and build the VehicleModel."""
    doc = load_document(path)
    return model_class(doc["kind"], str(path)).from_dict(doc, str(path))


def bundled_model_path(name: str) -> Path:
    """Path of a model shipped in models/data (e.g. 'physics_default')."""
    p = DATA_DIR / f"{name}.yaml"
    if not p.exists():
        names = sorted(q.stem for q in DATA_DIR.glob("*.yaml"))
        raise SchemaError(f"no bundled model {name!r}; bundled: {', '.join(names)}")
    return p


def default_model_path() -> Path:
    """The model the emulator flies when none is named: the bundled identified model of a
    real 250-size quad when present, else the physics vehicle."""
    hybrid = DATA_DIR / "hybrid_default.yaml"
    return hybrid if hybrid.exists() else DATA_DIR / "physics_default.yaml"
