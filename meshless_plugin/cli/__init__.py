"""Command line: python -m meshless_plugin run | compare | scenes (see cli/main.py)."""
