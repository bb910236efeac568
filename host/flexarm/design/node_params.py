"""Parameter sets for the node computed on the host (design-time math in double):
the one-link inversion model (flexarm.design.ctl_model) and the plant's device scales, as
{parameter name: raw value} ready for Client.set_raw / SilNode.set_raw."""
from flexarm.design import ctl_model, edge
from flexarm_protocol.params import lookup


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
            out[f"inv.{name}.m{m + 1}"] = v
    return out


def device_params(plant):
    """The node's edge conversions for a sim_plant plant (flexarm.design.edge): encoder
    scale, amplifier type and DAC counts per SI unit, per joint -> {name: raw}."""
    return {name: lookup(name).to_raw(v) if name != "node.joints" else v
            for name, v in edge.node_values(plant).items() if not name.startswith("conv.acc_per_count")}


def one_link_inversion(plant, eta=0.0, **kw):
    """Device and inversion parameters for the one-link arm (joint output eta = 0)."""
    out = device_params(plant)
    out.update(inversion_params(ctl_model.inversion_model(plant, eta=eta, **kw)))
    return out
