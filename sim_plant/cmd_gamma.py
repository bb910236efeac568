"""`flexarm-plant gamma`: Gamma(eta) of the one-link arm (De Luca-Siciliano section 4)."""
from flexarm_protocol.cli import UsageError, print_json

import sim_plant

HELP = "Gamma(eta) along the one-link arm and its first zero eta* (ft)"


def add_arguments(parser):
    parser.add_argument("--model", default="one_link", help="one_link (the only model with Gamma)")
    parser.add_argument("--config", action="append", default=[], metavar="KEY=VALUE",
                        help="one_link configuration override, e.g. load_scale=2")
    parser.add_argument("--samples", type=int, default=101, help="number of eta samples on [0, L]")
    parser.add_argument("--json", action="store_true", help="print one JSON object")


def run(args):
    if args.model != "one_link":
        raise UsageError(f"gamma is defined for model one_link, not {args.model!r}")
    if args.samples < 2:
        raise UsageError("--samples must be >= 2")
    cfg = sim_plant.parse_config(args.config)
    cfg.setdefault("noise", "0")
    out = sim_plant.gamma_samples(count=args.samples, **cfg)
    out["model"] = args.model
    out["paper_eta_star_ft"] = 0.934
    if args.json:
        print_json(out)
    else:
        print(f"eta* = {out['eta_star_ft']:.4f} ft (paper: 0.934 ft)")
        for e, g in zip(out["eta_ft"], out["gamma"]):
            print(f"{e:8.4f} ft  {g: .6f}")
    return 0
