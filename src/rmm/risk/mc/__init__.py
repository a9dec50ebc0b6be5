"""The Monte Carlo's parts: sampling at TCA (sampling), two-body orbits of many samples and the
closest-approach / first-contact search (orbits, search), windows and sample counts (window).
The public entry point is rmm.risk.montecarlo.montecarlo_pc."""
