"""`flexarm-plant static`: the NBS link's static pose for a target (Lee et al., eqs. 24-29)."""
from flexarm_protocol.cli import UsageError, print_json

import sim_plant

HELP = "static pose of the NBS link for its target: slide d, final joint angles, payload ratio"


def add_arguments(parser):
    parser.add_argument("--model", required=True, help="nbs_link (the only model with a target)")
    parser.add_argument("--case", metavar="FIG",
                        help="start from a paper case: fig6, fig7, fig8, fig9, fig10 "
                             "(sim_plant.nbs_cases; --config overrides it)")
    parser.add_argument("--config", action="append", default=[], metavar="KEY=VALUE",
                        help="plant configuration in SI (repeatable), e.g. length_m=3.048, "
                             "target_r_m=3.302, payload_n=177.93, elements=12")
    parser.add_argument("--json", action="store_true", help="print one JSON object")


def run(args):
    if args.model != "nbs_link":
        raise UsageError(f"static is defined for model nbs_link, not {args.model!r}")
    from sim_plant import nbs_cases
    cfg = nbs_cases.case_config(args.case) if args.case else {}
    cfg.update(sim_plant.parse_config(args.config))
    cfg.setdefault("noise", "0")
    plant = sim_plant.make_plant("nbs_link", **cfg)
    out = {"model": "nbs_link", **plant.static_pose()}
    if args.case:
        out["case"] = args.case
        out["paper"] = dict(nbs_cases.CASES[args.case]["paper"])
    if args.json:
        print_json(out)
    else:
        print(f"d = {out['d_m']:.5f} m   theta^f = {out['theta_f_deg']:.3f} deg   "
              f"phi^f = {out['phi_f_deg']:.3f} deg")
        print(f"payload ratio R = {out['payload_ratio']:.4f}   tip deflection = "
              f"{out['tip_deflection_m']:.5f} m   (l + d = {out['l_plus_d_m']:.5f} m)")
        if args.case:
            pp = out["paper"]
            print(f"paper ({args.case}): phi^f = {pp['phi_f_deg']} deg, R = {pp['payload_ratio']}")
    return 0
