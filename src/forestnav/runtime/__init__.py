"""The machine side: device sources, the actuator over the serial link, and the drive session."""
