"""The project's own command-line tools (each module has a ``main()``)."""
