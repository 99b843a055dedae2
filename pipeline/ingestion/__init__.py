"""Reading a raw drive into SI signals: checks, conversion, speed and distance, profile."""
