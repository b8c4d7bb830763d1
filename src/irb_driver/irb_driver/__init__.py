"""ABB robot controllers over EGM: the codec (egm), the sensor-side session (session), the driver node and a fake
controller for tests."""
