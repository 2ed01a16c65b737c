"""A virtual USB bus for pyusb: devices emulated at the USB level behind a ``usb.backend.IBackend``.

Drivers find and talk to an emulated device exactly as to hardware -- ``usb.core.find(...,
backend=VirtualUSBBackend([...]))``, ``set_configuration``, string descriptors read by GET_DESCRIPTOR
control transfers, ``dev.write``/``dev.read`` on bulk endpoints -- so the test suite runs the real
pyusb code path. (The idea follows pyftdi's virtual USB backend.)

A :class:`VirtualDevice` holds the descriptors and strings; a firmware subclass implements
:meth:`VirtualDevice.on_bulk_out` and answers with :meth:`VirtualDevice.respond`. Responses become
readable after a delay (integration, motion), scaled by ``delay_scale`` (0: no waiting), and a read
that would wait longer than its timeout fails with ``USBTimeoutError`` as libusb does.

Faults are requested with a :class:`Faults` spec and raised as the errors libusb reports
(``USBError(strerror, libusb_code, errno)``):

* ``access``: opening fails with EACCES (13) -- no permission on the device node;
* ``busy``: claiming the interface fails with EBUSY (16) -- another program holds it;
* ``disconnect@N``: the device leaves the bus instead of delivering reading N+1 (ENODEV, 19);
* ``timeout@N``: reading N+1 is never answered (the host's read times out, ETIMEDOUT 110);
* ``stall@N``: the IN endpoint halts instead of delivering reading N+1 (EPIPE, 32) until the host
  clears the halt; the firmware then answers again;
* ``garbage@N``: reading N+1 is answered with bytes that are not a valid response.

"Readings" are spectra the firmware delivers since power-on (dark and reference readings included).
"""

from __future__ import annotations

import errno
import random
import time
from collections import deque
from dataclasses import dataclass, field
from types import SimpleNamespace

import usb.backend
import usb.core

from brdfx.errors import DeviceError

# libusb error codes (libusb.h) and the strings pyusb's libusb1 backend gives them
_LIBUSB = {
    errno.EIO: (-1, "Input/output error"),
    errno.EACCES: (-3, "Access denied (insufficient permissions)"),
    errno.ENODEV: (-4, "No such device (it may have been disconnected)"),
    errno.ENOENT: (-5, "Entity not found"),
    errno.EBUSY: (-6, "Resource busy"),
    errno.ETIMEDOUT: (-7, "Operation timed out"),
    errno.EOVERFLOW: (-8, "Overflow"),
    errno.EPIPE: (-9, "Pipe error"),
}

DESC_DEVICE, DESC_CONFIG, DESC_STRING, DESC_INTERFACE, DESC_ENDPOINT = 1, 2, 3, 4, 5
GET_STATUS, GET_DESCRIPTOR, GET_CONFIGURATION = 0x00, 0x06, 0x08
LANGID_EN_US = 0x0409
READING_FAULTS = ("disconnect", "timeout", "stall", "garbage")


def usb_error(code: int) -> usb.core.USBError:
    """The exception pyusb's libusb1 backend raises for errno ``code``."""
    libusb_code, text = _LIBUSB[code]
    cls = usb.core.USBTimeoutError if code == errno.ETIMEDOUT else usb.core.USBError
    return cls(text, libusb_code, code)


@dataclass(frozen=True)
class Faults:
    """Faults to inject: ``access``, ``busy`` and reading faults ``kind@N`` (see the module docstring)."""

    access: bool = False
    busy: bool = False
    reading: dict[str, int] = field(default_factory=dict)  # kind -> N readings delivered first

    @classmethod
    def parse(cls, specs: list[str] | str | None) -> "Faults":
        if not specs:
            return cls()
        items = [s.strip() for spec in ([specs] if isinstance(specs, str) else specs)
                 for s in spec.split(",") if s.strip()]
        access = busy = False
        reading: dict[str, int] = {}
        for item in items:
            kind, _, n = item.partition("@")
            if kind in ("access", "busy") and not n:
                access, busy = access or kind == "access", busy or kind == "busy"
            elif kind in READING_FAULTS and n.isdigit():
                reading[kind] = int(n)
            else:
                raise DeviceError(f"--fault {item!r}: expected access, busy, or "
                                 f"{'|'.join(READING_FAULTS)}@N (N readings delivered first)")
        return cls(access, busy, reading)



@dataclass(frozen=True)
class EndpointSpec:
    address: int
    attributes: int = 0x02  # bulk
    max_packet: int = 512
    interval: int = 0


class _Pending:
    __slots__ = ("data", "ready_at")

    def __init__(self, data: bytes, ready_at: float):
        self.data = bytearray(data)
        self.ready_at = ready_at


class VirtualDevice:
    """A USB device's descriptors, strings and endpoint queues; firmware subclasses add behaviour."""

    vendor_id = 0
    product_id = 0
    bcd_device = 0x0100
    bcd_usb = 0x0200
    device_class = 0xFF
    max_packet0 = 64
    speed = 3  # libusb: 1 low, 2 full, 3 high
    has_serial_string = True  # iSerialNumber = 3, else 0 (no serial string descriptor)
    endpoints: tuple[EndpointSpec, ...] = ()

    def __init__(self, manufacturer: str, product: str, serial_number: str, *, faults: Faults | None = None,
                 delay_scale: float = 1.0, bus: int = 1, address: int = 2):
        self.strings = {1: manufacturer, 2: product, 3: serial_number}
        self.faults = faults or Faults()
        self.delay_scale = float(delay_scale)
        self.bus, self.address = bus, address
        self.connected = True
        self.configuration = 0
        self.claimed: set[int] = set()
        self.halted: set[int] = set()
        self.readings_delivered = 0
        self._reading_faults = dict(self.faults.reading)
        self._in: dict[int, deque[_Pending]] = {ep.address: deque() for ep in self.endpoints if ep.address & 0x80}
        self._rng = random.Random(serial_number)

    # -- firmware interface ------------------------------------------------------------------------
    def on_bulk_out(self, endpoint: int, data: bytes) -> None:
        """Firmware: a bulk OUT transfer arrived."""
        raise NotImplementedError

    def respond(self, endpoint: int, data: bytes, delay_s: float = 0.0) -> None:
        """Firmware: queue ``data`` on an IN endpoint, readable ``delay_s`` (scaled) from now."""
        self._in[endpoint].append(_Pending(data, time.monotonic() + delay_s * self.delay_scale))

    def deliver_reading(self, parts: list[tuple[int, bytes]], delay_s: float) -> None:
        """Firmware: queue a spectrum reading (data per IN endpoint), or apply the fault requested for
        this reading instead."""
        fault = next((k for k, n in self._reading_faults.items() if n == self.readings_delivered), None)
        if fault is not None and fault != "disconnect":
            del self._reading_faults[fault]  # one-shot; a disconnected device stays gone
        if fault == "disconnect":
            self.connected = False
            return
        if fault == "timeout":
            return
        if fault == "stall":
            self.halted.add(parts[0][0])
            return
        if fault == "garbage":
            parts = [(ep, self._rng.randbytes(len(data))) for ep, data in parts]
        self.readings_delivered += 1
        for endpoint, data in parts:
            self.respond(endpoint, data, delay_s)

    def sleep(self, seconds: float) -> None:
        """Firmware: block for ``seconds`` of instrument time (scaled by ``delay_scale``)."""
        if seconds > 0 and self.delay_scale > 0:
            time.sleep(seconds * self.delay_scale)

    # -- descriptors -------------------------------------------------------------------------------
    def device_descriptor(self) -> SimpleNamespace:
        return SimpleNamespace(
            bLength=18, bDescriptorType=DESC_DEVICE, bcdUSB=self.bcd_usb, bDeviceClass=self.device_class,
            bDeviceSubClass=0, bDeviceProtocol=0, bMaxPacketSize0=self.max_packet0, idVendor=self.vendor_id,
            idProduct=self.product_id, bcdDevice=self.bcd_device, iManufacturer=1, iProduct=2,
            iSerialNumber=3 if self.has_serial_string else 0,
            bNumConfigurations=1, address=self.address, bus=self.bus, port_number=1, port_numbers=(1,),
            speed=self.speed)

    def configuration_descriptor(self) -> SimpleNamespace:
        return SimpleNamespace(
            bLength=9, bDescriptorType=DESC_CONFIG, wTotalLength=9 + 9 + 7 * len(self.endpoints),
            bNumInterfaces=1, bConfigurationValue=1, iConfiguration=0, bmAttributes=0x80, bMaxPower=50,
            extra_descriptors=[])

    def interface_descriptor(self) -> SimpleNamespace:
        return SimpleNamespace(
            bLength=9, bDescriptorType=DESC_INTERFACE, bInterfaceNumber=0, bAlternateSetting=0,
            bNumEndpoints=len(self.endpoints), bInterfaceClass=0xFF, bInterfaceSubClass=0,
            bInterfaceProtocol=0, iInterface=0, extra_descriptors=[])

    def endpoint_descriptor(self, index: int) -> SimpleNamespace:
        ep = self.endpoints[index]
        return SimpleNamespace(
            bLength=7, bDescriptorType=DESC_ENDPOINT, bEndpointAddress=ep.address, bmAttributes=ep.attributes,
            wMaxPacketSize=ep.max_packet, bInterval=ep.interval, bRefresh=0, bSynchAddress=0,
            extra_descriptors=[])

    def descriptor_bytes(self, kind: int, index: int, langid: int) -> bytes:
        """The bytes a GET_DESCRIPTOR request returns (USB 2.0 section 9.6)."""
        if kind == DESC_DEVICE:
            d = self.device_descriptor()
            return bytes([18, DESC_DEVICE, d.bcdUSB & 0xFF, d.bcdUSB >> 8, d.bDeviceClass, 0, 0,
                          d.bMaxPacketSize0, d.idVendor & 0xFF, d.idVendor >> 8, d.idProduct & 0xFF,
                          d.idProduct >> 8, d.bcdDevice & 0xFF, d.bcdDevice >> 8, 1, 2, d.iSerialNumber, 1])
        if kind == DESC_CONFIG and index == 0:
            c, i = self.configuration_descriptor(), self.interface_descriptor()
            out = bytes([9, DESC_CONFIG, c.wTotalLength & 0xFF, c.wTotalLength >> 8, 1, 1, 0, 0x80, 50,
                         9, DESC_INTERFACE, 0, 0, i.bNumEndpoints, 0xFF, 0, 0, 0])
            for ep in self.endpoints:
                out += bytes([7, DESC_ENDPOINT, ep.address, ep.attributes, ep.max_packet & 0xFF,
                              ep.max_packet >> 8, ep.interval])
            return out
        if kind == DESC_STRING:
            if index == 0:
                return bytes([4, DESC_STRING, LANGID_EN_US & 0xFF, LANGID_EN_US >> 8])
            if index in self.strings and langid == LANGID_EN_US and (index != 3 or self.has_serial_string):
                text = self.strings[index].encode("utf-16-le")
                return bytes([2 + len(text), DESC_STRING]) + text
        raise usb_error(errno.EPIPE)  # a stalled control request, as hardware answers unknown descriptors

    # -- bulk IN -----------------------------------------------------------------------------------
    def read_in(self, endpoint: int, size: int, timeout_ms: int) -> bytes:
        queue = self._in.get(endpoint)
        if queue is None:
            raise usb_error(errno.EIO)
        timeout_s = (timeout_ms or 1000) / 1000.0
        now = time.monotonic()
        if not queue:
            self.sleep(timeout_s)
            raise usb_error(errno.ETIMEDOUT)
        head = queue[0]
        wait = head.ready_at - now
        if wait > timeout_s:
            self.sleep(timeout_s)
            raise usb_error(errno.ETIMEDOUT)
        if wait > 0:
            time.sleep(wait)
        max_packet = next(ep.max_packet for ep in self.endpoints if ep.address == endpoint)
        n = min(size, len(head.data))
        if n < len(head.data):  # a transfer ends on a packet boundary unless the data runs out
            n -= n % max_packet
        if n == 0:
            raise usb_error(errno.EOVERFLOW)
        chunk = bytes(head.data[:n])
        del head.data[:n]
        if not head.data:
            queue.popleft()
        return chunk


class _Handle:
    __slots__ = ("device",)

    def __init__(self, device: VirtualDevice):
        self.device = device


class VirtualUSBBackend(usb.backend.IBackend):
    """A pyusb backend whose bus holds the given :class:`VirtualDevice` objects."""

    def __init__(self, devices: list[VirtualDevice]):
        super().__init__()
        self.devices = list(devices)

    @staticmethod
    def _live(device: VirtualDevice) -> VirtualDevice:
        if not device.connected:
            raise usb_error(errno.ENODEV)
        return device

    def enumerate_devices(self):
        return iter([d for d in self.devices if d.connected])

    def get_parent(self, dev):
        return None

    def get_device_descriptor(self, dev):
        return dev.device_descriptor()

    def get_configuration_descriptor(self, dev, config):
        if config != 0:
            raise IndexError("configuration index out of range")
        return dev.configuration_descriptor()

    def get_interface_descriptor(self, dev, intf, alt, config):
        if (intf, alt, config) != (0, 0, 0):
            raise IndexError("interface index out of range")
        return dev.interface_descriptor()

    def get_endpoint_descriptor(self, dev, ep, intf, alt, config):
        if (intf, alt, config) != (0, 0, 0) or not 0 <= ep < len(dev.endpoints):
            raise IndexError("endpoint index out of range")
        return dev.endpoint_descriptor(ep)

    def open_device(self, dev):
        self._live(dev)
        if dev.faults.access:
            raise usb_error(errno.EACCES)
        return _Handle(dev)

    def close_device(self, dev_handle):
        dev_handle.device.claimed.clear()

    def set_configuration(self, dev_handle, config_value):
        dev = self._live(dev_handle.device)
        if config_value not in (0, 1):
            raise usb_error(errno.EPIPE)
        dev.configuration = config_value

    def get_configuration(self, dev_handle):
        return self._live(dev_handle.device).configuration

    def set_interface_altsetting(self, dev_handle, intf, altsetting):
        self._live(dev_handle.device)
        if (intf, altsetting) != (0, 0):
            raise usb_error(errno.EPIPE)

    def claim_interface(self, dev_handle, intf):
        dev = self._live(dev_handle.device)
        if dev.faults.busy:
            raise usb_error(errno.EBUSY)
        if intf != 0:
            raise usb_error(errno.ENOENT)
        dev.claimed.add(intf)

    def release_interface(self, dev_handle, intf):
        dev_handle.device.claimed.discard(intf)

    def _bulk_endpoint(self, dev_handle, ep, intf):
        """The device behind a bulk transfer: configured, interface claimed, endpoint not halted."""
        dev = self._live(dev_handle.device)
        if dev.configuration != 1 or intf not in dev.claimed:
            raise usb_error(errno.EIO)
        if ep in dev.halted:
            raise usb_error(errno.EPIPE)
        return dev

    def bulk_write(self, dev_handle, ep, intf, data, timeout):
        dev = self._bulk_endpoint(dev_handle, ep, intf)
        payload = bytes(data)
        dev.on_bulk_out(ep, payload)
        return len(payload)

    def bulk_read(self, dev_handle, ep, intf, buff, timeout):
        dev = self._bulk_endpoint(dev_handle, ep, intf)
        chunk = dev.read_in(ep, len(buff) * buff.itemsize, timeout)
        memoryview(buff).cast("B")[:len(chunk)] = chunk
        return len(chunk)

    def ctrl_transfer(self, dev_handle, bmRequestType, bRequest, wValue, wIndex, data, timeout):
        dev = self._live(dev_handle.device)
        device_to_host = bool(bmRequestType & 0x80)
        standard = (bmRequestType >> 5) & 3 == 0
        if not (standard and device_to_host):
            raise usb_error(errno.EPIPE)
        if bRequest == GET_DESCRIPTOR:
            reply = dev.descriptor_bytes(wValue >> 8, wValue & 0xFF, wIndex)
        elif bRequest == GET_STATUS:
            reply = bytes([0, 0])
        elif bRequest == GET_CONFIGURATION:
            reply = bytes([dev.configuration])
        else:
            raise usb_error(errno.EPIPE)
        n = min(len(reply), len(data) * data.itemsize)
        memoryview(data).cast("B")[:n] = reply[:n]
        return n

    def clear_halt(self, dev_handle, ep):
        self._live(dev_handle.device).halted.discard(ep)

    def reset_device(self, dev_handle):
        dev = self._live(dev_handle.device)
        dev.halted.clear()
        dev.configuration = 0
        for queue in dev._in.values():
            queue.clear()

    def is_kernel_driver_active(self, dev_handle, intf):
        return False

    def detach_kernel_driver(self, dev_handle, intf):
        pass

    def attach_kernel_driver(self, dev_handle, intf):
        pass
