"""Software-in-the-loop emulator of an ArduSub autopilot on a REMUS 100-class AUV."""

__version__ = "0.1.0"
