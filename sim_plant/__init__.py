"""sim_plant: emulator of the flexible arms of the papers (plant, sensors, amplifiers, CAN node)."""
