"""The documentation site's build: the MkDocs hooks (hooks.py) and the generated configuration reference."""
