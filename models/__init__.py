"""Robot description files shipped inside the wheel as ``rrr_pin.models``."""
