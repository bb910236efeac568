"""The numerical cases of Lee et al. (NBS), "Numerical results", converted to SI once.

The paper quotes inches, lbf, kPa and kg/cm^3; the model (sim_plant.nbs_link) takes SI.
Every conversion is written out here, next to the paper's number:

    IN  = 0.0254 m                 (1 in)
    LBF = 4.4482216152605 N        (1 lbf; the paper's "40 lbf = 177.92 N")
    KPA = 1e3 Pa                   (E = 6.895e7 kPa = 6.895e10 Pa)
    KG_PER_CM3 = 1e6 kg/m^3        (rho = 0.2713e-2 kg/cm^3 = 2713 kg/m^3)

COMMON: parameters (a)-(f) common to all cases (plant side). CASES: Figs. 6-10, each
the plant config (keys of sim_plant.nbs_link) and what the paper reports (phi^f, R,
settling time) and, for the controller engineer, the coarse/fine control parameters
(g), (h) of that figure (the plant does not use them). Fig. 11 is Fig. 10 with a 10 ms
sampling interval, Fig. 12 is Fig. 8 with 4 ms.

Paper inconsistencies kept as printed (not fitted): the Fig. 6 caption says l = 80 in,
c = 80/s^2, gamma_0 = 28.25/s while its text says l = 60 in, c = 60/s^2 (r^t = 65 in <
80 in would be unreachable, so the text's 60 in is used); for Fig. 6 the static
equilibrium of the paper's own equations gives phi^f = 44.3 deg, not the 43.07 deg
printed (docs/plant-nbs.md).
"""
IN = 0.0254
LBF = 4.4482216152605
KPA = 1.0e3
KG_PER_CM3 = 1.0e6

COMMON = {
    "youngs_pa": 6.895e7 * KPA,            # (a) aluminium, E = 6.895e7 kPa
    "density_kg_m3": 0.2713e-2 * KG_PER_CM3,  # (a) rho = 0.2713e-2 kg/cm^3
    "r_outer_m": 1.0 * IN,                 # (b) r_o = 1 in = 2.54 cm
    "r_inner_m": 0.9 * IN,                 # (b) r_i = 0.9 in = 2.286 cm
    "payload_n": 40.0 * LBF,               # (c) m^a = 40 lbf
    "target_theta_deg": 45.0,              # (d) theta^t
    "target_phi_deg": 45.0,                # (d) phi^t
    "theta0_deg": 0.0,                     # (e) theta(0)
    "phi0_deg": 90.0,                      # (e) phi(0)
    "elements": 12,                        # (f) n (plant)
}

# (f)-(h) of the common list: observer elements, coarse and fine control parameters.
COMMON_CONTROL = {"observer_elements": 4, "c1": 40.0, "c2": 40.0, "d1": 40.0, "d2": 40.0,
                  "lambda0": 25.0, "gamma0": 26.25, "xi": 4.0, "zeta": 4.0,
                  "switch_theta_deg": 5.0, "switch_phi_deg": 5.0}


def _case(length_in, target_r_in, r_outer_in=1.0, r_inner_in=0.9, paper=None, control=None):
    plant = dict(COMMON)
    plant.update({"length_m": length_in * IN, "target_r_m": target_r_in * IN,
                  "r_outer_m": r_outer_in * IN, "r_inner_m": r_inner_in * IN})
    ctl = dict(COMMON_CONTROL)
    ctl.update(control or {})
    return {"plant": plant, "paper": dict(paper or {}), "control": ctl,
            "inches": {"length": length_in, "target_r": target_r_in,
                       "r_outer": r_outer_in, "r_inner": r_inner_in}}


CASES = {
    # text: c1 = c2 = 60/s^2, d1 = d2 = 20/s (caption: 80/s^2, gamma_0 = 28.25/s)
    "fig6": _case(60.0, 65.0, paper={"phi_f_deg": 43.07, "payload_ratio": 11.4, "settling_s": 3.0},
                  control={"c1": 60.0, "c2": 60.0, "d1": 20.0, "d2": 20.0}),
    "fig7": _case(120.0, 130.0, paper={"phi_f_deg": 42.3, "payload_ratio": 5.7, "settling_s": 4.2}),
    "fig8": _case(240.0, 250.0, paper={"phi_f_deg": 34.8, "payload_ratio": 2.85, "settling_s": 5.0}),
    "fig9": _case(360.0, 370.0, 2.0, 1.9,
                  paper={"phi_f_deg": 41.2, "payload_ratio": 0.925, "settling_s": 5.0}),
    "fig10": _case(600.0, 620.0, 2.0, 1.9,
                   paper={"phi_f_deg": 34.2, "payload_ratio": 0.555, "settling_s": 20.0},
                   control={"c1": 10.0, "c2": 10.0, "lambda0": 10.0, "gamma0": 10.5}),
}
# Sampling-rate study: the same arms with the control and measurement held over dt_s.
SAMPLING = {"fig11": ("fig10", 0.010), "fig12": ("fig8", 0.004)}


def case_config(name, **overrides):
    """Plant config (SI keys of sim_plant.nbs_link) of paper case `name` (fig6..fig10)."""
    if name not in CASES:
        from .plant import ConfigError
        raise ConfigError(f"unknown NBS case {name!r} (known: {', '.join(CASES)})")
    cfg = dict(CASES[name]["plant"])
    cfg.update(overrides)
    return cfg
