"""brace_harness: the Brace controller (FMU or Zenoh service) driving MuJoCo and exudyn plants
built from the project's URDF, each checked against `brace inspect` before it is used."""

__version__ = "0.1.0"
