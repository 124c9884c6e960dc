"""Command line: ``python -m meshless_plugin run|compare|check``."""
