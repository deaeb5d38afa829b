"""Cross-checks of the project's models with other engines (`python -m cosim crosscheck ...`)."""
