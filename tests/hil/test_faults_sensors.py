"""HIL: the sensor plausibility rows of the fault table against flexarm-fw on vcan0
(see test_faults_bus.py for the set-up)."""


import fault_cases as fc


def test_encoder_jump(rig):
    print("HIL encoder jump: detection %d, reaction %d ticks" % fc.row_encoder_jump(rig))


def test_accelerometer_saturated(rig):
    print("HIL accel saturated: detection %d, reaction %d ticks" % fc.row_accel_saturated(rig))


def test_accelerometer_stuck(rig):
    print("HIL accel stuck: detection %d, reaction %d ticks" % fc.row_accel_stuck(rig))


def test_accelerometer_noise_filtered(rig):
    fc.row_accel_noise_filtered(rig)
