"""The DBC of a frame layout (cantools' writer) and its strict reader.

The DBC text is the single source of truth of the layout and of the E2E parameters:
the C codecs, the C application and the Python codec all read it back with
:func:`load_dbc`. Every frame carries ``E2EProfile`` (``PROFILE_02``), its 16-bit
``E2EDataID`` and the profile 2 ``E2EDataIDList`` derived from it
(:func:`tflm_codegen.can.e2e.data_id_list`), written as 16 comma-separated hex bytes,
entry ``c`` for counter ``c`` (:func:`format_data_id_list`, read by
:func:`message_data_id_list`).
"""

from __future__ import annotations

from collections import OrderedDict

import cantools
from cantools.database import Message, Node, Signal
from cantools.database.can import Database
from cantools.database.can.formats.dbc.dbc_attribute import DbcAttribute
from cantools.database.can.formats.dbc.dbc_attribute_definition import DbcAttributeDefinition
from cantools.database.can.formats.dbc.dbc_specifics import DbcSpecifics
from cantools.database.conversion import BaseConversion

from tflm_codegen.can.e2e import COUNTER_MODULUS, PROFILE, data_id_list
from tflm_codegen.can.layout import (
    NODE_CONTROLLER,
    NODE_OBSERVER,
    NODE_PLANT,
    FrameLayout,
    SignalLayout,
)

__all__ = ["build_database", "dbc_text", "format_data_id_list", "load_dbc", "message_attribute",
           "message_data_id_list"]


def _definitions() -> OrderedDict[str, DbcAttributeDefinition]:
    definitions: OrderedDict[str, DbcAttributeDefinition] = OrderedDict()
    for name, kind, type_name, default, lo, hi in (
            ("BusType", None, "STRING", "CAN", None, None),
            ("DBName", None, "STRING", "", None, None),
            ("E2EProfile", "BO_", "STRING", "", None, None),
            ("E2EDataID", "BO_", "INT", 0, 0, 0xFFFF),
            ("E2EDataIDList", "BO_", "STRING", "", None, None),
            ("E2EMaxDeltaCounter", "BO_", "INT", 0, 0, 14),
            ("GenMsgTimeoutTime", "BO_", "INT", 0, 0, 65_535)):
        definitions[name] = DbcAttributeDefinition(name, default_value=default, kind=kind,
                                                   type_name=type_name, minimum=lo, maximum=hi)
    return definitions


def _dbc_signal(s: SignalLayout) -> Signal:
    multiplexed = s.mux.startswith("m")
    return Signal(
        s.name, s.start, s.length, byte_order="little_endian", is_signed=s.signed,
        # cantools takes any mapping of choices; its hint says OrderedDict
        conversion=BaseConversion.factory(scale=s.scale, offset=0,
                                          choices=s.choices,  # type: ignore[arg-type]
                                          is_float=False),
        minimum=s.minimum, maximum=s.maximum, unit=s.unit or None, comment=s.comment,
        is_multiplexer=s.mux == "M",
        multiplexer_ids=[int(s.mux[1:])] if multiplexed else None,
        multiplexer_signal="Page" if multiplexed else None)


def build_database(layout: tuple[FrameLayout, ...], name: str,
                   max_counter_delta: int) -> Database:
    """The cantools database of a frame layout.

    Parameters
    ----------
    layout : tuple of FrameLayout
        From :func:`tflm_codegen.can.layout.frame_layout`.
    name : str
        Config name (``DBName``).
    max_counter_delta : int
        ``E2EMaxDeltaCounter`` of the received frames.

    Returns
    -------
    Database
        Messages in layout order; attributes ``E2EProfile``, ``E2EDataID`` and
        ``E2EDataIDList`` (every frame),
        ``E2EMaxDeltaCounter`` (received frames), ``GenMsgTimeoutTime`` (supervised inputs),
        ``GenMsgCycleTime`` (cyclic frames), ``BusType`` and ``DBName``.
    """
    definitions = _definitions()
    fd = any(frame.fd for frame in layout)

    def attribute(key: str, value: int | str) -> DbcAttribute:
        return DbcAttribute(value, definitions[key])

    messages = []
    for frame in layout:
        attributes: OrderedDict[str, DbcAttribute] = OrderedDict()
        attributes["E2EProfile"] = attribute("E2EProfile", PROFILE)
        attributes["E2EDataID"] = attribute("E2EDataID", frame.data_id)
        attributes["E2EDataIDList"] = attribute("E2EDataIDList",
                                                format_data_id_list(data_id_list(frame.data_id)))
        if NODE_OBSERVER in frame.receivers:
            attributes["E2EMaxDeltaCounter"] = attribute("E2EMaxDeltaCounter", max_counter_delta)
        if frame.timeout_ms is not None:
            attributes["GenMsgTimeoutTime"] = attribute("GenMsgTimeoutTime", frame.timeout_ms)
        signals = [_dbc_signal(s) for s in frame.signals]
        for signal in signals:
            signal.receivers.extend(frame.receivers)
        messages.append(Message(
            frame.frame_id, frame.name, frame.length, signals, comment=frame.comment,
            senders=[frame.sender], cycle_time=frame.cycle_ms,
            dbc_specifics=DbcSpecifics(attributes=attributes),
            is_extended_frame=frame.extended, is_fd=frame.fd, sort_signals=None))
    nodes = [Node(NODE_PLANT, comment="drive I/O: slider encoder and tip deflection sensor"),
             Node(NODE_CONTROLLER, comment="motion controller: force, commands"),
             Node(NODE_OBSERVER, comment=f"{name} vibration observer (tflm-codegen)")]
    database_attributes: OrderedDict[str, DbcAttribute] = OrderedDict()
    database_attributes["BusType"] = DbcAttribute("CAN FD" if fd else "CAN",
                                                  definitions["BusType"])
    database_attributes["DBName"] = DbcAttribute(name, definitions["DBName"])
    return Database(messages=messages, nodes=nodes, version="",
                    dbc_specifics=DbcSpecifics(attributes=database_attributes,
                                               attribute_definitions=definitions),
                    sort_signals=None)


def dbc_text(layout: tuple[FrameLayout, ...], name: str, max_counter_delta: int) -> str:
    """The DBC file of a frame layout (cantools' writer; deterministic)."""
    return build_database(layout, name, max_counter_delta).as_dbc_string(sort_signals=None)


def load_dbc(text: str) -> Database:
    """Parse DBC text with cantools in strict mode (overlapping signals are errors)."""
    db = cantools.database.load_string(text, database_format="dbc", strict=True,
                                       sort_signals=None)
    assert isinstance(db, Database), "database_format='dbc' loads a CAN database"
    return db


def message_attribute(message: Message, name: str) -> int:
    """The integer value of the DBC attribute ``name`` (``E2EDataID``, ``GenMsgTimeoutTime``
    ...) of a frame of a DBC read by :func:`load_dbc` (every frame there carries the DBC's
    attributes).

    Raises
    ------
    KeyError
        The frame has no such attribute.
    """
    if message.dbc is None:
        raise KeyError(f"{message.name}: no DBC attributes")
    return int(message.dbc.attributes[name].value)


def format_data_id_list(data_ids: tuple[int, ...]) -> str:
    """The DBC text of a DataIDList: ``0x71,0x5E,...`` (16 bytes, entry ``c`` for counter c)."""
    return ",".join(f"0x{d:02X}" for d in data_ids)


def message_data_id_list(message: Message) -> tuple[int, ...]:
    """The profile 2 DataIDList of a frame of a DBC read by :func:`load_dbc` (attribute
    ``E2EDataIDList``).

    Raises
    ------
    KeyError
        The frame has no ``E2EDataIDList``.
    ValueError
        It is not 16 comma-separated bytes.
    """
    if message.dbc is None:
        raise KeyError(f"{message.name}: no DBC attributes")
    text = str(message.dbc.attributes["E2EDataIDList"].value)
    data_ids = tuple(int(item, 0) for item in text.split(","))
    if len(data_ids) != COUNTER_MODULUS or not all(0 <= d <= 0xFF for d in data_ids):
        raise ValueError(f"{message.name}: E2EDataIDList {text!r} is not "
                         f"{COUNTER_MODULUS} comma-separated bytes")
    return data_ids
