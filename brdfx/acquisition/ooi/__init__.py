"""Ocean Optics USB2000/USB4000 spectrometers: the OOI protocol driver over pyusb and its USB-level emulation.
"""
