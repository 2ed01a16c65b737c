"""The JSON Schemas (draft 2020-12) of every document brdfx writes; installed as ``brdfx.schemas``."""
