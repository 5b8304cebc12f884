"""`kind: augmented`: a base model plus named physical effects (models/effects.py).

The discrepancy workflow writes these: the base model (embedded, so the file stands alone),
the effects it found with their fitted parameters, and the evidence for them. Loading one
gives the base model's own class built with the effects (every model implements
`with_effects`), so an augmented model is still a plain `VehicleModel`.
"""

from __future__ import annotations

from typing import Any

from models.effects import Effect, effects_from_list
from models.schema import check_document, open_document

KIND = "augmented"
SCHEMA_VERSION = 1


class AugmentedVehicle:
    """Namespace for the augmented file format; instances are the base model's class."""

    @staticmethod
    def build(base_doc: dict[str, Any], effects: tuple[Effect, ...], source: str = "<dict>"):
        from models.loader import model_class  # late: loader maps kinds to classes

        check_document(base_doc, f"{source}: base")
        if base_doc["kind"] == KIND:
            base = AugmentedVehicle.from_dict(base_doc, source)
        else:
            base = model_class(base_doc["kind"], source).from_dict(base_doc, f"{source} (base)")
        if not hasattr(base, "with_effects"):
            raise TypeError(f"{source}: a {base_doc['kind']} model cannot take effects")
        return base.with_effects(effects)

    @staticmethod
    def from_dict(doc: dict[str, Any], source: str = "<dict>"):
        top = open_document(doc, source, KIND, SCHEMA_VERSION)
        top.get_str("name", "augmented")
        base_doc = top.get_any("base")
        effects = effects_from_list(top.get_any("effects"), source)
        top.get_any("evidence", {})  # free-form provenance written by the discrepancy workflow
        top.done()
        if not isinstance(base_doc, dict):
            raise top.error("base", "must be a model mapping (kind, schema_version, ...)")
        return AugmentedVehicle.build(base_doc, effects, source)

    @staticmethod
    def to_dict(base_doc: dict[str, Any], effects: tuple[Effect, ...], name: str = "augmented",
                evidence: dict[str, Any] | None = None) -> dict[str, Any]:
        d: dict[str, Any] = {"kind": KIND, "schema_version": SCHEMA_VERSION, "name": name, "base": base_doc,
                             "effects": [e.to_dict() for e in effects]}
        if evidence:
            d["evidence"] = evidence
        return d
