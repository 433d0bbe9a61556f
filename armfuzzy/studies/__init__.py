"""Studies built on simulations: scenarios, experiments, PSO tuning, sweeps, the robustness
campaign and the adaptation study."""
