"""The simulation layer: configuration and plant presets, discretisation, the batch of stages
over the jitted loop, metrics, feasibility and the paper's named cases (mm, s, V)."""
