"""gprcli: relative pose and floor plan from two or more 360-degree panoramas of one room (GPR-Net)."""

__version__ = "0.6.3"  # the one place the version is written (pyproject.toml reads it); CHANGELOG.md says what changed
