"""Hardware abstraction of the drive: what the firmware may touch.

A real port implements these over the encoder interface, the current ADC, the PWM/current loop
and the CAN controller; the simulation's plant implements them in ``smctl``.
"""

from typing import Protocol


class Hal(Protocol):
    def read_encoder(self) -> int:
        """Absolute encoder position in counts (signed, multi-turn)."""

    def read_current_adc(self) -> int:
        """Phase-current ADC sample in counts (unsigned, mid-scale is zero current)."""

    def write_current_ref(self, iref_raw: int) -> None:
        """Current reference for the inner current loop, Q16 amperes."""

    def can_send(self, can_id: int, data: bytes) -> None:
        """Queue a classic CAN frame with an 11-bit ID for transmission."""


class WorkspaceHal(Protocol):
    """The work-space controller node's hardware: both joints' sensors and current outputs, the tip's
    force sensor (``firmware_model.workspace.WorkspaceNode``)."""

    def read_encoder_j(self, j: int) -> int:
        """Joint ``j``'s absolute encoder position in counts."""

    def read_current_adc_j(self, j: int) -> int:
        """Joint ``j``'s phase-current ADC sample in counts (mid-scale is zero current)."""

    def read_force(self, i: int) -> int:
        """The tip force sensor's axis ``i`` (0 = x, 1 = y), signed 16 bits at 2**-10 N."""

    def write_current_ref_j(self, j: int, iref_raw: int) -> None:
        """Current reference of joint ``j``'s inner current loop, Q16 amperes."""

    def can_send(self, can_id: int, data: bytes) -> None:
        """Queue a classic CAN frame with an 11-bit ID for transmission."""
