"""CAN identifiers of the PowerCube protocol and module-id arithmetic (ref §1).

A frame's id names its direction and kind: ``0x0E0 + id`` host → module commands, SET and
motion; ``0x0C0 + id`` GET; ``0x0A0 + id`` replies; ``0x100`` broadcasts (never answered).
"""

from __future__ import annotations

from typing import Final

#: Host → module commands, parameter writes and motion commands: ``0x0E0 + id``.
ID_PUT: Final = 0x0E0
#: Host → module parameter reads: ``0x0C0 + id``.
ID_GET: Final = 0x0C0
#: Module → host replies: ``0x0A0 + id``.
ID_ACK: Final = 0x0A0
#: Host → all modules broadcast, never answered.
ID_ALL: Final = 0x100
#: Module → host "MSGID_STATE" frames, ``0x060 + id``: when a module sends them is unknown
#: (ref §1, U). The driver logs them and never relies on them.
ID_STATE: Final = 0x060
#: Module ids are 1…31 (ref §1).
MIN_MODULE_ID: Final = 1
MAX_MODULE_ID: Final = 31
#: Mask that, with :data:`ID_ACK`, passes exactly 0x0A0…0x0BF (ref §1).
ID_BASE_MASK: Final = 0x7E0


def check_module_id(module: int) -> int:
    """Return ``module`` if it is a valid id 1…31 (ref §1), else raise ValueError."""
    if not isinstance(module, int) or not MIN_MODULE_ID <= module <= MAX_MODULE_ID:
        raise ValueError(f"module id {module!r} is outside 1…31 (protocol reference §1)")
    return module


def reply_id(module: int) -> int:
    """The CAN id a module answers on: ``0x0A0 + id`` (ref §1)."""
    return ID_ACK + check_module_id(module)


def module_of_reply(arbitration_id: int) -> int | None:
    """The module id of a reply frame id 0x0A1…0x0BF, or None (ref §1)."""
    if arbitration_id & ID_BASE_MASK == ID_ACK and arbitration_id != ID_ACK:
        return arbitration_id - ID_ACK
    return None
