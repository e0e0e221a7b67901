"""Firmware backends: what runs the drive firmware in the loop.

A backend makes the firmware nodes of a run from a node id and a HAL (:mod:`smctl.sim.hal`). The
controller kinds (:mod:`smctl.sim.controllers`) drive the nodes through their CAN entry point
``on_can_frame(can_id, data)`` and their control tick ``tick()``, and read the node's state after
each tick for the log and the float shadow:

* a drive node (``firmware_model.drive.DriveNode``): ``err``, ``law.sigma``, ``law.clipped``,
  ``iref``, ``enc``, ``adc``, ``ref_pos``, ``ref_vel``, ``rx_bad``, ``status``;
* a work-space node (``firmware_model.workspace.WorkspaceNode``): ``enc2``, ``adc2``, ``force``,
  ``ref``, ``modes``, ``f_ref``, ``e``, ``sp``, ``sf``, ``branch``, ``clipped2``, ``iref2``, ``x``,
  ``rx_bad``, ``status`` (lists the node replaces every tick rather than changes).

``python`` is the integer-only Python model of ``firmware_model``; another backend (a compiled twin
of the same firmware) registers here under its name and exposes the same attributes.
"""

from __future__ import annotations


class PythonFirmware:
    """The firmware model of ``firmware_model``, run in this process."""

    name = "python"

    def drive_node(self, node_id, hal):
        from firmware_model.drive import DriveNode

        return DriveNode(node_id, hal)

    def workspace_node(self, node_id, hal):
        from firmware_model.workspace import WorkspaceNode

        return WorkspaceNode(node_id, hal)


#: backend name -> class
BACKENDS = {"python": PythonFirmware}


def backend(name="python"):
    """The backend of that name (ValueError naming the known ones otherwise)."""
    try:
        return BACKENDS[name]()
    except KeyError:
        raise ValueError(f"unknown firmware backend {name!r}; expected one of {', '.join(BACKENDS)}") from None
