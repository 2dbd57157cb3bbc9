"""Plants: the physical arm in MuJoCo or exudyn (see base.py for the common interface)."""
