"""Parameter sets for the node computed on the host (design-time math in double):
the one-link inversion model (flexarm.design.ctl_model) and the plant's device scales, as
{parameter name: raw value} ready for Client.set_raw / SilNode.set_raw."""
import math

from flexarm.design import ctl_model
from flexarm_protocol.params import lookup

DAC_FS = 32767
DAC_V = 10.0


def inversion_params(model):
    """flexarm.twins.inversion.InversionModel -> {inv.* name: raw} (enable not included)."""
    r = model.raw()
    out = {f"inv.{k}": r[k] for k in ("n_modes", "b11_0", "m_link", "m_load", "j_load", "length",
                                      "eta", "gamma_margin", "kp", "kv")}
    out["inv.use_damping"] = int(r["use_damping"])
    out["inv.form"] = r["form"]
    for k in ("dk_theta", "dk_theta_dot", "dk_tau", "amp_pole"):
        out[f"inv.{k}"] = r[k]
    for name in ("phi_e", "dphi_e", "sigma", "k", "f", "phi_eta", "dk_delta", "dk_delta_dot"):
        for m, v in enumerate(r[name]):
            out[f"inv.{name}.m{m}"] = v
    return out


def device_params(plant):
    """The node's edge conversions for a sim_plant plant: encoder scale, amplifier type
    and DAC counts per SI unit, per joint -> {name: raw}."""
    cfg = plant.config
    out = {"node.joints": plant.joint_count}
    for j in range(plant.joint_count):
        cpr = cfg.get("encoder_cpr") or cfg.get(f"encoder_cpr_{j + 1}")
        out[f"conv.enc_rad_per_count.j{j + 1}"] = lookup(f"conv.enc_rad_per_count.j{j + 1}").to_raw(2 * math.pi / cpr)
        amp = plant.amplifier_modes[j]
        out[f"amp.type.j{j + 1}"] = 0 if amp == "velocity" else 1
        key = "velocity_per_volt" if amp == "velocity" else "torque_per_volt"
        per_volt = cfg.get(f"{key}_{j + 1}", cfg.get(key))
        out[f"amp.dac_per_unit.j{j + 1}"] = lookup(f"amp.dac_per_unit.j{j + 1}").to_raw(DAC_FS / DAC_V / per_volt)
    return out


def one_link_inversion(plant, eta=0.0, **kw):
    """Device and inversion parameters for the one-link arm (joint output eta = 0)."""
    out = device_params(plant)
    out.update(inversion_params(ctl_model.inversion_model(plant, eta=eta, **kw)))
    return out
