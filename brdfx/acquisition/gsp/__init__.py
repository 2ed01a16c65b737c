"""GSP/1 goniospectrophotometers: the protocol, the pyusb host driver and the virtual instrument's firmware.
"""
