"""What a resolved spec holds: everything a run needs, computed and checked before anything is written."""

from __future__ import annotations

from dataclasses import dataclass, field

from firmware_model.params import Compiled

from smctl.spec.experiment import Spec


@dataclass
class AxisResolved:
    index: int
    node_id: int
    law: str
    gain_nominal: float
    pole: float | None  # 1 - T d of the law (eq17/eq42)
    robust_range: tuple[float, float] | None  # stable range of true/nominal gain ratio r (eq42)
    compiled: Compiled
    firmware_law: str  # law the firmware runs ("off" for eq17)

    def as_dict(self) -> dict:
        return {
            "axis": self.index,
            "node_id": self.node_id,
            "law": self.law,
            "nominal_gain": self.gain_nominal,
            "closed_loop_pole": self.pole,
            "robust_gain_ratio_range": list(self.robust_range) if self.robust_range else None,
            "firmware_law": self.firmware_law,
            "registers": self.compiled.named(),
            "q_formats": self.compiled.formats,
            "lsb": self.compiled.lsb,
            "accumulator_headroom_bits": self.compiled.headroom_bits,
            "tap_error_bound_lsb": self.compiled.coef_error_lsb,
            "taps": self.compiled.taps_si,
        }


@dataclass
class Resolved:
    spec: Spec
    file: str
    runs_on: str  # "fixed" | "float"
    T_ns: int
    n_ticks: int
    host_ns: int
    bit_ns: int
    hb_ns: int
    axes: list[AxisResolved]
    bus_bits_per_s_worst: float
    bus_load_worst: float  # fraction of the bitrate
    frames_per_s: float
    notes: list[str] = field(default_factory=list)

    # axis 0 shortcuts (single-axis code and reports)
    @property
    def compiled(self) -> Compiled:
        return self.axes[0].compiled

    @property
    def pole(self):
        return self.axes[0].pole

    @property
    def robust_range(self):
        return self.axes[0].robust_range

    @property
    def firmware_law(self):
        return self.axes[0].firmware_law

    @property
    def gain_nominal(self):
        return self.axes[0].gain_nominal

    def as_dict(self) -> dict:
        return {
            "runs_on": self.runs_on,
            "T_ns": self.T_ns,
            "n_ticks": self.n_ticks,
            "host_period_ns": self.host_ns,
            "bit_ns": self.bit_ns,
            "heartbeat_ns": self.hb_ns,
            "frames_per_s": self.frames_per_s,
            "bus_load_worst_case": self.bus_load_worst,
            "axes": [a.as_dict() for a in self.axes],
            # axis 0, flat (single-axis readers)
            **{k: v for k, v in self.axes[0].as_dict().items() if k not in ("axis",)},
        }
