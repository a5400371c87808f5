"""Who sent this message: the publisher's GID with every message, for the subscriptions that ask for it.

rclpy 7.1.6's ``MessageInfo`` (the second argument of a two-argument subscription callback) carries the
timestamps and sequence numbers of ``rmw_message_info_t`` but not its ``publisher_gid`` (added to rclpy
later: ros2/rclpy#1465). :class:`GidExecutor` fills the gap: for a subscription marked with
:func:`want_publisher_gid` it takes the message with ``rcl_take_serialized_message`` (through ctypes, from
the rcl library rclpy itself loads), deserialises it with ``rclpy.serialization``, and calls the callback
with ``info["publisher_gid"]`` (16 bytes; with Fast DDS the first 12 are the sending participant's GUID
prefix, one per process). Every other entity is served by the stock SingleThreadedExecutor.

If the library or a symbol cannot be found, :data:`AVAILABLE` is False and the marked subscriptions are
served the stock way (``info`` without ``publisher_gid``).
"""
from __future__ import annotations

import ctypes
import os
import sys
from ctypes import POINTER, Structure, byref, c_bool, c_char_p, c_int, c_int64, c_size_t, c_uint8, c_uint64, c_void_p


from rclpy.exceptions import InvalidHandle
from rclpy.executors import SingleThreadedExecutor, await_or_execute
from rclpy.serialization import deserialize_message

GID_BYTES = 16      # RMW_GID_STORAGE_SIZE in Jazzy
PARTICIPANT_BYTES = 12  # Fast DDS: the GUID prefix, shared by every endpoint of one process (context)


class _Gid(Structure):
    _fields_ = [("implementation_identifier", c_char_p), ("data", c_uint8 * GID_BYTES)]


class _MessageInfo(Structure):  # rmw_message_info_t (Jazzy)
    _fields_ = [("source_timestamp", c_int64), ("received_timestamp", c_int64),
                ("publication_sequence_number", c_uint64), ("reception_sequence_number", c_uint64),
                ("publisher_gid", _Gid), ("from_intra_process", c_bool)]


class _Allocator(Structure):  # rcutils_allocator_t
    _fields_ = [("allocate", c_void_p), ("deallocate", c_void_p), ("reallocate", c_void_p),
                ("zero_allocate", c_void_p), ("state", c_void_p)]


class _Bytes(Structure):  # rcutils_uint8_array_t == rmw_serialized_message_t
    _fields_ = [("buffer", POINTER(c_uint8)), ("buffer_length", c_size_t), ("buffer_capacity", c_size_t),
                ("allocator", _Allocator)]


def _load():
    for folder in (os.path.join(sys.prefix, "lib"), ""):
        try:
            rcl = ctypes.CDLL(os.path.join(folder, "librcl.so"))
            rcutils = ctypes.CDLL(os.path.join(folder, "librcutils.so"))
        except OSError:
            continue
        rcutils.rcutils_get_default_allocator.restype = _Allocator
        rcutils.rcutils_uint8_array_init.argtypes = [POINTER(_Bytes), c_size_t, POINTER(_Allocator)]
        rcutils.rcutils_uint8_array_init.restype = c_int
        rcl.rcl_take_serialized_message.argtypes = [c_void_p, POINTER(_Bytes), POINTER(_MessageInfo), c_void_p]
        rcl.rcl_take_serialized_message.restype = c_int
        return rcl, rcutils
    return None


_LIBS = _load()
AVAILABLE = _LIBS is not None


class _Taker:
    def __init__(self):
        self.rcl, rcutils = _LIBS
        self.allocator = rcutils.rcutils_get_default_allocator()
        self.buf = _Bytes()
        if rcutils.rcutils_uint8_array_init(byref(self.buf), 256, byref(self.allocator)) != 0:
            raise MemoryError("cannot allocate a serialized-message buffer")

    def take(self, sub):
        """(message, info with publisher_gid) or None if nothing was there."""
        info = _MessageInfo()
        if self.rcl.rcl_take_serialized_message(sub.handle.pointer, byref(self.buf), byref(info), None) != 0:
            return None  # RCL_RET_SUBSCRIPTION_TAKE_FAILED: nothing to take (or an error: same to the caller)
        msg = deserialize_message(ctypes.string_at(self.buf.buffer, self.buf.buffer_length), sub.msg_type)
        return msg, {"source_timestamp": info.source_timestamp, "received_timestamp": info.received_timestamp,
                     "publication_sequence_number": info.publication_sequence_number,
                     "publisher_gid": bytes(info.publisher_gid.data)}


def want_publisher_gid(sub):
    """Mark a (two-argument callback) subscription: GidExecutor passes info["publisher_gid"] to it."""
    sub.socbots_publisher_gid = True
    return sub


class GidExecutor(SingleThreadedExecutor):
    """A SingleThreadedExecutor that hands marked subscriptions the publisher's GID."""

    def __init__(self, *args, **kwargs):
        super().__init__(*args, **kwargs)
        self._taker = _Taker() if AVAILABLE else None

    def _take_subscription(self, sub):
        if self._taker is None or not getattr(sub, "socbots_publisher_gid", False):
            return super()._take_subscription(sub)
        try:
            with sub.handle:
                got = self._taker.take(sub)
        except InvalidHandle:  # destroyed meanwhile, as the stock take handles it
            return None
        if got is None:
            return None

        async def _execute():
            await await_or_execute(sub.callback, *got)
        return _execute


def participant(info: dict | None) -> bytes | None:
    """The sending process's id from a message info (None when the GID is not known)."""
    gid = (info or {}).get("publisher_gid")
    return bytes(gid[:PARTICIPANT_BYTES]) if gid else None
