"""The node's edge conversions, SI <-> device counts, for a sim_plant plant: written once.

The device numbers (ADC and DAC full scales, volts, g) are the plant's (sim_plant.devices);
the plant's configuration gives the rest (encoder counts per revolution, accelerometer
sensitivity, tachometer gain, strain full scale, amplifier type and gain). The formulas
are the ones the node's conv.* and amp.* parameters hold (firmware/app: raw * scale):

    encoder      rad per count          2 pi / cpr
    accelerometer  m/s^2 per ADC count  g0 * ADC full scale V / (sensitivity V/g * 32767)
    tachometer   rad/s per ADC count    ADC full scale V / 32767 / (V per rad/s)
    strain gauge N m per ADC count      full scale N m / 32767
    amplifier    DAC counts per SI unit 32767 / 10 V / (SI unit per V); a command's code
                 is round(SI / (SI per V) / 10 V * 32767), clamped to +-32767

Users: the parameter sets of the node (flexarm.design.node_params, flexarm.experiments.
scenario) and the SIL twin loop (flexarm.sil.core_loop, DeviceScales).
"""
import math

from sim_plant import devices as dev


def encoder_cpr(plant, j):
    """Encoder counts per revolution of joint j (a model-wide encoder_cpr wins when > 0)."""
    c = plant.config
    return c.get("encoder_cpr") or c[f"encoder_cpr_{j + 1}"]


def amplifier(plant, j):
    """(mode, SI unit per volt) of joint j's amplifier: velocity (rad/s per V) or torque (N m per V)."""
    mode = plant.amplifier_modes[j]
    key = "velocity_per_volt" if mode == "velocity" else "torque_per_volt"
    c = plant.config
    return mode, c[f"{key}_{j + 1}"] if plant.joint_count > 1 and f"{key}_{j + 1}" in c else c[key]


def rad_per_count(cpr):
    return 2 * math.pi / cpr


def mps2_per_count(sensitivity_v_per_g):
    # the ADC's full scale over the sensor's V/g (the sensor's range only clips the signal)
    return dev.G0 * dev.ACCEL_ADC_FULL_SCALE_V / (sensitivity_v_per_g * float(dev.ADC_FULL_SCALE_CODE))


def rad_s_per_count(v_per_rad_s):
    return dev.TACHO_ADC_FULL_SCALE_V / dev.ADC_FULL_SCALE_CODE / v_per_rad_s


def nm_per_strain_count(full_scale_nm):
    return full_scale_nm / dev.ADC_FULL_SCALE_CODE


def dac_per_unit(si_per_volt):
    return dev.DAC_FULL_SCALE_CODE / dev.DAC_FULL_SCALE_V / si_per_volt


def dac_code(si, si_per_volt):
    """The amplifier's DAC code for an SI command (rounded, clamped to +-32767)."""
    fs = dev.DAC_FULL_SCALE_CODE
    return int(max(-fs, min(fs, round(si / si_per_volt / dev.DAC_FULL_SCALE_V * fs))))


def node_values(plant):
    """The node's device-edge parameters for the plant, SI (enum by name), by table name:
    node.joints and, per joint, amp.type, conv.enc_rad_per_count, conv.acc_per_count,
    amp.dac_per_unit."""
    out = {"node.joints": plant.joint_count}
    for j in range(plant.joint_count):
        mode, per_volt = amplifier(plant, j)
        out.update({f"amp.type.j{j + 1}": mode,
                    f"conv.enc_rad_per_count.j{j + 1}": rad_per_count(encoder_cpr(plant, j)),
                    f"conv.acc_per_count.j{j + 1}": mps2_per_count(plant.config["accel_sensitivity"]),
                    f"amp.dac_per_unit.j{j + 1}": dac_per_unit(per_volt)})
    return out


class DeviceScales:
    """SI <-> device conversions of a plant, per joint, for the SIL twin loop."""

    def __init__(self, plant):
        cfg = plant.config
        n = self.n = plant.joint_count
        self.amp = list(plant.amplifier_modes)
        self.rad_per_count = [rad_per_count(encoder_cpr(plant, j)) for j in range(n)]
        self.mps2_per_count = mps2_per_count(cfg["accel_sensitivity"])
        self.rad_s_per_count = rad_s_per_count(cfg["tacho_v_per_rad_s"])
        self.nm_per_strain_count = nm_per_strain_count(cfg["strain_full_scale"])
        self.si_per_volt = [amplifier(plant, j)[1] for j in range(n)]

    def inputs(self, r):
        """Sensor readings (sim_plant.SensorReadings) -> SI inputs of the controller."""
        return {"theta": [r.encoder[j] * self.rad_per_count[j] for j in range(self.n)],
                "omega": [r.tacho[j] * self.rad_s_per_count for j in range(self.n)],
                "tip_acc": [r.accel[j] * self.mps2_per_count for j in range(self.n)],
                "strain": [r.strain[j] * self.nm_per_strain_count for j in range(len(r.strain))]}

    def codes(self, cmds):
        """SI commands -> DAC codes."""
        return [dac_code(c, self.si_per_volt[j]) for j, c in enumerate(cmds)]
