"""``jointgym sweep``: search spaces, Optuna storages, the study and its workers, and its report."""
