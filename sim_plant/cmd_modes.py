"""`flexarm-plant modes`: natural frequencies and damping ratios of an emulated arm."""
from flexarm_protocol.cli import UsageError, print_json

import sim_plant
from sim_plant import modal

HELP = "natural frequencies (Hz) and damping ratios of the emulated arm, ascending"


def add_arguments(parser):
    parser.add_argument("--model", required=True, help="one_link | two_link | nbs_link")
    parser.add_argument("--config", action="append", default=[], metavar="KEY=VALUE",
                        help="plant configuration override (repeatable), e.g. elbow_deg=90, "
                             "joints=locked|free|servo")
    parser.add_argument("--json", action="store_true", help="print one JSON object")


def run(args):
    if args.model not in sim_plant.MODELS:
        raise UsageError(f"unknown model {args.model!r} (known: {', '.join(sim_plant.MODELS)})")
    cfg = sim_plant.parse_config(args.config)
    cfg.setdefault("noise", "0")
    plant = sim_plant.make_plant(args.model, **cfg)
    freqs, zetas = plant.modes()
    out = {
        "model": args.model,
        "joints": plant.config["joints"],
        "frequencies_hz": [float(f) for f in freqs],
        "damping_ratios": [float(z) for z in zetas],
        "damped_frequencies_hz": [float(f) for f in modal.damped_hz(freqs, zetas)],
    }
    if args.model == "two_link":
        out["elbow_deg"] = plant.true_state()["elbow_deg"]
    if args.json:
        print_json(out)
    else:
        for f, z, fd in zip(out["frequencies_hz"], out["damping_ratios"],
                            out["damped_frequencies_hz"]):
            print(f"{f:10.4f} Hz  zeta {z:7.4f}  damped {fd:10.4f} Hz")
    return 0
