"""The virtual hardware: a pyusb backend that emulates devices at the USB level, and the optical bench they
measure.
"""
