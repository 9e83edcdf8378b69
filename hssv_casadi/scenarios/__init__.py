"""The paper's simulation scenarios (``paper_runs``) and scenario files in TOML
(``scenario_files``)."""
