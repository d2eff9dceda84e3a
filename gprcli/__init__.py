"""gprcli: relative pose and floor plan from two or more 360-degree panoramas of one room (GPR-Net)."""

__version__ = "0.1.0"
