"""cellcal: find where a contactless sensor really sits on a robot (core: no hardware here)."""
__version__ = "0.1.0"
