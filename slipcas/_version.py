"""The package version, in one place: ``pyproject.toml`` reads it (``dynamic = ["version"]``)."""
__version__ = "0.1.0"

#: the release that removes what is deprecated now (old module paths, old argument spellings)
REMOVED_IN = "0.2.0"
