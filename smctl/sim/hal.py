"""The firmware's HAL implemented by the simulated plant and sensors: what the drive reads and writes.

Sensors are quantised as the hardware would: an encoder reads ``floor(q / LSB)`` counts (LSB =
2 pi / 2**encoder_bits), the phase-current ADC ``round(i / LSB) + mid-scale``, clamped to its
range, with optional Gaussian noise before the conversion; the force sensor ``round(F / 2**-10 N)``
in 16 bits. The firmware's current reference goes back through ``write_current_ref``; frames go
out on the timed bus as the node ``drive`` at the HAL's current time ``now_ns`` (set by the run).

:class:`SimHal` is one joint's drive (``firmware_model.hal.Hal``); :class:`WsHal` is the work-space
controller node's, which reads both joints and the force sensor.
"""

from __future__ import annotations

import math

from smctl.runlog.contract import F_LSB


class SimHal:
    """The drive's HAL for joint ``j``, implemented by the simulated plant and sensors."""

    def __init__(self, plant, j, enc_lsb, adc_lsb, adc_bits, noise_rms, rng, bus):
        self.q = plant.q
        self.plant = plant
        self.j = j
        self.inv_enc = 1.0 / enc_lsb
        self.inv_adc = 1.0 / adc_lsb
        self.adc_offset = 1 << (adc_bits - 1)
        self.adc_max = (1 << adc_bits) - 1
        self.noise = noise_rms
        self.rng = rng
        self.bus = bus
        self.now_ns = 0
        self.iref_raw = 0

    def read_encoder(self):
        return math.floor(self.plant.q[self.j] * self.inv_enc)

    def read_current_adc(self):
        i = self.plant.cur[self.j]
        if self.noise:
            i += self.rng.gauss(0.0, self.noise)
        c = math.floor(i * self.inv_adc + 0.5) + self.adc_offset
        if c < 0:
            return 0
        if c > self.adc_max:
            return self.adc_max
        return c

    def write_current_ref(self, iref_raw):
        self.iref_raw = iref_raw

    def can_send(self, can_id, data):
        self.bus.send(self.now_ns, "drive", can_id, data)


class WsHal:
    """HAL of the controller node: both joints' encoders, ADCs, current outputs; the force sensor."""

    def __init__(self, plant, enc_lsb, adc_lsb, adc_bits, bus):
        self.plant = plant
        self.inv_enc = 1.0 / enc_lsb
        self.inv_adc = 1.0 / adc_lsb
        self.adc_offset = 1 << (adc_bits - 1)
        self.adc_max = (1 << adc_bits) - 1
        self.bus = bus
        self.now_ns = 0
        self.iref_raw = [0, 0]

    def read_encoder_j(self, j):
        return math.floor(self.plant.q[j] * self.inv_enc)

    def read_current_adc_j(self, j):
        c = math.floor(self.plant.cur[j] * self.inv_adc + 0.5) + self.adc_offset
        return 0 if c < 0 else (self.adc_max if c > self.adc_max else c)

    def read_force(self, i):
        """Force sensor on the tip, 16 bits at 2**-10 N."""
        c = math.floor(self.plant.force[i] / F_LSB + 0.5)
        return -32768 if c < -32768 else (32767 if c > 32767 else c)

    def write_current_ref_j(self, j, raw):
        self.iref_raw[j] = raw

    # the drive-node base class' single-axis HAL, unused by the work-space tick
    def read_encoder(self):
        return self.read_encoder_j(0)

    def read_current_adc(self):
        return self.read_current_adc_j(0)

    def write_current_ref(self, raw):
        self.iref_raw[0] = raw

    def can_send(self, can_id, data):
        self.bus.send(self.now_ns, "drive", can_id, data)
