"""The project's scripts; the Python ones run as modules from the project root
(``python -m scripts.bench``), through the thin wrappers beside them."""
